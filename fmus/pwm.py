"""FMU wrapper of :mod:`controllers.pwm`: center-aligned PWM with exact edge times.

Duties are taken at the sample instants (the carrier's maxima, ``k Ts``); the gates and
``nextEventTime`` (the next edge, else the next sample instant) follow. Both outputs feed
the duty inputs through at a sample instant (declared as dependencies), because the new
period's gates are known only once its duties are: a master that sets the duties at
``t_k`` and then reads the outputs gets the new period's first edge. Between sample
instants a change of the duty inputs waits for the next instant.
"""

from controllers.pwm import EDGE_REL, CenterAlignedPwm
from fmus._slave import Integer, CoreSlave


class CenterAlignedPwmFmu(CoreSlave):
    description = ("Center-aligned PWM of three per-phase duty cycles (carrier maximum at each "
                   "sample instant, legs high in the middle of the period); exposes "
                   "nextEventTime so a master can land its steps on every edge.")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.bind(CenterAlignedPwm())
        self.t_now = 0.0
        self._dirty_out = True
        self._gates = (0, 0, 0)
        self._next = 0.0
        self._latched = None
        self.parameter("Ts", "s", "carrier period = sample time of the duty cycles", c,
                       tunable=False)
        for x in "abc":
            self.input(f"d{x}", "1", f"leg {x} duty cycle (0..1), taken at sample instants", 0.0,
                       on_change=self._touch)
        deps = ("da", "db", "dc")
        for i, x in enumerate("abc"):
            self.output(f"S{x}", None, f"leg {x} gate", lambda i=i: self._outputs()[0][i],
                        kind=Integer, depends=deps)
        self.output("nextEventTime", "s", "absolute time of the next gate edge (else the next "
                    "sample instant)", lambda: self._outputs()[1], depends=deps)

    def _touch(self):
        self._dirty_out = True

    def _sync(self):
        """Latch the inputs if ``t_now`` is a sample instant (once, or again if they changed)."""
        c = self.core
        k = c.period_index(self.t_now)
        duties = (self.da, self.db, self.dc)
        if abs(self.t_now - k * c.Ts) <= EDGE_REL * c.Ts and (c.k != k or duties != self._latched):
            c.latch(duties, self.t_now)
            self._latched = duties

    def _outputs(self):
        if self._dirty_out:
            self._sync()
            self._gates = self.core.gates(self.t_now)
            self._next = self.core.next_event(self.t_now)
            self._dirty_out = False
        return self._gates, self._next

    def exit_initialization_mode(self):
        super().exit_initialization_mode()
        self._latched = None
        self._dirty_out = True

    def step(self, t, h):
        self.t_now = t
        self._sync()
        self.t_now = t + h
        self._dirty_out = True
