"""What running the FMUs in a supervised child process costs (cosim.engine.supervise).

For ``vsi-rl-fcs`` (0.2 s simulated by default, the scenario as shipped: every output
recorded at 25 us, plots off), the wall time of ``cosim.experiment.run`` three ways,
interleaved, medians of ``--reps``:

(a) in this process (``isolate=False``: an FMU that crashes takes the process with it);
(b) in a forked child (the default of the ``cosim`` command and of any single-threaded
    process): the fork, the shared call note, the supervisor's polling, the rows passed
    to this process, which writes them;
(c) in a fork of this process's fork server (what a threaded process, a Dask worker of
    our local clusters, gets);
(d) in a new interpreter (what a daemon process, a Dask worker by Dask's default, gets).

Prints the medians and the ratios (b)/(a), (c)/(a) and (d)/(a). Run: ``python bench/bench_isolation.py
[--reps 7] [--stop 0.2]``.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cosim import experiment  # noqa: E402
from cosim.engine import supervise  # noqa: E402


def once(mode: str, stop: float, out: Path) -> float:
    cfg = experiment.load("vsi-rl-fcs", [f"stop_time={stop!r}"])
    experiment.prepare(cfg)
    can_fork, can_server = supervise._can_fork, supervise._can_forkserver
    if mode in "cd":
        supervise._can_fork = lambda: False
    if mode == "d":
        supervise._can_forkserver = lambda: False
    try:
        t0 = time.perf_counter()
        experiment.run(cfg, out, plots=False, isolate=mode != "a")
        return time.perf_counter() - t0
    finally:
        supervise._can_fork, supervise._can_forkserver = can_fork, can_server


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--stop", type=float, default=0.2)
    args = ap.parse_args()
    times = {m: [] for m in "abcd"}
    with tempfile.TemporaryDirectory() as tmp:
        once("a", 0.01, Path(tmp) / "warm")  # FMUs built, caches warm
        once("c", 0.01, Path(tmp) / "warm-server")  # the fork server started
        for _ in range(args.reps):
            for m in "abcd":
                times[m].append(once(m, args.stop, Path(tmp) / m))
    med = {m: statistics.median(v) for m, v in times.items()}
    names = {"a": "in this process", "b": "forked child", "c": "fork server", "d": "new interpreter"}
    print(f"vsi-rl-fcs, {args.stop:g} s simulated, wall s, median of {args.reps} (min-max):")
    for m in "abcd":
        print(f"  ({m}) {names[m]:16s} {med[m]:.3f}  ({min(times[m]):.3f}-{max(times[m]):.3f})")
    print("ratios: " + "   ".join(f"({m})/(a) = {med[m] / med['a']:.3f}" for m in "bcd"))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
    import os
    os._exit(0)  # pythonfmu's exit-time clean-up (see cosim.cli.entry)
