"""Paper 001 [Ramirez]: a grid-connected cascaded H-bridge, conventional and hybrid FCS-MPC;
Tables 2, 5, 6 and Fig. 8, 17, 18. Its scenarios: chb, chb-step, chb-changeover, chb-lf-step
(beside this file).
"""
from __future__ import annotations

from pathlib import Path

from cosim.papers.table import Case, Cell, Paper, start


def vo_cluster(run_dir: Path, f_c: float, cells: int = 3, f1: float = 50.0, periods: int = 5,
                above_pu: float = 5.0) -> dict:
    """Where the output voltage's harmonics lie, from a run's ``results.csv``: the three
    largest harmonics above ``above_pu`` p.u. of ``f1`` and the share of the harmonic mean
    square above it that lies within ``2 cells f_c +- f_c``, the cluster of PS-PWM
    ([Ramirez] section IV.A: "concentrated around six-times the carrier frequency")."""
    import numpy as np

    from cosim.analysis import metrics as m
    from cosim.engine.recorder import read_csv

    cols, data = read_csv(run_dir / "results.csv", ["plant.v_o"])  # its header read as CSV
    t, v = data[:, 0], data[:, cols.index("plant.v_o")]
    w = m.steady_window(t, f1, periods)
    freqs, amp = m.spectrum(v[w], m.sample_interval(t))
    harmonic = np.isclose(freqs / f1, np.round(freqs / f1)) & (freqs > above_pu * f1 * (1 + 1e-9))
    fh, ah = freqs[harmonic], amp[harmonic]
    top = fh[np.argsort(ah)[::-1][:3]]
    centre = 2 * cells * f_c
    share = float(np.sum(ah[np.abs(fh - centre) <= f_c] ** 2) / np.sum(ah ** 2))
    return {"vo_peak1_hz": float(top[0]), "vo_peak2_hz": float(top[1]), "vo_peak3_hz": float(top[2]),
            "vo_cluster_share_pct": 100.0 * share}


def paper() -> Paper:
    def cells_t2(vals, note):  # [Ramirez] Table 2 (simulation, 12.6 mH, 5 p.u.)
        names = ("v_c1", "v_c2", "v_c3", "v_o")
        keys = ("vc1_pu", "vc2_pu", "vc3_pu", "vo_pu")
        return [Cell(f"Table 2 (simulation): fundamental of {n}, p.u. of 30 V", "p.u.", v, k,
                     tol="cell_pu", note=note) for n, v, k in zip(names, vals, keys)]

    def cells_t56(mag, lag, asfs, note):  # [Ramirez] Tables 5 and 6 (experiments)
        return [Cell("Table 5 (experiment): magnitude error of i_f at 50 Hz", "%", mag, "i1_err_pct",
                     tol="mag_err", note="mag", experiment=True),
                Cell("Table 5 (experiment): phase lag of i_f at 50 Hz", "deg", lag, "phase_err_deg", -1.0,
                     tol="phase", note=note.get("lag", "experiment"), experiment=True),
                Cell("Table 6 (experiment): average switching frequency per semiconductor", "p.u.",
                     asfs, "commutations_device_pu", tol="fsw_pu", note=note.get("asfs", "experiment"),
                     experiment=True)]

    def cells_sec4(mag, lag, lag_note):  # [Ramirez] section IV, the text on Fig. 5 and 6
        return [Cell("section IV (simulation): magnitude error of i_f at 50 Hz", "%", mag, "i1_err_pct",
                     tol="mag_err", note="mag"),
                Cell("section IV (simulation): phase lag of i_f at 50 Hz", "deg", lag, "phase_err_deg",
                     -1.0, tol="phase", note=lag_note)]

    def cluster_cells():
        return [Cell(f"largest harmonic of v_o above 5 p.u., {i}", "Hz", None, f"vo_peak{i}_hz",
                     note="cluster") for i in (1, 2, 3)] + [
            Cell("share of the v_o harmonics above 5 p.u. within 6 f_c +- f_c", "%", None,
                 "vo_cluster_share_pct", note="cluster")]

    conv, hyb = ["controller=chb_mpc"], ["controller=chb_hybrid"]
    l63 = ["Lf=6.3e-3"]
    c2, c0 = "conventional, 12.6 mH, reference at k+2", "conventional, 12.6 mH, reference at k"
    c2_63, c0_63 = "conventional, 6.3 mH, reference at k+2", "conventional, 6.3 mH, reference at k"
    h5, h5_63 = "hybrid, 5 p.u., 12.6 mH", "hybrid, 5 p.u., 6.3 mH"
    h7, h7_63 = "hybrid, 7 p.u., 12.6 mH", "hybrid, 7 p.u., 6.3 mH"
    step_h, step_c = "hybrid, step 1.5 -> 3 A at a peak", "conventional, step 1.5 -> 3 A at a peak"
    lf_step = "hybrid, plant Lf 12.6 -> 6.3 mH at 0.1 s, model unchanged (Fig. 18)"
    conv_notes = {"lag": "phase", "asfs": "asfs_conv"}
    f_c7 = 350.0
    cases = [
        Case(c2, "chb", conv, cells_t2((1.165, 0.927, 0.186, 2.277), "t2_conv")
             + cells_sec4(0.83, 4.2, "phase") + cells_t56(1.83, 4.4, 50, conv_notes)),
        Case(c0, "chb", conv + ["ref_instant=0"], cells_sec4(0.83, 4.2, "phase")
             + cells_t56(1.83, 4.4, 50, conv_notes)),
        Case(c2_63, "chb", conv + l63, cells_t56(2.6, 5.1, 52, conv_notes)),
        Case(c0_63, "chb", conv + l63 + ["ref_instant=0"], cells_t56(2.6, 5.1, 52, conv_notes)),
        Case(h5, "chb", hyb, cells_t2((0.745, 0.770, 0.736, 2.246), "t2_hybrid")
             + cells_sec4(0.2, 0.0, "lag_hybrid") + cells_t56(0.10, 1.1, 10, {"lag": "lag_hybrid"})
             + cluster_cells()),
        Case(h5_63, "chb", hyb + l63, cells_t56(0.2, 1.2, 10, {"lag": "lag_hybrid", "asfs": "l63"})),
        Case(h7, "chb", hyb + [f"ctrl.f_c={f_c7:g}"],
             cells_t56(0.7, 1.0, 13.3, {"lag": "lag_hybrid"}) + cluster_cells()),
        Case(h7_63, "chb", hyb + [f"ctrl.f_c={f_c7:g}"] + l63,
             cells_t56(0.8, 1.0, 14, {"lag": "lag_hybrid", "asfs": "l63"})),
        Case(step_h, "chb-step", hyb + ["plant_step=1e-5"],
             [Cell("Fig. 8 (simulation): response time", "ms", 0.77, "response_s", 1e3, tol="time",
                   note="response")]),
        Case(step_c, "chb-step", conv + ["plant_step=1e-5"],
             [Cell("Fig. 8 (simulation): response time", "ms", 0.77, "response_s", 1e3, tol="time",
                   note="response")]),
        Case("hybrid changed over to conventional at 0.1 s (Fig. 17)", "chb-changeover", hyb,
             [Cell("after the change-over: average switching frequency per semiconductor", "p.u.",
                   None, "commutations_device_pu"),
              Cell("after the change-over: fundamental of v_c3, p.u. of 30 V", "p.u.", None, "vc3_pu")]),
        Case(lf_step, "chb-lf-step", hyb,
             [Cell("after the step: magnitude error of i_f at 50 Hz", "%", None, "i1_err_pct", note="l63"),
              Cell("after the step: phase lag of i_f at 50 Hz", "deg", None, "phase_err_deg", -1.0, note="l63"),
              Cell("after the step: average switching frequency per semiconductor", "p.u.", None,
                   "commutations_device_pu", note="l63")]),
    ]
    from controllers.chb_mpc import ChbHybrid

    plant = start("chb", "plant")
    core = ChbHybrid()                     # the hybrid's defaults, which the scenario keeps
    ts, vdc, lf, kp = core.Ts, core.Vdc[0], plant["Lf"], core.Kp
    f_c5 = core.f_c
    analyse = {h5: lambda d: vo_cluster(d, f_c5), h7: lambda d: vo_cluster(d, f_c7)}
    for c in cases:
        c.analyse = analyse.get(c.name)

    def lag(F, case):
        return F.f(case, "phase_err_deg", -1.0)

    def mag(F):
        steady = [c2, c0, c2_63, c0_63, h5, h7, h5_63, h7_63]
        return ("Magnitude errors are signed here (negative: our current below the reference); "
                f"ours are {F.span(steady, 'i1_err_pct')} % over the eight steady cases, against "
                "the paper's simulated 0.83 % (conventional) and 0.2 % (hybrid) of section IV and "
                "its experimental 0.1-2.6 %. The paper does not say how it measures them; in ours "
                "the plant and the controller's model match exactly.")

    def t2_conv(F):
        cell = lambda k: F.f(c2, k)
        return ("Conventional scheme, no balancing: the cells share the voltage unevenly (our "
                f"{cell('vc1_pu')} / {cell('vc2_pu')} / {cell('vc3_pu')} p.u. against the paper's "
                "1.165 / 0.927 / 0.186): ties between redundant cell vectors go to the fewest "
                "commutations, then to cell 1 first.")

    def phase(F):
        return ("Phase lag of the conventional scheme: the paper's 4.2 deg (section IV, simulated) "
                f"and 4.4 deg (Table 5, experiment) appear with the reference taken at k (ours {lag(F, c0)} deg at "
                f"12.6 mH, {lag(F, c0_63)} deg at 6.3 mH); compared at k+2, as the delay "
                f"compensation intends, our lag is {lag(F, c2)} deg ({lag(F, c2_63)} deg at 6.3 mH).")

    def lag_hybrid(F):
        return ("Phase lag of the hybrid scheme: ours is "
                f"{' / '.join(lag(F, c) for c in (h5, h7, h5_63, h7_63))} deg (5 and 7 p.u., 12.6 "
                "then 6.3 mH; negative: a lead) against the paper's 0 deg simulated (section IV) "
                "and 1.0-1.2 deg measured (Table 5): the PR controller's resonant term removes the "
                "error at 50 Hz, in our simulation as in the paper's; the paper's experiment has a "
                "128 V grid through a 2:1 transformer we do not model.")

    def asfs_conv(F):
        return ("ASFS counts every commutation of every semiconductor (twice the carrier for "
                f"unipolar PWM): hybrid {F.f(h5, 'commutations_device_pu')} and "
                f"{F.f(h7, 'commutations_device_pu')} p.u. at 5 and 7 p.u. carriers (paper 10 and "
                "13.3). The conventional scheme switches "
                f"{F.span([c2, c0, c2_63, c0_63], 'commutations_device_pu')} p.u. in our ideal "
                "simulation, far below the paper's experimental 50-52 p.u., which include its "
                "cell-balancing scheme ([47] of the paper), not described.")

    def response(F):
        delta = (None if F.value(step_h, "response_s") is None or F.value(step_c, "response_s") is None
                 else (F.value(step_h, "response_s") - F.value(step_c, "response_s")) * 1e3)
        return ("Response time: the first entry of |i_f - 3 sin(wt)| into 5 % of the new amplitude "
                "after a step at a reference peak. Both controllers then apply the full voltage and "
                "the current rises at the same slope; the hybrid enters the band "
                f"{'n/a' if delta is None else format(delta, '.2g')} ms later than the conventional "
                "scheme here, because at the step its current lies on a falling PWM ripple: its "
                "response depends on where in the carrier period the step falls.")

    def cluster(F):
        peaks = lambda c: ", ".join(F.f(c, f"vo_peak{i}_hz", spec=".0f") for i in (1, 2, 3))
        return ("v_o spectrum (hybrid, 12.6 mH; computed from each run's results.csv over the "
                f"figures' window): the largest harmonics above 5 p.u. are at {peaks(h5)} Hz (5 p.u. "
                f"carrier) and {peaks(h7)} Hz (7 p.u.). The share of the harmonic energy above 5 p.u. "
                f"within 6 f_c +- f_c (the PS-PWM cluster the paper shows) is "
                f"{F.f(h5, 'vo_cluster_share_pct')} % and {F.f(h7, 'vo_cluster_share_pct')} %. The "
                "FCS-MPC applies one cell vector per 100 us sample, so the PS-PWM edges are rounded "
                f"to the sample grid (a {100 * ts * f_c5:.3g} % duty step at {f_c5:g} Hz), which "
                "spreads the sideband energy; the PS-PWM alone puts its peaks at 2 n f_c "
                "(tests/controllers/test_pspwm.py).")

    def l63(F):
        return (f"At 6.3 mH the same PR gains double the loop gain (Kp Vdc Ts / Lf = "
                f"{kp * vdc * ts / (lf / 2):.2g}, against {kp * vdc * ts / lf:.2g} at 12.6 mH): the "
                f"hybrid tracks to {F.f(h5_63, 'i1_err_pct')} % and {lag(F, h5_63)} deg, but the PR "
                f"loop rings and the switching rises to {F.f(h5_63, 'commutations_device_pu')} and "
                f"{F.f(h7_63, 'commutations_device_pu')} p.u. at 5 and 7 p.u. carriers; with the "
                "plant stepped to 6.3 mH and the model left at 12.6 mH (Fig. 18) it switches "
                f"{F.f(lf_step, 'commutations_device_pu')} p.u. This is what the model gives, not "
                "the paper's experimental 10 and 14 p.u.")

    notes = {
        "setup": (f"Set-up ([Ramirez] section IV): 3 cells of {vdc:g} V, Rf = {plant['Rf']:g} ohm, "
                  f"grid 64 V peak 50 Hz, Ts = {ts * 1e6:g} us with a one-sample delay "
                  f"compensated, 3 A peak in phase with the grid; PR Kp = {kp:g}, Kr = {core.Kr:g} "
                  f"(as Kr*Ts), lambda_ss = {core.lambda_ss:g}, unipolar PS-PWM; plant exact, recorded at 50 us "
                  "(10 us for the steps); figures over the last 5 of 10 periods."),
        "experiment": ("Only Table 2 and Fig. 8 are simulations. Tables 5 and 6 are experiments (a "
                       "128 V grid through a 2:1 transformer, and for the conventional scheme a "
                       "cell-balancing method the paper does not describe): ours are ideal "
                       "simulations of the same set-up, judged against them all the same."),
        "mag": mag,
        "t2_conv": t2_conv,
        "t2_hybrid": ("Hybrid scheme: PS-PWM as the input restriction shares the voltage evenly "
                      "between the cells, as in the paper's Table 2."),
        "phase": phase,
        "lag_hybrid": lag_hybrid,
        "asfs_conv": asfs_conv,
        "response": response,
        "cluster": cluster,
        "l63": l63,
    }
    return Paper("001", "[Ramirez] hybrid FCS-MPC of a grid-connected cascaded H-bridge (paper "
                 "001), Tables 2, 5, 6 and Fig. 8, 17, 18", cases, notes)
