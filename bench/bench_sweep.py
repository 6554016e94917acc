"""Benchmark: the 8-point paper-002 sweep (both controllers x 4 sample times) on the sweep
engine with 1 and with 2 local Dask workers, measured in one run.

Each configuration runs into a fresh folder (nothing skipped), per-point plots off (as
``cosim sweep`` by default) and on (as ``cosim reproduce``). Prints wall times, the
speed-up, and the points' own wall times (their sum over the wall time of a run is the
parallel efficiency bound). Run: ``python bench/bench_sweep.py [--reps 2]``.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cosim import sweeps as sweep  # noqa: E402
from cosim.papers import reproduce


def points(stop=None):
    paper = reproduce.PAPERS["002"]()
    extra = [f"stop_time={stop!r}"] if stop else []
    return [sweep.Point(i, c.scenario, c.sets + extra, {"case": c.name}) for i, c in enumerate(paper.cases)]


def once(workers: int, plots: bool, out: Path, stop=None) -> tuple[float, float]:
    t0 = time.perf_counter()
    rows = sweep.run_points(points(stop), out, workers=workers, plots=plots, progress=False, sweep_plot=False)
    wall = time.perf_counter() - t0
    assert all(r["status"] == "ok" for r in rows)
    return wall, sum(r["wall_s"] for r in rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--stop", type=float, help="simulated seconds per point (default: the paper's 0.2 s)")
    args = ap.parse_args(argv)
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.reps):
            for plots in (False, True):
                for workers in (1, 2):
                    res.setdefault((plots, workers), []).append(
                        once(workers, plots, Path(tmp) / f"{plots}-{workers}-{r}", args.stop))
    print(f"8-point paper-002 sweep, {args.stop or 0.2:g} s simulated per point, median of {args.reps}")
    print(f"{'plots':6s} {'workers':>7s} {'wall s':>8s} {'sum of points s':>16s}")
    med = {}
    for (plots, workers), v in res.items():
        med[(plots, workers)] = statistics.median(x[0] for x in v)
        print(f"{str(plots):6s} {workers:7d} {med[(plots, workers)]:8.2f} "
              f"{statistics.median(x[1] for x in v):16.2f}")
    for plots in (False, True):
        print(f"speed-up 2 vs 1 worker, plots {plots}: {med[(plots, 1)] / med[(plots, 2)]:.2f}x")


if __name__ == "__main__":
    main()
