"""The acceptance criteria of ``cosim compare`` (:mod:`cosim.interop.criteria`) on their
own: the map's form, the figure and signal verdicts, the overall verdict, JUnit XML."""
from __future__ import annotations

import math

import numpy as np
import pytest
from lxml import etree

from cosim.engine.errors import ConfigError
from cosim.interop import criteria as crit


def test_no_criteria_means_every_figure_within_5_pct():
    c = crit.parse(None, "m.toml")
    assert not c.given and c.default.rel == 0.05 and not c.default.explicit and c.signals == []


@pytest.mark.parametrize("raw, key, words", [
    ({"figure": {}}, "criteria.figure", "unknown key"),
    ({"figures": {"thd_h50_pct": {"rel": -1}}}, "criteria.figures.thd_h50_pct.rel", ">= 0"),
    ({"figures": {"thd_h50_pct": {"relative": 0.1}}}, "criteria.figures.thd_h50_pct.relative", "unknown key"),
    ({"figures": {"thd_h50_pct": 0.05}}, "criteria.figures.thd_h50_pct", "rel and/or abs"),
    ({"signals": {"plant.ia": {"window": [0.1, 0.2]}}}, 'criteria.signals."plant.ia"', "max and/or rms"),
    ({"signals": {"plant.ia": {"max": 1, "window": [0.2, 0.1]}}}, 'criteria.signals."plant.ia".window', "start < end"),
    ({"signals": {"plant.ia": {"max": 1, "shift": "1 sample"}}}, 'criteria.signals."plant.ia".shift', "unknown unit 'sample'"),
    ({"signals": {"plant.ia": {"max": 1, "shift": "25 A"}}}, 'criteria.signals."plant.ia".shift', "a unit of A, not of s"),
    ({"signals": {"plant.ia": {"max": 1, "shift": "soon"}}}, 'criteria.signals."plant.ia".shift', "seconds"),
    ({"signals": {"ia": {"max": 1}}}, "criteria.signals.ia", "instance.variable"),
    ({"figure_default": 0.05}, "criteria.figure_default", "or false"),
    ({"figures": {"x": {"abs": 10 ** 400}}}, "criteria.figures.x.abs", "finite number"),
    ({"signals": {"p.x": {"max": 1, "shift": 10 ** 400}}}, 'criteria.signals."p.x".shift', "seconds"),
    ({"signals": {"p.x": {"max": 1, "window": [0, 10 ** 400]}}}, 'criteria.signals."p.x".window', "[start, end]"),
])
def test_bad_criteria_name_the_file_and_key(raw, key, words):
    with pytest.raises(ConfigError) as e:
        crit.parse(raw, "m.toml")
    assert e.value.file == "m.toml" and e.value.key == key and words in str(e.value)


def test_times_may_carry_a_unit_as_with_set():
    c = crit.parse({"signals": {"p.x": {"max": 1, "window": ["100ms", "0.2 s"], "shift": "25us"}}}, "m")
    assert c.signals[0].window == (0.1, 0.2) and c.signals[0].shift == 25e-6


def _figs(ours, theirs, c):
    return crit.judge_figures(c, ours, theirs, lambda n: f"missing {n}")


def test_a_figure_passes_within_the_larger_of_abs_and_rel():
    c = crit.parse({"figure_default": False, "figures": {"x": {"rel": 0.1, "abs": 0.5}, "y": {"rel": 0.1}}}, "m")
    v = {r["name"]: r for r in _figs({"x": 2.0, "y": 10.0}, {"x": 2.5, "y": 11.0 + 1e-9}, c)}
    assert v["x"]["verdict"] == "pass" and v["x"]["bound"] == 0.5       # abs is the larger
    assert v["y"]["verdict"] == "fail" and v["y"]["bound"] == pytest.approx(1.0)   # just past 10 %
    v = {r["name"]: r for r in _figs({"x": 2.0, "y": 10.0}, {"x": 2.5000001, "y": 9.0}, c)}
    assert v["x"]["verdict"] == "fail" and v["y"]["verdict"] == "pass"


def test_the_default_covers_every_figure_but_the_run_facts_and_a_missing_one_is_not_compared():
    c = crit.parse(None, "m")
    ours = {"a": 1.0, "wall_s": 3.0, "sim_s": 0.2, "record_step_s": 1e-5, "window_s": [0, 1], "b": 2.0,
            "c": None, "metric_errors": {"c": "no fundamental", "d": "too short"}}
    v = {r["name"]: r for r in _figs(ours, {"a": 1.04}, c)}
    assert set(v) == {"a", "b", "c", "d"}                       # c, d: ours could not compute them
    assert v["a"]["verdict"] == "pass"
    assert v["b"]["verdict"] == "not compared" and v["b"]["reason"] == "missing b"
    assert v["d"]["verdict"] == "not compared" and "too short" in v["d"]["reason"]
    assert crit.overall(list(v.values()), "ok") == ("pass", [])   # a default one does not decide
    assert crit.overall([v["b"], v["d"]], "ok")[0] == "fail"      # but nothing compared is no pass


def test_the_same_non_finite_figure_in_both_agrees():
    c = crit.parse({"figure_default": False, "figures": {"settle_s": {"rel": 0.1}}}, "m")
    assert _figs({"settle_s": math.inf}, {"settle_s": math.inf}, c)[0]["verdict"] == "pass"
    assert _figs({"settle_s": math.inf}, {"settle_s": 0.01}, c)[0]["verdict"] == "fail"
    assert _figs({"settle_s": math.nan}, {"settle_s": math.nan}, c)[0]["verdict"] == "pass"


def test_a_stated_criterion_that_cannot_be_compared_fails_the_comparison():
    c = crit.parse({"figures": {"b": {"rel": 0.1}}}, "m")
    v = _figs({"a": 1.0, "b": 2.0}, {"a": 1.0}, c)
    verdict, why = crit.overall(v, "ok")
    assert verdict == "fail" and "figure b" in why[0] and "could not be compared" in why[0]
    assert crit.overall([], "ok") == ("fail", ["nothing was compared: no criterion (figure_default = "
                                               "false and none stated)"])
    passed = [x for x in _figs({"a": 1.0, "b": 1.0}, {"a": 1.0, "b": 1.0}, c)]
    assert crit.overall(passed, "ok") == ("pass", [])
    assert crit.overall(passed, "failed") == ("fail", ["their run ended 'failed'"])
    assert crit.overall(passed, "ok", "terminated") == ("fail", ["our run ended 'terminated'"])


def test_a_signal_delayed_by_a_sample_passes_with_that_shift_only():
    t = np.arange(0, 0.02, 25e-6)
    ours = np.sin(2 * np.pi * 50 * t)
    theirs = np.sin(2 * np.pi * 50 * (t - 100e-6))      # their plant adds one 100 us sample
    raw = {"signals": {"plant.ia": {"max": 1e-9, "window": [0.005, 0.015]}}}
    plain = crit.parse(raw, "m").signals[0]
    raw["signals"]["plant.ia"]["shift"] = 100e-6
    shifted = crit.parse(raw, "m").signals[0]
    v0 = crit.judge_signal(plain, crit.signal_difference(plain, t, ours, t, theirs))
    v1 = crit.judge_signal(shifted, crit.signal_difference(shifted, t, ours, t, theirs))
    assert v0["verdict"] == "fail" and v0["value"] == pytest.approx(2 * np.pi * 50 * 100e-6, rel=1e-3)
    assert v1["verdict"] == "pass" and v1["value"] < 1e-9
    assert 0.005 <= v0["at_s"] <= 0.015 and v0["rows"] == 401


def _signal(raw, ta, ya, tb, yb):
    c = crit.parse({"signals": {"p.x": raw}}, "m").signals[0]
    return crit.judge_signal(c, crit.signal_difference(c, ta, ya, tb, yb))


def test_a_window_our_run_or_theirs_does_not_cover_is_not_compared():
    t = np.linspace(0, 1, 1001)
    v = _signal({"rms": 0.5, "window": [2.0, 3.0]}, t, t * 0, t, t * 0 + 1)
    assert v["verdict"] == "not compared" and "runs past the end of our run (1 s)" in v["reason"]
    v = _signal({"max": 0.5, "window": [0.1, 1e9]}, t, t * 0, t, t * 0)   # no "to the end"
    assert v["verdict"] == "not compared" and "runs past the end" in v["reason"]
    short = t <= 0.3                                   # their run failed at 0.3 s
    v = _signal({"max": 0.5}, t, t * 0, t[short], t[short] * 0)
    assert v["verdict"] == "not compared" and "their run covers 0 to 0.3 s" in v["reason"]
    v = _signal({"max": 0.5, "window": [0.1, 0.2]}, t, t * 0, t[short], t[short] * 0)
    assert v["verdict"] == "pass" and v["span_s"] == [0.1, 0.2] and v["rows"] == 101
    v = _signal({"max": 0.5, "shift": 0.01}, t, t * 0, t, t * 0)   # the last 10 ms cannot be read
    assert v["verdict"] == "pass" and v["span_s"] == [0.0, pytest.approx(0.99)]
    assert _signal({"max": 1}, t[:0], t[:0], t, t)["reason"] == "our run recorded no rows"
    assert _signal({"max": 1}, t, t, t[:0], t[:0])["reason"] == "their run recorded no rows"


def test_rms():
    t = np.linspace(0, 1, 1001)
    c = crit.parse({"signals": {"p.x": {"rms": 0.5}}}, "m").signals[0]
    v = crit.judge_signal(c, crit.signal_difference(c, t, t * 0, t, t * 0 + 1))
    assert v["verdict"] == "fail" and v["value"] == pytest.approx(1.0)


def test_junit_has_a_test_case_per_criterion(tmp_path):
    c = crit.parse({"figures": {"a": {"rel": 0.1}, "c": {"rel": 0.1}}}, "m")
    v = _figs({"a": 1.0, "b": 2.0, "c": 1.0}, {"a": 1.5, "b": 2.0}, c)
    result = {"scenario": "s", "plant": "p.fmu", "map": "m", "instance": "plant", "verdict": "fail",
              "why": ["2 of 3 criteria failed"], "criteria": v, "status": ["ok", "ok"], "wall_s": [0.1, 0.2]}
    crit.write_junit(tmp_path / "j.xml", result)
    root = etree.parse(str(tmp_path / "j.xml")).getroot()
    cases = root.findall(".//testcase")
    assert [x.get("name") for x in cases] == ["the comparison passes", "their run ends ok", "figure a",
                                              "figure c", "figure b"]
    assert [x.find("failure") is not None for x in cases] == [True, False, True, True, False]
    assert root.get("failures") == "3" and root.find("testsuite").get("tests") == "5"


def test_junit_fails_when_the_exit_status_does_even_with_no_failed_criterion(tmp_path):
    """Nothing to compare exits 1: the report says so, in a folder made for it."""
    result = {"scenario": "s", "plant": "p.fmu", "map": "m", "instance": "plant", "verdict": "fail",
              "why": ["nothing was compared"], "criteria": [], "status": ["ok", "ok"], "wall_s": [0.1, 0.2]}
    crit.write_junit(tmp_path / "new" / "j.xml", result)
    root = etree.parse(str(tmp_path / "new" / "j.xml")).getroot()
    failure = root.find(".//testcase[@name='the comparison passes']/failure")
    assert failure is not None and failure.get("message") == "nothing was compared"
