"""Plots beside the results, and `cosim plot RUN_DIR` redrawing them from saved results."""
from cosim import experiment
from cosim.cli import main

PNGS = {"currents.png", "spectrum.png", "gates.png"}


def test_run_draws_and_plot_redraws(tmp_path, capsys):
    out = tmp_path / "r"
    info = experiment.run(experiment.load("vsi-rl-fcs", ["stop_time=0.1"]), out)
    assert set(info["plots"]) == PNGS
    for name in PNGS:
        assert (out / name).stat().st_size > 10_000  # a real picture, not an empty file
        (out / name).unlink()
    assert main(["plot", str(out)]) == 0
    assert {p.name for p in out.glob("*.png")} == PNGS


def test_plot_needs_a_run_folder(tmp_path, capsys):
    assert main(["plot", str(tmp_path)]) == 2
    assert "no run.json" in capsys.readouterr().err


def test_spectrum_of_a_drifting_fundamental_is_drawn(tmp_path):
    """A THD refused by the drift rule (a 56.7 Hz current in a 56.25 Hz window) still gets
    its spectrum: every bin a bar, the refusal in the title instead of a number."""
    import numpy as np

    from cosim.analysis import plots

    dt, n = 50e-6, 3201
    t = np.arange(n) * dt
    data = np.column_stack([t, 12.7 * np.cos(2 * np.pi * 56.7 * t) + 0.1 * np.cos(2 * np.pi * 5000 * t)])
    spec = {"f1": 56.25, "periods": 9, "current": "plant.ia"}
    paths = plots.draw(tmp_path, spec, ["time", "plant.ia"], data, title="drift")
    assert {p.name for p in paths} == {"currents.png", "spectrum.png"}
    assert (tmp_path / "spectrum.png").stat().st_size > 10_000
    assert plots._figure_text(plots.m.thd_full, "full band", data[:3200, 1], dt, 56.25) \
        == "full band refused (the fundamental drifts)"


def test_draw_leaves_out_what_it_cannot_draw_and_says_why(tmp_path):
    """A record shorter than the figures' window: the gate plot is drawn, the waveform
    plots are left out with the window's reason; a gate not in the record says so."""
    import numpy as np

    from cosim.analysis import plots

    t = np.arange(201) * 1e-4                          # 20 ms: less than 5 periods of 50 Hz
    data = np.column_stack([t, np.sin(2 * np.pi * 50 * t), (t * 1e4).astype(int) % 2])
    spec = {"f1": 50.0, "periods": 5, "current": "p.ia"}
    skipped = []
    paths = plots.draw(tmp_path, spec, ["time", "p.ia", "c.Sa"], data,
                       plots={"gates": ["c.Sa"], "spectra": ["p.ia"], "panels": [["p.x"]]}, skipped=skipped)
    assert [p.name for p in paths] == ["gates.png"]
    reason = "need 5 whole periods of 50 Hz (0.1 s) of record, got 0.02 s"
    assert skipped == ["timeseries.png: none of p.x is in the record", f"spectra.png: {reason}",
                       f"currents.png, spectrum.png: {reason}"]
    assert plots.not_drawn(skipped) == (f"timeseries.png: none of p.x is in the record; "
                                        f"spectra.png, currents.png, spectrum.png: {reason}")
