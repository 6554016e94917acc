"""Benchmark: what a dead time costs the two-level plants per step.

Both cores stepped over the same random gate sequence (a new state every ``--hold``
steps), once with ideal switches and once with ``t_dead``, interleaved, the median of the
repetitions: the VSI + RL plant (:class:`plants.vsi_rl.VsiRl`, exact, at 25 us) and the
VSI + PMSM plant (:class:`plants.pmsm.Pmsm`, RK4, speed free, at 12.5 us). Prints wall
time per step and the ratio dead-time / ideal. Run:
``python bench/bench_dead_time.py [--steps 8000] [--hold 4] [--reps 7]``.
"""
from __future__ import annotations

import argparse
import random
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from plants.pmsm import Pmsm  # noqa: E402
from plants.switching import TWO_LEVEL_STATES  # noqa: E402
from plants.vsi_rl import VsiRl  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=8000)
    ap.add_argument("--hold", type=int, default=4, help="steps per gate state")
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--t-dead", type=float, default=2e-6)
    a = ap.parse_args()
    rng = random.Random(3)
    seq = [TWO_LEVEL_STATES[rng.randrange(8)] for _ in range(a.steps // a.hold) for _ in range(a.hold)]
    cases = {
        ("vsi_rl", "ideal"): (lambda: VsiRl(), lambda m, g: m.step(g, 25e-6)),
        ("vsi_rl", "dead"): (lambda: VsiRl(t_dead=a.t_dead), lambda m, g: m.step(g, 25e-6)),
        ("pmsm", "ideal"): (lambda: Pmsm(omega_m0=100.0), lambda m, g: m.step(g, 1.0, 12.5e-6)),
        ("pmsm", "dead"): (lambda: Pmsm(omega_m0=100.0, t_dead=a.t_dead), lambda m, g: m.step(g, 1.0, 12.5e-6)),
    }
    times = {k: [] for k in cases}
    for _ in range(a.reps):
        for k, (make, step) in cases.items():
            m = make()
            t0 = time.perf_counter()
            for g in seq:
                step(m, g)
            times[k].append((time.perf_counter() - t0) / len(seq) * 1e6)
    print(f"{len(seq)} steps, a new gate state every {a.hold}, t_dead = {a.t_dead * 1e6:g} us, "
          f"median of {a.reps} interleaved repetitions")
    print(f"{'plant':8s} {'ideal us/step':>14s} {'dead us/step':>13s} {'dead / ideal':>13s}")
    for plant in ("vsi_rl", "pmsm"):
        i, d = (statistics.median(times[(plant, k)]) for k in ("ideal", "dead"))
        print(f"{plant:8s} {i:14.2f} {d:13.2f} {d / i:13.2f}")


if __name__ == "__main__":
    main()
