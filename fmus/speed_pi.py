"""FMU wrapper of :class:`controllers.speed_pi.SpeedPi`: the drive's outer speed loop, a
discrete PI with torque limit and anti-windup, at its own (slower) sample time."""
from controllers.speed_pi import SpeedPi
from fmus._slave import CoreSlave


class SpeedPiController(CoreSlave):
    description = ("Discrete speed PI of a PMSM drive producing the torque reference, with "
                   "torque limit and anti-windup (our design; paper 000 gives no gains).")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.bind(SpeedPi())
        self.parameter("Ts", "s", "sample time of the speed loop", c, tunable=False)
        self.parameter("Kp", "N.m.s/rad", "proportional gain", c)
        self.parameter("Ki", "N.m/rad", "integral gain", c)
        self.parameter("Te_max", "N.m", "torque limit", c)
        self.parameter("omega_ref", "rad/s", "mechanical speed reference", c)
        self.input("omega_m", "rad/s", "mechanical speed (measured)", 0.0)
        self.output("Te_ref", "N.m", "torque reference", lambda: c.Te_ref)
        self.output("omega_ref_out", "rad/s", "the speed reference, for the current controller",
                    lambda: c.omega_ref)

    def step(self, t, h):
        self.core.step(self.omega_m, t)
