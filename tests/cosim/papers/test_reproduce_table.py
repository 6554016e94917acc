"""The reproduction tables' bookkeeping (cosim.papers.reproduce), without running a case: verdicts
against the stated tolerances, and notes whose every number of ours comes from the run."""
from __future__ import annotations

import zlib

import pytest

from cosim.engine.errors import ConfigError
from cosim.papers import p002
from cosim.papers import reproduce as rp
from cosim.papers import table as tb


def papers():
    # 003 with its default cases: the tuning (followup) only adds rows, not notes
    return [f() for f in rp.PAPERS.values()]


@pytest.mark.parametrize("tol, paper, ours, expected", [
    ("thd", 8.0, 10.0, "within"), ("thd", 8.0, 10.01, "diverges"), ("thd", 8.0, 5.99, "diverges"),
    ("time", 0.77, 0.847, "within"), ("time", 0.77, 0.848, "diverges"),
    ("phase", 4.4, 3.91, "within"), ("phase", 4.4, 3.89, "diverges"), ("phase", 1.1, -0.07, "diverges"),
    ("mag_err", 0.1, -0.4, "within"), ("mag_err", 0.1, -0.41, "diverges"),
    ("cell_pu", 0.186, 0.236, "within"), ("cell_pu", 0.186, 0.09, "diverges"),
    ("count", 0, 0, "within"), ("count", 0, 1, "diverges"),
    ("bound", 1.0, 0.99, "within"), ("bound", 1.0, 3.29, "diverges"),
    ("fsw", 5.0, None, "diverges"), ("fsw", 5.0, float("nan"), "diverges"),
])
def test_verdict_against_the_stated_tolerance(tol, paper, ours, expected):
    cell = tb.Cell("q", "", paper, "m", tol=tol)
    assert tb.verdict(cell, ours) == expected


def test_no_paper_value_is_na_and_a_paper_value_needs_a_tolerance():
    assert tb.verdict(tb.Cell("q", "", None, "m"), 3.0) == "n/a"
    with pytest.raises(ConfigError, match="no tolerance kind"):
        tb.verdict(tb.Cell("q", "", 1.0, "m"), 1.0)


def test_comparison_is_a_ratio_for_relative_and_a_difference_for_absolute_tolerances():
    assert tb.TOLERANCES["thd"].compare(9.0, 8.0) == "1.12x"
    assert tb.TOLERANCES["phase"].compare(-0.07, 1.1) == "-1.17"


@pytest.mark.parametrize("paper", papers(), ids=lambda p: p.key)
def test_every_paper_value_has_a_tolerance_and_every_note_exists(paper):
    for case in paper.cases:
        for c in case.cells:
            assert c.paper is None or c.tol in tb.TOLERANCES, (case.name, c.quantity)
            assert c.note is None or c.note in paper.notes, (case.name, c.quantity, c.note)


class _Fake(tb.Figures):
    """Figures made up per (case, metric), one of them bumped; records what a note reads."""

    def __init__(self, bump=None):
        super().__init__([])
        self.bump, self.read = bump, []

    def value(self, case, metric, scale=1.0):
        self.read.append((case, metric))
        v = 1.0 + zlib.crc32(f"{case}|{metric}".encode()) % 997 / 997.0
        return v * (10.0 if (case, metric) == self.bump else 1.0) * scale


@pytest.mark.parametrize("paper", papers(), ids=lambda p: p.key)
def test_each_figure_a_note_reads_shows_in_its_text(paper):
    """Change one computed figure and the note changes: no number of ours is typed."""
    names = {c.name for c in paper.cases}
    computed = [(k, n) for k, n in paper.notes.items() if callable(n)]
    assert computed, "a paper whose notes quote none of our figures"
    for key, note in computed:
        base = _Fake()
        text = note(base)
        assert base.read, f"note {key!r} reads no figure: make it plain text"
        for case, metric in set(base.read):
            assert case in names, f"note {key!r} reads case {case!r}, which the paper does not run"
            assert note(_Fake(bump=(case, metric))) != text, (key, case, metric)


def test_a_note_follows_the_run_not_a_copy(monkeypatch, tmp_path):
    """The 002 fixed-frequency note quotes this run's fundamental error: patch the figure,
    and table.md says the new number."""
    paper = p002.paper()
    case = next(c for c in paper.cases if c.name == "fixed frequency, Ts = 700 us")
    done = [(case, {"status": "ok", "i1_err_pct": 26.97})]
    rows = rp.table_rows(paper, done)
    rp._write(tmp_path, paper, rows, tb.Figures(done))
    assert "27 % at 700 us" in (tmp_path / "table.md").read_text()
    real = tb.Figures.value
    monkeypatch.setattr(tb.Figures, "value", lambda self, c, m, s=1.0: (
        12.5 if (c, m) == (case.name, "i1_err_pct") else real(self, c, m, s)))
    rp._write(tmp_path, paper, rows, tb.Figures(done))
    md = (tmp_path / "table.md").read_text()
    assert "12.5 % at 700 us" in md and "27 % at 700 us" not in md


def test_table_files_carry_verdicts_and_notes(tmp_path):
    paper = tb.Paper("t", "test", [tb.Case("a", "s", [], [
        tb.Cell("x", "%", 10.0, "x_pct", tol="thd", note="why"),
        tb.Cell("y", "deg", 1.0, "y_deg", tol="phase", experiment=True),
        tb.Cell("z", "", None, "z")])], notes={"setup": "text", "why": lambda F: f"x is {F.f('a', 'x_pct')}"})
    done = [(paper.cases[0], {"status": "ok", "x_pct": 20.0, "y_deg": 1.2, "z": 3.0})]
    rows = rp.table_rows(paper, done)
    assert [(r["verdict"], r["note"], r["source"]) for r in rows] == [
        ("diverges", 2, "simulation"), ("within", None, "experiment"), ("n/a", None, "")]
    rp._write(tmp_path, paper, rows, tb.Figures(done))
    csv_text = (tmp_path / "table.csv").read_text().splitlines()
    assert csv_text[0] == "quantity,case,unit,paper,source,ours,verdict,note"
    assert csv_text[1] == "x,a,%,10,simulation,20,diverges,2"
    md = (tmp_path / "table.md").read_text()
    assert "| x | a | % | 10 | 20 | 2.00x | diverges | 2 |" in md
    assert "| y | a | deg | 1 (experiment) | 1.2 | +0.2 | within |  |" in md
    assert "2. x is 20" in md and md.splitlines()[2].startswith("Verdicts: 1 within")


def test_span_reads_as_a_range():
    f = tb.Figures([(tb.Case(c, "s", [], []), {"status": "ok", "x": v})
                    for c, v in (("a", 1.5), ("b", 2.25), ("c", -0.3))])
    assert f.span(["a", "b"], "x") == "1.5-2.25"
    assert f.span(["a", "c"], "x") == "-0.3 to 1.5"
    assert f.span(["a", "missing"], "x") == "1.5" and f.span(["missing"], "x") == "n/a"


@pytest.mark.parametrize("paper", papers(), ids=lambda p: p.key)
def test_every_paper_draws_ours_beside_the_paper_s(tmp_path, monkeypatch, paper):
    from cosim.analysis import plots

    caught = {}
    monkeypatch.setattr(plots, "save", lambda fig, path, dpi=110: caught.setdefault("fig", fig) and path)
    rows = [{"quantity": c.quantity, "case": case.name, "unit": c.unit, "paper": c.paper,
             "ours": None if c.paper is None else c.paper * 1.01, "verdict": "within" if c.paper else "n/a"}
            for case in paper.cases for c in case.cells]
    assert rp.plot_table(tmp_path, paper, rows) == tmp_path / "table.png"
    shown = [ax for ax in caught["fig"].axes if ax.get_visible()]
    # the quantities the paper gives a number for
    assert len(shown) == len({(r["quantity"], r["unit"]) for r in rows if r["paper"] is not None})
    heights = [p.get_height() for ax in shown for c in ax.containers for p in c.patches]
    assert max(heights) > 0                       # the paper's and our bars are drawn
