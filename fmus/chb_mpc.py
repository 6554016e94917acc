"""FMU wrapper of :class:`controllers.chb_mpc.ChbFcsMpc`: conventional FCS-MPC of a 3-cell
grid-connected cascaded H-bridge with delay compensation (paper 001, Fig. 2, eq. 8)."""
from controllers.chb_mpc import ChbFcsMpc
from fmus._chb_ctrl import N_CELLS, bind_chb_controller, step_chb_controller
from fmus._slave import CoreSlave


class ChbFcsMpcController(CoreSlave):
    description = ("Conventional FCS-MPC of a single-phase 3-cell cascaded H-bridge with an L "
                   "filter, one-sample delay compensation, over all 27 cell switching vectors "
                   "(paper 001, Fig. 2).")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.bind(ChbFcsMpc(n=N_CELLS))
        bind_chb_controller(self, c)
        self.parameter("lambda_sw", "1", "weight of the commutation restriction (eq. 8), A^2 per "
                       "commutation (0: off)", c)

    def step(self, t, h):
        step_chb_controller(self, t)
