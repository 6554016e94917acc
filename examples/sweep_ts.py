"""A sweep of the sample time and a plot of a figure against it (paper 002, Table II).

    python examples/sweep_ts.py [--out FILE.png] [--stop SECONDS] [--ts 100us,300us,...]

A script that sweeps needs the ``if __name__ == "__main__":`` guard: Dask's local workers
are new processes that import it.
"""
import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import cosim  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="runs/example-sweep.png")
    ap.add_argument("--stop", type=float, default=0.2)
    ap.add_argument("--ts", default="100us,300us,500us,700us")
    args = ap.parse_args()

    table = cosim.sweep("vsi-rl-fcs", grid={"Ts": args.ts.split(",")}, stop_time=args.stop)
    table["Ts_us"] = [cosim.load("vsi-rl-fcs", Ts=t).variables["Ts"] * 1e6 for t in args.ts.split(",")]
    print(table[["Ts_us", "status", "thd_h50_pct", "fsw_device_hz"]].to_string(index=False))

    fig, ax = plt.subplots(figsize=(5, 3.5), layout="constrained")
    ax.plot(table["Ts_us"], table["thd_h50_pct"], "o-")
    ax.set(xlabel="Ts [us]", ylabel="THD of i_a, 50 harmonics [%]", title="classical FCS-MPC: THD against Ts")
    fig.savefig(args.out, dpi=120)
    print(args.out)


if __name__ == "__main__":   # Dask starts its workers as new processes that import this file
    main()
