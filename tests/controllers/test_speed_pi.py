"""Speed PI of the PMSM drive (our design for paper 000): arithmetic, step response against
the continuous design, saturation, anti-windup, torque-limited reversal."""
import math

import numpy as np
import pytest

from controllers.speed_pi import SpeedPi
from plants.params import ParameterError

J = 0.01  # 000, Table I
W_RATED = 1200 * 2 * math.pi / 60


def run_shaft(pi, omega0, TL, n, delay, lag=0.0, h=1e-5):
    """J domega/dt = Te - TL; Te follows Te_ref through a first-order lag ``lag`` (0: ideal
    current loop), the PI's output acting ``delay`` (0 or 1) of its samples late.
    Returns the speed and Te_ref at the PI samples."""
    m = int(round(pi.Ts / h))
    w, te = omega0, pi.Te_ref
    pending = pi.Te_ref
    speeds, refs = [], []
    for k in range(n):
        u = pi.step(w, k * pi.Ts)
        speeds.append(w)
        refs.append(u)
        applied, pending = (pending, u) if delay else (u, u)
        for _ in range(m):
            te = applied if lag == 0.0 else te + (applied - te) * h / lag
            w += h * (te - TL) / J
    return np.array(speeds), np.array(refs)


def test_one_step_arithmetic():
    pi = SpeedPi(omega_ref=2.0)
    # backward Euler: the integrator already holds Ki Ts e_k at the first output
    assert pi.step(0.0, 0.0) == pytest.approx(1.2 * 2.0 + 36.0 * 1e-3 * 2.0, rel=1e-15)
    assert pi.integrator == pytest.approx(0.072, rel=1e-15)
    assert pi.error == 2.0 and not pi.saturated
    pi.omega_ref = 1.0  # tunable between steps
    assert pi.step(0.0, 1e-3) == pytest.approx(1.2 + 0.072 + 0.036, rel=1e-15)


def test_small_step_matches_continuous_design():
    """zeta = 1, omega_n = 60 rad/s: y = 1 - exp(-w t) + w t exp(-w t) (PI zero included)."""
    step = 10.0  # Kp * 10 = 12 N m < Te_max: linear
    pi = SpeedPi(omega_ref=step)
    w, _ = run_shaft(pi, 0.0, 0.0, 200, delay=0)
    t = np.arange(200) * pi.Ts
    wn = 60.0
    y = 1 - np.exp(-wn * t) + wn * t * np.exp(-wn * t)
    # sampling at omega_n Ts = 0.06 changes the response by O(omega_n Ts): 3.4 % measured
    assert np.abs(w / step - y).max() < 0.05
    # the continuous peak 1 + exp(-2) = 13.5 % at 2/omega_n = 33 ms; +-1.5 points, +-5 ms
    assert w.max() / step - 1 == pytest.approx(math.exp(-2), abs=0.015)
    assert t[w.argmax()] == pytest.approx(2 / wn, abs=5e-3)
    assert not pi.saturated and w[-1] == pytest.approx(step, rel=1e-3)
    # with the master's one-sample delay: still well damped (15 % peak measured)
    w_d, _ = run_shaft(SpeedPi(omega_ref=step), 0.0, 0.0, 200, delay=1)
    assert w_d.max() / step - 1 < 0.2 and w_d[-1] == pytest.approx(step, rel=1e-3)


def test_saturation_and_conditional_integration():
    pi = SpeedPi(omega_ref=100.0)
    for k in range(200):
        assert pi.step(0.0, k * 1e-3) == 30.0 and pi.saturated
    assert pi.integrator == 0.0  # clamped: never integrated towards the limit
    # the output leaves the limit as soon as the error turns: no wound-up integrator to
    # unwind (a plain PI would hold 200 * 36e-3 * 100 = 720 N m here)
    pi.omega_ref = -10.0
    assert pi.step(0.0, 0.2) == pytest.approx(-12.0 - 0.36, rel=1e-15) and not pi.saturated
    # symmetric at the lower limit
    pi = SpeedPi(omega_ref=-100.0)
    assert pi.step(0.0, 0.0) == -30.0 and pi.integrator == 0.0


def test_integrates_when_the_error_pulls_back():
    pi = SpeedPi(omega_ref=0.0)
    pi.reset(45.0)
    assert pi.integrator == 30.0 and pi.Te_ref == 30.0  # reset clamps to the limit
    # at the limit with a positive error: the integrator stays
    assert pi.step(-1.0, 0.0) == 30.0 and pi.integrator == 30.0
    # a negative error integrates (it brings the output back inside)
    u = pi.step(0.5, 1e-3)
    assert pi.integrator == pytest.approx(30.0 - 0.018, rel=1e-15)
    assert u == pytest.approx(-0.6 + 29.982, rel=1e-15)


@pytest.mark.parametrize("TL", [10.0, -15.0])  # 000, Fig. 6: the two load torques
def test_reversal_is_torque_limited_without_large_overshoot(TL):
    pi = SpeedPi(omega_ref=-W_RATED)
    pi.reset(TL)  # steady state at +1200 rpm under TL
    n = 300
    w, refs = run_shaft(pi, W_RATED, TL, n, delay=1, lag=0.4e-3)
    t = np.arange(n) * pi.Ts
    ramp = 2 * W_RATED * J / (30.0 + TL)  # full negative torque against the load
    # saturated through the ramp until Kp e + TL = -30, i.e. the speed error is
    # (30 + TL)/Kp, reached J/Kp = 8.3 ms before the ramp's end at its slope (30 + TL)/J
    assert (refs[(t > 2e-3) & (t < ramp - J / pi.Kp - 1e-3)] == -30.0).all()
    assert (refs[t > ramp - J / pi.Kp + 2e-3] > -30.0).all()
    # overshoot of the new set-point below 2 % of the 251 rad/s step (design: 1.5 %)
    assert -W_RATED - w.min() < 0.02 * 2 * W_RATED
    # within 2 % of the step no later than 10 ms after the torque-limited ramp
    outside = np.flatnonzero(np.abs(w + W_RATED) > 0.02 * 2 * W_RATED)
    assert t[outside[-1]] < ramp + 10e-3
    assert w[-1] == pytest.approx(-W_RATED, abs=0.05)
    assert pi.integrator == pytest.approx(TL, abs=0.05)  # it has learnt the load again


def test_parameters_are_checked():
    for kw in (dict(Ts=0.0), dict(Kp=-1.0), dict(Ki=-1.0), dict(Te_max=0.0)):
        with pytest.raises(ParameterError, match=next(iter(kw))):
            SpeedPi(**kw)
    pi = SpeedPi()
    pi.Ts = 2e-3
    pi.validate()
    pi.omega_ref = 1.0
    assert pi.step(0.0, 0.0) == pytest.approx(1.2 + 36.0 * 2e-3, rel=1e-15)
