"""Bad [plots] and [metrics] settings, and `cosim plot` on folders it cannot draw from:
exit status 2 with one line naming the file and the key (or line), no traceback, nothing
written; a run shorter than the figures' window draws the plots it can, in `cosim run` and
in `cosim plot` alike, and says why the others are not drawn."""
from __future__ import annotations
import json
import re
import shutil
import sys
from pathlib import Path

import pytest

from cosim import experiment
from cosim.cli import main
from cosim.engine import master
from cosim.experiment import scenario_files

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for cli_output
from cli_output import one_line  # noqa: E402

BASE = scenario_files()["vsi-rl-fcs"].read_text()
SHORT = "need 5 whole periods of 50 Hz (0.1 s) of record, got 0.02 s"


@pytest.fixture
def no_fmu_load(monkeypatch, built):
    """Fail the test if the master instantiates any FMU (``built``: no build notes)."""

    def refuse(*a, **k):
        raise AssertionError("an FMU was loaded for a config that is invalid")

    monkeypatch.setattr(master, "FMU2Slave", refuse)


def setting(table: str, key: str, value: str):
    """The base config with ``key = value`` in ``[table]`` (replacing the key's line if any)."""
    def transform(s: str) -> str:
        head, body = s.split(f"[{table}]\n", 1)
        if re.search(rf"^{key} = ", body, re.M):
            body = re.sub(rf"^{key} = .*$", f"{key} = {value}", body, count=1, flags=re.M)
        else:
            body = f"{key} = {value}\n" + body
        return f"{head}[{table}]\n{body}"
    return transform


CASES = [
    # (id, plots/metrics, key, value, expected words)
    ("gates-number", "plots", "gates", "5", ["expected a list of 'instance.variable', got 5"]),
    ("gates-string", "plots", "gates", '"ctrl.Sa"', ["expected a list of 'instance.variable', got 'ctrl.Sa'"]),
    ("spectra-number", "plots", "spectra", "5", ["expected a list of 'instance.variable', got 5"]),
    ("window-string", "plots", "window", '"x"', ["a number > 0", "got 'x'"]),
    ("window-negative", "plots", "window", "-1", ["a number > 0", "got -1"]),
    ("window-huge", "plots", "window", "1e300", ["at most 1e+09", "got 1e+300"]),
    ("window-nan", "plots", "window", "nan", ["got nan"]),
    ("window-bool", "plots", "window", "true", ["got True"]),
    ("panels-number", "plots", "panels", "5", ["expected a list of panels", "got 5"]),
    ("panel-number", "plots", "panels", "[5]", ["expected a list of 'instance.variable', got 5"]),
    ("span-short", "plots", "span", "[0.01]", ["expected [t0, t1] in s, 0 <= t0 < t1, got [0.01]"]),
    ("span-reversed", "plots", "span", "[0.02, 0.01]", ["0 <= t0 < t1, got [0.02, 0.01]"]),
    ("f1-string", "metrics", "f1", '"x"', ["in Hz, a finite number > 0", "got 'x'"]),
    ("f1-zero", "metrics", "f1", "0", ["in Hz, a finite number > 0, got 0"]),
    ("f1-nan", "metrics", "f1", "nan", ["in Hz, a finite number > 0, got nan"]),
    ("periods-negative", "metrics", "periods", "-1", ["a whole number >= 1, got -1"]),
    ("periods-nan", "metrics", "periods", "nan", ["a whole number >= 1, got nan"]),
    ("periods-fraction", "metrics", "periods", "2.5", ["a whole number >= 1, got 2.5"]),
    ("max-harmonic", "metrics", "max_harmonic", "1", ["a whole number >= 2, got 1"]),
    ("switching-base-zero", "metrics", "switching_base_hz", "0", ["a finite number > 0, got 0"]),
    ("thd-of-number", "metrics", "thd_of", "5", ["expected a [metrics.thd_of] table, got 5"]),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_settings_are_config_errors(tmp_path, capsys, no_fmu_load, case):
    _, table, key, value, words = case
    text = setting(table, key, value)(BASE)
    assert text != BASE
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "o"
    status = main(["run", str(path), "--out", str(out)])
    line = one_line(capsys.readouterr().err)
    assert status == 2 and re.search(rf"{re.escape(f'{path}: {table}.{key}')}(\[\d+\])?: ", line), line
    for w in words:
        assert w in line, line
    assert not out.exists()


def test_a_window_longer_than_the_run_is_accepted(built):
    """A gate window or a figures' window longer than the run is not an error (the gate
    plot shows the whole run; the figures' window is a notice)."""
    cfg = experiment.load("vsi-rl-fcs", ["stop_time=0.02"])
    cfg.raw["plots"]["window"] = 1.0
    mds = experiment.prepare(cfg)
    assert any("the figures' window" in n for n in experiment.notices(cfg, mds))


@pytest.fixture(scope="module")
def short_run(tmp_path_factory, built):
    """A vsi-rl-fcs run of 0.02 s: shorter than its figures' 0.1 s window, longer than the
    gate plot's 0.4 ms; returns (folder, its run.json)."""
    out = tmp_path_factory.mktemp("short") / "r"
    info = experiment.run(experiment.load("vsi-rl-fcs", ["stop_time=0.02"]), out)
    return out, info


def copy_of(short_run, tmp_path, pngs=False):
    d = tmp_path / "run"
    shutil.copytree(short_run[0], d, ignore=None if pngs else shutil.ignore_patterns("*.png"))
    return d


def plot(capsys, d):
    status = main(["plot", str(d)])
    cap = capsys.readouterr()
    return status, cap.out, cap.err


def test_run_and_plot_of_a_short_run_draw_the_same(short_run, tmp_path, capsys):
    folder, info = short_run
    assert info["plots"] == ["gates.png"]                       # what can be drawn is
    assert info["plots_error"] == f"currents.png, spectrum.png: {SHORT}"
    assert "gates.png" in json.loads((folder / "run.json").read_text())["files"]  # its file, listed
    d = copy_of(short_run, tmp_path)
    status, out, err = plot(capsys, d)
    assert status == 0
    assert out.split() == [str(d / "gates.png")]
    assert one_line(err) == f"plots: not drawn: currents.png, spectrum.png: {SHORT}"
    assert sorted(p.name for p in d.glob("*.png")) == ["gates.png"]


def test_plot_of_a_short_run_with_nothing_to_draw_says_why(short_run, tmp_path, capsys):
    d = copy_of(short_run, tmp_path)
    info = json.loads((d / "run.json").read_text())
    del info["config"]["plots"]                 # the waveform plots only: all need the window
    (d / "run.json").write_text(json.dumps(info))
    status, out, err = plot(capsys, d)
    line = one_line(err)
    assert status == 2 and out == ""
    assert f"{d}: plots: not drawn: currents.png, spectrum.png: {SHORT}" in line, line
    assert not list(d.glob("*.png"))


@pytest.mark.parametrize("case", [
    ("empty-results", "results.csv", "", None, ["empty"]),
    ("header-only", "results.csv", "time,ctrl.Sa\n", None, ["no rows"]),
    ("not-a-number", "results.csv", "a,b\n1,zz\n", None, ["line 2: 'zz' is not a number"]),
    ("ragged", "results.csv", "time,ctrl.Sa\n0,1\n1e-4,1,0\n", None, ["line 3: 3 values under a header of 2 names"]),
    ("no-time", "results.csv", "a,b\n1,2\n", None, ["time first"]),
    ("run-json-empty", "run.json", "{}", "config", ["expected the run's config"]),
    ("no-record-step", "run.json", lambda i: i.pop("record_step_s"), "record_step_s", ["a number > 0"]),
    ("gates-number", "run.json", lambda i: i["config"]["plots"].update(gates=5), "config.plots.gates",
     ["expected a list of 'instance.variable', got 5"]),
    ("periods-fraction", "run.json", lambda i: i["config"]["metrics"].update(periods=2.5),
     "config.metrics.periods", ["a whole number >= 1, got 2.5"]),
    ("no-plot-asked", "run.json", lambda i: (i["config"].pop("plots"), i["config"].pop("metrics")), "config",
     ["no plot to draw"]),
], ids=lambda c: c[0])
def test_plot_of_files_cosim_run_did_not_write(short_run, tmp_path, capsys, case):
    _, name, content, key, words = case
    d = copy_of(short_run, tmp_path)
    if callable(content):
        info = json.loads((d / name).read_text())
        content(info)
        content = json.dumps(info)
    (d / name).write_text(content)
    status, out, err = plot(capsys, d)
    line = one_line(err)
    assert status == 2 and out == ""
    assert f"{d / name}: {key + ': ' if key else ''}" in line, line
    for w in words:
        assert w in line, line
    assert not list(d.glob("*.png"))
