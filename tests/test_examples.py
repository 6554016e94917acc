"""examples/ run as a user runs them (a new interpreter, short stop times) and write what
they say."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run(script: str, *args: str) -> str:
    r = subprocess.run([sys.executable, str(EXAMPLES / script), *args], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout


def test_run_and_plot(tmp_path, built):
    out = run("run_and_plot.py", "--out", str(tmp_path / "r"), "--stop", "0.12")
    assert "THD (50 harmonics)" in out and (tmp_path / "r" / "example_ia.png").is_file()


def test_custom_config(tmp_path, built):
    out = run("custom_config.py", "--out", str(tmp_path / "r"), "--stop", "0.12")
    assert "  plant  vsi_rl (built-in)   25 us          Vdc=520 R=5 L=0.005" in out
    assert "  at 100 ms: ctrl.I_ref = 5" in out and "peak |i_a| after the step" in out
    assert (tmp_path / "r" / "currents.png").is_file()


def test_sweep_with_its_plot(tmp_path, built):
    out = run("sweep_ts.py", "--out", str(tmp_path / "s.png"), "--stop", "0.12", "--ts", "100us,300us")
    rows = [line.split() for line in out.splitlines() if line.split()[:1] in (["100.0"], ["300.0"])]
    assert [r[1] for r in rows] == ["ok", "ok"] and float(rows[1][2]) > float(rows[0][2])
    assert (tmp_path / "s.png").is_file()


def test_compare_against_a_plant_fmu(tmp_path, built):
    out = run("compare_plant.py", "--out", str(tmp_path / "c"), "--stop", "0.05")
    diffs = {line.split()[0]: float(line.split()[-1]) for line in out.splitlines() if "max |diff|" in line}
    assert diffs["plant.ia"] <= 1e-10 and diffs["ctrl.Sa"] == 0
    assert (tmp_path / "c" / "cmp" / "compare.md").is_file()


def test_dead_time_table(tmp_path, built):
    out = run("dead_time.py", "--out", str(tmp_path / "d"), "--stop", "0.12", "--ts", "100us", "--dead", "0,4us")
    lines = (tmp_path / "d" / "dead_time.csv").read_text().splitlines()
    head = lines[0].split(",")
    rows = [dict(zip(head, line.split(","))) for line in lines[1:]]
    assert [(r["controller"], r["t_dead_us"]) for r in rows] == [
        ("classical", "0.0"), ("classical", "4.0"), ("fixed frequency", "0.0"), ("fixed frequency", "4.0")]
    assert float(rows[0]["dead_an1_V"]) == 0.0 and float(rows[2]["dead_an1_V"]) == 0.0
    ff = rows[3]   # PWM at 10 kHz: the loss is the textbook square wave's fundamental
    assert 0.9 < float(ff["dead_an1_V"]) / float(ff["est_fund_V"]) < 1.1
    assert "| fixed frequency | 100 | 4 |" in out


@pytest.mark.parametrize("name", sorted(p.name for p in EXAMPLES.glob("*.py")))
def test_every_example_is_tested(name):
    tested = Path(__file__).read_text()
    assert f'"{name}"' in tested
