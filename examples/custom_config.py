"""Run a custom config (examples/step_and_load.toml: another load and a reference step).

    python examples/custom_config.py [--out DIR] [--stop SECONDS]
"""
import argparse
from pathlib import Path

import cosim

ap = argparse.ArgumentParser()
ap.add_argument("--out", default="runs/example-step")
ap.add_argument("--stop", type=float, default=0.2)
args = ap.parse_args()

config = Path(__file__).with_name("step_and_load.toml")
print(cosim.show(str(config), stop_time=args.stop))
r = cosim.simulate(str(config), args.out, stop_time=args.stop)
after = r.data[r.data.index > 0.1]
print(f"peak |i_a| after the step: {after['plant.ia'].abs().max():.2f} {r.units['plant.ia']}")
print("plots:", ", ".join(p.name for p in Path(args.out).glob("*.png")))
