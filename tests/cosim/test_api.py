"""The Python API (cosim/api.py, issue 18): what the README shows works as it says."""
from __future__ import annotations

import gc
import json

import pandas as pd
import pytest

import cosim
from cosim.engine.errors import ConfigError


def test_the_readme_example(built):
    r = cosim.simulate("vsi-rl-fcs", stop_time=0.15)
    assert r.status == "ok" and r.units["plant.ia"] == "A"
    assert 0 < r.metrics["thd_h50_pct"] < 100
    assert r.metrics == json.loads((r.run_dir / "run.json").read_text())["metrics"]
    assert isinstance(r.data, pd.DataFrame) and r.data.index.name == "time"
    assert list(r.data.columns) == [c for c in r.units if c != "time"]
    assert r.data.index[-1] == pytest.approx(0.15) and r.data["plant.ia"].abs().max() > 5
    drawn = r.plot()
    assert {p.name for p in drawn} == {"gates.png", "currents.png", "spectrum.png"} and all(p.is_file() for p in drawn)
    folder = r.run_dir
    del r
    gc.collect()
    assert not folder.exists()     # the temporary folder went with the result


def test_variables_with_units_start_values_and_an_out_folder(tmp_path, built):
    r = cosim.simulate("vsi-rl-fcs", tmp_path / "run", Ts="300us", stop_time=0.02, start={"plant.R": 5.0},
                       plots=False)
    assert r.run_dir == tmp_path / "run" and (tmp_path / "run" / "results.csv").is_file()
    assert r.info["variables"]["Ts"] == 300e-6
    assert r.info["fmus"]["plant"]["parameters"]["R"] == 5.0
    same = cosim.simulate("vsi-rl-fcs", tmp_path / "again", sets=["Ts=300e-6", "stop_time=0.02", "plant.R=5.0"],
                          plots=False)
    assert (same.run_dir / "results.csv").read_bytes() == (r.run_dir / "results.csv").read_bytes()


def test_bad_input_is_a_config_error_naming_the_key(tmp_path):
    with pytest.raises(ConfigError, match=r"--set Ts=5mH: Ts is in s: mH is a unit of H"):
        cosim.simulate("vsi-rl-fcs", tmp_path / "r", Ts="5mH")
    with pytest.raises(ConfigError, match="not a scenario variable"):
        cosim.load("vsi-rl-fcs", Tss=1e-4)
    with pytest.raises(ConfigError, match="expected a number, a string or a bool"):
        cosim.load("vsi-rl-fcs", Ts=[1])
    assert not (tmp_path / "r").exists()


def test_show_load_and_the_version():
    assert cosim.load("vsi-rl-fcs", Ts="300us").variables["Ts"] == 300e-6
    text = cosim.show("vsi-rl-fcs", Ts="300us")
    assert "[--set Ts=300us]" in text and "instances" in text
    assert cosim.__version__ and cosim.__version__ != "0+unknown"


def test_sweep_returns_the_table(built):
    table = cosim.sweep("vsi-rl-fcs", grid={"Ts": ["100us", 300e-6]}, stop_time=0.12, workers=1)
    assert isinstance(table, pd.DataFrame) and len(table) == 2
    assert list(table["status"]) == ["ok", "ok"]
    assert table["thd_h50_pct"].iloc[1] > table["thd_h50_pct"].iloc[0] > 0   # Table II: THD grows with Ts


def test_build_and_export(tmp_path, built):
    paths = cosim.build(["vsi_rl"], tmp_path / "d", fmi=(2, 3))
    assert [p.name for p in paths] == ["vsi_rl.fmu", "vsi_rl_fmi3.fmu"]
    archive = cosim.export_ssp("vsi-rl-fcs", tmp_path / "s.ssp", stop_time=0.01)
    r = cosim.simulate(str(archive), tmp_path / "ssp-run", plots=False)
    assert r.status == "ok" and r.units["plant.ia"] == "A"


def test_no_submodule_shadows_an_api_function():
    """``import cosim.X`` binds ``cosim.X`` to the module: no module of cosim/ may share a
    name with a function of the API (cosim.sweep was a module once)."""
    import pkgutil

    modules = {m.name for m in pkgutil.iter_modules(cosim.__path__)}
    assert modules & set(cosim.__all__) == set()


@pytest.mark.parametrize("call,said", [
    (lambda: cosim.load("vsi-rl-fcs", delay=10**5000), "delay: expected an integer within 64 bits"),
    (lambda: cosim.load("vsi-rl-fcs", start=[("plant.R", 1)]), "start: expected a dict"),
    (lambda: cosim.load("vsi-rl-fcs", sets="Ts=300us"), "sets: expected a list of 'NAME=VALUE' strings"),
    (lambda: cosim.load(None), "expected a scenario name, a CONFIG.toml or a SYSTEM.ssp, got None"),
    (lambda: cosim.simulate("vsi-rl-fcs", fmi=4), "fmi: expected 2 or 3, got 4"),
    (lambda: cosim.simulate("vsi-rl-fcs", timeout=-1), "timeout: expected wall seconds > 0, got -1"),
    (lambda: cosim.plot("/nonexistent/run"), "no such folder"),
    (lambda: cosim.build("nonesuch"), "unknown built-in FMU 'nonesuch'"),
    (lambda: cosim.sweep("vsi-rl-fcs", grid={"I_ref": "12"}), "grid['I_ref']: expected a list of values"),
    (lambda: cosim.sweep("vsi-rl-fcs", grid={"Ts": ["100us,300us"]}), "without commas"),
    (lambda: cosim.show("vsi-rl-fcs", Ts="1e5000000us"), "overflows"),
])
def test_bad_arguments_are_config_errors(call, said):
    """Found by a hostile-input probe: each was a raw TypeError, ValueError or a wrong run."""
    with pytest.raises(ConfigError) as e:
        call()
    assert said in str(e.value)


def test_numpy_numbers_are_numbers():
    import numpy as np

    c = cosim.load("vsi-rl-fcs", Ts=np.float64(3e-4), delay=np.int64(1), two_step=np.bool_(True))
    assert (c.variables["Ts"], c.variables["delay"], c.variables["two_step"]) == (3e-4, 1, True)
