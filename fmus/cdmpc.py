"""FMU wrapper of :class:`controllers.pmsm_mpc.Cdmpc`: classical direct MPC with a
switching penalty for a two-level VSI-fed PMSM (paper 000, eq. 8-9, two-step prediction)."""
from controllers.pmsm_mpc import Cdmpc
from fmus._pmsm_ctrl import bind_pmsm_controller, step_pmsm_controller
from fmus._slave import CoreSlave


class CdmpcController(CoreSlave):
    description = ("Classical direct model predictive current control (CDMPC) of a two-level "
                   "VSI-fed PMSM with switching-effort penalty (paper 000, eq. 8-9).")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.bind(Cdmpc())
        bind_pmsm_controller(self, c)
        self.parameter("lambda_s", "1", "switching-effort weight (eq. 9)", c)

    def step(self, t, h):
        step_pmsm_controller(self, t)
