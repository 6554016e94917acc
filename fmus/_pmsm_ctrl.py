"""The interface shared by the PMSM drive's predictive controller FMUs (paper 000).

A helper of the wrappers, vendored into every FMU with the cores: it binds the common
parameters, measurements and outputs of :mod:`controllers.pmsm_mpc` controllers.
"""
from fmus._slave import Integer

#: (name, unit, description) of the parameters every PMSM controller has
COMMON = (
    ("Ts", "s", "sample time (the step the master must give this FMU)"),
    ("Vdc", "V", "model DC-link voltage"),
    ("Rs", "Ohm", "model stator resistance"),
    ("Ld", "H", "model d-axis inductance"),
    ("Lq", "H", "model q-axis inductance"),
    ("psi_pm", "Wb", "model PM flux linkage (peak phase value)"),
    ("noise_i", "A", "RMS of Gaussian noise added to the measured currents (0: none)"),
    ("quantum_i", "A", "quantisation step of the measured currents (0: none)"),
    ("noise_w", "rad/s", "RMS of Gaussian noise added to the measured speed (0: none)"),
    ("quantum_w", "rad/s", "quantisation step of the measured speed (0: none)"),
)


def bind_pmsm_controller(slave, core, speed_reference=False):
    """Declare on ``slave`` the common parameters, inputs and outputs of ``core``."""
    for name, unit, text in COMMON:
        slave.parameter(name, unit, text, core, tunable=name != "Ts")
    slave.parameter("p", None, "model pole pairs", core, kind=Integer, tunable=False)
    slave.parameter("seed", None, "seed of the measurement noise", core, kind=Integer, tunable=False)
    for x in "abc":
        slave.input(f"i{x}", "A", f"phase {x} current (measured)", 0.0)
    slave.input("theta_e", "rad", "electrical rotor angle (measured)", 0.0)
    slave.input("omega_m", "rad/s", "mechanical speed (measured)", 0.0)
    slave.input("Te_ref", "N.m", "torque reference", 0.0)
    if speed_reference:
        slave.input("omega_ref", "rad/s", "mechanical speed reference (mode criterion, eq. 17)", 0.0)
    for k, x in enumerate("abc"):
        slave.output(f"S{x}", None, f"leg {x} gate command", lambda k=k: core.gates[k], kind=Integer)
    for k, x in enumerate("abc"):
        slave.output(f"i{x}_ref", "A", f"phase {x} current reference at the instant the gates act",
                     lambda k=k: core.i_ref[k])
    slave.output("id_ref", "A", "d-axis current reference (amplitude-invariant)", lambda: core.id_ref)
    slave.output("iq_ref", "A", "q-axis current reference (amplitude-invariant)", lambda: core.iq_ref)
    slave.output("cost", "1", "cost of the chosen state", lambda: core.cost)
    slave.output("fsw", "Hz", "switching frequency measured from the switching periods (eq. 16)",
                 lambda: core.counter.fsw)


def step_pmsm_controller(slave, t):
    core = slave.core
    omega_ref = getattr(slave, "omega_ref", None)
    core.step((slave.ia, slave.ib, slave.ic), slave.theta_e, slave.omega_m, slave.Te_ref, t,
              omega_ref=omega_ref)
