"""FMU wrapper of :mod:`plants.vsi_rl`: two-level VSI feeding a star-connected RL load.

Binds FMI names to the core and nothing else. Gates are held over each communication
step, for which the core integrates exactly (with a dead time ``t_dead``, its end and any
current zero inside the step located in closed form); ``van``..``vcn`` are the voltages
applied during the step just completed (exact means over the step).
"""
from functools import partial

from fmus._slave import Integer, CoreSlave
from plants.vsi_rl import VsiRl


class VsiRlPlant(CoreSlave):
    description = ("Two-level three-phase VSI feeding a star-connected RL load with floating "
                   "neutral (paper 002); exact integration for gates held over each step.")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.bind(VsiRl())
        self.parameter("Vdc", "V", "DC-link voltage", c)
        self.parameter("R", "Ohm", "load resistance per phase", c)
        self.parameter("L", "H", "load inductance per phase", c)
        self.parameter("t_dead", "s", "dead time per leg after each gate edge (0: ideal switches); "
                       "the free-wheeling diodes conduct meanwhile", c)
        for x in "abc":
            self.input(f"S{x}", None, f"leg {x} gate: 1 = upper switch on, 0 = lower on", 0,
                       kind=Integer)
        for k, x in enumerate("abc"):
            self.output(f"i{x}", "A", f"phase {x} load current", partial(getattr, c, f"i{x}"))
        for x in "abc":
            self.output(f"v{x}n", "V", f"phase {x} voltage to the load neutral, over the last step",
                        partial(getattr, c, f"v{x}n"))
        self.dead_time_outputs(c)
        self.switch_counters(c)

    def step(self, t, h):
        self.core.step((self.Sa, self.Sb, self.Sc), h)
