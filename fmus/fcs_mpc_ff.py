"""FMU wrapper of :mod:`controllers.fcs_mpc_ff`: fixed-switching-frequency predictive
control of paper 002 (eq. 12-14), producing per-phase duty cycles for a PWM FMU.

One ``do_step`` is one sample: it reads the measured currents at the step's start time and
sets the duties, which a center-aligned PWM (:mod:`fmus.pwm`) applies over the sample.
"""

from controllers.fcs_mpc_ff import FcsMpcFf
from fmus._slave import Boolean, Integer, CoreSlave


class FcsMpcFfController(CoreSlave):
    description = ("Fixed-switching-frequency predictive current control of a two-level VSI "
                   "with RL load (paper 002, eq. 12-14): per-phase duty cycles for a "
                   "center-aligned PWM, with its own sinusoidal current reference.")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.bind(FcsMpcFf())
        self.parameter("Ts", "s", "sample time = PWM period (the step the master must give this FMU)",
                       c, tunable=False)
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
        for k, x in enumerate("abc"):
            self.output(f"d{x}", "1", f"leg {x} duty cycle for center-aligned PWM",
                        lambda k=k: c.duties[k])
        for k, x in enumerate("abc"):
            self.output(f"i{x}_ref", "A", f"phase {x} current reference at the instant the duties "
                        "take effect", lambda k=k: c.i_ref[k])
        self.output("sector", None, "chosen sector (adjacent active vectors V_n, V_n+1)",
                    lambda: c.sector, kind=Integer)
        self.output("cost", "A", "cost (eq. 14) of the chosen sector", lambda: c.cost)

    def step(self, t, h):
        self.core.step((self.ia, self.ib, self.ic), t)
