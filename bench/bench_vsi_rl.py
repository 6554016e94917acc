"""Benchmark: paper 002's default scenario (classical FCS-MPC, Ts = 100 us, plant at 25 us).

Measured side by side in one run, interleaved over repetitions (the machines are noisy:
only the ratios and the medians mean much):

(a) a direct Python loop over the same cores (no FMI, no recording): the cost of the
    physics and the algorithm alone;
(b) our master (``cosim.run``), recording every output at every plant step to CSV;
(c) a minimal hand-written fmpy loop over the same FMUs and steps (no recording, no
    events): the floor for any Python master over these FMUs.

Prints wall seconds per simulated second and the real-time factor (simulated / wall).
Run: ``python bench/bench_vsi_rl.py [--reps 5] [--sim 1.0]``.
"""
from __future__ import annotations

import argparse
import ctypes
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from controllers.fcs_mpc import FcsMpc  # noqa: E402
from cosim import config, run  # noqa: E402
from cosim.master import free_instance  # noqa: E402
from fmus.builder import ensure_built  # noqa: E402
from plants.vsi_rl import VsiRl  # noqa: E402

TS, H = 100e-6, 25e-6


def direct(sim: float) -> float:
    plant, ctrl = VsiRl(), FcsMpc(Ts=TS)
    n, per = round(sim / H), round(TS / H)
    gates = (0, 0, 0)
    t0 = time.perf_counter()
    for k in range(n):
        if k % per == 0:
            gates = ctrl.step((plant.ia, plant.ib, plant.ic), k * H)
        plant.step(gates, H)
    return time.perf_counter() - t0


def master(sim: float, out: Path) -> float:
    cfg = config.load("vsi-rl-fcs", [f"stop_time={sim}"])
    info = run.run(cfg, out, plots=False)
    return info["wall_s"]


def fmpy_loop(sim: float) -> float:
    fmus = {}
    for name in ("vsi_rl", "fcs_mpc"):
        path = ensure_built(name)[0]
        md = read_model_description(path)
        f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        fmus[name] = (f, {v.name: v.valueReference for v in md.modelVariables})
    t0 = time.perf_counter()
    for f, _ in fmus.values():
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
    (p, pv), (c, cv) = fmus["vsi_rl"], fmus["fcs_mpc"]
    u = lambda *names, vr=None: (ctypes.c_uint * len(names))(*[vr[n] for n in names])
    p_i, c_i = u("ia", "ib", "ic", vr=pv), u("ia", "ib", "ic", vr=cv)
    p_s, c_s = u("Sa", "Sb", "Sc", vr=pv), u("Sa", "Sb", "Sc", vr=cv)
    cur, gates = (ctypes.c_double * 3)(), (ctypes.c_int * 3)()
    pf, cf = p._functions, c._functions
    n, per = round(sim / H), round(TS / H)
    for k in range(n):
        t = k * H
        if k % per == 0:
            pf["fmi2GetReal"](p.component, p_i, 3, cur)
            cf["fmi2SetReal"](c.component, c_i, 3, cur)
            cf["fmi2DoStep"](c.component, t, TS, 1)
            cf["fmi2GetInteger"](c.component, c_s, 3, gates)
            pf["fmi2SetInteger"](p.component, p_s, 3, gates)
        pf["fmi2DoStep"](p.component, t, H, 1)
    wall = time.perf_counter() - t0
    for f, _ in fmus.values():
        f.terminate()
        free_instance(f)
    return wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--sim", type=float, default=1.0, help="simulated seconds per run")
    args = ap.parse_args(argv)
    ensure_built("vsi_rl")
    ensure_built("fcs_mpc")
    times = {"a direct cores": [], "b our master": [], "c minimal fmpy loop": []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.reps):
            times["a direct cores"].append(direct(args.sim))
            times["b our master"].append(master(args.sim, Path(tmp) / f"r{r}"))
            times["c minimal fmpy loop"].append(fmpy_loop(args.sim))
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"vsi-rl-fcs, Ts = 100 us, plant 25 us, {args.sim:g} s simulated, median of {args.reps}")
    print(f"{'':22s} {'wall s / sim s':>15s} {'real-time factor':>17s} {'vs (c)':>8s}")
    for k, v in med.items():
        per = v / args.sim
        print(f"{k:22s} {per:15.3f} {1 / per:17.2f} {v / med['c minimal fmpy loop']:8.2f}")
    print(f"(b) spread over repetitions: {min(times['b our master']) / args.sim:.3f}.."
          f"{max(times['b our master']) / args.sim:.3f} wall s per sim s")


if __name__ == "__main__":
    main()
