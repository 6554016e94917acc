"""The bookkeeping of a paper reproduction: the cells of a paper's tables (our figure
beside the paper's), the tolerances that give each row its verdict, and the notes.

A paper is a list of cases (a scenario and its ``--set`` overrides) and, per case, the
cells of the paper's tables: (quantity, unit, paper value, metric key, tolerance kind).

Verdicts. A row whose paper value is given is ``within`` when ours lies inside the
tolerance of its kind (:data:`TOLERANCES`, printed in the table's header), else
``diverges``, and a diverging row names the note that says why; ``n/a`` when the paper
gives no number. A paper value from an experiment is judged the same way and marked
``experiment``. Relative tolerances are compared, and printed, as ours/paper; absolute
ones (signed or near-zero quantities: phase lags, magnitude errors, cell voltages) as
ours - paper.

Notes are text, or functions of the run's figures (:class:`Figures`): a number in a note
that describes one of our results is always formatted from this run, never typed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

from cosim.engine.errors import ConfigError


@dataclass(frozen=True)
class Tolerance:
    """How close ours must be to the paper's to be ``within``."""
    label: str                   # what it applies to, for the table's header
    rel: float | None = None     # |ours - paper| <= rel |paper|
    abs: float | None = None     # |ours - paper| <= abs (in the row's unit)
    bound: bool = False          # the paper gives an upper bound: ours <= paper

    def within(self, ours: float, paper: float) -> bool:
        if self.bound:
            return ours <= paper
        if self.rel is not None:
            return abs(ours - paper) <= self.rel * abs(paper)
        return abs(ours - paper) <= self.abs

    def compare(self, ours: float, paper: float) -> str:
        """ours/paper for a relative tolerance, ours - paper for an absolute one."""
        if self.rel is not None or self.bound:
            return f"{ours / paper:.2f}x" if paper else ""
        return f"{ours - paper:+.3g}"

    def describe(self) -> str:
        if self.bound:
            return f"{self.label}: at most the paper's bound"
        if self.rel is not None:
            return f"{self.label}: {100 * self.rel:g} %"
        return f"{self.label}: {self.abs:g} (absolute)"


#: The tolerance of each kind of figure (the table's header states them).
TOLERANCES = {
    "time": Tolerance("times", rel=0.10),
    "thd": Tolerance("THD", rel=0.25),
    "es": Tolerance("e_s", rel=0.25),
    "fsw": Tolerance("switching frequency", rel=0.10),
    "cell_pu": Tolerance("cell and output voltages, p.u.", abs=0.05),
    "fsw_pu": Tolerance("switching frequency in p.u.", rel=0.15),
    "phase": Tolerance("phase, deg", abs=0.5),
    "mag_err": Tolerance("magnitude errors, percentage points", abs=0.5),
    "overshoot": Tolerance("overshoot (our choice: as THD)", rel=0.25),
    "count": Tolerance("counts (mode changes)", abs=0.0),
    "bound": Tolerance("a bound the paper states (V_O within +-1 V)", bound=True),
}


@dataclass
class Cell:
    quantity: str
    unit: str
    paper: float | None          # None: the paper gives no value ("-")
    metric: str                  # key in run.json's metrics
    scale: float = 1.0           # ours = metrics[metric] * scale (e.g. Hz -> kHz)
    tol: str | None = None       # key of TOLERANCES; required when ``paper`` is given
    note: str | None = None      # key of the note that explains this row (a divergence)
    experiment: bool = False     # the paper's value comes from an experiment


@dataclass
class Case:
    name: str
    scenario: str
    sets: list[str]
    cells: list[Cell]
    weight: float = 1.0          # scheduling: cost relative to the FMU-step estimate (cosim.sweeps)
    # analyse(run_dir) -> {metric: value}: figures of the paper's own, from the case's files
    analyse: object = None


class Figures:
    """This run's figures by case and metric, for the notes: every access is formatted
    from a result (``n/a`` when the case did not run, failed or has no such figure)."""

    def __init__(self, done: list):
        self._by = {case.name: res for case, res in done}

    def value(self, case: str, metric: str, scale: float = 1.0) -> float | None:
        res = self._by.get(case)
        if res is None or res.get("status") != "ok" or res.get(metric) is None:
            return None
        return res[metric] * scale

    def f(self, case: str, metric: str, scale: float = 1.0, spec: str = ".3g") -> str:
        v = self.value(case, metric, scale)
        return "n/a" if v is None else format(v, spec)

    def span(self, cases: list[str], metric: str, scale: float = 1.0, spec: str = ".3g") -> str:
        """``lo-hi`` over the cases that have the figure (one value if they agree)."""
        vs = [v for c in cases if (v := self.value(c, metric, scale)) is not None]
        if not vs:
            return "n/a"
        lo, hi = format(min(vs), spec), format(max(vs), spec)
        return lo if lo == hi else f"{lo}{' to ' if min(vs) < 0 else '-'}{hi}"


Note = str | Callable[[Figures], str]


@dataclass
class Paper:
    key: str
    title: str
    cases: list[Case]
    notes: dict[str, Note] = field(default_factory=dict)   # key -> text or text(figures)
    plot: object = None          # plot(out, rows) -> [paths], drawn beside table.md
    # followup(run, done) -> [(Case, result)]: cases that need the first results (a tuning);
    # run(cases, subfolder) runs cases on the same engine, done is [(Case, result)]
    followup: object = None


def verdict(cell: Cell, ours: float | None) -> str:
    """``within``, ``diverges`` or ``n/a`` (the paper gives no number)."""
    if cell.paper is None:
        return "n/a"
    if cell.tol not in TOLERANCES:
        raise ConfigError(f"cell {cell.quantity!r} has a paper value but no tolerance kind "
                          f"(expected one of {', '.join(TOLERANCES)})")
    if ours is None or not math.isfinite(ours):
        return "diverges"
    return "within" if TOLERANCES[cell.tol].within(ours, cell.paper) else "diverges"


def start(scenario: str, instance: str, sets: list[str] | None = None) -> dict:
    """Start values of an instance of a scenario, as resolved: the set-up a note quotes
    comes from the scenario that ran, never from a copy of its numbers."""
    from cosim import experiment

    return experiment.load(scenario, sets).fmu(instance).start
