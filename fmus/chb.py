"""FMU wrapper of :mod:`plants.chb`: single-phase cascaded H-bridge (3 cells) with an L
filter to a sinusoidal grid (paper 001). Exact integration for gates held over a step."""
from functools import partial

from fmus._slave import Integer, CoreSlave
from plants.chb import Chb

N_CELLS = 3  # the FMU's interface is fixed at build time (the core takes any n)


class ChbPlant(CoreSlave):
    description = ("Single-phase grid-connected cascaded H-bridge with 3 cells, an ideal dc "
                   "source per cell and an L filter to a sinusoidal grid (paper 001); exact "
                   "integration for gates held over each step; Lf tunable during a run.")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.bind(Chb(n=N_CELLS))
        for i in range(1, N_CELLS + 1):
            self.parameter(f"Vdc{i}", "V", f"dc voltage of cell {i}", c)
        self.parameter("Lf", "H", "filter inductance (tunable: the -50 % test)", c)
        self.parameter("Rf", "Ohm", "filter resistance", c)
        self.parameter("Vg", "V", "grid voltage amplitude (peak)", c)
        self.parameter("fg", "Hz", "grid frequency", c)
        for i in range(1, N_CELLS + 1):
            for leg in (1, 2):
                self.input(f"S{leg}_{i}", None, f"cell {i} leg {leg} gate: 1 = upper switch on", 0,
                           kind=Integer)
        self.output("i_f", "A", "filter current, converter to grid", partial(getattr, c, "i_f"))
        self.output("v_o", "V", "converter output voltage over the last step", partial(getattr, c, "v_o"))
        for i in range(1, N_CELLS + 1):
            self.output(f"v_c{i}", "V", f"cell {i} output voltage over the last step",
                        partial(getattr, c, f"v_c{i}"))
        self.output("v_g", "V", "grid voltage at the end of the last step", partial(getattr, c, "v_g"))
        self.switch_counters(c, n=4 * N_CELLS)  # cell i, T1..T4 -> switch index 4(i-1)+1..+4
        self._gates = [f"S{leg}_{i}" for i in range(1, N_CELLS + 1) for leg in (1, 2)]

    def step(self, t, h):
        self.core.step(tuple(getattr(self, g) for g in self._gates), t, h)
