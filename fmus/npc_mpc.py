"""FMU wrapper of :class:`controllers.npc_mpc.SequentialMpc`: multistep sequential MPC of
the 3L-NPC back-to-back converter (paper 003): machine-side current and grid-side power
control on an N_k-best sphere decoder, then the pair that balances the neutral point."""
import math
import time

from controllers.npc_mpc import SequentialMpc
from fmus._slave import Boolean, Integer, String, CoreSlave

_MEAS = ("ia_m", "ib_m", "ic_m", "theta_e", "omega_m", "ia_g", "ib_g", "ic_g",
         "v_ga", "v_gb", "v_gc", "Vdc1", "Vdc2", "Te_ref")
_UNITS = {"theta_e": "rad", "omega_m": "rad/s", "Te_ref": "N.m", "Vdc1": "V", "Vdc2": "V",
          "v_ga": "V", "v_gb": "V", "v_gc": "V"}


class SequentialMpcController(CoreSlave):
    description = ("Multistep sequential MPC of a three-level NPC back-to-back PMSG converter "
                   "(paper 003): the N_k (machine) and N_l (grid) best switching sequences from a "
                   "sphere decoder, then the pair minimising the predicted neutral-point "
                   "imbalance; baselines 'standard' and 'linearised'.")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.bind(SequentialMpc())
        self.parameter("Ts", "s", "sample time (the step the master must give this FMU)", c, tunable=False)
        for name, text in (("N_h", "prediction horizon (steps)"), ("N_k", "machine-side candidates"),
                           ("N_l", "grid-side candidates")):
            self.parameter(name, None, text, c, kind=Integer, tunable=False)
        self.parameter("lam", "1", "switching-effort weight (per unit)", c)
        self.parameter("lam_V", "1", "neutral-point balancing weight (V^-2, per unit of the costs)", c)
        self.parameter("Vdc_ref", "V", "DC-link voltage reference", c)
        self.parameter("Q_ref", "W", "grid reactive power reference (var)", c)
        self.parameter("method", None, "sequential, standard or linearised", c, kind=String, tunable=False)
        self.parameter("stage2", None, "pair selection: total (J_m + J_n + lam_V J_O) or vo (eq. 33)",
                       c, kind=String, tunable=False)
        self.parameter("search", None, "single (one N_k-best search) or repeated (the paper's Alg. 2)",
                       c, kind=String, tunable=False)
        self.parameter("warm_start", None, "start each search from the shifted last candidates' "
                       "radius (same result, fewer nodes)", c, kind=Boolean, tunable=False)
        for name in _MEAS:
            self.input(name, _UNITS.get(name, "A"), f"measured {name}" if name != "Te_ref" else
                       "torque reference (generator convention)", 0.0 if name not in ("Vdc1", "Vdc2") else 350.0)
        for side, what in (("m", "machine"), ("g", "grid")):
            for k, x in enumerate("abc"):
                self.output(f"s{x}_{side}", None, f"{what}-side phase {x} state: -1 N, 0 O, 1 P",
                            lambda k=k, side=side: int((c.s_machine if side == "m" else c.s_grid)[k]),
                            kind=Integer)
        self.output("visited", None, "sphere-decoder nodes visited this step (machine + grid)",
                    lambda: int(c.visited), kind=Integer)
        self.output("P_ref", "W", "grid active power reference from the DC-link PI", lambda: c.P_ref)
        self.output("J_total", "1", "cost of the chosen pair", lambda: 0.0 if math.isnan(c.J_total) else c.J_total)
        self.t_step = 0.0
        self.output("t_step", "s", "wall time of the last controller step (both searches and the "
                    "pair selection; a computation-time measure of this host, not simulated time)",
                    lambda: self.t_step)

    def step(self, t, h):
        meas = {n: getattr(self, n) for n in _MEAS}
        t0 = time.perf_counter()
        self.core.step(meas, t)
        self.t_step = time.perf_counter() - t0
