"""Every run ends in a defined state with its record intact (cosim.engine.supervise,
cosim.experiment.RunFolder), shown with fault-injection FMUs built at test time: the native
C plant of tests/fixtures/native with a segfault, an abort, a hang or a terminate request
compiled in, and the pythonfmu probe calling os.abort(). Each case through the command
line: its exit status, run.json's status and what it says, and results.csv a readable
prefix of the record."""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.engine.recorder import read_csv

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from native_fmu import build_native_fmu, have_compiler  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
needs_gcc = pytest.mark.skipif(not have_compiler(), reason="needs gcc and fmpy's FMI headers")
TS, H = 100e-6, 25e-6


def loop(tmp_path: Path, fmu: Path, stop: float, name="loop", kind="fmi2", extra="") -> str:
    """The paper-002 loop (classical FCS-MPC, Ts = 100 us) around the native plant."""
    text = f"""stop_time = {stop!r}
{extra}
[[fmus]]
name = "plant"
fmu = "{fmu}"
step = {H!r}
[[fmus]]
name = "ctrl"
fmu = "fcs_mpc"
step = {TS!r}
delay = 0
[fmus.start]
Ts = {TS!r}
"""
    for k, g in enumerate(("Sa", "Sb", "Sc"), 1):
        text += f'[[connections]]\nfrom = "ctrl.{g}"\nto = "plant.inverter.S[{k}]"\n'
    for k, c in enumerate(("ia", "ib", "ic"), 1):
        text += f'[[connections]]\nfrom = "plant.load.i[{k}]"\nto = "ctrl.{c}"\n'
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return str(path)


def probe_alone(tmp_path: Path, probes, fault: str, at: float = 0.02) -> Path:
    """The probe plant alone for 0.05 s at 1 ms, its ``fault`` (fail_at, abort_at) at ``at``."""
    path = tmp_path / f"{fault}.toml"
    path.write_text(f"""stop_time = 0.05
[[fmus]]
name = "plant"
fmu = "{probes['probe_plant']}"
step = 0.001
[fmus.start]
{fault} = {at!r}
""")
    return path


def run_cli(capsys, *args):
    status = main(["run", *map(str, args)])
    return status, capsys.readouterr()


def ending(out: Path):
    info = json.loads((out / "run.json").read_text())
    columns, data = read_csv(out / "results.csv")
    return info, columns, data


def assert_prefix(data, until: float):
    """Rows on the 25 us grid from 0, in order, none past ``until``."""
    t = data[:, 0]
    assert t[0] == 0.0 and t[-1] <= until + 1e-12
    np.testing.assert_allclose(np.diff(t), H, rtol=1e-9)


@needs_gcc
@pytest.mark.parametrize("fault, signal", [("crash_at", "SIGSEGV"), ("abort_at", "SIGABRT")])
def test_a_crashing_fmu_ends_the_run_as_crashed_with_its_record(tmp_path, capsys, built, fault, signal):
    at = 2.5  # s simulated: more than a second of wall time, so rows were flushed before
    fmu = build_native_fmu("fmi2", tmp_path / "fmus", **{fault: at})
    out = tmp_path / "out"
    status, io = run_cli(capsys, loop(tmp_path, fmu, 3.0), "--out", out)
    assert status == 1 and "died of " + signal in io.err
    info, columns, data = ending(out)
    assert info["status"] == "crashed"
    err = info["error"]
    assert (err["signal"], err["instance"], err["function"]) == (signal, "plant", "fmi2DoStep")
    assert err["time_s"] == pytest.approx(at, abs=H)       # the step that started at >= 2.5 s
    assert any("master.py" in line for line in err["python_stack"])  # faulthandler's stack
    assert columns[0] == "time" and "plant.load.i[1]" in columns
    assert_prefix(data, at)
    assert data[-1, 0] > 0.5          # rows from at least the first flush are there
    assert sorted(info["files"]) == sorted(p.name for p in out.iterdir())  # nothing else
    assert "crash.log" in info["files"]


def test_a_pythonfmu_fmu_that_aborts(tmp_path, capsys, probes):
    path = probe_alone(tmp_path, probes, "abort_at")
    status, io = run_cli(capsys, path, "--out", tmp_path / "out")
    info, _, data = ending(tmp_path / "out")
    assert status == 1 and info["status"] == "crashed" and info["error"]["signal"] == "SIGABRT"
    assert info["error"]["instance"] == "plant" and info["error"]["time_s"] == pytest.approx(0.02)


@needs_gcc
def test_a_hanging_fmu_ends_the_run_as_timeout(tmp_path, capsys, built):
    fmu = build_native_fmu("fmi2", tmp_path / "fmus", hang_at=0.01)
    out = tmp_path / "out"
    t0 = time.perf_counter()
    status, io = run_cli(capsys, loop(tmp_path, fmu, 0.05), "--out", out, "--timeout", 3)
    assert status == 1 and time.perf_counter() - t0 < 30
    info, _, data = ending(out)
    assert info["status"] == "timeout" and "timeout of 3 s" in info["error"]["message"]
    assert (info["error"]["instance"], info["error"]["function"]) == ("plant", "fmi2DoStep")
    assert info["error"]["time_s"] == pytest.approx(0.01, abs=H)
    assert_prefix(data, 0.01)
    assert data[-1, 0] == pytest.approx(0.01, abs=H)  # a second and more after the last row


@needs_gcc
@pytest.mark.parametrize("kind", ["fmi2", "fmi3"])
def test_a_terminate_request_ends_the_run_as_terminated(tmp_path, capsys, built, kind):
    at = 0.01  # the plant's step from 0.01 s asks to end the simulation at its end, 0.010025 s
    fmu = build_native_fmu(kind, tmp_path / "fmus", terminate_at=at)
    out = tmp_path / "out"
    status, io = run_cli(capsys, loop(tmp_path, fmu, 0.05), "--out", out)
    assert status == 0 and "terminated" in io.err
    info, _, data = ending(out)
    assert info["status"] == "terminated"
    assert info["terminated"]["instance"] == "plant" and info["terminated"]["time_s"] == pytest.approx(at)
    assert info["terminated"]["reached_s"] == pytest.approx(at + H, rel=1e-12)
    assert data[-1, 0] == pytest.approx(at + H, rel=1e-12)   # the row where the FMU stopped
    assert_prefix(data, at + H)
    assert not [line for line in (out / "fmu_warnings.log").read_text().splitlines() if line]
    assert "error" not in info


def test_rerun_into_a_used_folder_replaces_the_earlier_run(tmp_path, capsys, probes, built):
    out = tmp_path / "out"
    status, _ = run_cli(capsys, "vsi-rl-fcs", "--set", "stop_time=0.1", "--out", out)
    assert status == 0 and {"currents.png", "spectrum.png"} <= {p.name for p in out.iterdir()}
    path = probe_alone(tmp_path, probes, "fail_at")
    status, _ = run_cli(capsys, path, "--out", out)
    info = json.loads((out / "run.json").read_text())
    assert status == 1 and info["status"] == "failed" and info["error"]["instance"] == "plant"
    # the earlier run's files are gone: no old plots beside the new record
    assert sorted(p.name for p in out.iterdir()) == sorted(info["files"])
    assert not list(out.glob("*.png")) and read_csv(out / "results.csv")[0] == ["time", "plant.y",
                                                                               "plant.u_seen", "plant.v_seen"]


def test_a_folder_with_files_no_run_wrote_is_refused_unless_overwrite(tmp_path, capsys, built):
    out = tmp_path / "out"
    out.mkdir()
    (out / "my notes.txt").write_text("keep me")
    status, io = run_cli(capsys, "vsi-rl-fcs", "--set", "stop_time=0.02", "--out", out)
    assert status == 2 and str(out) in io.err and "my notes.txt" in io.err and "--overwrite" in io.err
    assert (out / "my notes.txt").read_text() == "keep me" and not (out / "run.json").exists()
    status, _ = run_cli(capsys, "vsi-rl-fcs", "--set", "stop_time=0.02", "--out", out, "--overwrite")
    assert status == 0 and not (out / "my notes.txt").exists()


def test_two_runs_into_one_folder_the_second_is_refused(tmp_path, built):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "cosim.cli", "run", "vsi-rl-fcs", "--set", "stop_time=2", "--out", str(out)]
    first = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while not (out / "run.json").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        second = subprocess.run(cmd[:-2] + ["--set", "stop_time=0.01", "--out", str(out)], cwd=ROOT,
                                capture_output=True, text=True)
        assert second.returncode == 2 and "in use by another run" in second.stderr
    finally:
        assert first.wait(120) == 0
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "ok" and info["stop_time_s"] == 2
    assert read_csv(out / "results.csv")[1][-1, 0] == pytest.approx(2.0)  # one run's rows only


@needs_gcc
def test_stop_time_off_a_fixed_step_is_a_config_error(tmp_path, capsys, built):
    fmu = build_native_fmu("fmi2", tmp_path / "fmus", variable_step=False)
    status, io = run_cli(capsys, loop(tmp_path, fmu, 0.01001), "--out", tmp_path / "out")
    assert status == 2 and "fmus[0].step" in io.err and "cannot take a shorter last step" in io.err
    assert not (tmp_path / "out").exists()


@needs_gcc
def test_the_last_step_ends_at_the_stop_time(tmp_path, capsys, built):
    """stop_time 0.01001 s is not a whole number of 25 us plant steps (nor of the 100 us
    controller's): the last steps are shortened, no step passes the stop time, and the
    record ends at it."""
    fmu = build_native_fmu("fmi2", tmp_path / "fmus")
    status, _ = run_cli(capsys, loop(tmp_path, fmu, 0.01001), "--out", tmp_path / "out")
    info, _, data = ending(tmp_path / "out")
    assert status == 0 and info["status"] == "ok"
    assert data[-1, 0] == pytest.approx(0.01001, abs=1e-15) and data[-2, 0] == pytest.approx(0.01)


@pytest.mark.parametrize("delay", [0, 1])
def test_no_step_passes_the_stop_time(tmp_path, probes, delay):
    """The probes log every step: with stop_time 12.5 ms, off both the 1 ms plant grid and
    the 3 ms controller grid, each FMU's last step is cut to end at 12.5 ms."""
    from cosim import experiment
    from tests.cosim.engine.test_master import calls, probe_config

    path, log = probe_config(tmp_path, probes, stop=12.5e-3, ctrl_delay=delay)
    info = experiment.run(experiment.load(str(path)), tmp_path / "out", plots=False)
    c = calls(log)
    for name, step in (("plant", 1e-3), ("ctrl", 3e-3)):
        mine = [x for x in c if x[0] == name]
        *full, last = mine
        assert all(h == pytest.approx(step, rel=1e-12) for _, _, h, _ in full)
        assert last[1] + last[2] == pytest.approx(12.5e-3, rel=1e-12) and last[2] < step
    assert info["status"] == "ok"


def _temp_dirs() -> set[str]:
    import tempfile

    return {p.name for p in Path(tempfile.gettempdir()).iterdir() if p.name.startswith(("cosim_", "cosim-ssp-"))}


@needs_gcc
def test_no_temporary_folder_survives_a_crash(tmp_path, capsys, built):
    before = _temp_dirs()
    fmu = build_native_fmu("fmi2", tmp_path / "fmus", crash_at=0.005)
    status, _ = run_cli(capsys, loop(tmp_path, fmu, 0.01), "--out", tmp_path / "out")
    assert status == 1 and _temp_dirs() - before == set()


@needs_gcc
def test_an_fmu_without_a_binary_for_this_platform_is_refused_before_the_run(tmp_path, capsys, built):
    """A config error at prepare (exit 2, one line naming the FMU, the platform looked for
    and the platforms it has): nothing is written, the earlier run's files stay as they were."""
    import zipfile

    import fmpy

    src = build_native_fmu("fmi2", tmp_path / "fmus")
    bare = tmp_path / "fmus" / "bare.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bare, "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith("binaries/"):
                zout.writestr(item, zin.read(item))
    out = tmp_path / "out"
    assert run_cli(capsys, loop(tmp_path, src, 0.01, name="good"), "--out", out)[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    status, io = run_cli(capsys, loop(tmp_path, bare, 0.01, name="bare"), "--out", out)
    assert status == 2
    lines = [l for l in io.err.splitlines() if l.strip()]
    assert len(lines) == 1 and "Traceback" not in io.err, io.err
    assert lines[0].startswith("cosim run: error: ") and str(bare) in lines[0], lines[0]
    assert f"no binary for this platform (looked for binaries/{fmpy.platform}/" in lines[0], lines[0]
    assert "it has no binaries" in lines[0], lines[0]
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert json.loads((out / "run.json").read_text())["config_file"].endswith("good.toml")


def test_interrupt_ends_the_run_as_interrupted(tmp_path, built):
    import signal

    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "cosim.cli", "run", "vsi-rl-fcs", "--set", "stop_time=5", "--out", str(out)]
    # SIGINT as a terminal gives it, also where this test runs in a background job (which
    # starts with SIGINT ignored, and Python then keeps it ignored)
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while not (out / "results.csv").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.5)   # rows on disk: the recorder flushes once a second
    proc.send_signal(signal.SIGINT)
    assert proc.wait(60) == 130
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "interrupted" and info["error"]["instance"] in ("plant", "ctrl", None)
    _, data = read_csv(out / "results.csv")
    assert 0.5 < data[-1, 0] < 5.0
    assert not (out / ".cosim.lock").exists()


@pytest.mark.parametrize("start", ["forkserver", "interpreter"])
def test_an_abort_is_a_crash_however_the_child_started(tmp_path, capsys, probes, monkeypatch, start):
    """A threaded process (a Dask worker) starts the child from its fork server, a daemon
    one as a new interpreter: the ending, the call in progress and the record are the same."""
    from cosim.engine import supervise

    monkeypatch.setattr(supervise, "_can_fork", lambda: False)
    if start == "interpreter":
        monkeypatch.setattr(supervise, "_can_forkserver", lambda: False)
    path = probe_alone(tmp_path, probes, "abort_at")
    status, io = run_cli(capsys, path, "--out", tmp_path / "out")
    info, columns, _ = ending(tmp_path / "out")
    assert status == 1 and info["status"] == "crashed" and info["error"]["signal"] == "SIGABRT"
    assert info["error"]["instance"] == "plant" and info["error"]["time_s"] == pytest.approx(0.02)
    assert info["error"]["function"] == "fmi2DoStep" and columns[0] == "time"   # the header is there
