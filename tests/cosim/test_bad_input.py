"""Every bad-input case stops before any FMU is loaded: exit status 2, one clear line
naming the file and key, no traceback. A non-physical parameter fails at initialisation
with exit status 1, naming the parameter and the accepted range."""
from __future__ import annotations
import re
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
FMU_LINE = BASE.splitlines().index('fmu = "vsi_rl"') + 1  # where the syntax case breaks the file


@pytest.fixture
def no_fmu_load(monkeypatch, built):
    # ``built``: FMUs exist beforehand, so stderr holds the error alone (no build notes)
    """Fail the test if the master instantiates any FMU."""

    def refuse(*a, **k):
        raise AssertionError("an FMU was loaded for a config that is invalid")

    monkeypatch.setattr(master, "FMU2Slave", refuse)


def run_cli(capsys, *args):
    status = main(["run", *args])
    cap = capsys.readouterr()
    return status, cap.err


def write(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


CASES = [
    # (id, transform of the base config, expected key, expected words)
    ("toml-syntax", lambda s: s.replace('fmu = "vsi_rl"', 'fmu = "vsi_rl'), None, ["TOML syntax", f"line {FMU_LINE}"]),
    ("unknown-fmu", lambda s: s.replace('fmu = "vsi_rl"', 'fmu = "no_such.fmu"'), "fmus[0].fmu", ["FMU not found"]),
    ("unknown-instance", lambda s: s.replace('from = "ctrl.Sa"', 'from = "ctl.Sa"'), "connections[0].from",
     ["unknown instance 'ctl'"]),
    ("unknown-variable", lambda s: s.replace('from = "ctrl.Sa"', 'from = "ctrl.Sx"'), "connections[0].from",
     ["no variable 'Sx'"]),
    ("input-to-input", lambda s: s.replace('from = "ctrl.Sa"', 'from = "ctrl.ia"'), "connections[0].from",
     ["input-to-input"]),
    ("output-to-output", lambda s: s.replace('to = "plant.Sa"', 'to = "plant.ia"'), "connections[0].to",
     ["output-to-output"]),
    ("impossible-conversion", lambda s: s.replace('to = "plant.Sa"', 'to = "plant.Sa"\nthreshold = 0.5'),
     "connections[0]", ["ctrl.Sa (Integer) -> plant.Sa (Integer)", "Boolean destination only"]),
    ("step-not-ticks", lambda s: s.replace('plant_step = 25e-6', 'plant_step = 25.00000001e-6'),
     "fmus[0].step", ["not a whole number of ticks"]),
    ("ts-disagrees", lambda s: s.replace('Ts = "$Ts"', 'Ts = 200e-6'), "fmus[1].step",
     ["Ts = 0.0002", "must agree"]),
    ("stop-time-zero", lambda s: s.replace('stop_time = 0.2 ', 'stop_time = 0.0 '), "stop_time", ["> 0"]),
    ("event-unknown-variable", lambda s: s + '\n[[events]]\nat = 0.01\nset = "ctrl.Iref"\nvalue = 5.0\n',
     "events[0].set", ["no variable 'Iref'"]),
    ("event-not-ticks", lambda s: s + '\n[[events]]\nat = 0.0100000000001\nset = "ctrl.I_ref"\nvalue = 5.0\n',
     "events[0].at", ["not a whole number of ticks"]),
    ("event-on-connected-input", lambda s: s + '\n[[events]]\nat = 0.01\nset = "plant.Sa"\nvalue = 1\n',
     "events[0].set", ["driven by"]),
    ("start-on-output", lambda s: re.sub(r"^R = 10\.0", "ia = 1.0\nR = 10.0", s, count=1, flags=re.M),
     "fmus[0].start.ia", ["output"]),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_config_errors(tmp_path, capsys, no_fmu_load, case):
    _, transform, key, words = case
    text = transform(BASE)
    assert text != BASE, "the case did not change the config"
    path = write(tmp_path, text)
    status, err = run_cli(capsys, path, "--out", str(tmp_path / "o"))
    line = one_line(err)
    assert status == 2
    assert path in line
    if key:
        assert f": {key}: " in line, line
    for w in words:
        assert w in line, line


def test_missing_file(capsys, no_fmu_load):
    status, err = run_cli(capsys, "nowhere/none.toml")
    assert status == 2 and "config file not found: nowhere/none.toml" in one_line(err)


def test_unknown_scenario(capsys, no_fmu_load):
    status, err = run_cli(capsys, "no-such-scenario")
    line = one_line(err)
    assert status == 2 and "unknown scenario 'no-such-scenario'" in line and "vsi-rl-fcs" in line


def test_unknown_set_name(capsys, no_fmu_load):
    status, err = run_cli(capsys, "vsi-rl-fcs", "--set", "Tss=1e-4")
    assert status == 2 and "--set Tss" in one_line(err)


def test_set_scenario_variable_then_instance_variable(tmp_path):
    cfg = experiment.load("vsi-rl-fcs", ["Ts=300e-6", "plant.R=5"])
    assert cfg.fmu("ctrl").step == 300_000 and cfg.fmu("ctrl").start["Ts"] == pytest.approx(300e-6)
    assert cfg.fmu("plant").start["R"] == 5


def test_non_physical_parameter_fails_at_initialisation(tmp_path, capsys):
    status, err = run_cli(capsys, "vsi-rl-fcs", "--set", "plant.L=0", "--out", str(tmp_path / "o"))
    assert status == 1
    assert "fmi2ExitInitializationMode" in err and "'plant'" in err
    assert re.search(r"parameter L = 0(\.0)? H is outside the accepted range \(0, inf\) H", err), err
    assert (tmp_path / "o" / "run.json").exists()


# -- issue 16: bad values, wrong types, careless --set, output paths, bounds ---------------
MINI = """stop_time = 0.01
{top}
[[fmus]]
name = "{name}"
fmu = "vsi_rl"
step = {step}
{fmu}
"""
SQUARES = "".join(f'v{i} = "$v{i - 1} * $v{i - 1}"\n' for i in range(1, 41))
MINI_CASES = [
    # (id, format fields, expected key, expected words)
    ("tick-nan", {"top": "tick = nan"}, "tick", ["expected a tick from 1e-15 s to 1 s, got nan"]),
    ("tick-inf", {"top": "tick = inf"}, "tick", ["expected a tick from 1e-15 s to 1 s, got inf"]),
    ("tick-tiny", {"top": "tick = 1e-300"}, "tick", ["expected a tick from 1e-15 s to 1 s, got 1e-300"]),
    ("divide-by-zero", {"top": "[variables]\nh = 25e-6", "step": '"$h / 0"'}, "fmus[0].step",
     ["cannot evaluate '$h / 0': division by zero"]),
    ("nested-minus", {"top": "[variables]\nh = 25e-6", "step": '"' + "-" * 100_000 + '$h"'}, "fmus[0].step",
     ["expression of 100002 characters; at most 500"]),
    ("deep-nesting", {"top": "[variables]\nh = 25e-6", "step": '"' + "-" * 60 + '$h"'}, "fmus[0].step",
     ["nested deeper than 40 levels"]),
    ("squares-float", {"top": "[variables]\nv0 = 2.0\n" + SQUARES}, "variables.v10",   # 2^(2^10) = 2^1024 > the largest double
     ["the result is inf (it overflows)"]),
    ("squares-int", {"top": "[variables]\nv0 = 2\n" + SQUARES}, "variables.v6", ["an integer beyond +-2^63"]),
    ("string-arithmetic", {"top": '[variables]\nS = "abc"\nS2 = "$S * 1000000000"'}, "variables.S2",
     ["$S is 'abc', not a number"]),
    ("variables-number", {"top": "variables = 5"}, "variables", ["expected a table of name = value, got 5"]),
    ("variables-string", {"top": 'variables = "ab"'}, "variables", ["expected a table of name = value, got 'ab'"]),
    ("connections-number", {"top": "connections = 5"}, "connections", ["expected a list of [[connections]] tables"]),
    ("connections-of-numbers", {"top": "connections = [5]"}, "connections[0]", ["expected a table, got 5"]),
    ("events-number", {"top": "events = 5"}, "events", ["expected a list of [[events]] tables, got 5"]),
    ("record-number", {"top": "record = 5"}, "record", ["expected a [record] table, got 5"]),
    ("record-variables-string", {"top": '[record]\nvariables = "plant.ia"'}, "record.variables",
     ["expected a list of 'instance.variable'"]),
    ("metrics-number", {"top": "metrics = 5"}, "metrics", ["expected a [metrics] table, got 5"]),
    ("delay-true", {"fmu": "delay = true"}, "fmus[0].delay", ["expected 0 or 1", "got True"]),
    ("name-not-ascii", {"name": "pläntß"}, "fmus[0].name", ["ASCII letters, digits and _", "'pläntß'"]),
    # from the hostile-input probe of the first version
    ("name-too-long", {"name": "a" * 101}, "fmus[0].name", ["at most 100"]),
    ("step-below-a-tick", {"step": "1e-300"}, "fmus[0].step", ["1e-300 s is shorter than one tick (1e-09 s)"]),
    ("record-step-below-a-tick", {"top": "[record]\nstep = 1e-20"}, "record.step", ["shorter than one tick"]),
    ("event-below-a-tick", {"top": '[[events]]\nat = 1e-20\nset = "plant.Sa"\nvalue = 1'}, "events[0].at",
     ["shorter than one tick"]),
    ("record-step-huge", {"top": "[record]\nstep = 1e300"}, "record.step", ["1e+300 s is more than the master counts"]),
    ("event-unknown-key", {"top": '[[events]]\nat = 0.005\nset = "plant.Sa"\nvalue = 1\nfoo = 1'}, "events[0].foo",
     ["unknown key; expected at, set, value"]),
    ("event-value-nan", {"top": '[[events]]\nat = 0.005\nset = "plant.R"\nvalue = nan'}, "events[0].value",
     ["expected a finite value, got nan"]),
    ("start-nan", {"fmu": "[fmus.start]\nR = nan"}, "fmus[0].start.R", ["plant.R is a Real: expected a finite number, got nan"]),
    ("variables-cycle", {"top": '[variables]\na = "$b"\nb = "$a"', "step": '"$a"'}, "variables.a",
     ["$b is not known yet: a variable may use only the variables above it"]),
    ("variable-uses-itself", {"top": '[variables]\nTs = "$Ts * 2"'}, "variables.Ts", ["$Ts is not known yet"]),
    ("integer-beyond-32-bits", {"fmu": "[fmus.start]\nSa = 4294967300"}, "fmus[0].start.Sa",
     ["plant.Sa is an Integer: expected an integer from -2^31 to 2^31 - 1, got 4294967300"]),
    ("integer-of-5000-digits", {"top": "[variables]\nI = " + "9" * 5000}, None, ["cannot read: Exceeds the limit"]),
]


@pytest.mark.parametrize("case", MINI_CASES, ids=[c[0] for c in MINI_CASES])
def test_bad_values_and_types(tmp_path, capsys, no_fmu_load, case):
    _, fields, key, words = case
    path = write(tmp_path, MINI.format(**{"top": "", "name": "plant", "step": "25e-6", "fmu": "", **fields}))
    out = tmp_path / "o"
    status, err = run_cli(capsys, path, "--out", str(out))
    line = one_line(err)
    assert status == 2 and (f"{path}: {key}: " if key else f"{path}: ") in line, line
    for w in words:
        assert w in line, line
    assert not out.exists()


def test_set_errors_name_the_set(capsys, no_fmu_load):
    """An error in a value given by --set names the --set as typed, then the key it reached."""
    for args, words in ((["--set", "Ts=abc"], ["--set Ts=abc: expected a time in seconds, got 'abc' (in fmus[1].step)"]),
                        (["--set", "Ts=1e-4", "--set", "plant.R=abc"],
                         ["--set plant.R=abc: plant.R is a Real: expected a number, got 'abc' (in fmus[0].start.R)"]),
                        (["--set", "Iref=5"], ["--set Iref=5: not a scenario variable", "did you mean I_ref"]),
                        (["--set", "ctrl.Iref=5"], ["no variable 'Iref' (similar: I_ref"])):
        status, err = run_cli(capsys, "vsi-rl-fcs", *args)
        line = one_line(err)
        assert status == 2, line
        for w in words:
            assert w in line, line


def test_an_fmus_entry_that_is_not_a_table_with_a_set():
    from cosim.engine.config import from_dict
    from cosim.engine.errors import ConfigError

    raw = {"stop_time": 0.01, "fmus": [5, {"name": "p", "fmu": "vsi_rl", "step": 25e-6}]}
    with pytest.raises(ConfigError, match="expected a table, got 5") as e:
        from_dict(raw, "x.toml", ["p.R=1"], base=Path("."), builtin=["vsi_rl"])
    assert e.value.key == "fmus[0]"


def test_keys_have_no_leading_dot():
    from cosim.engine.config import from_dict
    from cosim.engine.errors import ConfigError

    raw = {"stop_time": 0.01, "fmus": [{"name": "p", "fmu": "vsi_rl", "step": 25e-6, "start": {"R": "$nope"}}]}
    with pytest.raises(ConfigError) as e:
        from_dict(raw, "x.ssp", [], base=Path("."), builtin=["vsi_rl"])
    assert e.value.key == "fmus[0].start.R"


def test_a_run_beyond_the_limits_is_refused_before_it_starts(tmp_path, capsys, no_fmu_load):
    """stop_time = 1e12 (an endless run): refused with the estimate, nothing written;
    --no-limits lets it through the check (not run here)."""
    out = tmp_path / "o"
    status, err = run_cli(capsys, "vsi-rl-fcs", "--set", "stop_time=1e12", "--out", str(out))
    line = one_line(err)
    assert status == 2 and "--set stop_time=1e12: 1e+12 s would take 5e+16 FMU steps" in line, line
    assert "GB of results; the limits are 1e+09 steps and 10 GB (cosim run --no-limits runs it anyway)" in line
    assert not out.exists()
    cfg = experiment.load("vsi-rl-fcs", ["stop_time=1e12"])
    cfg.limits = False
    experiment.prepare(cfg)          # no error: the check is off
    # the estimate counts every recorded column: a run within the steps but beyond 10 GB
    cfg = experiment.load("vsi-rl-fcs", ["stop_time=1e4"])   # 1e4 s: 4e8 + 1e8 steps
    with pytest.raises(Exception, match=r"5e\+08 FMU steps and write up to 2\d\d GB"):
        experiment.prepare(cfg)


def test_the_endless_cases_end_quickly(tmp_path, built):
    """As a user meets them, from process start: an endless run and 40 chained squares are
    refused (exit 2) at once; the time they took is printed (a hang guard of 60 s here)."""
    import subprocess
    import sys
    import time

    squares = tmp_path / "squares.toml"
    squares.write_text(MINI.format(top="[variables]\nv0 = 2\n" + SQUARES, name="plant", step="25e-6", fmu=""))
    for args in (["vsi-rl-fcs", "--set", "stop_time=1e12"], [str(squares)]):
        t0 = time.monotonic()
        r = subprocess.run([sys.executable, "-m", "cosim.cli", "run", *args, "--out", str(tmp_path / "o")],
                           capture_output=True, text=True, timeout=60)
        print(f"{args[-1]}: refused after {time.monotonic() - t0:.2f} s")
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, words", [
    (["run", "vsi-rl-fcs", "--out", "{file}"], ["--out: ", "is a file; expected a folder"]),
    (["run", "vsi-rl-fcs", "--out", "{file}/sub"], ["--out: ", "is a file, not a folder"]),
    (["export-ssp", "vsi-rl-fcs", "-o", "{folder}"], ["-o: ", "is a folder; expected the file to write"]),
    (["export-ssp", "vsi-rl-fcs", "-o", "{file}/s.ssp"], ["-o: ", "is a file, not a folder"]),
    (["export-osp", "vsi-rl-fcs", "-o", "{file}/osp"], ["-o: ", "is a file, not a folder"]),
    (["build", "vsi_rl", "--out", "{file}/fmus"], ["--out: ", "is a file, not a folder"]),
], ids=["run-out-file", "run-out-under-file", "ssp-folder", "ssp-under-file", "osp-under-file", "build-under-file"])
def test_output_paths_that_cannot_be_written(tmp_path, capsys, no_fmu_load, args, words):
    """Exit 2, one line, before anything is built, run or written (no NAME.part left)."""
    file, folder = tmp_path / "afile", tmp_path / "adir"
    file.write_text("mine\n")
    folder.mkdir()
    before = sorted(p.name for p in tmp_path.rglob("*"))
    status = main([a.format(file=file, folder=folder) for a in args])
    line = one_line(capsys.readouterr().err)
    assert status == 2, line
    for w in words:
        assert w in line, line
    assert sorted(p.name for p in tmp_path.rglob("*")) == before and file.read_text() == "mine\n"


def test_configs_that_are_not_text_or_not_files(tmp_path, capsys, no_fmu_load):
    folder = tmp_path / "d.toml"
    folder.mkdir()
    binary = tmp_path / "b.toml"
    binary.write_bytes(bytes(range(128, 256)))
    for target, words in ((str(folder), "is a folder; expected a scenario name, a CONFIG.toml"),
                          (str(binary), "b.toml: not a TOML file (TOML is UTF-8 text; byte 0 is b'\\x80')")):
        status, err = run_cli(capsys, target)
        assert status == 2 and words in one_line(err), err


@pytest.mark.parametrize("args, words", [
    (["run", "--timeout", "abc"], "argument --timeout: expected wall seconds > 0, got 'abc'"),
    (["run", "--timeout", "0"], "expected wall seconds > 0, got '0'"),
    (["run", "--timeout", "nan"], "expected wall seconds > 0, got 'nan'"),
    (["run", "--out", ""], "--out: expected a folder, got an empty name"),
    (["run", "--no-such-option"], "unrecognized arguments: --no-such-option"),
    (["sweep", "vsi-rl-fcs", "--workers", "abc"], "argument --workers: invalid int value: 'abc'"),
])
def test_command_line_errors_are_one_line(capsys, no_fmu_load, args, words):
    try:
        status = main(args)       # a bad value main() checks
    except SystemExit as e:       # a bad option argparse refuses
        status = e.code
    assert status == 2
    assert words in one_line(capsys.readouterr().err)


def test_a_refused_folder_is_one_line_even_with_notices(tmp_path, capsys, no_fmu_load):
    """The notices of a run (here: a run shorter than its figures' window) are printed once
    the run has its folder; a folder refused is its one line alone."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "mine.txt").write_text("x")
    status, err = run_cli(capsys, "vsi-rl-fcs", "--set", "stop_time=0.02", "--out", str(out))
    assert status == 2 and "holds files no run wrote (mine.txt)" in one_line(err)


def test_the_limits_of_an_archive_are_checked_when_it_runs(tmp_path, capsys, no_fmu_load):
    """An SSP archive of a long run exports (nothing runs) and is refused by cosim run, unless
    --no-limits: the archive's own check at load leaves the limits to the run."""
    path = tmp_path / "long.ssp"
    assert main(["export-ssp", "vsi-rl-fcs", "--set", "stop_time=1e6", "-o", str(path)]) == 0
    capsys.readouterr()
    status, err = run_cli(capsys, str(path), "--out", str(tmp_path / "o"))
    assert status == 2 and "FMU steps" in one_line(err)
    cfg = experiment.load(str(path))
    cfg.limits = False               # what --no-limits does
    experiment.prepare(cfg)
    experiment.release(cfg)
