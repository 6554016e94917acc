"""No silently wrong results (issue-style cases, with the probe FMUs): a value that is not
finite stops the run, naming instance, variable and time, unless the config allows it."""
from __future__ import annotations

import json

import numpy as np
import pytest

from cosim import experiment
from cosim.engine.errors import CosimError
from cosim.engine.recorder import read_csv


def probe_loop(tmp_path, probes, plant_start="", connection="", extra="", stop=0.05):
    path = tmp_path / "loop.toml"
    path.write_text(f"""stop_time = {stop!r}
{extra}
[[fmus]]
name = "plant"
fmu = "{probes['probe_plant']}"
step = 0.001
[fmus.start]
{plant_start}
[[fmus]]
name = "ctrl"
fmu = "{probes['probe_ctrl']}"
step = 0.003
[fmus.start]
Ts = 0.003
[[connections]]
from = "plant.y"
to = "ctrl.m"
{connection}
[[connections]]
from = "ctrl.y"
to = "plant.u"
""")
    return str(path)


def test_a_nan_output_stops_the_run(tmp_path, probes):
    cfg = experiment.load(probe_loop(tmp_path, probes, "nan_at = 0.01"))
    with pytest.raises(CosimError, match=r"plant\.y \(output\) is nan at t = 0\.011 s") as e:
        experiment.run(cfg, tmp_path / "out", plots=False)
    assert "allow_nonfinite" in str(e.value)
    info = json.loads((tmp_path / "out" / "run.json").read_text())
    assert info["status"] == "failed"
    assert (info["error"]["instance"], info["error"]["variable"]) == ("plant", "y")
    assert info["error"]["time_s"] == pytest.approx(0.011)
    _, data = read_csv(tmp_path / "out" / "results.csv")
    assert np.all(np.isfinite(data)) and data[-1, 0] == pytest.approx(0.010)  # rows before it


def test_a_connection_that_overflows_stops_the_run(tmp_path, probes):
    # 1e308 * y + 1.7e308 passes the largest double once y > 0.08
    cfg = experiment.load(probe_loop(tmp_path, probes, connection="factor = 1e308\noffset = 1.7e308", stop=0.2))
    with pytest.raises(CosimError, match=r"ctrl\.m \(input \(from plant\.y\)\) is inf") as e:
        experiment.run(cfg, tmp_path / "out", plots=False)
    t = e.value.time
    assert 0.07 < t < 0.1 and 1e308 * (t - 0.003) + 1.7e308 > np.finfo(float).max * 0.99


def test_allow_nonfinite_lets_a_variable_be_nan(tmp_path, probes):
    path = tmp_path / "alone.toml"
    path.write_text(f"""stop_time = 0.02
allow_nonfinite = ["plant.y"]
[[fmus]]
name = "plant"
fmu = "{probes['probe_plant']}"
step = 0.001
[fmus.start]
nan_at = 0.01
""")
    info = experiment.run(experiment.load(str(path)), tmp_path / "out", plots=False)
    assert info["status"] == "ok"
    cols, data = read_csv(tmp_path / "out" / "results.csv")
    y = data[:, cols.index("plant.y")]
    assert np.isnan(y[-1]) and np.all(np.isfinite(y[:11]))


def test_allow_nonfinite_names_a_variable_that_exists(tmp_path, probes):
    from cosim.engine.errors import ConfigError

    cfg = experiment.load(probe_loop(tmp_path, probes, extra='allow_nonfinite = ["plant.nope"]'))
    with pytest.raises(ConfigError, match="has no variable 'nope'") as e:
        experiment.prepare(cfg)
    assert e.value.key == "allow_nonfinite[0]"


def test_a_nan_into_an_integer_input_stops_the_run(tmp_path, probes, built):
    """A Real NaN converted for an Integer input (a gate): named, not a traceback."""
    path = tmp_path / "gate.toml"
    path.write_text(f"""stop_time = 0.02
[[fmus]]
name = "src"
fmu = "{probes['probe_plant']}"
step = 25e-6
[fmus.start]
nan_at = 0.01
[[fmus]]
name = "plant"
fmu = "vsi_rl"
step = 25e-6
[[connections]]
from = "src.y"
to = "plant.Sa"
""")
    with pytest.raises(CosimError, match=r"plant\.Sa \(Integer input \(from src\.y\)\) is nan"):
        experiment.run(experiment.load(str(path)), tmp_path / "out", plots=False)


def two_controllers(tmp_path, probes, delay_a, delay_b):
    """Two probe controllers feeding each other, with the delays given."""
    path = tmp_path / "loop.toml"
    fmus = "".join(f"""[[fmus]]
name = "{name}"
fmu = "{probes['probe_ctrl']}"
step = 0.001
delay = {delay}
[fmus.start]
Ts = 0.001
""" for name, delay in (("a", delay_a), ("b", delay_b)))
    path.write_text(f"""stop_time = 0.01
{fmus}[[connections]]
from = "a.y"
to = "b.m"
[[connections]]
from = "b.y"
to = "a.m"
""")
    return str(path)


def test_an_algebraic_loop_is_a_config_error(tmp_path, probes):
    from cosim.engine.errors import ConfigError

    with pytest.raises(ConfigError, match=r"algebraic loop: (a\.m -> a\.y -> b\.m -> b\.y -> a\.m|"
                                          r"a\.y -> b\.m -> b\.y -> a\.m -> a\.y)") as e:
        experiment.prepare(experiment.load(two_controllers(tmp_path, probes, 0, 0)))
    assert e.value.key.startswith("connections[")
    # one sample of delay in the loop breaks it: no error
    experiment.prepare(experiment.load(two_controllers(tmp_path, probes, 0, 1)))


def test_notices_before_the_run_and_strict(tmp_path, probes, capsys):
    """An input nothing drives, a step longer than the run, a figures' window the run
    cannot fill: printed, in run.json's notices, each figure over the window null with the
    reason; --strict makes them an error (exit 2) before the run."""
    from cosim.cli import main

    path = tmp_path / "careless.toml"
    path.write_text(f"""stop_time = 0.01
[[fmus]]
name = "plant"
fmu = "{probes['probe_plant']}"
step = 0.001
[[fmus]]
name = "ctrl"
fmu = "{probes['probe_ctrl']}"
step = 0.1
[fmus.start]
Ts = 0.1
[[connections]]
from = "plant.y"
to = "ctrl.m"
[metrics]
f1 = 50.0
periods = 5
current = "plant.y"
means = {{ y_mean = "plant.y" }}
""")
    out = tmp_path / "out"
    status = main(["run", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    info = json.loads((out / "run.json").read_text())
    assert status == 0 and info["status"] == "ok"
    notes = info["notices"]
    assert any("plant.u is an input that no connection" in n and "start value 0" in n for n in notes)
    assert any("plant.v is an input" in n for n in notes)
    assert any("ctrl's step (0.1 s) is longer than the run (0.01 s)" in n for n in notes)
    assert any("figures' window (5 period(s) of 50 Hz = 0.1 s) is longer than the run" in n for n in notes)
    assert all(n in err for n in notes)
    m = info["metrics"]
    for k in ("thd_h50_pct", "thd_full_pct", "i1_A", "f1_measured_hz", "y_mean"):
        assert m[k] is None and "need 5 whole periods" in m["metric_errors"][k], k
    status = main(["run", str(path), "--out", str(tmp_path / "strict"), "--strict"])
    err = capsys.readouterr().err
    assert status == 2 and "--strict: 5 notice(s)" in err and not (tmp_path / "strict").exists()  # and label


def test_an_unrecordable_variable_is_a_config_error_or_a_notice(tmp_path, probes):
    """A String output: naming it in [record] is an error; recording every output leaves
    it out and says so."""
    from cosim.engine.errors import ConfigError

    path = tmp_path / "s.toml"
    text = f"""stop_time = 0.01
[[fmus]]
name = "ctrl"
fmu = "{probes['probe_ctrl']}"
step = 0.001
[fmus.start]
Ts = 0.001
"""
    path.write_text(text)
    cfg = experiment.load(str(path))
    mds = experiment.prepare(cfg)
    assert any("ctrl: 1 output(s) not recorded" in n and "label (a String)" in n
               for n in experiment.notices(cfg, mds))
    path.write_text(text + '[record]\nvariables = ["ctrl.label"]\n')
    with pytest.raises(ConfigError, match="the master records Real, Integer and Boolean"):
        experiment.prepare(experiment.load(str(path)))
