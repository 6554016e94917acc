"""FMI 3.0 builds (``cosim build --fmi 3``, pythonfmu3): every built-in FMU passes fmpy's
validation, and every shipped scenario run on the FMI 3.0 builds writes the results.csv of
the FMI 2.0 builds (``run.json`` differs in the FMUs' descriptions and wall times only)."""
from __future__ import annotations

import csv
import json
import zipfile
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

from cosim import experiment
from cosim.cli import main
from fmus import builder

#: columns that hold the host's wall time per step (npc_mpc's t_step), not simulation results
WALL_CLOCK = {"ctrl.t_step"}


@pytest.fixture(scope="module")
def built3(fmu_dir):
    return {name: builder.ensure_built(name, fmu_dir, 3)[0] for name in builder.BUILTIN}


def test_every_fmi3_build_validates(built3, capsys):
    for name, path in built3.items():
        assert path.name == f"{name}_fmi3.fmu"
        assert validate_fmu(str(path)) == [], name
        with zipfile.ZipFile(path) as z:
            md = z.read("modelDescription.xml").decode()
            assert json.loads(z.read("resources/fcsmpc_build.json"))["fmi"] == "3.0"
        assert 'fmiVersion="3.0"' in md and 'causality="independent"' in md, name
    assert main(["validate", *map(str, built3.values())]) == 0
    assert capsys.readouterr().out.count(": no problems") == len(built3)


def rows(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as f:
        r = list(csv.reader(f))
    return r[0], r[1:]


def same_results(tmp_path: Path, name: str, sets: list[str]) -> None:
    infos = {}
    for fmi in (2, 3):
        cfg = experiment.load(name, sets)
        infos[fmi] = experiment.run(cfg, tmp_path / f"fmi{fmi}", plots=False, fmi=fmi)
        assert infos[fmi]["status"] == "ok", infos[fmi].get("error")
    a, b = tmp_path / "fmi2" / "results.csv", tmp_path / "fmi3" / "results.csv"
    cols, ra = rows(a)
    cols3, rb = rows(b)
    assert cols == cols3 and len(ra) == len(rb) > 1
    keep = [j for j, c in enumerate(cols) if c not in WALL_CLOCK]
    if len(keep) == len(cols):
        assert a.read_bytes() == b.read_bytes(), name
    else:
        assert [[r[j] for j in keep] for r in ra] == [[r[j] for j in keep] for r in rb], name
    for fmi, info in infos.items():   # the FMI 3.0 run ran FMI 3.0 builds
        assert {f["build"]["fmi"] for f in info["fmus"].values()} == {f"{fmi}.0"}
    drop = ("fmus", "wall_s", "init_wall_s", "loop_wall_s", "record_tail_s", "started", "finished", "out",
            "results")
    m2, m3 = (dict(infos[f]["metrics"]) for f in (2, 3))
    for m in (m2, m3):
        m.pop("wall_s", None)
        for k in [k for k in m if k.startswith("t_step")]:
            m.pop(k)
    assert m2 == m3
    assert {k: v for k, v in infos[2].items() if k not in drop and k != "metrics"} == \
        {k: v for k, v in infos[3].items() if k not in drop and k != "metrics"}


@pytest.mark.parametrize("name", sorted(experiment.list_scenarios()))
def test_fmi3_builds_give_the_same_results(tmp_path, built, built3, name):
    """Each shipped scenario for its shipped stop time (39 s for all twelve, both builds, on
    the 2-core machine of 2026-12-18: the master's runs are short, plots are not drawn)."""
    same_results(tmp_path, name, [])


def test_cli_builds_both_versions_and_refuses_others(tmp_path, capsys):
    assert main(["build", "vsi_rl", "--fmi", "2,3", "--out", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.glob("*.fmu")) == ["vsi_rl.fmu", "vsi_rl_fmi3.fmu"]
    capsys.readouterr()
    for bad in ("4", "2,x", ""):
        with pytest.raises(SystemExit) as e:
            main(["build", "vsi_rl", "--fmi", bad, "--out", str(tmp_path)])
        assert e.value.code == 2
        assert f"argument --fmi: expected 2, 3 or 2,3, got {bad!r}" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["run", "--fmi", "2,3"])
    assert "argument --fmi: expected 2 or 3, got '2,3'" in capsys.readouterr().err
