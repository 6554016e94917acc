"""Benchmark: cost of one step of paper 003's multistep sequential MPC (both sides), in
steady state at 1125 rpm and 20 N m, for N_h = 1..5 and N_k = N_l = 1, 5, 10.

A direct loop over the cores (``plants.npc_b2b`` + ``controllers.npc_mpc``, no FMI), with
the one-sample delay of the ``npc-steady`` scenario. Each configuration starts from the
same steady state: a warm-up of ``--warmup`` s with an N_h = 1 controller (a long horizon
from rest spends most of its time in the start-up transient, where the search explores
far more of the tree), then the controller under test takes over with the warm-up's
applied states and DC-link integrator, and ``--steps`` of its steps are timed. Reported per
step (``--warm``: with the controller's warm start): wall time (``perf_counter``) and CPU time of this process (``process_time``, less
sensitive to other load on the machine), mean and max, and visited nodes (machine + grid),
mean and max. Run: ``python bench/bench_npc_step.py [--steps 400] [--horizons 1,2,3,4,5]``.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from controllers.npc_mpc import SequentialMpc  # noqa: E402
from plants.npc_b2b import NpcBackToBack  # noqa: E402

TS, TORQUE, SPEED = 50e-6, 20.0, 1125.0 * 2 * math.pi / 60


def steady_start(warmup: float, n_k: int):
    plant = NpcBackToBack(h_int=10e-6, omega_m0=SPEED)
    ctrl = SequentialMpc(Ts=TS, N_h=1, N_k=n_k, N_l=n_k)
    applied = ((0, 0, 0), (0, 0, 0))
    k = 0
    for k in range(round(warmup / TS)):
        applied = _sample(plant, ctrl, applied, k)
    return plant, ctrl, applied, k + 1


def _sample(plant, ctrl, applied, k):
    t = k * TS
    meas = plant.outputs()
    meas["Te_ref"] = TORQUE
    new = ctrl.step(meas, t)
    plant.step(applied[0], applied[1], TORQUE, t, TS)   # the states chosen at t act from t + Ts
    return new


def measure(n_h: int, n_k: int, steps: int, warmup: float, warm_start: bool = False) -> dict:
    plant, warm, applied, k0 = steady_start(warmup, n_k)
    ctrl = SequentialMpc(Ts=TS, N_h=n_h, N_k=n_k, N_l=n_k, warm_start=warm_start)
    ctrl.u_app_m, ctrl.u_app_g, ctrl.integ = warm.u_app_m, warm.u_app_g, warm.integ
    ctrl.s_machine, ctrl.s_grid = warm.s_machine, warm.s_grid
    wall, cpu, nodes = [], [], []
    for k in range(k0, k0 + steps):
        t = k * TS
        meas = plant.outputs()
        meas["Te_ref"] = TORQUE
        w0, c0 = time.perf_counter(), time.process_time()
        new = ctrl.step(meas, t)
        w1, c1 = time.perf_counter(), time.process_time()
        plant.step(applied[0], applied[1], TORQUE, t, TS)
        applied = new
        wall.append(w1 - w0)
        cpu.append(c1 - c0)
        nodes.append(ctrl.visited)
    vo = plant.outputs()["V_O"]
    return {"wall_ms": 1e3 * statistics.fmean(wall), "wall_max_ms": 1e3 * max(wall),
            "cpu_ms": 1e3 * statistics.fmean(cpu), "nodes": statistics.fmean(nodes),
            "nodes_max": max(nodes), "vo_end": vo}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=400, help="timed controller steps per point")
    ap.add_argument("--warmup", type=float, default=0.04, help="s of N_h = 1 warm-up")
    ap.add_argument("--horizons", default="1,2,3,4,5")
    ap.add_argument("--nks", default="1,5,10")
    ap.add_argument("--warm", action="store_true", help="the controller's warm start "
                    "(shifted last candidates as the initial radius)")
    args = ap.parse_args(argv)
    print(f"{'N_h':>3} {'N_k':>4} | {'wall ms':>8} {'max':>7} | {'cpu ms':>7} | "
          f"{'nodes':>7} {'max':>6}")
    for n_h in (int(x) for x in args.horizons.split(",")):
        for n_k in (int(x) for x in args.nks.split(",")):
            r = measure(n_h, n_k, args.steps, args.warmup, args.warm)
            print(f"{n_h:3d} {n_k:4d} | {r['wall_ms']:8.3f} {r['wall_max_ms']:7.2f} | "
                  f"{r['cpu_ms']:7.3f} | {r['nodes']:7.1f} {r['nodes_max']:6d}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
