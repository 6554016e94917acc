"""The PMSM drive's FMUs against their cores, to round-off (same inputs, same outputs)."""
from __future__ import annotations

import math
import random

import pytest

from controllers.pmsm_mpc import Cdmpc, Ppc, SwitchedDmpc
from controllers.speed_pi import SpeedPi
from cosim.engine.fmi import free_instance
from plants.pmsm import Pmsm
from tests_helpers_fmu import open_fmu  # tests/fmus/conftest.py puts it on sys.path

TS = 12.5e-6


@pytest.mark.parametrize("t_dead", [0.0, 2e-6])
def test_pmsm_fmu_equals_core(built, t_dead):
    fmu, vr = open_fmu(built["pmsm"], start={"omega_m0": 50.0, "B": 1e-3, "t_dead": t_dead})
    core = Pmsm(omega_m0=50.0, B=1e-3, t_dead=t_dead)
    rng = random.Random(4)
    outs = ["ia", "ib", "ic", "id", "iq", "theta_e", "omega_m", "Te", "van", "dead_an", "dead_cn"]
    for k in range(200):
        gates = [rng.randint(0, 1) for _ in range(3)]
        TL = rng.uniform(-20, 20)
        fmu.setInteger([vr["Sa"], vr["Sb"], vr["Sc"]], gates)
        fmu.setReal([vr["TL"]], [TL])
        fmu.doStep(k * TS, TS)
        core.step(gates, TL, TS)
        o = core.outputs()
        assert fmu.getReal([vr[n] for n in outs]) == pytest.approx([o[n] for n in outs], rel=1e-12, abs=1e-12)
        assert fmu.getInteger([vr[f"n_on_S{j}"] for j in range(1, 7)]) == list(core.n_on)
    fmu.terminate()
    free_instance(fmu)


@pytest.mark.parametrize("name, cls", [("cdmpc", Cdmpc), ("ppc", Ppc), ("sdmpc", SwitchedDmpc)])
def test_pmsm_controller_fmus_equal_cores(built, name, cls):
    fmu, vr = open_fmu(built[name])
    core = cls()
    rng = random.Random(5)
    ins = ["ia", "ib", "ic", "theta_e", "omega_m", "Te_ref"] + (["omega_ref"] if name == "sdmpc" else [])
    for k in range(400):
        iq = rng.uniform(-15, 15)
        th = rng.uniform(0, 2 * math.pi)
        ia = iq * -math.sin(th)
        ib = iq * -math.sin(th - 2 * math.pi / 3)
        vals = [ia + rng.gauss(0, 0.5), ib + rng.gauss(0, 0.5), 0.0, th, rng.uniform(100, 130),
                rng.uniform(-25, 25)]
        vals[2] = -vals[0] - vals[1]
        w_ref = 125.66 if k < 200 else rng.uniform(100, 130)
        if name == "sdmpc":
            vals.append(w_ref)
        fmu.setReal([vr[n] for n in ins], vals)
        fmu.doStep(k * TS, TS)
        core.step(tuple(vals[:3]), vals[3], vals[4], vals[5], k * TS, omega_ref=w_ref if name == "sdmpc" else None)
        assert fmu.getInteger([vr["Sa"], vr["Sb"], vr["Sc"]]) == list(core.gates), k
        assert fmu.getReal([vr["cost"], vr["fsw"], vr["iq_ref"]]) == pytest.approx(
            [core.cost, core.counter.fsw, core.iq_ref], rel=1e-12, abs=1e-12)
        if name == "sdmpc":
            assert fmu.getInteger([vr["mode"]]) == [core.mode]
    fmu.terminate()
    free_instance(fmu)


def test_speed_pi_fmu_equals_core(built):
    fmu, vr = open_fmu(built["speed_pi"], start={"omega_ref": 125.0})
    core = SpeedPi(omega_ref=125.0)
    w = 0.0
    for k in range(300):
        w += 0.8 * (k % 7 - 3)
        fmu.setReal([vr["omega_m"]], [w])
        fmu.doStep(k * 1e-3, 1e-3)
        assert fmu.getReal([vr["Te_ref"]]) == pytest.approx([core.step(w, k * 1e-3)], rel=1e-12, abs=1e-12)
    fmu.terminate()
    free_instance(fmu)
