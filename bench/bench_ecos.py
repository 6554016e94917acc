"""Benchmark: our master against Ecos (ecospy 0.7.2, a C++ engine) on the same FMUs and steps,
measured side by side in one run.

System: ``vsi-rl-fcs-delay`` exported as SSP (plant at 25 us, FCS-MPC at 100 us, Ecos's
per-model step hints from the archive, base step 25 us). Both run without recording every
output (ours: ``record_step = 1 ms``; Ecos: no CSV writer). Ecos publishes a decimated
FMU's outputs one base step early (tests/cosim/interop/test_ecos.py), so the trajectories
differ; the FMU calls, the steps and the work per step are the same.

Wall times, median of ``--reps`` interleaved repetitions:

- ours, loop: the master's run loop (``loop_wall_s``);
- Ecos, step_until: ``EcosSimulation.step_until`` alone on the SSP archive, in a Python
  process of its own (ecospy loads libecosc.so at import, which needs libtbb.so.12 on
  LD_LIBRARY_PATH);
- Ecos API, step_until: the same system built with ecospy's structure API
  (``EcosSimulationStructure.add_model(name, path, step_size_hint)``, typed connections,
  the start values as a parameter set), the same FMU files.

Run: ``python bench/bench_ecos.py [--reps 3] [--sim 1.0]``.
"""
from __future__ import annotations

import argparse
import importlib.metadata
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cosim import experiment  # noqa: E402

# the timed part, the same for both: init, step_until alone timed, terminate
_TIMED = """
with {make} as sim:
    sim.init(parameter_set="default")
    t0 = time.perf_counter()
    sim.step_until(stop)
    wall = time.perf_counter() - t0
    sim.terminate()
print("WALL " + json.dumps(wall))
"""
ECOS = """
import json, sys, time
from ecospy import EcosSimulation
ssp, stop = sys.argv[1], float(sys.argv[2])
""" + _TIMED.format(make="EcosSimulation(ssp_path=ssp, step_size=25e-6)")

# the same system built with ecospy's structure API: each FMU with its step as a hint
ECOS_API = """
import json, sys, time
from ecospy import EcosSimulation, EcosSimulationStructure
spec, stop = json.loads(sys.argv[1]), float(sys.argv[2])
ss = EcosSimulationStructure()
for name, path, step in spec["models"]:
    ss.add_model(name, path, step)
for kind, src, dst in spec["connections"]:
    getattr(ss, f"make_{kind}_connection")(src, dst)
ss.add_parameter_set("default", spec["start"])
""" + _TIMED.format(make='EcosSimulation(structure=ss, step_size=spec["base"])')


def structure(cfg) -> dict:
    """vsi-rl-fcs-delay for ECOS_API: models with their steps, typed connections, start
    values as one parameter set."""
    from cosim.engine.fmi import read_fmu, variable_map

    models, start, types = [], {}, {}
    for spec in cfg.fmus:
        models.append((spec.name, str(spec.path), cfg.t(spec.step)))
        vmap = variable_map(read_fmu(spec.path))
        types[spec.name] = {n: v.type for n, v in vmap.items()}
        for k, v in spec.start.items():
            start[f"{spec.name}::{k}"] = v
    kinds = {"Real": "real", "Integer": "int", "Boolean": "bool"}
    conns = [(kinds[types[c.src[0]][c.src[1]]], "::".join(c.src), "::".join(c.dst)) for c in cfg.connections]
    return {"models": models, "connections": conns, "start": start,
            "base": min(cfg.t(f.step) for f in cfg.fmus)}


def ours(sim: float, out: Path) -> float:
    cfg = experiment.load("vsi-rl-fcs-delay", [f"stop_time={sim!r}", "record_step=1e-3"])
    return experiment.run(cfg, out, plots=False)["loop_wall_s"]


def ecos(arg: str, sim: float, script: str = ECOS) -> float:
    env = {"PATH": "/usr/bin:/bin", "LD_LIBRARY_PATH": str(Path(sys.prefix) / "lib")}
    r = subprocess.run([sys.executable, "-c", script, arg, repr(sim)], capture_output=True, text=True,
                       env=env, timeout=600)
    if r.returncode:
        raise RuntimeError(f"ecospy run failed ({r.returncode}): {r.stderr[-1000:]}")
    return json.loads(next(line for line in r.stdout.splitlines() if line.startswith("WALL "))[5:])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--sim", type=float, default=1.0, help="simulated s")
    args = ap.parse_args(argv)
    times = {"ours, loop": [], "Ecos, step_until": [], "Ecos API, step_until": []}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cfg = experiment.load("vsi-rl-fcs-delay", [f"stop_time={args.sim!r}"])
        archive = experiment.export_ssp(cfg, tmp / "system.ssp")
        experiment.prepare(cfg)   # built-in FMU names resolved to built files
        api = json.dumps(structure(cfg))
        for rep in range(args.reps):
            times["ours, loop"].append(ours(args.sim, tmp / f"ours-{rep}"))
            times["Ecos, step_until"].append(ecos(str(archive), args.sim))
            times["Ecos API, step_until"].append(ecos(api, args.sim, ECOS_API))
    print(f"vsi-rl-fcs-delay, {args.sim:g} s simulated, median of {args.reps} "
          f"(ecospy {importlib.metadata.version('ecospy')})")
    for k, v in times.items():
        print(f"  {k:18s} {statistics.median(v):7.3f} s  (spread {min(v):.3f}..{max(v):.3f})")
    m = {k: statistics.median(v) for k, v in times.items()}
    print(f"ratio Ecos / ours = {m['Ecos, step_until'] / m['ours, loop']:.2f} (the SSP archive), "
          f"{m['Ecos API, step_until'] / m['ours, loop']:.2f} (the structure API, step hints per model)")


if __name__ == "__main__":
    main()
