"""``cosim compare`` as a validation gate (issue 22): the map's criteria judged, the exit
status CI reads (0 pass, 1 fail, 2 bad input), the JUnit report, against our own plant FMU
and against the native C plant of tests/fixtures/native with its resistance changed."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from lxml import etree

from cosim.cli import main

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from native_fmu import MAP, build_native_fmu, have_compiler  # noqa: E402

OURS_MAP = Path(__file__).resolve().parents[3] / "examples" / "ours.toml"
needs_gcc = pytest.mark.skipif(not have_compiler(), reason="needs gcc and fmpy's FMI headers")

# What must agree with a plant whose R may differ: a loose THD and error band, the
# fundamental within 1 %, the current trajectory within 0.05 A.
GATE = MAP + """
[criteria]
figure_default = false
[criteria.figures]
thd_h50_pct = { rel = 0.10 }
es_rms_A = { rel = 0.05 }
i1_A = { rel = 0.01 }
[criteria.signals]
"plant.ia" = { max = 0.05, rms = 0.01, window = [0.1, 0.2] }
"""


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    if not have_compiler():
        pytest.skip("needs gcc and fmpy's FMI headers")
    d = tmp_path_factory.mktemp("native_gate")
    return {"same": build_native_fmu("fmi2", d), "r110": build_native_fmu("fmi2", d, r_factor=1.1),
            "fail": build_native_fmu("fmi2", d, fail_at=0.05), "crash": build_native_fmu("fmi2", d, crash_at=0.0)}


def _compare(tmp_path, plant, map_text=None, map_path=None, extra=()):
    tmp_path.mkdir(parents=True, exist_ok=True)
    if map_path is None:
        map_path = tmp_path / "map.toml"
        map_path.write_text(map_text)
    out = tmp_path / "cmp"
    status = main(["compare", "vsi-rl-fcs", "--plant", str(plant), "--map", str(map_path), "--out", str(out),
                   "--junit", str(tmp_path / "junit.xml"), *extra])
    r = json.loads((out / "compare.json").read_text()) if (out / "compare.json").is_file() else None
    return status, r


def _verdicts(r):
    return {v["criterion"]: v["verdict"] for v in r["criteria"]}


def test_our_plant_against_itself_passes_every_criterion(tmp_path, built, capsys):
    """The README's command: our plant FMU through examples/ours.toml, every criterion of it
    compared and passed, exit 0; the JUnit file holds one test case per criterion."""
    status, r = _compare(tmp_path, built["vsi_rl"], map_path=OURS_MAP, extra=["--no-plots"])
    out = capsys.readouterr().out
    assert status == 0, out
    v = _verdicts(r)
    assert r["verdict"] == "pass" and set(v.values()) == {"pass"}
    assert {"figure fsw_device_hz", "figure dead_an1_V", "signal plant.ia max", "signal ctrl.Sa rms"} <= set(v)
    assert out.rstrip().splitlines()[-1] == "verdict: PASS"
    root = etree.parse(str(tmp_path / "junit.xml")).getroot()
    cases = root.findall("testsuite/testcase")
    assert len(cases) == len(r["criteria"]) + 2            # + the verdict and their run's status
    assert {c.get("name") for c in cases} == set(v) | {"the comparison passes", "their run ends ok"}
    assert root.get("failures") == "0" and root.find("testsuite").get("skipped") == "0"
    md = (tmp_path / "cmp" / "compare.md").read_text()
    assert md.splitlines()[2].startswith("**Verdict: PASS**")


@needs_gcc
def test_a_plant_with_10_pct_more_resistance_fails_the_right_criteria(tmp_path, native, capsys):
    """Same model, R 10 % higher inside their FMU: the current trajectory and the
    fundamental fail; THD and the tracking error stay within their looser bands. The same
    map against the unchanged native plant passes."""
    status, r = _compare(tmp_path, native["r110"], GATE)
    out = capsys.readouterr().out
    assert status == 1
    v = _verdicts(r)
    assert {k for k, x in v.items() if x == "fail"} == {"figure i1_A", "signal plant.ia max", "signal plant.ia rms"}
    assert {k for k, x in v.items() if x == "pass"} == {"figure thd_h50_pct", "figure es_rms_A"}
    last = out.rstrip().splitlines()[-1]
    assert last.startswith("verdict: FAIL (3 of 5 criteria failed: figure i1_A, signal plant.ia max, signal plant.ia rms")
    cases = {c.get("name"): c for c in etree.parse(str(tmp_path / "junit.xml")).getroot().iter("testcase")}
    assert cases["figure i1_A"].find("failure") is not None and cases["figure es_rms_A"].find("failure") is None
    assert (tmp_path / "cmp" / "compare.png").is_file()
    status, r = _compare(tmp_path / "same", native["same"], GATE)
    assert status == 0 and set(_verdicts(r).values()) == {"pass"}


@needs_gcc
def test_a_criterion_on_what_their_fmu_lacks_is_not_compared_and_fails_the_gate(tmp_path, native):
    """Their FMU has no switch counters: a stated criterion on them is ``not compared`` (not
    a pass), and the comparison fails; the same figure under the default alone does not."""
    text = MAP + """
[criteria]
[criteria.figures]
fsw_device_hz = { rel = 0.01 }
[criteria.signals]
"plant.n_on_S1" = { max = 0 }
"""
    status, r = _compare(tmp_path, native["same"], text)
    assert status == 1
    v = {x["criterion"]: x for x in r["criteria"]}
    for name in ("figure fsw_device_hz", "signal plant.n_on_S1 max"):
        assert v[name]["verdict"] == "not compared"
        assert "n_on_S1" in v[name]["reason"]
    assert "2 stated criteria could not be compared" in r["why"][0]
    cases = {c.get("name"): c for c in etree.parse(str(tmp_path / "junit.xml")).getroot().iter("testcase")}
    assert cases["figure fsw_device_hz"].find("failure") is not None
    assert cases["figure thd_h50_pct"].find("failure") is None          # the default ones pass
    status, r = _compare(tmp_path / "d", native["same"], MAP)             # no [criteria]
    v = {x["criterion"]: x for x in r["criteria"]}
    assert status == 0 and v["figure fsw_device_hz"]["verdict"] == "not compared"
    assert etree.parse(str(tmp_path / "d" / "junit.xml")).find(
        ".//testcase[@name='figure fsw_device_hz']/skipped") is not None


@needs_gcc
@pytest.mark.parametrize("kind, status", [("fail", "failed"), ("crash", "crashed")])
def test_their_run_failing_is_a_verdict_with_the_report_written(tmp_path, native, kind, status):
    """An error at 0.05 s, or a crash in the first step (no row at all): exit 1, the report
    written; the trajectory their run does not cover is not compared, not passed."""
    code, r = _compare(tmp_path, native[kind], GATE)
    assert code == 1 and r["verdict"] == "fail" and r["status"] == ["ok", status]
    assert r["why"][0] == f"their run ended {status!r}"
    v = {x["criterion"]: x for x in r["criteria"]}
    assert v["signal plant.ia max"]["verdict"] == "not compared"
    assert v["figure i1_A"]["verdict"] == "not compared" and status in v["figure i1_A"]["reason"]
    root = etree.parse(str(tmp_path / "junit.xml"))
    assert root.find(".//testcase[@name='their run ends ok']/failure") is not None
    assert (tmp_path / "cmp" / "compare.md").read_text().splitlines()[2].startswith("**Verdict: FAIL**")


def test_a_signal_typo_is_refused_before_anything_runs_and_no_old_verdict_stays(tmp_path, built, capsys):
    """Bad input exits 2 before the runs (their folders are not made) and removes the
    compare.json and JUnit file of an earlier comparison in the same places."""
    (tmp_path / "cmp").mkdir()
    for old in ("compare.json", "compare.md", "compare.png"):
        (tmp_path / "cmp" / old).write_text("an earlier verdict: pass")
    (tmp_path / "junit.xml").write_text("<testsuites/>")
    text = OURS_MAP.read_text().split("[criteria]")[0] + '[criteria.signals]\n"plant.iz" = { max = 0.1 }\n'
    status, r = _compare(tmp_path, built["vsi_rl"], text)
    err = capsys.readouterr().err
    assert status == 2 and "our 'plant' has no variable 'iz'; its variables: Vdc, R, L" in err
    assert not (tmp_path / "cmp" / "ours").exists()
    assert sorted(p.name for p in (tmp_path / "cmp").iterdir()) == [] and not (tmp_path / "junit.xml").exists()


def test_the_junit_file_may_go_into_a_new_folder_but_not_onto_the_reports(tmp_path, built, capsys):
    out = tmp_path / "cmp"
    args = ["compare", "vsi-rl-fcs", "--plant", str(built["vsi_rl"]), "--map", str(OURS_MAP), "--out", str(out),
            "--no-plots", "--junit"]
    assert main(args + [str(out / "compare.json")]) == 2
    assert "one of the comparison's own files" in capsys.readouterr().err
    assert main(args + [str(tmp_path / "ci" / "reports" / "j.xml")]) == 0
    assert etree.parse(str(tmp_path / "ci" / "reports" / "j.xml")).getroot().get("failures") == "0"


@pytest.mark.parametrize("criteria, key", [
    ('[criteria.figures]\nthd_h5O_pct = { rel = 0.1 }', "criteria.figures.thd_h5O_pct"),
    ('[criteria.figures]\nmetric_errors = { rel = 0.1 }', "criteria.figures.metric_errors"),
    ('[criteria.signals]\n"plant.iz" = { max = 0.1 }', 'criteria.signals."plant.iz"'),
    ('[criteria.signals]\n"plant.ia" = { max = 0.1, window = [0.2] }', 'criteria.signals."plant.ia".window'),
])
def test_a_bad_criterion_is_bad_input_naming_the_map_and_key(tmp_path, built, capsys, criteria, key):
    text = OURS_MAP.read_text().split("[criteria]")[0] + "[criteria]\n" + criteria + "\n"
    status, _ = _compare(tmp_path, built["vsi_rl"], text, extra=["--set", "stop_time=0.02", "--no-plots"])
    err = capsys.readouterr().err
    assert status == 2
    assert f"map.toml: {key}:" in err, err
    if "thd_h5O" in criteria:
        assert "similar: thd_h50_pct" in err


@needs_gcc
def test_criteria_from_a_file_of_their_own(tmp_path, native, capsys):
    """``--criteria FILE``: the acceptance criteria kept beside a map someone else wrote, in
    place of the map's (here the map has none); its errors name that file."""
    (tmp_path / "map.toml").write_text(MAP)
    (tmp_path / "accept.toml").write_text(GATE[len(MAP):])
    out = tmp_path / "cmp"
    base = ["compare", "vsi-rl-fcs", "--plant", str(native["r110"]), "--map", str(tmp_path / "map.toml"),
            "--out", str(out), "--no-plots", "--criteria"]
    assert main(base + [str(tmp_path / "accept.toml")]) == 1
    r = json.loads((out / "compare.json").read_text())
    assert {v["criterion"] for v in r["criteria"] if v["verdict"] == "fail"} == {
        "figure i1_A", "signal plant.ia max", "signal plant.ia rms"}
    assert r["criteria_file"] == str(tmp_path / "accept.toml")
    capsys.readouterr()
    (tmp_path / "typo.toml").write_text('[criteria.signals]\n"plant.iz" = { max = 1 }\n')
    assert main(base + [str(tmp_path / "typo.toml")]) == 2
    assert f"{tmp_path / 'typo.toml'}: criteria.signals.\"plant.iz\"" in capsys.readouterr().err
    (tmp_path / "bare.toml").write_text("[figures]\nthd_h50_pct = { rel = 0.1 }\n")
    assert main(base + [str(tmp_path / "bare.toml")]) == 2
    assert "bare.toml: figures: unknown key; expected criteria" in capsys.readouterr().err
    (tmp_path / "other.toml").write_text(GATE)     # another map: its [criteria] serve
    (tmp_path / "map.toml").write_text(MAP + '[criteria.figures]\ni1_A = { rel = 0.5 }\n')
    assert main(base + [str(tmp_path / "other.toml")]) == 1
    r = json.loads((out / "compare.json").read_text())
    assert {v["criterion"] for v in r["criteria"]} == {"figure thd_h50_pct", "figure es_rms_A", "figure i1_A",
                                                       "signal plant.ia max", "signal plant.ia rms"}
    assert f"criteria from {tmp_path / 'other.toml'}; the map's own [criteria] not used" in r["notes"]
    assert main(base + [" "]) == 2 and "--criteria: expected a criteria file" in capsys.readouterr().err
