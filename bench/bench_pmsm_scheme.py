"""Benchmark: what the PMSM plant's internal RK4 step costs and how accurate it is.

The plant of paper 000 (:class:`plants.pmsm.Pmsm`, Table I machine) stepped at the
scenario's 12.5 us with RK4 substeps of at most ``h_int``, against an independent
DOP853 integration (scipy, rtol 1e-12, atol 1e-12: stator flux linkage in the stationary
frame as state, as in tests/plants/test_pmsm.py), over the same random gate sequence and a
load torque, with the speed free and moving (from 100 rad/s, the Fig. 6 speed range).

For each ``h_int``: wall time per 12.5 us step (median of interleaved repetitions) and the
largest current and speed errors against DOP853 over the run. Run:
``python bench/bench_pmsm_scheme.py [--ms 20] [--reps 5]``.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from plants.pmsm import Pmsm  # noqa: E402
from plants.switching import TWO_LEVEL_STATES  # noqa: E402

H = 12.5e-6
TL, W0, TH0 = 10.0, 100.0, 0.3
H_INTS = (1e-6, 2.5e-6, 6.25e-6, 12.5e-6)


def reference(m: Pmsm, gates) -> np.ndarray:
    """Rows (i_d, i_q, omega_m) after each step, by DOP853 on the flux-linkage model."""
    Rs, Ld, Lq, psi, p, J, B, Vdc = m.Rs, m.Ld, m.Lq, m.psi_pm, m.p, m.J, m.B, m.Vdc

    def currents(pa, pb, th):
        c, s = math.cos(th), math.sin(th)
        i_d = (c * pa + s * pb - psi) / Ld
        i_q = (-s * pa + c * pb) / Lq
        return i_d, i_q, c * i_d - s * i_q, s * i_d + c * i_q

    def rhs(t, y, va, vb):
        pa, pb, w, th = y
        _, _, ia, ib = currents(pa, pb, th)
        return [va - Rs * ia, vb - Rs * ib, (1.5 * p * (pa * ib - pb * ia) - TL - B * w) / J, p * w]

    y = np.array([psi * math.cos(TH0), psi * math.sin(TH0), W0, TH0])
    rows = []
    for sa, sb, sc in gates:
        vn = Vdc * (sa + sb + sc) / 3.0
        van, vbn, vcn = Vdc * sa - vn, Vdc * sb - vn, Vdc * sc - vn
        va, vb = (2 * van - vbn - vcn) / 3.0, (vbn - vcn) / math.sqrt(3.0)
        y = solve_ivp(rhs, (0.0, H), y, args=(va, vb), method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
        i_d, i_q, _, _ = currents(y[0], y[1], y[3])
        rows.append((i_d, i_q, y[2]))
    return np.array(rows)


def run(h_int: float, gates) -> tuple[float, np.ndarray]:
    m = Pmsm(omega_m0=W0, theta_e0=TH0, h_int=h_int)
    rows = []
    t0 = time.perf_counter()
    for g in gates:
        m.step(g, TL, H)
        rows.append((m.id, m.iq, m.omega_m))
    return time.perf_counter() - t0, np.array(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ms", type=float, default=20.0, help="simulated milliseconds")
    ap.add_argument("--reps", type=int, default=5)
    args = ap.parse_args(argv)
    n = round(args.ms * 1e-3 / H)
    rng = np.random.default_rng(5)
    gates = [TWO_LEVEL_STATES[j] for j in rng.integers(0, 8, n)]
    ref = reference(Pmsm(omega_m0=W0, theta_e0=TH0), gates)
    times = {h: [] for h in H_INTS}
    got = {}
    for _ in range(args.reps):
        for h in H_INTS:
            wall, got[h] = run(h, gates)
            times[h].append(wall / n)
    i_scale = np.max(np.abs(ref[:, :2]))
    print(f"Pmsm, {args.ms:g} ms at 12.5 us steps, random gates, TL = {TL} N m, speed "
          f"{W0:g} -> {ref[-1, 2]:.1f} rad/s, |i_dq| up to {i_scale:.1f} A; median of {args.reps}")
    print(f"{'h_int us':>9s} {'substeps':>8s} {'us/step':>8s} {'x vs 1 us':>9s} {'max |di| A':>11s} "
          f"{'max |dw| rad/s':>14s}")
    base = statistics.median(times[H_INTS[0]])
    for h in H_INTS:
        t = statistics.median(times[h])
        di = np.max(np.abs(got[h][:, :2] - ref[:, :2]))
        dw = np.max(np.abs(got[h][:, 2] - ref[:, 2]))
        print(f"{h * 1e6:9.2f} {math.ceil(H / h * (1 - 1e-12)):8d} {t * 1e6:8.2f} {t / base:9.3f} "
              f"{di:11.2e} {dw:14.2e}")


if __name__ == "__main__":
    main()
