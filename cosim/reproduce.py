"""``cosim reproduce PAPER``: run a paper's cases and put our figures beside the paper's.

Each paper is a list of cases (a scenario and its ``--set`` overrides) and, per case, the
cells of the paper's tables: (quantity, unit, paper value, metric key). The cases run on
the sweep engine (:mod:`cosim.sweep`: Dask, resumable, one folder per case under
``out/points``, their table in ``out/sweep.csv``); then
``table.csv`` (``quantity,case,unit,paper,ours``, one row per cell of the paper's tables,
so a cell reported under two definitions gets two rows) and ``table.md`` (the same with
ours/paper, and the notes that explain the divergences) are written.
"""
from __future__ import annotations

import csv
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

from cosim.errors import ConfigError


@dataclass
class Cell:
    quantity: str
    unit: str
    paper: float | None          # None: the paper gives no value ("-")
    metric: str                  # key in run.json's metrics
    scale: float = 1.0           # ours = metrics[metric] * scale (e.g. Hz -> kHz)


@dataclass
class Case:
    name: str
    scenario: str
    sets: list[str]
    cells: list[Cell]
    weight: float = 1.0          # scheduling: cost relative to the FMU-step estimate (cosim.sweep)


@dataclass
class Paper:
    key: str
    title: str
    cases: list[Case]
    notes: list[str] = field(default_factory=list)
    plot: object = None          # plot(out, rows) -> [paths], drawn beside table.md
    # followup(run, done) -> [(Case, result)]: cases that need the first results (a tuning);
    # run(cases, subfolder) runs cases on the same engine, done is [(Case, result)]
    followup: object = None


def _paper_002() -> Paper:
    # 002, Table II (THD(i_a) %, THD(v_an) %, e_s A) and Table III (switching frequency)
    table2 = {
        "classical": {100: (8.07, 140.91, 0.75), 300: (22.18, 144.42, 2.1),
                      500: (43.89, 166.15, 3.67), 700: (289.25, 285.60, 52.91)},
        "fixed frequency": {100: (1.99, 151.03, 0.3), 300: (5.72, 154.57, 0.9),
                            500: (9.10, 157.87, 1.5), 700: (11.63, 167.26, 2.3)},
    }
    table3 = {"classical": {100: 2.66, 300: 1.33, 500: 0.666, 700: None},
              "fixed frequency": {100: 10.0, 300: 3.33, 500: 2.0, 700: 1.42}}
    scenario = {"classical": "vsi-rl-fcs", "fixed frequency": "vsi-rl-ff"}
    cases = []
    for ctrl, rows in table2.items():
        for ts_us, (thd_i, thd_v, es) in rows.items():
            fsw = table3[ctrl][ts_us]
            cells = [
                Cell("THD(i_a), harmonics 2..50", "%", thd_i, "thd_h50_pct"),
                Cell("THD(i_a), full band", "%", thd_i, "thd_full_pct"),
                Cell("THD(v_an), harmonics 2..50", "%", thd_v, "thd_h50_v_pct"),
                Cell("THD(v_an), full band", "%", thd_v, "thd_full_v_pct"),
                Cell("e_s", "A", es, "es_rms_A"),
                Cell("f_sw, turn-ons per switch", "kHz", fsw, "fsw_device_hz", 1e-3),
                Cell("f_sw, commutations per switch", "kHz", fsw, "commutations_device_hz", 1e-3),
            ]
            cases.append(Case(f"{ctrl}, Ts = {ts_us} us", scenario[ctrl], [f"Ts={ts_us}e-6"], cells))
    notes = [
        "Set-up: Vdc = 520 V, R = 10 ohm, L = 10 mH, 10 A peak at 50 Hz, no computation delay "
        "(as the paper); plant, PWM and recording on a 25 us grid, PWM edges landed on exactly; "
        "figures over the last 5 of 10 periods (0.1-0.2 s). e_s is against the continuous "
        "reference sine.",
        "THD: the paper does not say over which band. We give harmonics 2..50 and the full band "
        "up to the recording's Nyquist (20 kHz); the same paper value stands beside both.",
        "f_sw: the paper does not define it either. Its fixed-frequency values are 1/Ts: one "
        "turn-on per switch per period. Its classical 100 us value (2.66 kHz) is close to our "
        "commutations (every on and off) per switch, not to our turn-ons: the paper seems to "
        "count the two controllers differently. Both definitions are given. Its classical "
        "300 and 500 us values are exactly 2.66/2 and 2.66/4 kHz; our commutations per switch "
        "there are 0.83 and 0.37 kHz.",
        "Classical at 700 us: the Euler model (eq. 11) predicts a jump of Ts/L * 2/3 Vdc = 24 A "
        "per sample for any active vector against a 10 A reference, so from rest every active "
        "vector costs more than a zero vector: the controller never leaves V0, the current stays "
        "at zero, e_s is the reference RMS (7.07 A) and THD is undefined. The paper's e_s of "
        "52.91 A exceeds what this load can carry at all (|i| <= 2 Vdc / 3R = 34.7 A).",
        "THD(v_an): the load phase voltage of a two-level inverter is a multilevel pulse train "
        "whose distortion sits around the switching frequency and its multiples, so its THD is "
        "mostly a matter of the band. Classical: the paper's 141-166 % lie between our 2..50 and "
        "full-band (20 kHz) values. Fixed frequency: our full band to 20 kHz gives 124-141 %, "
        "below the paper's 151-167 %; with a 5 us grid (100 kHz band) the 100 us case gives "
        "179 % (cosim run vsi-rl-ff --set plant_step=5e-6): the paper's band is not stated.",
        "Fixed frequency: our fundamental current exceeds the reference by 4 % at 100 us and by "
        "27 % at 700 us (i1_err_pct in each run.json): eq. 13-14 weigh the vectors by the inverse "
        "of their cost, not by the volt-seconds the reference needs, which leaves a steady-state "
        "error that grows with Ts, as the paper itself observes for 300 us and above. Part of "
        "it is the Euler prediction (eq. 11): 1 - R Ts/L = 0.3 at 700 us against exp(-R Ts/L) = "
        "0.50; with the exact discretisation the same controller gives e_s = 0.34/0.95/1.36/"
        "1.94 A (a core-level check, not a scenario).",
    ]
    return Paper("002", "Rojas et al., predictive control techniques in a VSI (paper 002), Tables II-III",
                 cases, notes)


def _paper_000() -> Paper:
    step = "pmsm-torque-step"
    steady = "pmsm-steady"
    fsw = [Cell("f_sw, turn-ons per switch", "kHz", 5.0, "fsw_device_hz", 1e-3),
           Cell("f_sw, eq. 16 (mean over the window)", "kHz", 5.0, "fsw_meas_hz", 1e-3)]
    cases = [
        Case("CDMPC, lambda_s = 0.09, torque step 15 -> -25 Nm", step,
             ["controller=cdmpc", "ctrl.lambda_s=0.09"],
             [Cell("settling time (5 % band)", "ms", 0.65, "settling_s", 1e3),
              Cell("overshoot, % of the final value", "%", None, "overshoot_final_pct"),
              Cell("overshoot, % of the step", "%", None, "overshoot_step_pct"), *fsw]),
        Case("PPC, K* = 16, torque step 15 -> -25 Nm", step, ["controller=ppc"],
             [Cell("settling time (5 % band)", "ms", 0.88, "settling_s", 1e3),
              Cell("overshoot, % of the final value", "%", 12.6, "overshoot_final_pct"),
              Cell("overshoot, % of the step", "%", 12.6, "overshoot_step_pct"), *fsw]),
        Case("switched DMPC, steady, 1200 rpm, 10 Nm", steady,
             ["speed=125.66370614359172", "TL=10"],
             [Cell("THD(i_a), band to fs/2 = 40 kHz", "%", 4.78, "thd_full_pct"),
              Cell("THD(i_a), harmonics 2..50", "%", 4.78, "thd_h50_pct"), *fsw,
              Cell("mode changes in the steady window", "", 0, "mode_changes_window")]),
        Case("switched DMPC, steady, -1200 rpm, -15 Nm", steady,
             ["speed=-125.66370614359172", "TL=-15"],
             [Cell("THD(i_a), band to fs/2 = 40 kHz", "%", 3.13, "thd_full_pct"),
              Cell("THD(i_a), harmonics 2..50", "%", 3.13, "thd_h50_pct"), *fsw,
              Cell("mode changes in the steady window", "", 0, "mode_changes_window")]),
        Case("switched DMPC, steady, 1200 rpm, 10 Nm, speed noise 0.1 rad/s RMS", steady,
             ["speed=125.66370614359172", "TL=10", "noise_w=0.1", "noise_i=0.05"],
             [Cell("THD(i_a), band to fs/2 = 40 kHz", "%", 4.78, "thd_full_pct"),
              Cell("mode changes in the steady window", "", 0, "mode_changes_window")]),
        Case("switched DMPC, Fig. 6: start, reversal at 0.12 s, load step at 0.22 s",
             "pmsm-speed-reversal", [],
             [Cell("time in mode 1 (CDMPC)", "ms", None, "time_mode1_s", 1e3),
              Cell("time in mode 2 (PPC)", "ms", None, "time_mode2_s", 1e3),
              Cell("mode changes", "", None, "mode_changes"),
              Cell("THD(i_a) at -1200 rpm, -15 Nm, band to 10 kHz", "%", 3.13, "thd_full_pct")]),
    ]
    notes = [
        "Set-up: Table I of 000; 80 kHz sampling with a one-sample computation delay and "
        "two-step prediction; plant stepped at the sample time, RK4 inside at 1 us. Torque "
        "steps at a locked 1200 rpm (0.075 s, step at 0.02 s); steady states from the "
        "operating speed (0.1 s); figures over the last three electrical periods (50 ms).",
        "Settling time is the last exit from a band of +-5 % of the step around the final "
        "value; the paper does not define it. Overshoot: the paper's 12.6 % does not say of "
        "what; both bases are given.",
        "f_sw: the paper's about 5 kHz for CDMPC comes from lambda_s = 0.09 (Fig. 5a); "
        "turn-ons per switch are counted by the plant, eq. 16 is the controllers' own "
        "measurement (mean over the window).",
        "THD: Fig. 7 includes the switching band, up to fs/2 = 40 kHz here (recording at "
        "12.5 us); over harmonics 2..50 only it is much lower. The -15 Nm case runs at "
        "-1200 rpm, as in Fig. 6. The Fig. 6 run records at 50 us (band to 10 kHz).",
        "Not given by the paper, chosen by us: the speed PI (zeta = 1, omega_n = 150 rad/s: "
        "Kp = 3, Ki = 225, 1 kHz, 30 N m limit, clamping anti-windup), the hysteresis "
        "thresholds J_L = 1 and J_H = 5 rad/s, the torque-step test speed (1200 rpm, held). "
        "With the speed PI's default omega_n = 60 rad/s the load step of Fig. 6 takes about "
        "80 ms to recover and the drive ends the 0.3 s run in mode 1.",
    ]
    return Paper("000", "Liu et al., switched DMPC of a PMSM drive (paper 000), Fig. 5-7",
                 cases, notes)


def _paper_001() -> Paper:
    def cells_t2(vals):  # 001, Table 2 (simulation, 12.6 mH, 5 p.u.)
        names = ("v_c1", "v_c2", "v_c3", "v_o")
        keys = ("vc1_pu", "vc2_pu", "vc3_pu", "vo_pu")
        return [Cell(f"Table 2 (simulation): fundamental of {n}, p.u. of 30 V", "p.u.", v, k)
                for n, v, k in zip(names, vals, keys)]

    def cells_t56(mag, lag, asfs):  # 001, Tables 5 and 6 (experiments)
        return [Cell("Table 5 (experiment): magnitude error of i_f at 50 Hz", "%", mag, "i1_err_pct"),
                Cell("Table 5 (experiment): phase lag of i_f at 50 Hz", "deg", lag, "phase_err_deg", -1.0),
                Cell("Table 6 (experiment): average switching frequency per semiconductor", "p.u.",
                     asfs, "commutations_device_pu")]

    conv, hyb = ["controller=chb_mpc"], ["controller=chb_hybrid"]
    l63 = ["Lf=6.3e-3"]
    cases = [
        Case("conventional, 12.6 mH, reference at k+2", "chb", conv,
             cells_t2((1.165, 0.927, 0.186, 2.277)) + cells_t56(1.83, 4.4, 50)),
        Case("conventional, 12.6 mH, reference at k", "chb", conv + ["ref_instant=0"],
             cells_t56(1.83, 4.4, 50)),
        Case("conventional, 6.3 mH, reference at k+2", "chb", conv + l63, cells_t56(2.6, 5.1, 52)),
        Case("conventional, 6.3 mH, reference at k", "chb", conv + l63 + ["ref_instant=0"],
             cells_t56(2.6, 5.1, 52)),
        Case("hybrid, 5 p.u., 12.6 mH", "chb", hyb,
             cells_t2((0.745, 0.770, 0.736, 2.246)) + cells_t56(0.10, 1.1, 10)),
        Case("hybrid, 5 p.u., 6.3 mH", "chb", hyb + l63, cells_t56(0.2, 1.2, 10)),
        Case("hybrid, 7 p.u., 12.6 mH", "chb", hyb + ["ctrl.f_c=350"], cells_t56(0.7, 1.0, 13.3)),
        Case("hybrid, 7 p.u., 6.3 mH", "chb", hyb + ["ctrl.f_c=350"] + l63, cells_t56(0.8, 1.0, 14)),
        Case("hybrid, step 1.5 -> 3 A at a peak", "chb-step", hyb + ["plant_step=1e-5"],
             [Cell("Fig. 8 (simulation): response time", "ms", 0.77, "response_s", 1e3)]),
        Case("conventional, step 1.5 -> 3 A at a peak", "chb-step", conv + ["plant_step=1e-5"],
             [Cell("Fig. 8 (simulation): response time", "ms", 0.77, "response_s", 1e3)]),
        Case("hybrid changed over to conventional at 0.1 s (Fig. 17)", "chb-changeover", hyb,
             [Cell("after the change-over: average switching frequency per semiconductor", "p.u.",
                   None, "commutations_device_pu"),
              Cell("after the change-over: fundamental of v_c3, p.u. of 30 V", "p.u.", None, "vc3_pu")]),
        Case("hybrid, plant Lf 12.6 -> 6.3 mH at 0.1 s, model unchanged (Fig. 18)", "chb-lf-step", hyb,
             [Cell("after the step: magnitude error of i_f at 50 Hz", "%", None, "i1_err_pct"),
              Cell("after the step: phase lag of i_f at 50 Hz", "deg", None, "phase_err_deg", -1.0),
              Cell("after the step: average switching frequency per semiconductor", "p.u.", None,
                   "commutations_device_pu")]),
    ]
    notes = [
        "Set-up (001, Sec. IV): 3 cells of 30 V, Rf = 0.6 ohm, grid 64 V peak 50 Hz, Ts = 100 us "
        "with a one-sample delay compensated, 3 A peak in phase with the grid; PR Kp = 2.1, "
        "Kr = 200 (as Kr*Ts), lambda_ss = 0.8, unipolar PS-PWM; plant exact, recorded at 50 us "
        "(10 us for the steps); figures over the last 5 of 10 periods.",
        "Only Table 2 and Fig. 8 are simulations. Tables 5 and 6 are experiments (a 128 V grid "
        "through a 2:1 transformer, and for the conventional scheme a cell-balancing method [47] "
        "the paper does not describe): ours are ideal simulations of the same set-up.",
        "Conventional scheme, no balancing: the cells share the voltage unevenly (our 1.23/0.91/"
        "0.09 p.u. against the paper's 1.165/0.927/0.186): ties between redundant cell vectors go "
        "to the fewest commutations, then to cell 1 first.",
        "Phase lag: the paper's 4.4 deg appears only with the reference taken at k (ours 4.0 deg); "
        "compared at k+2, as the delay compensation intends, the lag is 0.46 deg. Magnitude "
        "errors are signed here (negative: current below the reference).",
        "ASFS counts every commutation of every semiconductor (twice the carrier for unipolar "
        "PWM): hybrid 10.8 and 13.3 p.u. at 5 and 7 p.u. carriers (paper 10 and 13.3). The "
        "conventional scheme switches 14-15 p.u. in our ideal simulation, far below the paper's "
        "experimental 50-52 p.u., which include its unknown balancing scheme.",
        "Response time: the first entry of |i_f - 3 sin(wt)| into 5 % of the new amplitude after "
        "a step at a reference peak. Both controllers then apply the full voltage and the current "
        "rises at the same slope; the hybrid starts about 0.15 ms later because at the step its "
        "current lies on a falling PWM ripple: its response depends on where in the carrier "
        "period the step falls, and is not within 10 % of the conventional one here.",
        "v_o spectrum (hybrid, 12.6 mH): the largest harmonics above 5 p.u. are at 1150, 1750 "
        "and 650 Hz (5 p.u. carrier) and 1850, 1750, 1150 Hz (7 p.u.): not all within 2 n f_c +- "
        "f_c, which holds only about a quarter of the harmonic energy above 5 p.u. The FCS-MPC "
        "applies one cell vector per 100 us sample, so the PS-PWM edges are rounded to the sample "
        "grid (a 2.5 % duty step at 250 Hz), which spreads the sideband energy into lower "
        "frequencies; the PS-PWM alone puts its peaks at 2 n f_c (tests/controllers).",
        "At 6.3 mH the same PR gains double the loop gain (Kp Vdc Ts / Lf = 1.0, the stability "
        "margin): the hybrid still tracks to 0.3 % and 0.04 deg, but the PR loop rings and the "
        "switching rises to about 28 p.u. at both carriers; with the plant stepped to 6.3 mH and "
        "the model left at 12.6 mH (Fig. 18) it switches about 33 p.u. As the spec says, this is "
        "what the model gives, not the paper's experimental 10 and 14 p.u.",
    ]
    return Paper("001", "Hybrid FCS-MPC of a grid-connected cascaded H-bridge (paper 001), "
                 "Tables 2, 5, 6 and Fig. 8, 17, 18", cases, notes)


# visited nodes per step (machine + grid) measured at N_k = 5, 1125 rpm: a scheduling weight
_NODES_003 = {1: 40, 2: 200, 3: 600, 4: 1500, 5: 3800}
_THD, _FSW_M = "machine current THD, harmonics 2..50 (Fig. 6, 10d)", \
    "switching frequency per device, machine side (Fig. 9d, 10f)"


def _weight_003(nh: int, nk: int, method: str = "sequential") -> float:
    """Cost of a point relative to its FMU steps: the plant's RK4 plus the two searches."""
    nodes = _NODES_003.get(nh, 4000) * (nk / 5) ** 0.5 * (1.0 if method == "sequential" else 0.6)
    return 1.0 + nodes / 50.0


def _paper_003(horizons=(1, 2, 3, 4, 5), nks=(1, 4, 5, 10), nk_horizons=(1, 3, 5),
               startup=True, equal_fsw=True, tune_iterations=4, tune_tol=0.01) -> Paper:
    """Fig. 6, 7, 9, 10 of 003 are trends over N_h and N_k, not numbers: ``paper`` is empty
    and the notes state the trends; ``table.csv`` holds our data for each point.

    ``startup``: the Fig. 8 start-up (V_O within +-1 V and V_dc settling in about 0.03 s
    are the paper's numbers). ``equal_fsw``: the sequential method at N_k = 5 once more,
    with lambda tuned per N_h (secant on log f_sw against log lambda, at most
    ``tune_iterations`` rounds, to within ``tune_tol``) so that its machine-side switching
    frequency equals that of N_h = 1 at lambda = 0.1: THD against N_h at equal f_sw.
    """
    figs = [Cell(_THD, "%", None, "thd_h50_pct"),
            Cell("machine current THD, band to 10 kHz", "%", None, "thd_full_pct"),
            Cell("RMSE of the torque (Fig. 9a, 10e)", "N m", None, "te_rmse_Nm"),
            Cell("RMSE of the reactive power (Fig. 9b, 10a)", "var", None, "q_rmse_var"),
            Cell("RMSE of V_O (Fig. 9c, 10g)", "V", None, "vo_rmse_V"),
            Cell("max |V_O|", "V", None, "vo_max_V"),
            Cell(_FSW_M, "Hz", None, "fsw_machine_hz"),
            Cell("switching frequency per device, grid side (Fig. 10c)", "Hz", None, "fsw_grid_hz"),
            Cell("visited nodes per step, machine + grid, mean (Fig. 7)", "", None, "visited_mean"),
            Cell("controller wall time per step, mean (this machine)", "ms", None, "t_step_mean_s", 1e3)]
    cases = [Case(f"{method}, N_h = {nh}, N_k = N_l = 5", "npc-steady",
                  [f"method={method}", f"N_h={nh}", "N_k=5"], figs, _weight_003(nh, 5, method))
             for method in ("sequential", "standard", "linearised") for nh in horizons]
    cases += [Case(f"sequential, N_h = {nh}, N_k = N_l = {nk}", "npc-steady",
                   ["method=sequential", f"N_h={nh}", f"N_k={nk}"], figs, _weight_003(nh, nk))
              for nh in nk_horizons for nk in nks if nk != 5 and nh in horizons]
    cases += [Case(f"sequential, eq. 33 as printed (least V_O first), N_h = {nh}, N_k = N_l = 5",
                   "npc-steady", ["method=sequential", f"N_h={nh}", "N_k=5", "ctrl.stage2=vo"], figs,
                   _weight_003(nh, 5)) for nh in horizons if nh <= 3]
    if startup:
        cases.append(Case("start-up (Fig. 8): 0 -> 1125 rpm, N_h = 3, N_k = N_l = 4", "npc-startup", [], [
            Cell("max |V_O| over the run (Fig. 8c: within +-1 V)", "V", 1.0, "vo_peak_run_V"),
            Cell("V_dc within 1 % of 700 V after (Fig. 8c: settling about 0.03 s)", "s", 0.03, "response_s"),
            Cell("RMS of Te - Te_ref over the run (Fig. 8a)", "N m", None, "te_track_rmse_run_Nm"),
            Cell("RMS of Te - Te_ref, last 9 periods", "N m", None, "te_track_rmse_Nm"),
            Cell("RMSE of the speed, last 9 periods", "rad/s", None, "speed_err_rmse_rad_s"),
            Cell("RMSE of V_O, last 9 periods", "V", None, "vo_rmse_V"),
            Cell("RMSE of the reactive power, last 9 periods (Fig. 8b)", "var", None, "q_rmse_var"),
            Cell("visited nodes per step, mean", "", None, "visited_mean")], _weight_003(3, 4)))
    notes = [
        "Set-up: Table I of 003, 1125 rpm, a prescribed driving torque of 20 N m and the same "
        "torque reference (our operating point), DC link 700 V pre-charged, Ts = 50 us with a "
        "one-sample delay compensated, lambda = 0.1 and lambda_V = 0.02 on per-unit costs (one "
        "base for both sides: 1 A and sqrt(3/2) E x 1 A), the plant's RK4 at 10 us; figures "
        "over 9 electrical periods (0.16 s) after 40 ms.",
        "The paper gives these results as curves (Fig. 6, 7, 9, 10), not numbers: the paper "
        "column is empty. Its trends: current THD falls with N_h (Fig. 6); visited nodes grow "
        "far more slowly than 27^N_h (Fig. 7); torque and Q errors are low for N_h > 3, larger "
        "N_k degrades them at short horizons; small N_k degrades the DC-link balance (Fig. 9); "
        "for N_h = 5 the three methods perform alike, N_k = 5 gives the lowest V_O error "
        "(Fig. 10).",
        "Sequential pair selection minimises J_m + J_n + lambda_V J_O over the N_k x N_l "
        "first-step pairs (eq. 29); the literal eq. 33 (least V_O first) is available as "
        "ctrl stage2 = vo: it holds V_O within +-0.2 V but doubles the switching frequency.",
        "Rotation over the horizon: predicted in alpha-beta with the reference and the grid "
        "voltage rotated step by step (speed frozen, angle not), so eq. 21-22's frozen "
        "matrices are exact here. The turbine of eq. 9-10 is left out (no C_p curve given).",
    ]
    if startup:
        notes.append(
            "Start-up (scenario npc-startup): the turbine at standstill with a constant 20 N m "
            "driving torque, the DC link pre-charged to 700 V, a speed PI at 1 kHz (Kp = 3, "
            "Ki = 225, 30 N m limit; ours) whose torque reference (motor convention) reaches "
            "the MPC through a connection with factor -1 (generator convention). The paper "
            "does not give its start-up torque, inertia or speed loop.")
    if equal_fsw:
        notes.append(
            "Equal switching frequency: the rows 'equal f_sw' re-run the sequential method "
            "(N_k = N_l = 5) with lambda tuned per N_h so that the machine-side switching "
            "frequency equals that of N_h = 1 at lambda = 0.1; the tuning rounds run on the "
            "same engine (folders tune1, tune2, ...), the point closest to the target is "
            "reported with its lambda.")
    followup = None
    if equal_fsw and len(horizons) > 1:
        def followup(run, done):
            return _equal_fsw_003(run, done, horizons, figs, tune_iterations, tune_tol)
    return Paper("003", "Multistep sequential MPC of a 3L-NPC back-to-back PMSG (paper 003), "
                 "Fig. 6-10 (trends) and the Fig. 8 start-up", cases, notes, plot=_plot_003,
                 followup=followup)


def _next_lambda(pts: list[tuple[float, float]], target: float) -> float:
    """The next lambda to try for a machine-side f_sw of ``target``, from the (lambda, f_sw)
    points so far: f_sw falls with lambda, but in steps and with noise (it counts
    commutations over 0.16 s), so once the target is bracketed the guess is interpolated
    (log-log) inside the bracket, else extrapolated with a bounded slope; a guess already
    tried is replaced by a geometric bisection (or a further step out). 4 significant
    digits."""
    def sig(x):
        return float(f"{x:.4g}")

    done = {sig(lam) for lam, _ in pts}
    high = [p for p in pts if p[1] > target]           # switching too much: lambda too small
    low = [p for p in pts if p[1] < target]
    if high and low:
        (l1, f1) = max(high, key=lambda p: p[0])
        (l2, f2) = min(low, key=lambda p: p[0])
        if l1 < l2 and f1 != f2:
            x = math.log(l1) + math.log(target / f1) * math.log(l2 / l1) / math.log(f2 / f1)
            guess = sig(math.exp(x))
        else:
            guess = sig(math.sqrt(l1 * l2))
        if guess in done or not min(l1, l2) <= guess <= max(l1, l2):
            guess = sig(math.sqrt(l1 * l2))
        return guess
    near = sorted(pts, key=lambda p: abs(math.log(p[1] / target)))
    slope = -0.5                                       # f_sw ~ lambda^-0.5 until measured
    if len(near) > 1 and near[0][0] != near[1][0] and near[0][1] != near[1][1]:
        s = math.log(near[1][1] / near[0][1]) / math.log(near[1][0] / near[0][0])
        slope = min(max(s, -3.0), -0.2)
    lam, f = near[0]
    step = min(max(math.exp(math.log(target / f) / slope), 0.25), 4.0)
    guess = sig(lam * step)
    while guess in done:                               # not moved enough: go further out
        step = step ** 1.5 if step != 1.0 else (1.5 if f < target else 1 / 1.5)
        guess = sig(lam * step)
    return guess


def _equal_fsw_003(run, done, horizons, figs, iterations, tol) -> list:
    """Tune lambda per N_h to the machine-side f_sw of N_h = 1 at lambda = 0.1 (see
    :func:`_paper_003`); returns the chosen (Case, result) per N_h > first."""
    base = {c.name: r for c, r in done}
    fsw = {}
    for nh in horizons:
        r = base.get(f"sequential, N_h = {nh}, N_k = N_l = 5")
        if r is None or r.get("status") != "ok" or not r.get("fsw_machine_hz"):
            return []                          # the fixed-lambda point failed: nothing to tune
        fsw[nh] = r["fsw_machine_hz"]
    lam0 = 0.1
    target = fsw[horizons[0]]
    tried = {nh: [(lam0, fsw[nh], base[f"sequential, N_h = {nh}, N_k = N_l = 5"])] for nh in horizons[1:]}

    def case(nh, lam):
        return Case(f"sequential, N_h = {nh}, N_k = N_l = 5, equal f_sw (lambda = {lam:.4g})",
                    "npc-steady", ["method=sequential", f"N_h={nh}", "N_k=5", f"ctrl.lam={lam!r}"],
                    figs, _weight_003(nh, 5))

    for it in range(1, iterations + 1):
        todo = []
        for nh, pts in tried.items():
            if min(abs(f / target - 1.0) for _, f, _ in pts) <= tol:
                continue
            todo.append((nh, _next_lambda([(lam, f) for lam, f, _ in pts], target)))
        if not todo:
            break
        results = run([case(nh, lam) for nh, lam in todo], f"tune{it}")
        for (nh, lam), r in zip(todo, results):
            if r.get("status") == "ok" and r.get("fsw_machine_hz"):
                tried[nh].append((lam, r["fsw_machine_hz"], r))
    out = [(case(horizons[0], lam0), base[f"sequential, N_h = {horizons[0]}, N_k = N_l = 5"])]
    for nh, pts in tried.items():
        lam, _, r = min(pts, key=lambda p: abs(p[1] / target - 1.0))
        out.append((case(nh, lam), r))
    return out


def _plot_003(out: Path, rows: list[dict]) -> list[Path]:
    """Like Fig. 7, 9c and 6: visited nodes, V_O error and current THD against N_h, and the
    THD at fixed lambda beside the THD at equal switching frequency."""
    import re

    from cosim.plots import plt, save

    series: dict = {}
    for r in rows:
        m = re.fullmatch(r"(\w+), N_h = (\d), N_k = N_l = (\d+)(, equal f_sw)?.*", r["case"])
        if m and r["ours"] is not None:
            label = f"{m.group(1)}, N_k = {m.group(3)}" + (", equal f_sw" if m.group(4) else "")
            series.setdefault((r["quantity"], label), []).append((int(m.group(2)), r["ours"]))
    panels = [("visited nodes per step, machine + grid, mean (Fig. 7)", True, None),
              ("RMSE of V_O (Fig. 9c, 10g)", True, None), (_THD, False, None),
              (_THD, False, "sequential, N_k = 5")]
    fig, axes = plt.subplots(1, 4, figsize=(17, 4))
    for ax, (q, logy, only) in zip(axes, panels):
        for (qq, label), pts in sorted(series.items()):
            if qq != q or len(pts) < 2 or (only and not label.startswith(only)) \
                    or (not only and "equal f_sw" in label):
                continue
            pts.sort()
            ax.plot([p for p, _ in pts], [v for _, v in pts], "o-", label=label)
        ax.set_xlabel("N_h")
        ax.set_title(q if not only else "THD at fixed lambda = 0.1 and at equal f_sw", fontsize=8)
        if logy:
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
        if only or ax is axes[0]:
            ax.legend(fontsize=7)
    return [save(fig, Path(out) / "fig7_9_10.png")]


PAPERS = {"002": _paper_002, "000": _paper_000, "001": _paper_001, "003": _paper_003}


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return f"{v:.4g}"


def reproduce(key: str, out: Path, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True) -> list[dict]:
    """Run every case of paper ``key`` with the sweep engine into ``out`` (one folder per
    case under ``out/points``, resumable); write table.csv/table.md; return the rows."""
    from cosim import sweep

    if key not in PAPERS:
        raise ConfigError(f"unknown paper {key!r}; expected one of {', '.join(PAPERS)}")
    return reproduce_paper(PAPERS[key](), out, workers, scheduler, progress)


def reproduce_paper(paper: Paper, out: Path, workers: int | None = None, scheduler: str | None = None,
                    progress: bool = True) -> list[dict]:
    """As :func:`reproduce`, for a :class:`Paper` built by hand (a subset of cases, say)."""
    from cosim import sweep

    out = Path(out)

    def run(cases, folder):
        points = [sweep.Point(i, case.scenario, case.sets, {"case": case.name}, case.name,
                              weight=case.weight) for i, case in enumerate(cases)]
        return sweep.run_points(points, folder, workers=workers, scheduler=scheduler, plots=True,
                                progress=progress)

    done = list(zip(paper.cases, run(paper.cases, out)))
    if paper.followup:
        done += paper.followup(lambda cases, sub: run(cases, out / sub), done)
    rows = []
    for case, res in done:
        for c in case.cells:
            v = res.get(c.metric) if res["status"] == "ok" else None
            rows.append({"quantity": c.quantity, "case": case.name, "unit": c.unit, "paper": c.paper,
                         "ours": None if v is None else v * c.scale})
    _write(out, paper, rows)
    if paper.plot:
        paper.plot(out, rows)
    return rows


def _write(out: Path, paper: Paper, rows: list[dict]) -> None:
    with open(out / "table.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["quantity", "case", "unit", "paper", "ours"])
        for r in rows:
            w.writerow([r["quantity"], r["case"], r["unit"], _fmt(r["paper"]), _fmt(r["ours"])])
    lines = [f"# {paper.title}", "", "| quantity | case | unit | paper | ours | ours/paper |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        ratio = (f"{r['ours'] / r['paper']:.2f}" if r["paper"] and r["ours"] is not None else "")
        lines.append(f"| {r['quantity']} | {r['case']} | {r['unit']} | {_fmt(r['paper'])} | "
                     f"{_fmt(r['ours'])} | {ratio} |")
    lines += ["", "## Notes", ""] + [f"- {n}" for n in paper.notes] + [""]
    (out / "table.md").write_text("\n".join(lines))


def print_table(rows: list[dict], stream=None) -> None:
    stream = stream or sys.stdout
    w = max(len(r["quantity"]) for r in rows)
    wc = max(len(r["case"]) for r in rows)
    print(f"{'quantity':{w}s}  {'case':{wc}s}  {'unit':4s}  {'paper':>8s}  {'ours':>8s}", file=stream)
    for r in rows:
        print(f"{r['quantity']:{w}s}  {r['case']:{wc}s}  {r['unit']:4s}  {_fmt(r['paper']):>8s}  "
              f"{_fmt(r['ours']):>8s}", file=stream)
