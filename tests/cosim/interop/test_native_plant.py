"""Our controllers against a plant FMU built elsewhere: the native C fixture of
tests/fixtures/native (FMI 2.0, gcc at test time), named and typed unlike ours (Real gates
``inverter.S[k]``, dotted names, value references shared across types), through a map
file (``cosim compare``) and as a plain config; its warnings, errors, fixed step and
must-set parameter. The fixture integrates exactly, as our plant does: results agree to
round-off."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim import experiment
from cosim.interop import compare
from cosim.cli import main
from cosim.engine.errors import ConfigError, FmuError
from cosim.engine.recorder import read_csv

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from native_fmu import MAP, build_native_fmu, have_compiler  # noqa: E402

pytestmark = pytest.mark.skipif(not have_compiler(), reason="needs gcc and fmpy's FMI headers")



@pytest.fixture(scope="module")
def native(tmp_path_factory):
    d = tmp_path_factory.mktemp("native")
    return {"plain": build_native_fmu("fmi2", d), "fixed": build_native_fmu("fmi2", d, variable_step=False),
            "warn": build_native_fmu("fmi2", d, warn_at=0.01), "fail": build_native_fmu("fmi2", d, fail_at=0.01),
            "needs": build_native_fmu("fmi2", d, needs_start=True), "dir": d}


def write_map(tmp_path, text=MAP, name="map.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_compare_fcs_mpc_against_native_plant(tmp_path, built, native, capsys):
    """``cosim compare``: the same gates at every row and the currents to round-off."""
    out = tmp_path / "cmp"
    status = main(["compare", "vsi-rl-fcs", "--plant", str(native["plain"]), "--map", write_map(tmp_path),
                   "--set", "stop_time=0.1", "--out", str(out)])
    text = capsys.readouterr().out
    assert status == 0, text
    r = json.loads((out / "compare.json").read_text())
    d = {x["ours"]: x for x in r["differences"]}
    for g in ("ctrl.Sa", "ctrl.Sb", "ctrl.Sc"):
        assert d[g]["rows_differing"] == 0
    for i, x in (("plant.ia", "load.i[1]"), ("plant.ib", "load.i[2]"), ("plant.ic", "load.i[3]")):
        # results.csv keeps 12 digits: one unit of the last digit of a 10 A current is 1e-10 A
        assert d[i]["theirs"] == f"plant.{x}" and d[i]["max_abs"] <= 1e-10
    figs = {f["figure"]: f for f in r["figures"]}
    assert figs["thd_h50_pct"]["theirs"] == pytest.approx(figs["thd_h50_pct"]["ours"], rel=1e-9)
    assert figs["es_rms_A"]["theirs"] == pytest.approx(figs["es_rms_A"]["ours"], rel=1e-9)
    assert figs["fsw_device_hz"]["theirs"] is None      # no switch counters in their FMU
    assert any("turn_on_counters" in n for n in r["notes"])
    assert (out / "compare.png").is_file() and (out / "compare.md").is_file()
    assert "largest trajectory differences" in text


def test_compare_from_python(tmp_path, built, native):
    import cosim

    r = cosim.compare("vsi-rl-fcs", plant=str(native["plain"]), map_file=write_map(tmp_path), out=tmp_path / "cmp",
                      stop_time=0.02, plots=False)
    d = {x["ours"]: x for x in r["differences"]}
    assert d["ctrl.Sa"]["rows_differing"] == 0 and d["plant.ia"]["max_abs"] <= 1e-10
    assert json.loads((tmp_path / "cmp" / "compare.json").read_text())["differences"] == r["differences"]


def _their_run(tmp_path, scenario, sets, plant, map_text=MAP, name="theirs"):
    """A scenario with the plant replaced, as a plain Config, run in tmp_path/name."""
    pm = compare.load_map(write_map(tmp_path, map_text, f"{name}.toml"))
    ours = experiment.load(scenario, sets)
    raw, notes = compare.their_config(ours.raw, pm, plant, Path(ours.file).parent)
    cfg = experiment.from_dict(raw, pm.file, [], base=tmp_path)
    return cfg, tmp_path / name


def test_fixed_step_plant_falls_back_to_the_grid(tmp_path, built, native):
    """A plant that cannot take a variable step in the PWM's event group: the group keeps
    its 25 us grid (and says so); the result is that of our plant with align = false."""
    sets = ["stop_time=0.02"]
    cfg, out = _their_run(tmp_path, "vsi-rl-ff", sets, native["fixed"])
    info = experiment.run(cfg, out, plots=False)
    assert any("cannot handle a variable communication step" in n and "plant" in n for n in info["notices"])
    ours = experiment.run(experiment.load("vsi-rl-ff", sets + ["align=false"]), tmp_path / "ours", plots=False)
    ca, da = read_csv(tmp_path / "ours" / "results.csv")
    cb, db = read_csv(out / "results.csv")
    np.testing.assert_array_equal(da[:, 0], db[:, 0])
    for k in (1, 2, 3):
        np.testing.assert_allclose(db[:, cb.index(f"plant.load.i[{k}]")], da[:, ca.index(f"plant.i{'abc'[k - 1]}")],
                                   rtol=0, atol=1e-9)
    assert ours["status"] == "ok"


def test_warning_status_is_logged_and_the_run_goes_on(tmp_path, built, native):
    cfg, out = _their_run(tmp_path, "vsi-rl-fcs", ["stop_time=0.02"], native["warn"])
    info = experiment.run(cfg, out, plots=False)
    assert info["status"] == "ok"
    log = (out / "fmu_warnings.log").read_text()
    assert "plant: fmi2DoStep returned fmi2Warning at t = 0.01 s" in log
    _, data = read_csv(out / "results.csv")
    assert data[-1, 0] == pytest.approx(0.02)


def test_error_status_stops_the_run(tmp_path, built, native):
    cfg, out = _their_run(tmp_path, "vsi-rl-fcs", ["stop_time=0.02"], native["fail"])
    with pytest.raises(FmuError) as e:
        experiment.run(cfg, out, plots=False)
    assert e.value.instance == "plant" and e.value.function == "fmi2DoStep"
    assert e.value.time == pytest.approx(0.01)
    assert json.loads((out / "run.json").read_text())["status"] == "failed"
    _, data = read_csv(out / "results.csv")          # what was computed is kept
    assert data[-1, 0] == pytest.approx(0.01)


def test_parameter_that_must_be_set_before_initialisation(tmp_path, built, native):
    no_v = MAP.replace('Vdc = "dc.V"\n', "")
    cfg, out = _their_run(tmp_path, "vsi-rl-fcs", ["stop_time=0.01"], native["needs"], no_v, "unset")
    with pytest.raises(FmuError, match="dc.V must be set > 0 before initialisation"):
        experiment.run(cfg, out, plots=False)
    cfg, out = _their_run(tmp_path, "vsi-rl-fcs", ["stop_time=0.01"], native["needs"], MAP, "set")
    assert experiment.run(cfg, out, plots=False)["status"] == "ok"


def test_boolean_integer_and_string_variables(tmp_path, built, native):
    text = MAP + '[start]\n"label" = "bench 3"\n"protection.I_max" = 5.0\n'
    cfg, out = _their_run(tmp_path, "vsi-rl-fcs", ["stop_time=0.02"], native["plain"], text)
    cfg.record = None                                  # every output, theirs included
    experiment.run(cfg, out, plots=False)
    cols, data = read_csv(out / "results.csv")
    trip = data[:, cols.index("plant.protection.trip")]
    i = np.abs(data[:, [cols.index(f"plant.load.i[{k}]") for k in (1, 2, 3)]]).max(axis=1)
    assert set(np.unique(trip)) == {0.0, 1.0}
    # the trip output of a row is that of the currents at the same instant
    np.testing.assert_array_equal(trip[1:] == 1.0, i[1:] > 5.0)
    sw = data[:, cols.index("plant.inverter.switchings")]
    assert sw[-1] > 0 and np.all(np.diff(sw) >= 0)


@pytest.mark.parametrize("edit,key,words", [
    (lambda s: s.replace('"load.i[1]"', '"load.current[1]"'), "variables.ia", ["has no variable 'load.current[1]'"]),
    (lambda s: s.replace('ia = "load.i[1]"', 'ia = "inverter.S[1]"'), "variables.ia",
     ["our ia is an output, their inverter.S[1] is an input"]),
    (lambda s: s.replace('Sa = "inverter.S[1]"', 'Sa = { name = "inverter.S[1]", threshold = 0.5 }'),
     "variables.Sa", ["Boolean destination only"]),
    (lambda s: s.replace('Sa = "inverter.S[1]"', 'Sa = { name = "inverter.S[1]", scale = 2 }'),
     "variables.Sa.scale", ["unknown key"]),
    (lambda s: s.replace('Sa = "inverter.S[1]"', 'Sx = "inverter.S[1]"'), "variables.Sx",
     ["our 'plant' has no variable 'Sx'"]),
    (lambda s: s.replace('Sa = "inverter.S[1]"\n', ''), "variables",
     ["plant.Sa has no mapping"]),
    (lambda s: s.replace('instance = "plant"', 'instance = "plnt"'), "instance", ["no instance 'plnt'"]),
])
def test_bad_maps_are_config_errors(tmp_path, built, native, edit, key, words):
    path = write_map(tmp_path, edit(MAP))
    with pytest.raises(ConfigError) as e:
        experiment.compare("vsi-rl-fcs", str(native["plain"]), path, tmp_path / "o", ["stop_time=0.01"], plots=False)
    text = str(e.value)
    assert path in text and f": {key}: " in text, text
    for w in words:
        assert w in text, text
