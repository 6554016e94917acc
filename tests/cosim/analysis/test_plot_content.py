"""What the plots show (issue 19): y labels with the units the results carry, integer axes
for discrete signals, legends beside the data, event times marked, a window around the
first event, min/max envelopes for fast signals, spectra as bars. The figures are caught
before they are written (plots.save)."""
from __future__ import annotations

import numpy as np
import pytest

from cosim.analysis import plots
from cosim.analysis.spec import event_span


@pytest.fixture
def caught(monkeypatch, tmp_path):
    figs = {}

    def save(fig, path, dpi=110):
        figs[path.name] = fig
        return path

    monkeypatch.setattr(plots, "save", save)
    return figs


def run(tmp_path, n=4001, fast=False):
    t = np.linspace(0.0, 1.0, n)
    x = np.where(np.arange(n) % 2, 1.0, -1.0) * 300 if fast else 5 * np.sin(2 * np.pi * 5 * t)
    mode = (t > 0.5).astype(float) + 1
    data = np.column_stack([t, x, mode])
    return ["time", "a.x", "a.mode"], data


def test_units_integer_axes_legends_events_and_the_event_window(tmp_path, caught):
    cols, data = run(tmp_path)
    drawn = plots.draw(tmp_path, {}, cols, data, title="t", plots={"panels": [["a.x"], ["a.mode"]]},
                       units={"a.x": "A", "a.mode": ""}, events=[(0.5, "a.u = 1")], around=(cols, data, event_span(0.5, {}, 0.0, 1.0)))
    assert [p.name for p in drawn] == ["timeseries.png", "event.png"]
    ax_x, ax_mode = caught["timeseries.png"].axes
    assert ax_x.get_ylabel() == "[A]" and ax_mode.get_ylabel() == ""
    assert ax_mode.yaxis.get_major_locator()._integer and not ax_x.yaxis.get_major_locator().__dict__.get("_integer")
    assert ax_x.get_legend()._loc == 2 and ax_x.get_legend().get_bbox_to_anchor().x0 > ax_x.bbox.x1 - 1  # beside
    marks = [ln for ln in ax_x.lines if list(ln.get_xdata()) == [500.0, 500.0]]
    assert len(marks) == 1 and ax_x.texts[0].get_text() == "a.u = 1"
    assert "0 to 1000 ms" in ax_x.get_title()
    (ev,) = caught["event.png"].axes[:1]
    lo, hi = ev.get_xlim()
    assert lo > 0.0 and hi < 1000.0 and lo < 500 < hi      # a window around the event
    assert "around the first event, at 500 ms (a.u = 1)" in ev.get_title()


def test_fast_signals_get_an_envelope_smooth_ones_do_not(tmp_path, caught):
    for fast in (True, False):
        cols, data = run(tmp_path, fast=fast)
        plots.draw(tmp_path, {}, cols, data, plots={"panels": [["a.x"]]}, units={"a.x": "V"})
        ax = caught["timeseries.png"].axes[0]
        assert bool(ax.collections) is fast, fast                    # the min..max band
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert any("min..max" in x for x in labels) is fast


def test_spectra_are_bars_at_the_bins(tmp_path, caught):
    t = np.arange(0, 1001) * 1e-4       # 0.1 s: five periods of 50 Hz
    x = np.sin(2 * np.pi * 50 * t) + 0.05 * np.sin(2 * np.pi * 250 * t)
    data = np.column_stack([t, x])
    plots.draw(tmp_path, {"f1": 50.0, "periods": 5}, ["time", "a.v"], data, plots={"spectra": ["a.v"]},
               units={"a.v": "V"})
    ax = caught["spectra.png"].axes[0]
    bars = [p for c in ax.containers for p in c.patches]
    assert len(bars) > 50                                         # every bin a bar
    fifth = [p for p in bars if abs(p.get_x() + p.get_width() / 2 - 5.0) < 1e-9]
    assert fifth and fifth[0].get_height() == pytest.approx(5.0, rel=1e-3)   # 5 % at order 5
    assert "% of 1 V" in ax.get_ylabel()
