"""Plots beside the results, and `cosim plot RUN_DIR` redrawing them from saved results."""
from cosim import config, run
from cosim.cli import main

PNGS = {"currents.png", "spectrum.png", "gates.png"}


def test_run_draws_and_plot_redraws(tmp_path, capsys):
    out = tmp_path / "r"
    info = run.run(config.load("vsi-rl-fcs", ["stop_time=0.1"]), out)
    assert set(info["plots"]) == PNGS
    for name in PNGS:
        assert (out / name).stat().st_size > 10_000  # a real picture, not an empty file
        (out / name).unlink()
    assert main(["plot", str(out)]) == 0
    assert {p.name for p in out.glob("*.png")} == PNGS


def test_plot_needs_a_run_folder(tmp_path, capsys):
    assert main(["plot", str(tmp_path)]) == 2
    assert "no run.json" in capsys.readouterr().err
