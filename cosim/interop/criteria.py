"""Acceptance criteria of ``cosim compare``: what must agree between our run and theirs,
a verdict per criterion and one for the whole comparison.

In the map file (:mod:`cosim.interop.compare`)::

    [criteria]
    figure_default = { rel = 0.05 }     # every figure not listed below (false: none)
    [criteria.figures]                  # per figure: rel and/or abs
    thd_h50_pct = { rel = 0.02 }
    es_rms_A = { abs = 0.005 }          # A, as the figure
    [criteria.signals]                  # per recorded signal, our name, in our units
    "plant.ia" = { max = 0.2, rms = 0.05, window = [0.1, 0.2], shift = 25e-6 }

A figure passes when ``|theirs - ours| <= max(abs, rel * |ours|)`` (an omitted tolerance
is 0; the same infinite or NaN value in both agrees). A signal's ``max`` bounds the
largest ``|theirs - ours|`` over the window, ``rms`` its RMS; theirs is read ``shift``
seconds later than ours (a plant that adds a sample of delay: one sample; interpolated
linearly between their rows), the window defaults to the whole run (times in s, or with a
unit of time as ``--set`` takes them: ``"25us"``), and a window that our run or theirs does
not cover is not compared. Without ``[criteria]``: every figure within
5 % of ours (``rel = 0.05``), no trajectory bound. The run's facts (simulated and wall
time, record step) are not figures and are not compared by default.

Each criterion ends ``pass``, ``fail`` or ``not compared`` (with the reason: their FMU
lacks a variable the figure needs, their run could not compute it, their run failed). The
comparison passes when no criterion failed, both runs ended ``ok``, something was
compared, and every criterion the map states was compared (one it states but that cannot
be checked is a failure of the comparison: a gate that cannot look must not say yes). A
figure-default criterion that cannot be compared is listed and does not decide.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from cosim.analysis.figures import RUN_FACTS
from cosim.engine import units
from cosim.engine.config import known_keys, near_names
from cosim.engine.errors import ConfigError

DEFAULT_REL = 0.05
_KNOWN = {"figure_default", "figures", "signals"}
_FIGURE_KEYS = {"rel", "abs"}
_SIGNAL_KEYS = {"max", "rms", "window", "shift"}

PASS, FAIL, NOT_COMPARED = "pass", "fail", "not compared"


@dataclass
class FigureCriterion:
    rel: float = 0.0
    abs: float = 0.0
    explicit: bool = True

    def bound(self, ours: float) -> float:
        return max(self.abs, self.rel * abs(ours))

    def text(self) -> str:
        parts = ([f"rel {self.rel:g}"] if self.rel else []) + ([f"abs {self.abs:g}"] if self.abs else [])
        return " or ".join(parts) or "exact"


@dataclass(frozen=True)
class SignalCriterion:
    signal: str
    measure: str              # "max" or "rms"
    bound: float
    window: tuple | None = None
    shift: float = 0.0

    @property
    def name(self) -> str:
        return f"{self.signal} {self.measure}"


@dataclass
class Criteria:
    default: FigureCriterion | None
    figures: dict             # figure name -> FigureCriterion
    signals: list             # SignalCriterion
    given: bool               # a [criteria] table was given
    file: str = ""            # where it was


def _float(v):
    """``v`` as a finite float, or None (not a number, a bool, NaN, inf, or an integer too
    large for a float: TOML integers have no bound)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    try:
        x = float(v)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def _seconds(v):
    """A time in s: a number, or a string with a unit of time (``"25us"``, ``"0.1 s"``, as
    ``--set`` takes them); None if it is neither (a ValueError for a unit that is not of
    time)."""
    if isinstance(v, str):
        parts = units.split(v)
        if parts is None:
            return None
        return units.convert(*parts, "s")
    return _float(v)


def _time(v, file, key, what) -> float:
    try:
        t = _seconds(v)
    except ValueError as e:   # a unit that is not one of time
        raise ConfigError(str(e), file, key) from None
    if t is None:
        raise ConfigError(f"expected {what} in seconds (or with a unit: \"25us\"), got {v!r:.40}", file, key)
    return t


def _window(v, file, key):
    if v is None:
        return None
    if not isinstance(v, list) or len(v) != 2:
        raise ConfigError(f"expected [start, end] in seconds, got {v!r:.60}", file, key)
    lo, hi = (_time(x, file, key, "[start, end]") for x in v)
    if not 0.0 <= lo < hi:
        raise ConfigError(f"expected [start, end] with 0 <= start < end, got {v!r:.60}", file, key)
    return lo, hi


def _nonneg(v, file, key) -> float:
    x = _float(v)
    if x is None or x < 0.0:
        raise ConfigError(f"expected a finite number >= 0, got {v!r:.40}", file, key)
    return x


def _figure(v, file, key, explicit=True) -> FigureCriterion:
    if not isinstance(v, dict) or not v:
        raise ConfigError("expected a table with rel and/or abs, e.g. { rel = 0.05 }", file, key)
    known_keys(v, _FIGURE_KEYS, file, key)
    return FigureCriterion(rel=_nonneg(v.get("rel", 0.0), file, f"{key}.rel"),
                           abs=_nonneg(v.get("abs", 0.0), file, f"{key}.abs"), explicit=explicit)


def parse(raw, file: str) -> Criteria:
    """The ``[criteria]`` table of a map file (``raw``: None when absent); a ConfigError
    naming ``file`` and the key for anything else than the form above."""
    if raw is None:
        return Criteria(FigureCriterion(rel=DEFAULT_REL, explicit=False), {}, [], False, file)
    if not isinstance(raw, dict):
        raise ConfigError("expected a table ([criteria])", file, "criteria")
    known_keys(raw, _KNOWN, file, "criteria")
    d = raw.get("figure_default", {"rel": DEFAULT_REL})
    if d is False:
        default = None
    elif isinstance(d, dict):
        default = _figure(d, file, "criteria.figure_default", explicit=False)
    else:
        raise ConfigError(f"expected a table with rel and/or abs, or false, got {d!r}", file,
                          "criteria.figure_default")
    figs = raw.get("figures", {})
    if not isinstance(figs, dict):
        raise ConfigError("expected a table of figure = { rel = ..., abs = ... }", file, "criteria.figures")
    figures = {name: _figure(v, file, f"criteria.figures.{name}") for name, v in figs.items()}
    sigs = raw.get("signals", {})
    if not isinstance(sigs, dict):
        raise ConfigError("expected a table of \"instance.variable\" = { max = ..., rms = ... }",
                          file, "criteria.signals")
    signals = []
    for name, v in sigs.items():
        key = f"criteria.signals.{_quoted(name)}"
        if not isinstance(name, str) or "." not in name:
            raise ConfigError(f"expected a recorded signal 'instance.variable' (quoted in TOML), got "
                              f"{name!r}", file, key)
        if not isinstance(v, dict):
            raise ConfigError("expected a table with max and/or rms (window, shift)", file, key)
        known_keys(v, _SIGNAL_KEYS, file, key)
        if "max" not in v and "rms" not in v:
            raise ConfigError("expected max and/or rms: a bound on the difference", file, key)
        window = _window(v.get("window"), file, f"{key}.window")
        shift = _time(v.get("shift", 0.0), file, f"{key}.shift", "a time shift")
        for measure in ("max", "rms"):
            if measure in v:
                signals.append(SignalCriterion(name, measure, _nonneg(v[measure], file, f"{key}.{measure}"),
                                               window, float(shift)))
    return Criteria(default, figures, signals, True, file)


def _quoted(name) -> str:
    return f'"{name}"' if isinstance(name, str) and "." in name else str(name)


def _near(name: str, names) -> str:
    near = near_names(name, list(names))
    return f" (similar: {', '.join(near)})" if near else ""


def check_names(crit: Criteria, file: str, our_figures: dict, our_errors: dict, our_columns) -> None:
    """A ConfigError for a criterion naming a figure or signal our run does not have (a typo
    in the map, not a difference between the plants)."""
    names = [k for k, v in our_figures.items() if _number(v) or v is None]
    for name in crit.figures:
        known = name in names or name in our_errors or "all" in our_errors
        if not known or name == "metric_errors":
            raise ConfigError(f"our run has no figure {name!r}{_near(name, names)}", file,
                              f"criteria.figures.{name}")
    for c in crit.signals:
        if c.signal not in our_columns:
            raise ConfigError(f"our run records no {c.signal!r}{_near(c.signal, our_columns)}", file,
                              f"criteria.signals.{_quoted(c.signal)}")


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is_figure(name: str, value) -> bool:
    """A figure of what the run computed, for the default criterion: not the run's facts
    (simulated and wall time, record step), not a wall time of an FMU's own."""
    return (_number(value) or value is None) and name not in RUN_FACTS and "wall" not in name \
        and name != "metric_errors"


def judge_figures(crit: Criteria, fig_a: dict, fig_b: dict, why_missing) -> list[dict]:
    """One verdict per figure criterion: the stated ones, then (with a default) every other
    figure of ours, those our run could not compute included. ``why_missing(name)``: the
    reason a figure is not in their run."""
    errs_a = fig_a.get("metric_errors") or {}
    names = list(crit.figures)
    if crit.default is not None:
        ours = {**{k: None for k in errs_a if k != "all"}, **fig_a}
        names += [k for k, v in ours.items() if _is_figure(k, v) and k not in crit.figures]
    out = []
    for name in names:
        c = crit.figures.get(name, crit.default)
        v = {"criterion": f"figure {name}", "kind": "figure", "name": name, "explicit": c.explicit,
             "tolerance": c.text(), "ours": fig_a.get(name), "theirs": fig_b.get(name)}
        if not _number(v["ours"]):
            why = errs_a.get(name, errs_a.get("all", "not a number"))
            v.update(verdict=NOT_COMPARED, reason=f"our run could not compute it: {why}")
        elif not _number(v["theirs"]):
            v.update(verdict=NOT_COMPARED, reason=why_missing(name))
        elif not (math.isfinite(v["ours"]) and math.isfinite(v["theirs"])):
            same = v["ours"] == v["theirs"] or (math.isnan(v["ours"]) and math.isnan(v["theirs"]))
            v.update(verdict=PASS if same else FAIL, difference=None,
                     bound=c.bound(v["ours"]) if math.isfinite(v["ours"]) else None,
                     reason="the same non-finite value in both" if same else "not finite in one run")
        else:
            d = v["theirs"] - v["ours"]
            b = c.bound(v["ours"])
            v.update(difference=d, bound=b, verdict=PASS if abs(d) <= b else FAIL)
        out.append(v)
    return out


def signal_difference(c: SignalCriterion, ta, ya, tb, yb):
    """``(t, d)`` over the criterion's window: our times ``ta`` in it whose shifted time
    lies within their run, and ``d = theirs(t + shift) - ours(t)`` (theirs already in our
    units, interpolated linearly); or a str saying why there is nothing to compare."""
    if len(ta) == 0:
        return "our run recorded no rows"
    if len(tb) == 0:
        return "their run recorded no rows"
    lo, hi = c.window if c.window is not None else (ta[0], ta[-1])
    tol = 1e-9 * max(abs(ta[-1]), 1e-9)   # the rows' time scale, not the window's
    if hi > ta[-1] + tol:
        return f"the window [{lo:g}, {hi:g}] s runs past the end of our run ({ta[-1]:g} s)"
    # theirs must reach as far as a whole run of theirs would: to the window's end, read
    # `shift` later, but not past our run's end (their stop time is ours)
    need_lo, need_hi = max(lo + c.shift, ta[0]), min(hi + c.shift, ta[-1])
    if tb[0] > need_lo + tol or tb[-1] < need_hi - tol:
        return (f"their run covers {tb[0]:g} to {tb[-1]:g} s, not the window [{lo:g}, {hi:g}] s"
                + (_shifted(c.shift) if c.shift else ""))
    sel = (ta >= lo - tol) & (ta <= hi + tol) & (ta + c.shift >= tb[0] - tol) & (ta + c.shift <= tb[-1] + tol)
    if not sel.any():
        return f"no row of ours in the window [{lo:g}, {hi:g}] s" + (_shifted(c.shift) if c.shift else "")
    t = ta[sel]
    same = c.shift == 0.0 and len(ta) == len(tb) and np.array_equal(ta, tb)
    theirs = yb[sel] if same else np.interp(t + c.shift, tb, yb)
    return t, theirs - ya[sel]


def _shifted(shift: float) -> str:
    return f", theirs read {shift:g} s later" if shift > 0 else f", theirs read {-shift:g} s earlier"


def judge_signal(c: SignalCriterion, diff) -> dict:
    """The verdict of signal criterion ``c`` on ``diff``: ``(t, d)`` from
    :func:`signal_difference`, or the reason it cannot be compared."""
    v = {"criterion": f"signal {c.name}", "kind": "signal", "name": c.signal, "measure": c.measure,
         "explicit": True, "bound": c.bound, "window": list(c.window) if c.window else None,
         "shift_s": c.shift}
    if isinstance(diff, str):
        v.update(verdict=NOT_COMPARED, reason=diff)
        return v
    t, d = diff
    a = np.abs(d)
    if c.measure == "max":
        k = int(np.argmax(a))
        value, v["at_s"] = float(a[k]), float(t[k])
    else:
        value = float(np.sqrt(np.mean(d ** 2)))
    v.update(value=value, rows=int(len(t)), span_s=[float(t[0]), float(t[-1])],
             verdict=PASS if value <= c.bound else FAIL)
    if not math.isfinite(value):
        v.update(verdict=FAIL, reason="not finite")
    return v


def overall(verdicts: list[dict], their_status: str, our_status: str = "ok") -> tuple[str, list[str]]:
    """The comparison's verdict and why: it fails when a criterion failed, a stated one
    could not be compared, nothing at all was compared, or either run did not end ``ok``."""
    why = []
    for who, status in (("our", our_status), ("their", their_status)):
        if status != "ok":
            why.append(f"{who} run ended {status!r}")
    failed = [v["criterion"] for v in verdicts if v["verdict"] == FAIL]
    if failed:
        why.append(f"{len(failed)} of {len(verdicts)} {'criterion' if len(verdicts) == 1 else 'criteria'} "
                   f"failed: {', '.join(failed)}")
    unchecked = [v["criterion"] for v in verdicts if v["verdict"] == NOT_COMPARED and v["explicit"]]
    if unchecked:
        why.append(f"{len(unchecked)} stated {'criterion' if len(unchecked) == 1 else 'criteria'} could "
                   f"not be compared: {', '.join(unchecked)}")
    if not any(v["verdict"] in (PASS, FAIL) for v in verdicts):
        why.append("nothing was compared" + (f" ({len(verdicts)} criteria, none could be)" if verdicts
                                             else ": no criterion (figure_default = false and none stated)"))
    return (FAIL if why else PASS), why


def write_junit(path, result: dict) -> None:
    """``result`` (compare.json's dict) as a JUnit XML report (Jenkins' junit-10.xsd): one
    test case for the verdict (a failure exactly when ``cosim compare`` exits 1), one for
    their run's status, one per criterion (a failure for ``fail`` and for a stated criterion
    not compared, skipped for a default one)."""
    verdicts = result["criteria"]
    overall_case = ET.Element("testcase", classname="compare", name="the comparison passes", time="0")
    if result["verdict"] != PASS:   # so that a failure of the exit status is one here too
        ET.SubElement(overall_case, "failure", message="; ".join(result["why"]))
    cases = [overall_case]
    status = result["status"][1]
    run_case = ET.Element("testcase", classname="compare.run", name="their run ends ok", time="0")
    if status != "ok":
        ET.SubElement(run_case, "failure", message=f"their run ended {status!r}")
    cases.append(run_case)
    for v in verdicts:
        e = ET.Element("testcase", classname=f"compare.{v['kind']}", name=v["criterion"], time="0")
        text = describe(v)
        if v["verdict"] == FAIL:
            ET.SubElement(e, "failure", message=text)
        elif v["verdict"] == NOT_COMPARED:
            ET.SubElement(e, "failure" if v["explicit"] else "skipped", message=text)
        else:
            ET.SubElement(e, "system-out").text = text
        cases.append(e)
    failures = sum(1 for c in cases if c.find("failure") is not None)
    skipped = sum(1 for c in cases if c.find("skipped") is not None)
    suite = ET.Element("testsuite", name=f"cosim compare {result['scenario']}", tests=str(len(cases)),
                       failures=str(failures), errors="0", skipped=str(skipped),
                       time=f"{sum(w or 0.0 for w in result['wall_s']):.3f}")
    props = ET.SubElement(suite, "properties")
    for k in ("plant", "map", "criteria_file", "instance", "verdict"):
        ET.SubElement(props, "property", name=k, value=str(result.get(k)))
    suite.extend(cases)
    root = ET.Element("testsuites", name="cosim compare", tests=str(len(cases)),   # Jenkins' junit-10.xsd
                      failures=str(failures), errors="0", time=suite.get("time"))
    root.append(suite)
    ET.indent(root)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)


def describe(v: dict) -> str:
    """One line for a verdict."""
    if v["verdict"] == NOT_COMPARED:
        return f"not compared: {v['reason']}"
    if v["kind"] == "figure":
        if v.get("difference") is None:
            return f"{v['verdict']}: ours {v['ours']!r}, theirs {v['theirs']!r} ({v.get('reason')})"
        return (f"{v['verdict']}: ours {v['ours']:.6g}, theirs {v['theirs']:.6g}, difference "
                f"{v['difference']:.3g}, allowed {v['bound']:.3g} ({v['tolerance']})")
    where = f" at {v['at_s']:.6g} s" if "at_s" in v else ""
    what = "largest |difference|" if v["measure"] == "max" else "RMS difference"
    win = f" over [{v['window'][0]:g}, {v['window'][1]:g}] s" if v["window"] else " over the run"
    rows = f" ({v['rows']} rows, {v['span_s'][0]:g} to {v['span_s'][1]:g} s)"
    shift = _shifted(v["shift_s"]) if v["shift_s"] else ""
    return f"{v['verdict']}: {what} {v['value']:.3g}{where}, allowed {v['bound']:.3g}{win}{rows}{shift}"
