"""Dead time against the two controllers of paper 002: one table (issue 21).

    python examples/dead_time.py [--out runs/dead-time] [--stop 0.2] [--ts 100us,300us]
                                 [--dead 0,1us,2us,4us]

Classical FCS-MPC (``vsi-rl-fcs``: it picks its switching instants) and fixed-frequency
FCS-MPC with PWM (``vsi-rl-ff``), each at every sample time and dead time, as sweeps on
the sweep engine. The table (``dead_time.csv`` and ``dead_time.md`` in ``--out``) gives per
run the THD of i_a, its 5th and 7th harmonic amplitudes, the fundamental current error, the
device switching frequency, and the fundamental of what the dead time took from the phase
voltage (``dead_an1_V``, from the plant's integral ``plant.dead_an``) beside the textbook
estimates: the mean loss ``t_dead f_sw Vdc`` and its fundamental, a square wave's ``4/pi``
of it. Vdc is the scenarios' 520 V.

A script that sweeps needs the ``if __name__ == "__main__":`` guard: Dask's local workers
are new processes that import it.
"""
import argparse
import math
from pathlib import Path

import cosim
from cosim.sweeps import shared_cluster

VDC = 520.0
COLUMNS = ["controller", "Ts_us", "t_dead_us", "thd_h50_pct", "ia_h5_A", "ia_h7_A", "i1_err_pct",
           "fsw_device_hz", "dead_an1_V", "est_mean_V", "est_fund_V"]


def table(out: Path, stop: float, ts: list[str], dead: list[str]):
    rows = []
    for name, scenario in (("classical", "vsi-rl-fcs"), ("fixed frequency", "vsi-rl-ff")):
        sweep = cosim.sweep(scenario, grid={"Ts": ts, "t_dead": dead}, stop_time=stop,
                            out=out / scenario)
        for _, r in sweep.iterrows():
            cfg = cosim.load(scenario, Ts=r["Ts"], t_dead=r["t_dead"])
            t_dead = cfg.variables["t_dead"]
            est = t_dead * r["fsw_device_hz"] * VDC
            rows.append({"controller": name, "Ts_us": round(cfg.variables["Ts"] * 1e6, 3),
                         "t_dead_us": round(t_dead * 1e6, 3),
                         **{k: r[k] for k in COLUMNS[3:9]},
                         "est_mean_V": est, "est_fund_V": 4 / math.pi * est})
    return rows


def write(out: Path, rows: list[dict]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "dead_time.csv", "w") as f:
        f.write(",".join(COLUMNS) + "\n")
        for r in rows:
            f.write(",".join(str(r[c]) for c in COLUMNS) + "\n")
    fmt = lambda v: v if isinstance(v, str) else f"{v:.4g}"  # noqa: E731
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(fmt(r[c]) for c in COLUMNS) + " |" for r in rows]
    (out / "dead_time.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(out / "dead_time.md")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="runs/dead-time")
    ap.add_argument("--stop", type=float, default=0.2)
    ap.add_argument("--ts", default="100us,300us")
    ap.add_argument("--dead", default="0,1us,2us,4us")
    args = ap.parse_args()
    out = Path(args.out)
    with shared_cluster():   # one Dask cluster for both sweeps
        rows = table(out, args.stop, args.ts.split(","), args.dead.split(","))
    write(out, rows)


if __name__ == "__main__":   # Dask starts its workers as new processes that import this file
    main()
