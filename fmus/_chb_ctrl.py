"""The interface shared by the cascaded H-bridge's controller FMUs (paper 001): a helper
of the wrappers, vendored into every FMU with the cores."""
from fmus._slave import Integer

N_CELLS = 3


def bind_chb_controller(slave, core):
    """Declare the common parameters, inputs and outputs of a :mod:`controllers.chb_mpc` core."""
    slave.parameter("Ts", "s", "sample time (the step the master must give this FMU)", core, tunable=False)
    for i in range(1, N_CELLS + 1):
        slave.parameter(f"Vdc{i}", "V", f"model dc voltage of cell {i}", core)
    slave.parameter("Lf", "H", "model filter inductance", core)
    slave.parameter("Rf", "Ohm", "model filter resistance", core)
    slave.parameter("I_ref", "A", "current reference amplitude (peak), in phase with the grid", core)
    slave.parameter("f_ref", "Hz", "reference (and grid) frequency", core)
    slave.parameter("ref_instant", None, "reference instant in the current cost: 2 = i*(k+2), 0 = i*(k)",
                    core, kind=Integer)
    slave.input("i_f", "A", "filter current (measured)", 0.0)
    slave.input("v_g", "V", "grid voltage (measured)", 0.0)
    names = [f"S{leg}_{i}" for i in range(1, N_CELLS + 1) for leg in (1, 2)]
    for k, name in enumerate(names):
        slave.output(name, None, f"gate of cell {name[-1]} leg {name[1]}", lambda k=k: core.gates[k], kind=Integer)
    for i in range(N_CELLS):
        slave.output(f"u{i + 1}", None, f"cell {i + 1} switching function (-1, 0, 1)",
                     lambda i=i: core.u[i], kind=Integer)
    slave.output("i_ref", "A", "current reference at the instant the gates act", lambda: core.i_ref)
    slave.output("cost", "1", "cost of the chosen state", lambda: core.cost)


def step_chb_controller(slave, t):
    slave.core.step(slave.i_f, slave.v_g, t)
