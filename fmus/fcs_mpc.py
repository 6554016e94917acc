"""FMU wrapper of :mod:`controllers.fcs_mpc`: classical FCS-MPC of paper 002 (eq. 9-11).

One ``do_step`` is one sample: it reads the measured currents at the step's start time and
sets the gates. When the gates act (same sample or next) is the master's computation-delay
model; ``two_step`` makes the controller compensate a one-sample delay.
"""

from controllers.fcs_mpc import FcsMpc
from fmus._slave import Boolean, Integer, CoreSlave


class FcsMpcController(CoreSlave):
    description = ("Classical finite-control-set MPC of a two-level VSI with RL load (paper 002, "
                   "eq. 9-11) with its own sinusoidal current reference.")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.bind(FcsMpc())
        self.parameter("Ts", "s", "sample time (the step the master must give this FMU)", c,
                       tunable=False)
        self.parameter("R", "Ohm", "model load resistance", c)
        self.parameter("L", "H", "model load inductance", c)
        self.parameter("Vdc", "V", "model DC-link voltage", c)
        self.parameter("I_ref", "A", "reference amplitude (peak)", c)
        self.parameter("f_ref", "Hz", "reference frequency", c)
        self.parameter("two_step", None, "two-step prediction: compensate a one-sample "
                       "computation delay", c, kind=Boolean, tunable=False)
        self.parameter("exact_model", None, "predict with the exact discretisation of the RL "
                       "load (false: forward Euler, eq. 11)", c, kind=Boolean, tunable=False)
        for x in "abc":
            self.input(f"i{x}", "A", f"measured phase {x} current", 0.0)
        for x in "abc":
            self.output(f"S{x}", None, f"leg {x} gate command", lambda x=x: c.gates["abc".index(x)],
                        kind=Integer)
        for k, x in enumerate("abc"):
            self.output(f"i{x}_ref", "A", f"phase {x} current reference at the instant the gates "
                        "take effect", lambda k=k: c.i_ref[k])
        self.output("cost", "A", "cost (eq. 9) of the chosen state", lambda: c.cost)

    def step(self, t, h):
        self.core.step((self.ia, self.ib, self.ic), t)
