"""`cosim reproduce 002`: both controllers at Ts = 100..700 us, our Table II/III beside
the paper's ([Rojas] Tables II-III), with checks on the fixed-frequency controller:
f_sw = 1/Ts, a THD below the classical one, e_s within 25 % of the paper's."""
from __future__ import annotations

import csv

import pytest

from cosim.papers import reproduce

TS_US = (100, 300, 500, 700)
PAPER_FF_ES = {100: 0.3, 300: 0.9, 500: 1.5, 700: 2.3}  # [Rojas] Table II, fixed frequency


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep002")
    rows = reproduce.reproduce("002", out)
    return out, {(r["quantity"], r["case"]): r for r in rows}, rows


@pytest.fixture(scope="module")
def table_dir_rows(table):
    return table[0], table[2]


def ours(table, quantity, ctrl, ts):
    return table[1][(quantity, f"{ctrl}, Ts = {ts} us")]["ours"]


def test_files_one_row_per_cell_and_definition(table):
    out, rows, _ = table
    with open(out / "table.csv") as f:
        data = list(csv.reader(f))
    assert data[0] == ["quantity", "case", "unit", "paper", "source", "ours", "verdict", "note"]
    # 2 controllers x 4 Ts x 8 cells (THD twice: 2 bands; f_sw twice: 2 definitions), the 5 us
    # grid's THD(v_an) and the exact discretisation's e_s and fundamental error at 4 Ts
    assert len(data) == 1 + 2 * 4 * 8 + 1 + 4 * 2
    md = (out / "table.md").read_text()
    assert "## Notes" in md and "700 us" in md
    assert (out / "table.png").stat().st_size > 10_000     # ours beside the paper's, drawn


@pytest.mark.parametrize("ts", TS_US)
def test_fixed_frequency_switches_at_one_over_ts(table, ts):
    # f_sw from the plant's turn-on counters = 1/Ts within 0.5 % ([Rojas] Table III)
    assert ours(table, "f_sw, turn-ons per switch", "fixed frequency", ts) == pytest.approx(1e3 / ts, rel=5e-3)


@pytest.mark.parametrize("ts", (100, 300, 500))
def test_fixed_frequency_thd_below_classical(table, ts):
    for band in ("harmonics 2..50", "full band"):
        q = f"THD(i_a), {band}"
        assert ours(table, q, "fixed frequency", ts) < ours(table, q, "classical", ts)


@pytest.mark.parametrize("ts", TS_US)
def test_fixed_frequency_es_within_25_pct(table, ts):
    assert ours(table, "e_s", "fixed frequency", ts) == pytest.approx(PAPER_FF_ES[ts], rel=0.25)


def test_every_divergence_has_a_note_and_every_note_its_figures(table_dir_rows):
    out, rows = table_dir_rows
    assert reproduce.unexplained(rows) == []
    notes = (out / "table.md").read_text().split("## Notes", 1)[1]
    assert "n/a" not in notes  # a figure a note quotes is missing from the run


def test_the_paper_f_sw_stands_on_the_definition_it_matches(table):
    rows = table[1]
    for ts in TS_US:  # classical: commutations per switch; fixed frequency: turn-ons per switch
        assert rows[("f_sw, turn-ons per switch", f"classical, Ts = {ts} us")]["paper"] is None
        assert rows[("f_sw, commutations per switch", f"fixed frequency, Ts = {ts} us")]["paper"] is None
        assert rows[("f_sw, turn-ons per switch", f"fixed frequency, Ts = {ts} us")]["verdict"] == "within"
