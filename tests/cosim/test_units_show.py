"""Issue 18: scenario variables declare units ([units]); --set takes unit suffixes, converted
exactly; run.json maps every column to its unit; `cosim show` lists the knobs with values,
units and the file's comments; a config extends another; --version; reproduce names every
paper; inspect has a variability column."""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

from cosim import experiment
from cosim.cli import PAPERS, main
from cosim.engine.errors import ConfigError

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for cli_output
from cli_output import one_line  # noqa: E402


def test_a_suffix_gives_the_same_config_as_the_si_number():
    a = experiment.load("vsi-rl-fcs", ["Ts=300us", "stop_time=20ms", "plant_step=25us"])
    b = experiment.load("vsi-rl-fcs", ["Ts=300e-6", "stop_time=0.02", "plant_step=25e-6"])
    assert a.variables == b.variables and a.stop == b.stop
    assert [(f.name, f.step, f.start) for f in a.fmus] == [(f.name, f.step, f.start) for f in b.fmus]
    assert a.echo == ["--set Ts=300us: Ts = 0.0003 s", "--set stop_time=20ms: stop_time = 0.02 s",
                      "--set plant_step=25us: plant_step = 2.5e-05 s"] and b.echo == []
    # decimal arithmetic: 100 * 1e-6 in floats is 9.999999999999999e-05, the suffix is exact
    assert experiment.load("vsi-rl-fcs", ["Ts=100us"]).variables["Ts"] == 100e-6 != 100 * 1e-6
    rpm = experiment.load("pmsm-steady", ["speed=1200rpm"]).variables["speed"]
    assert rpm == pytest.approx(125.66370614359172, rel=1e-15)


def test_ts_in_us_and_in_seconds_write_the_same_results(tmp_path, built, capsys):
    for name, ts in (("us", "300us"), ("s", "300e-6")):
        assert main(["run", "vsi-rl-fcs", "--set", f"Ts={ts}", "--set", "stop_time=0.02",
                     "--out", str(tmp_path / name)]) == 0
    err = capsys.readouterr().err
    assert err.count("--set Ts=300us: Ts = 0.0003 s") == 1            # echoed once
    assert (tmp_path / "us" / "results.csv").read_bytes() == (tmp_path / "s" / "results.csv").read_bytes()


@pytest.mark.parametrize("setting,said", [
    ("Ts=5mH", "--set Ts=5mH: Ts is in s: mH is a unit of H, not of s (write ns, us, µs, ms, s, ks, Ms)"),
    ("Ts=3parsec", "--set Ts=3parsec: Ts is in s: unknown unit 'parsec' (in s, write ns, us, µs, ms, s, ks, Ms)"),
    ("delay=1us", "--set delay=1us: delay has no unit declared ([units] of vsi-rl-fcs.toml): give a plain number (SI)"),
    ("plant.L=5mH", "--set plant.L=5mH: a unit suffix is for the scenario variables that declare a unit"),
])
def test_a_wrong_suffix_is_bad_input(tmp_path, capsys, setting, said):
    assert main(["run", "vsi-rl-fcs", "--set", setting, "--out", str(tmp_path / "r")]) == 2
    assert said in one_line(capsys.readouterr().err)
    assert not (tmp_path / "r").exists()


def test_the_units_table_is_checked(tmp_path):
    base = (experiment.locate("vsi-rl-fcs")[0]).read_text()
    for extra, key, said in (('[units]\nnope = "s"\n', "units.nope", "not a variable of [variables]"),
                             ('[units]\nTs = "furlong"\n', "units.Ts", "unknown unit 'furlong'")):
        cfg = tmp_path / "c.toml"
        cfg.write_text(base.split("[units]")[0] + extra + "\n[[fmus]]" + base.split("[[fmus]]", 1)[1])
        with pytest.raises(ConfigError) as e:
            experiment.load(str(cfg))
        assert e.value.key == key and said in str(e.value)


def test_run_json_maps_every_column_to_its_unit(tmp_path, built):
    experiment.run(experiment.load("vsi-rl-fcs", ["stop_time=0.01"]), tmp_path, plots=False)
    info = json.loads((tmp_path / "run.json").read_text())
    header = (tmp_path / "results.csv").read_text().splitlines()[0].split(",")
    assert list(info["units"]) == header
    assert info["units"]["time"] == "s" and info["units"]["plant.ia"] == "A" and info["units"]["plant.van"] == "V"
    assert info["units"]["ctrl.Sa"] == "" and info["units"]["plant.n_on_S1"] == ""


def test_show_lists_the_knobs(capsys):
    assert main(["show", "vsi-rl-fcs", "--set", "Ts=300us"]) == 0
    out = capsys.readouterr().out
    ts = next(line for line in out.splitlines() if line.split()[:1] == ["Ts"])
    assert ts.split()[1:3] == ["0.0003", "s"]
    assert "[--set Ts=300us] controller sample time ([Rojas] Table II: 100, 300, 500, 700 us)" in ts
    assert "  record_step  2.5e-05  s     = $plant_step; s: the result grid" in out
    for part in ("instances", "  plant  vsi_rl (built-in)   25 us", "  ctrl.Sa -> plant.Sa", "events\n  (none)",
                 "record\n  every 25 us: every output of every FMU", "  current = plant.ia", "  window = 0.002"):
        assert part in out, part


def test_show_of_a_config_that_extends_another(capsys):
    assert main(["show", "chb-step"]) == 0
    out = capsys.readouterr().out
    assert f"extends: {experiment.locate('chb')[0]}" in out
    i_ref = next(line for line in out.splitlines() if line.split()[:1] == ["I_ref"])
    assert i_ref.split()[1:3] == ["1.5", "A"] and "A peak before the step ([Ramirez] Fig. 8)" in i_ref
    lf = next(line for line in out.splitlines() if line.split()[:1] == ["Lf"])   # from chb.toml
    assert "H, plant and controller model" in lf
    assert "  at 105 ms: ctrl.I_ref = 3" in out


# -- extends ------------------------------------------------------------------------------
def test_the_derived_scenarios_are_their_base_with_their_changes():
    def shape(c):
        return ([(f.name, f.fmu if hasattr(f, "fmu") else f.builtin, f.step, f.start) for f in c.fmus],
                [(x.src, x.dst) for x in c.connections], c.record, c.record_step, c.units)

    delay = experiment.load("vsi-rl-fcs-delay")
    assert experiment.config_files(delay) == [experiment.locate("vsi-rl-fcs")[0], experiment.locate("vsi-rl-fcs-delay")[0]]
    base = experiment.load("vsi-rl-fcs", ["delay=1", "two_step=true"])
    assert shape(delay) == shape(base) and delay.metrics == base.metrics
    for name in ("chb-step", "chb-changeover", "chb-lf-step"):
        c = experiment.load(name)
        assert [(x.src, x.dst) for x in c.connections] == [(x.src, x.dst) for x in experiment.load("chb").connections]
        assert len(c.events) == 1


def test_a_config_extends_a_scenario(tmp_path, built):
    cfg = tmp_path / "mine.toml"
    cfg.write_text('extends = "vsi-rl-fcs"\n[variables]\nTs = 300e-6  # mine\n'
                   '[[fmus]]\nname = "plant"\n[fmus.start]\nR = 5.0\n'
                   '[[events]]\nat = 0.01\nset = "ctrl.I_ref"\nvalue = 5.0\n')
    c = experiment.load(str(cfg), ["stop_time=0.02"])
    assert c.variables["Ts"] == 300e-6 and c.fmu("plant").start == {"Vdc": 520.0, "R": 5.0, "L": 10e-3, "t_dead": 0.0}
    assert [(e.target, e.value) for e in c.events] == [(("ctrl", "I_ref"), 5.0)]
    assert len(c.connections) == 6 and c.fmu("ctrl").step == 300_000
    assert experiment.run(c, tmp_path / "run", plots=False)["status"] == "ok"


@pytest.mark.parametrize("text,key,said", [
    ('extends = "no-such"\n', "extends", "unknown scenario 'no-such'"),
    ('extends = "other.toml"\n', "extends", "config file not found"),
    ('extends = 3\n', "extends", "expected a scenario name or a config path"),
    ('extends = "mine.toml"\n', "extends", "a cycle"),
    ('extends = "vsi-rl-fcs"\n[[fmus]]\nfmu = "vsi_rl"\n', "fmus[0]", "expected a table with a name"),
])
def test_a_bad_extends_names_the_file_and_key(tmp_path, text, key, said):
    cfg = tmp_path / "mine.toml"
    cfg.write_text(text)
    with pytest.raises(ConfigError) as e:
        experiment.load(str(cfg))
    assert e.value.key == key and said in str(e.value) and e.value.file == str(cfg)


def test_an_fmu_path_in_an_extended_config_is_relative_to_its_file(tmp_path, built):
    (tmp_path / "base").mkdir()
    shutil.copy(built["vsi_rl"], tmp_path / "base" / "plant.fmu")
    text = experiment.locate("vsi-rl-fcs")[0].read_text().replace('fmu = "vsi_rl"', 'fmu = "plant.fmu"')
    (tmp_path / "base" / "base.toml").write_text(text)
    (tmp_path / "child.toml").write_text('extends = "base/base.toml"\n')
    c = experiment.load(str(tmp_path / "child.toml"))
    assert Path(c.fmu("plant").path) == tmp_path / "base" / "plant.fmu"


def test_a_sweep_point_covers_the_extended_file(tmp_path):
    from cosim import sweeps

    base = tmp_path / "base.toml"
    base.write_text(experiment.locate("vsi-rl-fcs")[0].read_text())
    (tmp_path / "child.toml").write_text('extends = "base.toml"\n')
    point = sweeps.grid_points(str(tmp_path / "child.toml"), ["Ts=100e-6"])[0]
    key = sweeps.point_key(point)
    base.write_text(base.read_text().replace("R = 10.0", "R = 11.0"))
    assert sweeps.point_key(point) != key


# -- the small things ---------------------------------------------------------------------
def test_version(capsys):
    import cosim

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"cosim (fcsmpc-cosim) {cosim.__version__}"
    assert cosim.__version__ == experiment._versions()["fcsmpc-cosim"]


def test_reproduce_help_names_every_paper(capsys):
    from cosim.papers.reproduce import PAPERS as KNOWN

    assert set(PAPERS) == set(KNOWN)
    with pytest.raises(SystemExit):
        main(["reproduce", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert all(f"{k} (" in out for k in KNOWN)


def test_inspect_has_a_variability_column(capsys, built):
    assert main(["inspect", str(built["vsi_rl"])]) == 0
    lines = capsys.readouterr().out.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("name "))
    assert lines[head].split() == ["name", "causality", "variability", "type", "unit", "start", "description"]
    row = {line.split()[0]: line.split() for line in lines[head + 2:]}
    assert row["R"][1:3] == ["parameter", "tunable"] and row["Sa"][1:3] == ["input", "discrete"]


def test_units_found_by_the_probe(tmp_path):
    """The Greek mu as the micro sign, kNm, ASCII digits only, and show on a config whose
    [variables] tomlkit cannot keep comments for."""
    assert experiment.load("vsi-rl-fcs", ["Ts=100μs"]).variables["Ts"] == 100e-6      # U+03BC
    assert experiment.load("pmsm-torque-step", ["Te0=0.01kNm"]).variables["Te0"] == 10.0
    with pytest.raises(ConfigError):
        experiment.load("vsi-rl-fcs", ["Ts=１００us"])          # full-width digits: not a number here
    cfg = tmp_path / "c.toml"
    cfg.write_text('extends = "vsi-rl-fcs"\nvariables.Ts = 200e-6\n')
    from cosim.describe import render

    c = experiment.load(str(cfg))
    assert "Ts           0.0002   s" in render(c, experiment.config_files(c))


def test_extends_of_a_folder_or_an_archive_is_refused(tmp_path):
    (tmp_path / "d").mkdir()
    (tmp_path / "a.ssp").write_bytes(b"PK")
    for target, said in (("d", "is a folder"), ("a.ssp", "an SSP archive cannot be extended")):
        cfg = tmp_path / "c.toml"
        cfg.write_text(f'extends = "{target}"\n')
        with pytest.raises(ConfigError) as e:
            experiment.load(str(cfg))
        assert e.value.key == "extends" and said in str(e.value)


def test_a_relative_fmu_path_two_extends_down_from_another_folder(tmp_path, built, monkeypatch):
    (tmp_path / "rel" / "sub").mkdir(parents=True)
    shutil.copy(built["vsi_rl"], tmp_path / "rel" / "sub" / "plant.fmu")
    (tmp_path / "rel" / "sub" / "base.toml").write_text(
        'extends = "vsi-rl-fcs"\n[[fmus]]\nname = "plant"\nfmu = "plant.fmu"\n')
    (tmp_path / "rel" / "child.toml").write_text('extends = "sub/base.toml"\n')
    monkeypatch.chdir(tmp_path)
    c = experiment.load("rel/child.toml")
    assert Path(c.fmu("plant").path).resolve() == (tmp_path / "rel" / "sub" / "plant.fmu").resolve()


def test_stop_time_of_an_archive_takes_a_suffix(tmp_path, built):
    archive = experiment.export_ssp(experiment.load("vsi-rl-fcs", ["stop_time=0.01"]), tmp_path / "s.ssp")
    c = experiment.load(str(archive), ["stop_time=20ms"])
    assert c.stop == experiment.load(str(archive), ["stop_time=0.02"]).stop == 20_000_000
    assert c.echo == ["--set stop_time=20ms: stop_time = 0.02 s"]
