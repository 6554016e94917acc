"""Benchmark: paper 000's Fig. 6 scenario (switched DMPC + speed PI, 80 kHz, 0.3 s) through
our master against a direct Python loop over the same cores, measured in one run.

(a) direct loop: Pmsm stepped at 12.5 us, SwitchedDmpc every 12.5 us with its one-sample
    delay (its gates act from the next sample), SpeedPi every 1 ms, the same events;
(b) ``cosim run pmsm-speed-reversal`` as shipped (recording at 50 us, figures, no plots).
Prints wall s per simulated s, and (b)/(a). Run: ``python bench/bench_pmsm.py [--reps 3]``.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from controllers.pmsm_mpc import SwitchedDmpc  # noqa: E402
from controllers.speed_pi import SpeedPi  # noqa: E402
from cosim import experiment  # noqa: E402
from plants.pmsm import Pmsm  # noqa: E402

TS, TS_SPEED, STOP = 12.5e-6, 1e-3, 0.3
W = 125.66370614359172


def direct() -> float:
    plant, ctrl, pi = Pmsm(), SwitchedDmpc(), SpeedPi(Kp=3.0, Ki=225.0, omega_ref=W)
    gates, te_ref, TL = (0, 0, 0), 0.0, 10.0
    per = round(TS_SPEED / TS)
    t0 = time.perf_counter()
    for k in range(round(STOP / TS)):
        t = k * TS
        if k == round(0.12 / TS):
            pi.omega_ref = -W
        if k == round(0.22 / TS):
            TL = -15.0
        if k % per == 0:
            te_ref = pi.step(plant.omega_m, t)
        new = ctrl.step(plant.phase_currents(), plant.theta_e, plant.omega_m, te_ref, t,
                        omega_ref=pi.omega_ref)
        plant.step(gates, TL, TS)
        gates = new  # one sample of computation delay
    return time.perf_counter() - t0


def master(out) -> float:
    return experiment.run(experiment.load("pmsm-speed-reversal"), out, plots=False)["wall_s"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args(argv)
    a, b = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.reps):
            a.append(direct() / STOP)
            b.append(master(Path(tmp) / f"r{r}") / STOP)
    ma, mb = statistics.median(a), statistics.median(b)
    print(f"pmsm-speed-reversal (Fig. 6), {STOP:g} s simulated, median of {args.reps}")
    print(f"(a) direct loop over the cores   {ma:7.3f} wall s per simulated s")
    print(f"(b) our master                   {mb:7.3f} wall s per simulated s")
    print(f"(b)/(a) = {mb / ma:.2f}")


if __name__ == "__main__":
    main()
