"""FMU wrapper of :class:`controllers.pmsm_mpc.Ppc`: predictive period control, a direct
MPC with a fixed switching frequency (paper 000, eq. 10-16, two-step prediction)."""
from controllers.pmsm_mpc import Ppc
from fmus._pmsm_ctrl import bind_pmsm_controller, step_pmsm_controller
from fmus._slave import CoreSlave


class PpcController(CoreSlave):
    description = ("Predictive period control (PPC) of a two-level VSI-fed PMSM: direct MPC "
                   "regulating the switching periods to K* samples (paper 000, eq. 10-16).")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.bind(Ppc())
        bind_pmsm_controller(self, c)
        self.parameter("K_star", "1", "switching-period reference in samples (K* = 16: 5 kHz at 80 kHz)", c)
        self.parameter("lambda_K", "1", "period-regulation weight (eq. 11)", c)

    def step(self, t, h):
        step_pmsm_controller(self, t)
