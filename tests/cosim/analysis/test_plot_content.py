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


@pytest.mark.parametrize("f1, dt, periods", [(50.0, 25e-6, 2), (60.0, 12.5e-6, 3)])   # 2 periods of 60 Hz: not whole rows
def test_the_rate_of_a_cumulative_signal_beside_the_current(tmp_path, caught, f1, dt, periods):
    """``rates.png``: a cumulative signal whose rate is a square wave against the current's
    sign (the dead time's lost volt-seconds), its rate drawn with the fundamental's peak
    4/pi of the square wave's height (over the figures' window); nothing when the signal
    does not change."""
    t = np.arange(0, periods / f1 + 0.02 + dt / 2, dt)
    ia = 10 * np.sin(2 * np.pi * f1 * t)
    height = 3.0
    lost = np.concatenate([[0.0], np.cumsum(height * np.sign(ia[1:]) * dt)])
    spec = {"f1": f1, "periods": periods, "current": "p.ia", "rate_fundamentals": {"dead_an1_V": "p.dead_an"}}
    cols = ["time", "p.ia", "p.dead_an"]
    drawn = plots.draw(tmp_path, spec, cols, np.column_stack([t, ia, lost]), units={"p.dead_an": "V.s", "p.ia": "A"})
    assert "rates.png" in [p.name for p in drawn]
    ax = caught["rates.png"].axes[0]
    labels = ax.get_legend().get_texts()
    peak = float(labels[1].get_text().split("(")[1].split(" ")[0])
    assert peak == pytest.approx(4 / np.pi * height, rel=2e-3)     # a sampled square wave
    assert ax.get_ylabel() == "d/dt p.dead_an [V]"
    caught.clear()
    drawn = plots.draw(tmp_path, spec, cols, np.column_stack([t, ia, 0 * lost]))
    assert "rates.png" not in [p.name for p in drawn] and "rates.png" not in caught
