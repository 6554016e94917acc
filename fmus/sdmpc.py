"""FMU wrapper of :class:`controllers.pmsm_mpc.SwitchedDmpc`: CDMPC in transients, PPC in
steady state, chosen by a hysteresis on the speed criterion (paper 000, eq. 17-18)."""

from controllers.pmsm_mpc import SwitchedDmpc
from fmus._pmsm_ctrl import bind_pmsm_controller, step_pmsm_controller
from fmus._slave import Integer, CoreSlave


class SwitchedDmpcController(CoreSlave):
    description = ("Switched direct MPC of a two-level VSI-fed PMSM: classical DMPC (mode 1) in "
                   "transients, predictive period control (mode 2) in steady state, with a "
                   "hysteresis on J_cri = |w* - w| + |w_k - w_k-1| (paper 000, eq. 17-18).")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.bind(SwitchedDmpc())
        bind_pmsm_controller(self, c, speed_reference=True)
        self.parameter("lambda_s", "1", "switching-effort weight of mode 1 (eq. 9)", c)
        self.parameter("K_star", "1", "switching-period reference in samples (mode 2)", c)
        self.parameter("lambda_K", "1", "period-regulation weight of mode 2 (eq. 11)", c)
        self.parameter("J_L", "rad/s", "lower hysteresis threshold: below it, mode 2 (PPC)", c)
        self.parameter("J_H", "rad/s", "upper hysteresis threshold: above it, mode 1 (CDMPC)", c)
        self.output("mode", None, "operating mode: 1 CDMPC (transient), 2 PPC (steady state)",
                    lambda: c.mode, kind=Integer)
        self.output("j_cri", "rad/s", "mode criterion J_cri (eq. 18)", lambda: c.j_cri)

    def step(self, t, h):
        step_pmsm_controller(self, t)
