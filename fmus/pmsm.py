"""FMU wrapper of :mod:`plants.pmsm`: two-level VSI feeding a PMSM with mechanical dynamics.

The gates and the load torque are held over each communication step; the core integrates
with RK4 at an internal step of at most ``h_int`` (with a dead time ``t_dead``, also cut at
its end and at each diode event, located inside the step).
"""
from functools import partial

from fmus._slave import Boolean, Integer, CoreSlave
from plants.pmsm import Pmsm


class PmsmPlant(CoreSlave):
    description = ("Two-level three-phase VSI feeding a PMSM (paper 000, Table I; Ld may differ "
                   "from Lq) with mechanical dynamics, load torque and friction; RK4 at an "
                   "internal step of at most h_int; speed_locked for constant-speed tests.")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.bind(Pmsm())
        for name, unit, text in (("Vdc", "V", "DC-link voltage"), ("Rs", "Ohm", "stator resistance"),
                                 ("Ld", "H", "d-axis inductance"), ("Lq", "H", "q-axis inductance"),
                                 ("psi_pm", "Wb", "PM flux linkage (peak phase value)"),
                                 ("J", "kg.m2", "inertia"), ("B", "N.m.s/rad", "viscous friction"),
                                 ("h_int", "s", "largest internal integration step (RK4)")):
            self.parameter(name, unit, text, c)
        self.parameter("p", None, "pole pairs", c, kind=Integer, tunable=False)
        self.parameter("speed_locked", None, "hold the speed at omega_m0 (constant-speed tests)", c,
                       kind=Boolean, tunable=False)
        self.parameter("omega_m0", "rad/s", "initial (or locked) mechanical speed", c, tunable=False)
        self.parameter("theta_e0", "rad", "initial electrical rotor angle", c, tunable=False)
        self.parameter("t_dead", "s", "dead time per leg after each gate edge (0: ideal switches); "
                       "the free-wheeling diodes conduct meanwhile", c)
        for x in "abc":
            self.input(f"S{x}", None, f"leg {x} gate: 1 = upper switch on, 0 = lower on", 0, kind=Integer)
        self.input("TL", "N.m", "load torque (motor convention: J dw/dt = Te - TL - B w)", 0.0)
        for x in "abc":
            self.output(f"i{x}", "A", f"phase {x} current", partial(getattr, c, f"i{x}"))
        self.group(["ia", "ib", "ic"], c.phase_currents)   # one inverse Park for the three
        for name, unit, text in (("id", "A", "d-axis current (amplitude-invariant)"),
                                 ("iq", "A", "q-axis current (amplitude-invariant)"),
                                 ("theta_e", "rad", "electrical rotor angle in [0, 2 pi)"),
                                 ("omega_m", "rad/s", "mechanical speed"),
                                 ("omega_e", "rad/s", "electrical speed"),
                                 ("Te", "N.m", "electromagnetic torque")):
            self.output(name, unit, text, partial(getattr, c, name))
        for x in "abc":
            self.output(f"v{x}n", "V", f"phase {x} voltage to the neutral, over the last step",
                        partial(getattr, c, f"v{x}n"))
        self.dead_time_outputs(c)
        self.switch_counters(c)

    def step(self, t, h):
        self.core.step((self.Sa, self.Sb, self.Sc), self.TL, h)
