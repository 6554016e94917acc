"""``cosim reproduce PAPER``: run a paper's cases and put our figures beside the paper's.

The papers (one package each: :mod:`cosim.papers.p000` .. ``p003``, their cases, notes and
figures, their scenarios beside them) are lists of cases whose cells
(:mod:`cosim.papers.table`) name the figures; the cases run on the sweep engine
(:mod:`cosim.sweeps`: Dask, resumable, one folder per case under ``out/points``, their
table in ``out/sweep.csv``); then ``table.csv`` (one row per cell of the paper's tables, so
a cell reported under two definitions gets two rows: ``quantity,case,unit,paper,source,
ours,verdict,note``), ``table.md`` (the same with the comparison, and the notes) and
``table.png`` (every quantity, ours beside the paper's, per case) are written.
"""
from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

from cosim.engine.errors import ConfigError
from cosim.papers import p000, p001, p002, p003
from cosim.papers.table import TOLERANCES, Figures, Note, Paper, verdict

PAPERS = {"002": p002.paper, "000": p000.paper, "001": p001.paper, "003": p003.paper}


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return f"{v:.4g}"


def reproduce(key: str, out: Path, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True) -> list[dict]:
    """Run every case of paper ``key`` with the sweep engine into ``out`` (one folder per
    case under ``out/points``, resumable); write table.csv/table.md; return the rows."""
    if key not in PAPERS:
        raise ConfigError(f"unknown paper {key!r}; expected one of {', '.join(PAPERS)}")
    return reproduce_paper(PAPERS[key](), out, workers, scheduler, progress)


def reproduce_paper(paper: Paper, out: Path, workers: int | None = None, scheduler: str | None = None,
                    progress: bool = True) -> list[dict]:
    """As :func:`reproduce`, for a :class:`Paper` built by hand (a subset of cases, say)."""
    from cosim import sweeps as sweep

    out = Path(out)

    def run(cases, folder):
        points = [sweep.Point(i, case.scenario, case.sets, {"case": case.name}, case.name,
                              weight=case.weight) for i, case in enumerate(cases)]
        results = sweep.run_points(points, folder, workers=workers, scheduler=scheduler, plots=True,
                                   progress=progress, sweep_plot=False)   # table.png instead
        for p, case, res in zip(points, cases, results):
            if case.analyse and res.get("status") == "ok":
                res.update(case.analyse(Path(folder) / "points" / p.id))
        return results

    with sweep.shared_cluster():   # the follow-up stage runs on the cases' cluster
        done = list(zip(paper.cases, run(paper.cases, out)))
        if paper.followup:
            done += paper.followup(lambda cases, sub: run(cases, out / sub), done)
    rows = table_rows(paper, done)
    _write(out, paper, rows, Figures(done))
    plot_table(out, paper, rows)
    if paper.plot:
        paper.plot(out, rows)
    return rows


def plot_table(out: Path, paper: Paper, rows: list[dict]) -> Path | None:
    """``table.png``: every quantity the paper gives a number for, ours beside the paper's
    per case (ours green where within the tolerance, red where it diverges, grey where the
    paper gives no number), so a reader sees at a glance where we match."""
    from cosim.analysis.plots import plt, save

    quantities = list(dict.fromkeys((r["quantity"], r["unit"]) for r in rows if r["paper"] is not None))
    if not quantities:
        return None
    ncol = min(3, len(quantities))
    nrow = -(-len(quantities) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 3.3 * nrow + 0.8), squeeze=False)
    for ax in axes.flat[len(quantities):]:
        ax.set_visible(False)
    colour = {"within": "tab:green", "diverges": "tab:red"}
    for ax, (q, unit) in zip(axes.flat, quantities):
        mine = [r for r in rows if r["quantity"] == q and r["unit"] == unit]
        x = range(len(mine))
        ax.bar([i - 0.2 for i in x], [r["paper"] if r["paper"] is not None else 0 for r in mine], width=0.38,
               color="0.7", label="paper")
        ax.bar([i + 0.2 for i in x], [r["ours"] if r["ours"] is not None else 0 for r in mine], width=0.38,
               color=[colour.get(r["verdict"], "0.35") for r in mine], label="ours")
        for i, r in zip(x, mine):
            if r["paper"] is None:
                ax.annotate("no paper value", (i - 0.2, 0), fontsize=6, rotation=90, ha="center", va="bottom")
            if r["ours"] is None:
                ax.annotate("not computed", (i + 0.2, 0), fontsize=6, rotation=90, ha="center", va="bottom")
        ax.set_xticks(list(x))
        ax.set_xticklabels([r["case"] for r in mine], rotation=30, ha="right", fontsize=6)
        ax.set_title(f"{q} [{unit}]" if unit else q, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    axes.flat[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, 1.0))
    fig.suptitle(f"{paper.title}: the paper's values (grey) and ours (green within the tolerance, "
                 "red diverging)", fontsize=10)
    return save(fig, Path(out) / "table.png")


def table_rows(paper: Paper, done: list) -> list[dict]:
    """One row per cell of every case run: paper value, ours, verdict and the note's number."""
    number = {key: i + 1 for i, key in enumerate(paper.notes)}
    rows = []
    for case, res in done:
        for c in case.cells:
            if c.note is not None and c.note not in number:
                raise ConfigError(f"paper {paper.key}: cell {c.quantity!r} of case {case.name!r} "
                                  f"names note {c.note!r}, which the paper does not have")
            v = res.get(c.metric) if res.get("status") == "ok" else None
            ours = None if v is None else v * c.scale
            verdict_ = verdict(c, ours)
            tol = TOLERANCES.get(c.tol)
            rows.append({
                "quantity": c.quantity, "case": case.name, "unit": c.unit, "paper": c.paper,
                "source": "" if c.paper is None else ("experiment" if c.experiment else "simulation"),
                "ours": ours, "verdict": verdict_,
                "compare": tol.compare(ours, c.paper) if tol and c.paper is not None and ours is not None else "",
                "note": number.get(c.note)})
    return rows


def unexplained(rows: list[dict]) -> list[dict]:
    """The rows that diverge from the paper with no note to say why."""
    return [r for r in rows if r["verdict"] == "diverges" and not r["note"]]


def _write(out: Path, paper: Paper, rows: list[dict], figures: Figures) -> None:
    with open(out / "table.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["quantity", "case", "unit", "paper", "source", "ours", "verdict", "note"])
        for r in rows:
            w.writerow([r["quantity"], r["case"], r["unit"], _fmt(r["paper"]), r["source"],
                        _fmt(r["ours"]), r["verdict"], r["note"] or ""])
    count = {v: sum(r["verdict"] == v for r in rows) for v in ("within", "diverges", "n/a")}
    bare = len(unexplained(rows))
    lines = [f"# {paper.title}", "",
             f"Verdicts: {count['within']} within the paper's value, {count['diverges']} diverge"
             + (f" ({bare} without a note)" if bare else " (each with a note that says why)")
             + f", {count['n/a']} n/a (the paper gives no number).", "",
             "Tolerances (ours against the paper's; a value from an experiment is judged the same "
             "way, and marked): " + "; ".join(t.describe() for t in TOLERANCES.values()) + ". "
             "'ours vs paper' is ours/paper for a relative tolerance, ours - paper for an "
             "absolute one.", "",
             "| quantity | case | unit | paper | ours | ours vs paper | verdict | note |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        paper_cell = _fmt(r["paper"]) + (" (experiment)" if r["source"] == "experiment" else "")
        lines.append(f"| {r['quantity']} | {r['case']} | {r['unit']} | {paper_cell} | "
                     f"{_fmt(r['ours'])} | {r['compare']} | {r['verdict']} | "
                     f"{'' if r['note'] is None else r['note']} |")
    lines += ["", "## Notes", ""]
    lines += [f"{i + 1}. {render(note, figures)}" for i, note in enumerate(paper.notes.values())]
    (out / "table.md").write_text("\n".join(lines) + "\n")


def render(note: Note, figures: Figures) -> str:
    return note(figures) if callable(note) else note


def print_table(rows: list[dict], stream=None) -> None:
    stream = stream or sys.stdout
    w = max(len(r["quantity"]) for r in rows)
    wc = max(len(r["case"]) for r in rows)
    print(f"{'quantity':{w}s}  {'case':{wc}s}  {'unit':4s}  {'paper':>8s}  {'ours':>8s}  verdict",
          file=stream)
    for r in rows:
        print(f"{r['quantity']:{w}s}  {r['case']:{wc}s}  {r['unit']:4s}  {_fmt(r['paper']):>8s}  "
              f"{_fmt(r['ours']):>8s}  {r['verdict']}", file=stream)
