"""Run a scenario from Python and plot from the DataFrame.

    python examples/run_and_plot.py [--out DIR] [--stop SECONDS]

Paper 002's classical FCS-MPC at Ts = 300 us: the phase-a current against its reference
over the last two periods, and the figures the run computed.
"""
import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import cosim  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--out", default="runs/example-run", help="the run folder")
ap.add_argument("--stop", type=float, default=0.2, help="stop time, s")
args = ap.parse_args()

r = cosim.simulate("vsi-rl-fcs", args.out, Ts="300us", stop_time=args.stop, plots=False)
print(f"THD (50 harmonics) {r.metrics['thd_h50_pct']:.2f} %, switching frequency "
      f"{r.metrics['fsw_device_hz']:.0f} Hz")

last = r.data[r.data.index >= args.stop - 0.04]          # the last two periods of 50 Hz
fig, ax = plt.subplots(figsize=(8, 3.5), layout="constrained")
ax.plot(last.index * 1e3, last["plant.ia"], label="i_a (plant)")
ax.step(last.index * 1e3, last["ctrl.ia_ref"], where="post", label="i_a* (controller)")
ax.set(xlabel="time [ms]", ylabel=f"current [{r.units['plant.ia']}]", title="vsi-rl-fcs, Ts = 300 us")
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1))
out = Path(args.out) / "example_ia.png"
fig.savefig(out, dpi=120)
print(out)
