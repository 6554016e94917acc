"""The figures read a finished run's results.csv without loading it whole: only the columns
they name, over the rows of their window (issue 15: memory that grew with run length)."""
from __future__ import annotations

import json

import numpy as np

from cosim import experiment
from cosim.analysis import figures
from cosim.engine import recorder


def _run(tmp_path, monkeypatch, stop: float):
    """vsi-rl-fcs to ``stop``: (run.json, the shapes of every array read back, the path)."""
    shapes = []

    def spy(path, columns=None, first=0):
        cols, data = recorder.read_csv(path, columns, first)
        shapes.append(data.shape)
        return cols, data

    monkeypatch.setattr(experiment, "read_csv", spy)
    out = tmp_path / f"run{stop}"
    info = experiment.run(experiment.load("vsi-rl-fcs", [f"stop_time={stop}"]), out, plots=False)
    monkeypatch.undo()
    return info, shapes, out / "results.csv"


def test_figures_read_the_window_not_the_run(tmp_path, monkeypatch, built):
    short, s_shapes, _ = _run(tmp_path, monkeypatch, 0.1)
    long, l_shapes, csv = _run(tmp_path, monkeypatch, 0.4)
    cols, full = recorder.read_csv(csv)
    assert full.shape[0] > 3.5 * s_shapes[0][0]         # the record did grow with the run
    # beyond the time column read whole, what is loaded does not grow with the run: the
    # same columns over the same window (a row more or less where the window starts)
    assert len(l_shapes) == len(s_shapes) == 2, (l_shapes, s_shapes)
    (l_rows, l_cols), (s_rows, s_cols) = l_shapes[1], s_shapes[1]
    assert l_cols == s_cols < len(cols) and abs(l_rows - s_rows) <= 1
    # and the figures are those of the whole record
    whole = json.loads(json.dumps(figures.compute(experiment.load("vsi-rl-fcs").metrics, cols, full)))
    got = {k: v for k, v in long["metrics"].items() if k not in ("sim_s", "wall_s", "record_step_s")}
    assert got == whole and short["status"] == long["status"] == "ok"
    assert np.isfinite(got["thd_h50_pct"])
