"""FMU wrapper of :mod:`plants.npc_b2b`: three-level NPC back-to-back converter with a PMSG
on the machine side, an RL filter to the 50 Hz grid and a split DC link (paper 003).

The converter states (-1, 0, 1 per phase: N, O, P) and the driving torque are held over
each step; the core integrates with RK4 at an internal step of at most ``h_int``.
"""

from fmus._slave import Boolean, Integer, CoreSlave
from plants.npc_b2b import NpcBackToBack

_OUTPUTS = (("ia_m", "A", "machine phase a current, out of the machine"),
            ("ib_m", "A", "machine phase b current"), ("ic_m", "A", "machine phase c current"),
            ("ia_g", "A", "grid phase a current, into the grid"),
            ("ib_g", "A", "grid phase b current"), ("ic_g", "A", "grid phase c current"),
            ("theta_e", "rad", "electrical rotor angle"), ("omega_m", "rad/s", "mechanical speed"),
            ("Te", "N.m", "electromagnetic torque (generator convention: brakes the rotor)"),
            ("Vdc1", "V", "upper DC-link capacitor voltage (P to O)"),
            ("Vdc2", "V", "lower DC-link capacitor voltage (O to N)"),
            ("Vdc", "V", "DC-link voltage Vdc1 + Vdc2"),
            ("V_O", "V", "neutral-point imbalance Vdc1 - Vdc2"),
            ("P", "W", "active power into the grid (eq. 7)"), ("Q", "W", "reactive power (eq. 7), var"),
            ("v_ga", "V", "grid phase a voltage"), ("v_gb", "V", "grid phase b voltage"),
            ("v_gc", "V", "grid phase c voltage"))


class NpcBackToBackPlant(CoreSlave):
    description = ("Three-level NPC back-to-back converter (paper 003): PMSG with mechanical "
                   "dynamics and a prescribed driving torque on the machine side, RL filter to "
                   "a 50 Hz grid, two DC-link capacitors with the physical neutral-point current; "
                   "RK4 at an internal step of at most h_int; speed_locked holds the speed at "
                   "omega_m0 (a speed-imposing test bench).")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.bind(NpcBackToBack())
        for name, unit, text in (("Rs", "Ohm", "stator resistance"), ("Ls", "H", "stator inductance"),
                                 ("psi_pm", "Wb", "PM flux (power-invariant dq)"),
                                 ("Rg", "Ohm", "grid filter resistance"), ("Lg", "H", "grid filter inductance"),
                                 ("E", "V", "grid phase voltage amplitude (peak)"),
                                 ("C", "F", "capacitance of each DC-link capacitor"),
                                 ("J", "kg.m2", "inertia"), ("B", "N.m.s/rad", "viscous friction"),
                                 ("h_int", "s", "largest internal integration step (RK4)")):
            self.parameter(name, unit, text, c)
        self.parameter("p", None, "pole pairs", c, kind=Integer, tunable=False)
        self.parameter("speed_locked", None, "hold the speed at omega_m0 (T_drive, J, B then have "
                       "no effect)", c, kind=Boolean, tunable=False)
        for name, unit, text in (("Vdc1_0", "V", "initial upper capacitor voltage"),
                                 ("Vdc2_0", "V", "initial lower capacitor voltage"),
                                 ("omega_m0", "rad/s", "initial (or locked) mechanical speed")):
            self.parameter(name, unit, text, c, tunable=False)
        for side, what in (("m", "machine"), ("g", "grid")):
            for x in "abc":
                self.input(f"s{x}_{side}", None, f"{what}-side phase {x} state: -1 N, 0 O, 1 P", 0, kind=Integer)
        self.input("T_drive", "N.m", "driving (turbine) torque on the rotor", 0.0)
        self._o = c.outputs()
        for name, unit, text in _OUTPUTS:
            self.output(name, unit, text, lambda name=name: self._o[name])
        self.switch_counters(c, n=24)  # 12 machine-side (S1..S4 per leg), then 12 grid-side
        self._sm = ("sa_m", "sb_m", "sc_m")
        self._sg = ("sa_g", "sb_g", "sc_g")

    def exit_initialization_mode(self):
        super().exit_initialization_mode()
        self._o = self.core.outputs()

    def step(self, t, h):
        c = self.core
        c.step(tuple(getattr(self, n) for n in self._sm), tuple(getattr(self, n) for n in self._sg),
               self.T_drive, t, h)
        self._o = c.outputs()
