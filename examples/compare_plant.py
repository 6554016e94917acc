"""Validate our controller against a plant FMU made elsewhere: `cosim.compare` runs the
scenario with our plant and with theirs (mapped by name), the controller unchanged.

    python examples/compare_plant.py [--out DIR] [--stop SECONDS]

The stand-in for "their" plant is our own plant built as an FMI 3.0 FMU, so the two runs
must agree to round-off: replace PLANT and the map for a real one.
"""
import argparse
from pathlib import Path

import cosim

ap = argparse.ArgumentParser()
ap.add_argument("--out", default="runs/example-compare")
ap.add_argument("--stop", type=float, default=0.1)
args = ap.parse_args()

out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)
plant = [p for p in cosim.build(["vsi_rl"], out / "fmus", fmi=(3,))][0]     # their plant FMU
mapping = out / "map.toml"
mapping.write_text('instance = "plant"\n[variables]\n'            # our name = their name
                   + "".join(f'{v} = "{v}"\n' for v in ("Sa", "Sb", "Sc", "ia", "ib", "ic", "Vdc", "R", "L")))
report = cosim.compare("vsi-rl-fcs", plant=str(plant), map_file=str(mapping), out=out / "cmp", stop_time=args.stop)
for d in report["differences"]:
    print(f"{d['ours']:12s} {d['theirs']:12s} max |diff| {d['max_abs']:.3g}")
print(f"verdict: {report['verdict']}", *report["why"])   # no [criteria] in the map: figures within 5 %
print(out / "cmp" / "compare.md")
