"""FMU wrapper of :class:`controllers.chb_mpc.ChbHybrid`: hybrid FCS-MPC of a 3-cell CHB,
PR controller + unipolar phase-shifted PWM as the input restriction (paper 001, eq. 10-19)."""
from controllers.chb_mpc import ChbHybrid
from fmus._chb_ctrl import N_CELLS, bind_chb_controller, step_chb_controller
from fmus._slave import CoreSlave


class ChbHybridController(CoreSlave):
    description = ("Hybrid FCS-MPC of a single-phase 3-cell cascaded H-bridge: a PR current "
                   "controller and per-cell unipolar phase-shifted PWM give reference switching "
                   "functions that restrict the FCS-MPC choice with weight lambda_ss (0: the "
                   "conventional controller) (paper 001, eq. 10-19).")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.bind(ChbHybrid(n=N_CELLS))
        bind_chb_controller(self, c)
        self.parameter("Kp", "1", "PR proportional gain (p.u. of a cell voltage per A)", c)
        self.parameter("Kr", "1", "PR resonant gain (enters as Kr*Ts)", c)
        self.parameter("f_c", "Hz", "PS-PWM carrier frequency (250 Hz = 5 p.u.)", c)
        self.parameter("lambda_ss", "1", "weight of the PWM input restriction (0: conventional)", c)
        self.output("m", "1", "PR output: output-voltage reference in p.u. of one cell", lambda: c.m)
        for i in range(N_CELLS):
            self.output(f"u_pwm{i + 1}", "1", f"cell {i + 1} reference switching function of the PS-PWM",
                        lambda i=i: c.u_pwm[i])

    def step(self, t, h):
        step_chb_controller(self, t)
