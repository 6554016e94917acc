"""Ecos (ecospy 0.7.2 from PyPI: a C++ co-simulation engine, its CLI and a Python API) runs
systems we export, with no environment variable but LD_LIBRARY_PATH for the libtbb.so.12 its
binaries link (the tbb wheel puts it in <prefix>/lib). ecospy is not imported here: its
module loads libecosc.so at import, which needs that variable set before the process starts.

What Ecos does with an exported ``.ssp`` (checked below):
- it applies a parameter set only when named (``--parameterSet default``; every component's
  set is called ``default``), else it runs with the FMUs' own start values;
- its fixed-step algorithm honours ``osp:StepSizeHint`` with decimation, Jacobi like libcosim,
  but it publishes a decimated FMU's outputs after the first base step of its step: the
  gates a controller computes at t = k Ts act from k Ts + base step (25 us), not from
  (k + 1) Ts as in libcosim and our ``delay = 1``. With every FMU at one step the two
  semantics coincide, and there the currents agree with ours to Ecos's CSV precision.
"""
from __future__ import annotations

import csv
import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cosim import experiment

ECOSPY = Path(importlib.util.find_spec("ecospy").origin).parent
TBB_DIR = Path(sys.prefix) / "lib"
# Ecos writes CSV values with printf's %f: six decimals
CSV_HALF_UNIT = 0.5e-6


@pytest.fixture(scope="module")
def env():
    assert (TBB_DIR / "libtbb.so.12").is_file(), f"no libtbb.so.12 in {TBB_DIR}: pip install tbb"
    return {"PATH": "/usr/bin:/bin", "LD_LIBRARY_PATH": str(TBB_DIR)}


@pytest.fixture(scope="module")
def ecos(tmp_path_factory):
    """The ecos CLI binary (the wheel installs it without its executable bit)."""
    exe = tmp_path_factory.mktemp("ecos") / "ecos"
    shutil.copyfile(ECOSPY / "binaries" / "ecos", exe)
    exe.chmod(0o755)
    return exe


def ecos_simulate(ecos, env, archive: Path, stop: float, step: float) -> list[dict]:
    r = subprocess.run([str(ecos), "simulate", "--path", archive.name, "--stopTime", repr(stop),
                        "--stepSize", repr(step), "--parameterSet", "default"],
                       cwd=archive.parent, capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    with open(archive.with_suffix(".csv"), newline="") as f:
        return list(csv.DictReader(f, skipinitialspace=True))


def ours(archive: Path, out: Path) -> dict[int, dict]:
    experiment.run(experiment.load(str(archive)), out, plots=False)
    with open(out / "results.csv", newline="") as f:
        return {round(float(r["time"]) * 1e9): r for r in csv.DictReader(f)}


def gates(row: dict, ecos: bool) -> tuple[int, ...]:
    return tuple(int(row[f"ctrl::S{x}[INT]" if ecos else f"ctrl.S{x}"]) for x in "abc")


def test_ecos_cli_runs_an_exported_system_as_our_master_does(tmp_path, built, env, ecos):
    """Every FMU at Ts = 100 us: Ecos's Jacobi step is our delay 1; gates equal at every
    step, currents to the CSV's six decimals."""
    archive = experiment.export_ssp(experiment.load("vsi-rl-fcs-delay", ["plant_step=1e-4", "stop_time=0.02"]),
                                    tmp_path / "s.ssp")
    theirs = ecos_simulate(ecos, env, archive, 0.02, 1e-4)
    mine = ours(archive, tmp_path / "ours")
    assert len(theirs) == 201 and all(r["ctrl::two_step[BOOL]"] == "1" for r in theirs)  # the set applied
    for r in theirs:
        m = mine[round(float(r["time"]) * 1e9)]
        assert gates(r, True) == gates(m, False), r["time"]
        for x in "abc":
            assert abs(float(r[f"plant::i{x}[REAL]"]) - float(m[f"plant.i{x}"])) <= CSV_HALF_UNIT + 1e-9, r["time"]
    assert any(abs(float(r["plant::ia[REAL]"])) > 5 for r in theirs)  # currents, not zeros


def test_ecos_decimation_publishes_a_controller_s_gates_one_base_step_after_the_sample(tmp_path, built, env, ecos):
    """The shipped scenario (plant 25 us, ctrl 100 us, base step 25 us): the same Jacobi
    master with one difference, named here. Ours (and libcosim's) gates change at multiples
    of Ts; Ecos's at multiples of Ts plus one base step."""
    archive = experiment.export_ssp(experiment.load("vsi-rl-fcs-delay", ["stop_time=0.004"]), tmp_path / "s.ssp")
    theirs = ecos_simulate(ecos, env, archive, 0.004, 25e-6)
    mine = sorted(ours(archive, tmp_path / "ours").items())

    def changes(seq):
        return [t for (t, g), (_, h) in zip(seq, seq[1:]) if g != h]

    ecos_changes = changes([(round(float(r["time"]) * 1e9), gates(r, True)) for r in theirs])
    our_changes = changes([(t, gates(r, False)) for t, r in mine])
    assert len(ecos_changes) > 10 and len(our_changes) > 10
    # changes are listed at the row before: the new gates are in the row at t + 25 us
    assert {(t + 25_000) % 100_000 for t in ecos_changes} == {25_000}
    assert {(t + 25_000) % 100_000 for t in our_changes} == {0}


API = """
import json, sys
from ecospy import EcosSimulation
out = []
for ssp in sys.argv[1:]:
    with EcosSimulation(ssp_path=ssp, step_size=1e-4) as sim:
        sim.init(parameter_set="default")
        sim.step_until(0.01)
        out.append([sim.get_real("plant::" + x) for x in ("ia", "ib", "ic")])
        sim.terminate()
print("VALUES " + json.dumps(out))
"""


def test_two_systems_one_after_the_other_in_ecos_s_python_api(tmp_path, built, env):
    """One Python process, ecospy's EcosSimulation twice (each FMU instantiated, run, freed,
    then again): both runs give our currents at t = 0.01 s, and the process ends with
    status 0 (pythonfmu's exit-time use-after-free aborted about one run in twenty before
    the loader finalised it: see test_c_host.py)."""
    sets = ["plant_step=1e-4", "stop_time=0.01"]
    a = experiment.export_ssp(experiment.load("vsi-rl-fcs-delay", sets), tmp_path / "a.ssp")
    b = experiment.export_ssp(experiment.load("vsi-rl-fcs-delay", [*sets, "I_ref=5"]), tmp_path / "b.ssp")
    r = subprocess.run([sys.executable, "-c", API, str(a), str(b)], capture_output=True, text=True,
                       timeout=300, env=env)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    values = json.loads(next(line for line in r.stdout.splitlines() if line.startswith("VALUES "))[7:])
    for archive, got in zip((a, b), values):
        last = ours(archive, tmp_path / archive.stem)[10_000_000]
        assert got == pytest.approx([float(last[f"plant.i{x}"]) for x in "abc"], rel=1e-10, abs=1e-9), archive.name
    assert values[0] != values[1]
