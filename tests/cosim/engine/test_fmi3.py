"""FMI 3.0 co-simulation FMUs in the master (cosim.engine.fmi3): the native C plant of
tests/fixtures/native (``vsi_rl_fmi3``) in the paper-002 loop with our FCS-MPC, against
the same loop with our own plant; Boolean and Int32 outputs; errors and warnings.

The native plant integrates the RL load exactly as ``plants/vsi_rl.py`` (same closed
form, in C), so both loops see the same currents to round-off and the controller takes
the same decisions: gates equal at every row, currents to 1e-10 A (round-off of 1600
exact steps is about 1e-13 A; the CSV keeps 12 significant digits, one unit of the last
digit is 1e-11 A below 10 A and 1e-10 A from 10 A up).
"""
from __future__ import annotations

import ctypes
import json
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

_TESTS = str(Path(__file__).resolve().parents[2])  # tests/, for native_fmu
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)
from native_fmu import build_native_fmu, have_compiler  # noqa: E402

if not have_compiler():
    pytest.skip("the native FMI 3.0 fixture needs gcc on x86_64 Linux and fmpy's FMI headers",
                allow_module_level=True)

from fmpy import read_model_description  # noqa: E402

from cosim import experiment  # noqa: E402
from cosim.engine import fmi3
from cosim.engine.errors import ConfigError, FmuError  # noqa: E402
from cosim.engine.recorder import read_csv  # noqa: E402

STOP = 0.04              # s: two periods of the 50 Hz reference
TS, PLANT_STEP = 100e-6, 25e-6   # vsi-rl-fcs: Ts = 100 us, plant and record step 25 us
CURRENT_TOL = 1e-10      # A: one unit of the last of 12 digits of a 10 A current (module docstring)

CTRL = f"""
[[fmus]]
name = "ctrl"
fmu = "fcs_mpc"
step = {TS!r}
delay = 0
[fmus.start]
Ts = {TS!r}
two_step = false
I_ref = 10.0
f_ref = 50.0
Vdc = 520.0
R = 10.0
L = 10e-3
"""

# the plant of each loop: its [[fmus]] table, gate inputs and current outputs
OURS = ('''
[[fmus]]
name = "plant"
fmu = "vsi_rl"
step = {step!r}
[fmus.start]
Vdc = 520.0
R = 10.0
L = 10e-3
''', ["Sa", "Sb", "Sc"], ["ia", "ib", "ic"])
NATIVE = ('''
[[fmus]]
name = "plant"
fmu = "{fmu}"
step = {step!r}
[fmus.start]
"dc.V" = 520.0
"load.R" = 10.0
"load.L" = 10e-3
{extra}
''', ["inverter.S[1]", "inverter.S[2]", "inverter.S[3]"], ["load.i[1]", "load.i[2]", "load.i[3]"])


def loop_config(tmp_path: Path, plant, name: str, stop: float = STOP, **fmt) -> str:
    """The vsi-rl-fcs loop (no metrics, plots: the run is shorter than their window)."""
    table, gates, currents = plant
    text = f"stop_time = {stop!r}\n" + table.format(step=PLANT_STEP, **fmt) + CTRL
    for g, s in zip(("Sa", "Sb", "Sc"), gates):
        text += f'[[connections]]\nfrom = "ctrl.{g}"\nto = "plant.{s}"\n'
    for i, c in zip(currents, ("ia", "ib", "ic")):
        text += f'[[connections]]\nfrom = "plant.{i}"\nto = "ctrl.{c}"\n'
    text += f"[record]\nstep = {PLANT_STEP!r}\n"
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return str(path)


def native(tmp_path: Path, **options) -> Path:
    return build_native_fmu("fmi3", tmp_path / "fmus", **options)


def results(out: Path) -> dict:
    columns, data = read_csv(out / "results.csv")
    return {c: data[:, k] for k, c in enumerate(columns)}


@pytest.fixture(scope="module")
def loops(tmp_path_factory, built):
    """Both loops run once: (ours, native) results, and the native run's run.json."""
    tmp = tmp_path_factory.mktemp("fmi3_loop")
    experiment.run(experiment.load(loop_config(tmp, OURS, "ours")), tmp / "ours", plots=False)
    cfg = loop_config(tmp, NATIVE, "native", fmu=native(tmp), extra="")
    info = experiment.run(experiment.load(cfg), tmp / "native", plots=False)
    return results(tmp / "ours"), results(tmp / "native"), info


def test_model_description_normalised(tmp_path):
    md = read_model_description(native(tmp_path), validate=False)
    fmi3.normalise(md)
    by = {v.name: v for v in md.modelVariables}
    assert md.fmiVersion == "3.0"
    assert [by[n].type for n in ("inverter.S[1]", "load.i[1]", "dc.V", "inverter.switchings",
                                 "protection.trip", "label")] == [
        "Real", "Real", "Real", "Integer", "Boolean", "String"]
    assert fmi3.fmi3_type(by["load.i[1]"]) == "Float64"
    assert fmi3.fmi3_type(by["inverter.switchings"]) == "Int32"
    fmi3.normalise(md)  # twice: no change
    assert by["inverter.switchings"].type == "Integer"
    assert fmi3.fmi3_type(by["inverter.switchings"]) == "Int32"


def test_closed_loop_matches_our_plant(loops):
    ours, nat, info = loops
    assert info["status"] == "ok"
    n = round(STOP / PLANT_STEP) + 1
    assert len(ours["time"]) == len(nat["time"]) == n
    np.testing.assert_array_equal(nat["time"], ours["time"])
    for g in ("ctrl.Sa", "ctrl.Sb", "ctrl.Sc"):
        np.testing.assert_array_equal(nat[g], ours[g])
    for i, ref in zip(NATIVE[2], OURS[2]):
        np.testing.assert_allclose(nat[f"plant.{i}"], ours[f"plant.{ref}"], rtol=0, atol=CURRENT_TOL)
    # a real loop, not two idle plants: the current tracks the 10 A reference
    assert np.max(np.abs(nat["plant.load.i[1]"])) > 8.0
    assert np.ptp(nat["ctrl.Sa"]) == 1
    params = info["fmus"]["plant"]["parameters"]  # read back through fmi3GetFloat64
    assert params == {"dc.V": 520.0, "load.R": 10.0, "load.L": 10e-3, "protection.I_max": 1e9}


def test_integer_and_boolean_outputs_recorded(loops, tmp_path):
    ours, nat, _ = loops
    sw = nat["plant.inverter.switchings"]
    # every leg change is one commutation of its upper switch
    legs = sum(ours[f"plant.n_com_S{k}"] for k in (1, 2, 3))
    np.testing.assert_array_equal(sw, legs)
    assert sw[0] == 0 and sw[-1] > 100 and np.all(np.diff(sw) >= 0)
    assert np.all(nat["plant.protection.trip"] == 0)  # I_max = 1e9 A
    # a trip level inside the current's range: trip is true exactly when some |i| exceeds it
    cfg = loop_config(tmp_path, NATIVE, "trip", fmu=native(tmp_path), extra='"protection.I_max" = 5.0')
    experiment.run(experiment.load(cfg), tmp_path / "trip", plots=False)
    r = results(tmp_path / "trip")
    over = np.max(np.abs([r["plant.load.i[1]"], r["plant.load.i[2]"], r["plant.load.i[3]"]]), axis=0) > 5.0
    np.testing.assert_array_equal(r["plant.protection.trip"], over)
    assert 0 < over.sum() < len(over)


def test_step_error_stops_the_run(tmp_path, built):
    # 0.01012 s lies between two plant steps: the step at 0.010125 s fails (405 x 25 us)
    cfg = loop_config(tmp_path, NATIVE, "fail", fmu=native(tmp_path, fail_at=0.01012), extra="")
    with pytest.raises(FmuError) as e:
        experiment.run(experiment.load(cfg), tmp_path / "out", plots=False)
    err = e.value
    assert err.instance == "plant" and err.status == 3
    assert err.time == pytest.approx(0.010125, abs=1e-12)
    assert "'plant'" in str(err) and "t = 0.010125 s" in str(err)
    assert any("injected failure" in line for line in err.log)  # the FMU's log, via fmi3
    info = json.loads((tmp_path / "out" / "run.json").read_text())
    assert info["status"] == "failed" and info["error"]["instance"] == "plant"
    _, data = read_csv(tmp_path / "out" / "results.csv")
    assert data[-1, 0] == pytest.approx(0.010125, abs=1e-12)  # rows up to the failure kept


def test_step_warning_is_logged_and_the_run_completes(tmp_path, built):
    cfg = loop_config(tmp_path, NATIVE, "warn", fmu=native(tmp_path, warn_at=0.01012), extra="")
    info = experiment.run(experiment.load(cfg), tmp_path / "out", plots=False)
    assert info["status"] == "ok"
    warnings = (tmp_path / "out" / "fmu_warnings.log").read_text().splitlines()
    assert warnings and all(w.startswith("plant: ") for w in warnings)
    told = [w for w in warnings if "injected warning" in w]  # the FMU's message, via fmi3
    assert len(told) == 1 and "t = 0.010125 " in told[0]
    _, data = read_csv(tmp_path / "out" / "results.csv")
    assert data[-1, 0] == pytest.approx(STOP)


def test_model_exchange_only_is_refused(tmp_path, built):
    src = native(tmp_path)
    me = tmp_path / "me.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(me, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b"<CoSimulation", b"<ModelExchange")
            zout.writestr(item, data)
    cfg = loop_config(tmp_path, NATIVE, "me", fmu=me, extra="")
    with pytest.raises(ConfigError) as e:
        experiment.run(experiment.load(cfg), tmp_path / "out", plots=False)
    assert e.value.key == "fmus[0].fmu" and e.value.file == cfg
    assert str(me) in str(e.value) and "model exchange only" in str(e.value)


class _FakeFmi3:
    """fmi3 functions in Python, for the adapter's wrappers alone (no library)."""

    def __init__(self, terminate=False, early=False):
        self.terminate, self.early, self.calls = terminate, early, []

    def functions(self):
        def do_step(c, t, h, no_set, event, terminate, early, last):
            terminate.contents.value, early.contents.value = self.terminate, self.early
            last.contents.value = t + h / 2
            return 0

        def get_boolean(c, vr, nvr, values, n):
            assert isinstance(values, ctypes.Array) and values._type_ is ctypes.c_bool
            for k in range(n):
                values[k] = vr[k] % 2 == 1
            return 0

        def set_boolean(c, vr, nvr, values, n):
            assert values._type_ is ctypes.c_bool
            self.calls.append(list(values))
            return 0

        f = {name: (lambda *a: 0) for name in (
            "fmi3GetFloat64", "fmi3SetFloat64", "fmi3GetInt32", "fmi3SetInt32",
            "fmi3GetString", "fmi3SetString", "fmi3ExitInitializationMode", "fmi3Terminate",
            "fmi3FreeInstance")}
        f.update(fmi3DoStep=do_step, fmi3GetBoolean=get_boolean, fmi3SetBoolean=set_boolean,
                 fmi3EnterInitializationMode=lambda c, *a: self.calls.append(a) or 0)
        return f


def adapter(fake):
    a = object.__new__(fmi3.FMU3Adapter)  # no library: only the wrappers are exercised
    a.instanceName, a.component, a._setup, a.logged = "x", None, (0, 0.0, 0.0, 0, 0.0), []
    a._logger = lambda env, name, status, cat, msg: a.logged.append((name, status, msg.decode()))
    a._functions = a._wrap(fake.functions())
    return a


def test_do_step_early_return_is_an_error():
    a = adapter(_FakeFmi3(early=True))
    assert a._functions["fmi2DoStep"](None, 0.2, 0.1, 1) == 3
    (name, status, msg), = a.logged
    assert name == b"x" and status == 3 and "from t = 0.2 s" in msg
    assert "earlyReturn = true at lastSuccessfulTime = 0.25 s" in msg


@pytest.mark.parametrize("early, reached", [(False, 0.2 + 0.1), (True, 0.25)])
def test_do_step_terminate_is_fmi2_discard_with_fmi2_terminated(early, reached):
    """terminateSimulation: as FMI 2 says it (fmi2Discard, fmi2Terminated true, the time
    reached as fmi2LastSuccessfulTime: the step's end, or lastSuccessfulTime if it returned
    early), and no log line the FMU did not write."""
    a = adapter(_FakeFmi3(terminate=True, early=early))
    flag, last = ctypes.c_int(), ctypes.c_double()
    assert a._functions["fmi2GetBooleanStatus"](None, 3, ctypes.byref(flag)) == 0 and flag.value == 0
    assert a._functions["fmi2DoStep"](None, 0.2, 0.1, 1) == 2
    assert a._functions["fmi2GetBooleanStatus"](None, 3, ctypes.byref(flag)) == 0 and flag.value == 1
    assert a._functions["fmi2GetRealStatus"](None, 2, ctypes.byref(last)) == 0
    assert last.value == pytest.approx(reached, rel=1e-15)
    assert a.logged == []


def test_boolean_arrays_converted_and_setup_kept():
    fake = _FakeFmi3()
    a = adapter(fake)
    assert a._functions["fmi2DoStep"](None, 0.0, 0.1, 1) == 0
    vr = (ctypes.c_uint * 3)(1, 2, 3)
    val = (ctypes.c_int * 3)()
    assert a._functions["fmi2GetBoolean"](None, vr, 3, val) == 0
    assert list(val) == [1, 0, 1]
    assert a._functions["fmi2SetBoolean"](None, vr, 3, (ctypes.c_int * 3)(0, 1, 1)) == 0
    assert fake.calls == [[False, True, True]]
    a._functions["fmi2SetupExperiment"](None, 0, 0.0, 0.0, 1, 0.04)
    a._functions["fmi2EnterInitializationMode"](None)
    assert fake.calls[-1] == (0, 0.0, 0.0, 1, 0.04)  # fmi3EnterInitializationMode's arguments


def edited_native(tmp_path):
    """The native FMI 3.0 plant with variables of types the master neither records nor sets
    added to its model description (Float32 and array outputs, a Float32 parameter):
    enough for the checks before a run, which read the model description only."""
    fmu = native(tmp_path)
    with zipfile.ZipFile(fmu) as z:
        members = {n: z.read(n) for n in z.namelist()}
    xml = members["modelDescription.xml"].decode()
    xml = xml.replace("  </ModelVariables>", """\
    <Float32 name="load.p" valueReference="20" causality="output" variability="continuous"
             initial="exact" start="0"/>
    <Float64 name="load.v" valueReference="21" causality="output" variability="continuous"
             initial="exact" start="0 0 0"><Dimension start="3"/></Float64>
    <Float32 name="load.k" valueReference="22" causality="parameter" variability="fixed" start="1"/>
  </ModelVariables>""").replace("  </ModelStructure>", """\
    <Output valueReference="20" dependencies=""/>
    <Output valueReference="21" dependencies=""/>
  </ModelStructure>""")
    members["modelDescription.xml"] = xml.encode()
    edited = tmp_path / "edited.fmu"
    with zipfile.ZipFile(edited, "w") as z:
        for n, data in members.items():
            z.writestr(n, data)
    return edited


def test_a_start_value_of_a_type_the_master_cannot_set(tmp_path, built):
    """A Float32 parameter given a start value: the type is what is wrong, not the value."""
    cfg_path = loop_config(tmp_path, NATIVE, "f32", fmu=edited_native(tmp_path), extra='"load.k" = 2.5')
    with pytest.raises(ConfigError, match=r"fmus\[0\]\.start\.load\.k: plant\.load\.k is a Float32, which the "
                                          r"master cannot set \(it sets Real/Float64, Integer/Int32"):
        experiment.prepare(experiment.load(cfg_path))


def test_unrecordable_fmi3_outputs_are_named(tmp_path, built):
    """FMI 3.0 types the master does not record (Float32, an array): left out of "every
    output" with a notice naming them, a config error when [record] names one."""
    edited = edited_native(tmp_path)
    cfg_path = loop_config(tmp_path, NATIVE, "edited", fmu=edited, extra="")
    cfg = experiment.load(cfg_path)
    mds = experiment.prepare(cfg)
    notes = [n for n in experiment.notices(cfg, mds) if "not recorded" in n]
    assert len(notes) == 1 and "plant: 2 output(s) not recorded" in notes[0], notes
    assert "load.p (a Float32)" in notes[0] and "load.v (an array of Float64)" in notes[0]
    for name in ("load.p", "load.v"):
        text = Path(cfg_path).read_text().replace(
            "[record]\n", f'[record]\nvariables = ["plant.{name}"]\n')
        Path(cfg_path).write_text(text)
        with pytest.raises(ConfigError, match=rf"plant\.{name}.*the master records Real, Integer and Boolean"):
            experiment.prepare(experiment.load(cfg_path))
        Path(cfg_path).write_text(text.replace(f'variables = ["plant.{name}"]\n', ""))
