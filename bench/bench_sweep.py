"""Benchmark: paper 002's sweep (every case of ``cosim reproduce 002``: both controllers
x 4 sample times and the variants, 13 points, 0.2 s each) on the sweep engine with 1 and
with 2 local Dask workers, measured in one run.

Each configuration runs into a fresh folder (nothing skipped): per-point plots off (as
``cosim sweep`` by default) and on (as ``cosim reproduce``), each on a new cluster ("cold":
a lone ``cosim sweep``), and plots off on a cluster kept from an earlier sweep ("warm":
the later stages inside ``sweeps.shared_cluster()``, as ``cosim reproduce`` runs its
follow-ups, or repeated ``cosim.sweep`` calls). Prints wall times, the speed-ups, and the
points' own wall times (their sum over the wall time of a run is the parallel efficiency
bound). Run: ``python bench/bench_sweep.py [--reps 2]``.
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


def once(workers: int, plots: bool, out: Path, stop=None, keep=False) -> tuple[float, float]:
    """One sweep: on the kept cluster of this worker count (``keep``, inside
    ``shared_cluster()``), else on a new one."""
    shared, sweep._SHARED = sweep._SHARED, (sweep._SHARED if keep else None)
    try:
        t0 = time.perf_counter()
        rows = sweep.run_points(points(stop), out, workers=workers, plots=plots, progress=False, sweep_plot=False)
        wall = time.perf_counter() - t0
    finally:
        sweep._SHARED = shared
    assert all(r["status"] == "ok" for r in rows)
    return wall, sum(r["wall_s"] for r in rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--stop", type=float, help="simulated seconds per point (default: the paper's 0.2 s)")
    args = ap.parse_args(argv)
    res = {}
    n = len(points())
    with tempfile.TemporaryDirectory() as tmp, sweep.shared_cluster():
        for workers in (1, 2):   # start the kept clusters (not measured)
            once(workers, False, Path(tmp) / f"warm-up-{workers}", args.stop, keep=True)
        for r in range(args.reps):
            for mode, plots in (("cold", False), ("cold", True), ("warm", False)):
                for workers in (1, 2):
                    res.setdefault((mode, plots, workers), []).append(
                        once(workers, plots, Path(tmp) / f"{mode}-{plots}-{workers}-{r}", args.stop,
                             keep=mode == "warm"))
    print(f"{n}-point paper-002 sweep, {args.stop or 0.2:g} s simulated per point, median of {args.reps}")
    print(f"{'cluster':7s} {'plots':6s} {'workers':>7s} {'wall s':>8s} {'sum of points s':>16s}")
    med = {}
    for (mode, plots, workers), v in res.items():
        med[(mode, plots, workers)] = statistics.median(x[0] for x in v)
        print(f"{mode:7s} {str(plots):6s} {workers:7d} {med[(mode, plots, workers)]:8.2f} "
              f"{statistics.median(x[1] for x in v):16.2f}")
    for mode, plots in (("cold", False), ("cold", True), ("warm", False)):
        print(f"speed-up 2 vs 1 worker, {mode} cluster, plots {plots}: "
              f"{med[(mode, plots, 1)] / med[(mode, plots, 2)]:.2f}x")


if __name__ == "__main__":
    main()
