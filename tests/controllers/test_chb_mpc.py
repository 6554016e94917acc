"""CHB FCS-MPC of paper 001: brute force over all gate states, redundancy, closed loop."""
import itertools
import math
import time
import zlib

import numpy as np
import pytest

from controllers.chb_mpc import ChbFcsMpc, ChbHybrid, gates_for
from plants.params import ParameterError

TS, LF, RF, VG, F = 100e-6, 12.6e-3, 0.6, 64.0, 50.0
W = 2 * math.pi * F

# --- an independent brute force over all 4^n gate states, from the paper's equations ------


class Brute:
    """Shadow of a controller written from 001 eq. 2-8, 12-13, 17-19 (numpy, 4^n gate states)."""

    def __init__(self, n, vdc, hybrid, ref_instant, vg_predict, lambda_sw=0.0, lam=0.8,
                 Kp=2.1, Kr=200.0, fc=250.0, I=3.0):
        self.n, self.vdc, self.hybrid = n, np.asarray(vdc, float), hybrid
        self.ref_instant, self.vg_predict = ref_instant, vg_predict
        self.lambda_sw, self.lam, self.Kp, self.Kr, self.fc, self.I = lambda_sw, lam, Kp, Kr, fc, I
        self.G = np.array(list(itertools.product((0, 1), repeat=2 * n)))  # all gate states
        self.U = self.G[:, 0::2] - self.G[:, 1::2]  # eq. 2
        self.vo = self.U @ self.vdc  # eq. 3
        # Documented candidate order: index sum d(u_i) 3^(i-1), d(0)=0, d(1)=1, d(-1)=2.
        d = np.where(self.U == -1, 2, self.U)
        self.uidx = d @ (3 ** np.arange(n))
        self.applied = np.zeros(2 * n, int)
        self.vg_prev = self.t_prev = None
        self.r1 = self.r2 = self.e1 = 0.0

    def ref(self, t):
        return self.I * math.sin(W * t)

    def step(self, i, vg, t):
        a, b = 1 - TS * RF / LF, TS / LF  # eq. 6, forward Euler sign
        u_app = self.applied[0::2] - self.applied[1::2]
        i1 = a * i + b * (u_app @ self.vdc - vg)  # eq. 5 with the applied state
        vg1 = vg
        if self.vg_predict == "sine" and self.vg_prev is not None:
            dd = t - self.t_prev
            if abs(math.sin(W * dd)) >= 1e-6 and dd > 0:
                vg1 = vg * math.cos(W * TS) + math.sin(W * TS) * (
                    vg * math.cos(W * dd) - self.vg_prev) / math.sin(W * dd)
        i2 = a * i1 + b * (self.vo - vg1)  # eq. 5 again, every gate state
        J = (self.ref(t + self.ref_instant * TS) - i2) ** 2  # eq. 19 first term
        comm = (self.G != self.applied).sum(axis=1)  # eq. 8 summed over the cells
        if self.hybrid:
            e = self.ref(t) - i
            c = math.cos(W * TS)
            r = self.Kr * TS * (e - c * self.e1) + 2 * c * self.r1 - self.r2  # eq. 12
            m = self.Kp * e + r
            tt = t + 1.5 * TS
            x = np.mod(self.fc * tt - np.arange(self.n) / (2 * self.n), 1.0)
            car = 1 - 4 * np.abs(x - 0.5)
            v = m / self.n
            upwm = (v > car).astype(int) - (-v > car).astype(int)  # eq. 17, unipolar
            J = J + self.lam * ((upwm - self.U) ** 2).sum(axis=1)  # eq. 18-19
            self.r2, self.r1, self.e1 = self.r1, r, e
        else:
            J = J + self.lambda_sw * comm
        tol = J.min() + 1e-12 * (1 + J.min())
        near = np.flatnonzero(J <= tol)
        n11 = ((self.G[:, 0::2] == 1) & (self.G[:, 1::2] == 1)).sum(axis=1)
        j = min(near, key=lambda q: (comm[q], self.uidx[q], n11[q]))
        # Costs per switching vector: the best gate realisation of each u.
        per_u = np.full(3 ** self.n, np.inf)
        np.minimum.at(per_u, self.uidx, J)
        self.applied = self.G[j].copy()
        self.vg_prev, self.t_prev = vg, t
        return tuple(int(g) for g in self.G[j]), J[j], per_u


CASES = [
    # (hybrid, ref_instant, vg_predict, lambda_sw, jitter)
    (False, 2, "sine", 0.0, False), (False, 0, "sine", 0.0, False),
    (False, 2, "hold", 0.0, False), (False, 2, "sine", 0.02, False),
    (False, 0, "hold", 0.3, True),
    (True, 2, "sine", 0.0, False), (True, 0, "sine", 0.0, False),
    (True, 2, "hold", 0.0, True), (True, 0, "hold", 0.0, False),
]


@pytest.mark.parametrize("hybrid,ref_instant,vg_predict,lambda_sw,jitter", CASES)
@pytest.mark.parametrize("n,vdc", [(3, (30.0, 30.0, 30.0)), (2, (30.0, 41.0))])
def test_brute_force(hybrid, ref_instant, vg_predict, lambda_sw, jitter, n, vdc):
    """1500 random states per case: currents near the reference +- 1.5 A, grid 64 V +-5 V
    noise, consecutive samples (or jittered spacing): the same gates and costs as the shadow."""
    rng = np.random.default_rng(zlib.crc32(repr((hybrid, ref_instant, vg_predict, lambda_sw, n)).encode()))
    kw = dict(n=n, Vdc=vdc, ref_instant=ref_instant, vg_predict=vg_predict)
    if hybrid:
        c = ChbHybrid(**kw)
    else:
        c = ChbFcsMpc(lambda_sw=lambda_sw, **kw)
    bf = Brute(n, vdc, hybrid, ref_instant, vg_predict, lambda_sw=lambda_sw)
    t = rng.uniform(0, 0.02)
    n_diff_u = 0
    for _ in range(1500):
        t += TS * (rng.uniform(0.5, 3.0) if jitter else 1.0)
        i = 3.0 * math.sin(W * t) + rng.uniform(-1.5, 1.5)
        vg = VG * math.sin(W * t) + rng.uniform(-5, 5)
        costs = c.evaluate(i, vg, t)
        g, J, per_u = bf.step(i, vg, t)
        # Costs: same formulas in another evaluation order, float round-off only.
        assert np.allclose(costs, per_u, rtol=1e-9, atol=1e-12)
        got = c.step(i, vg, t)
        assert got == g
        assert c.cost == pytest.approx(J, rel=1e-9, abs=1e-12)
        assert c.u == tuple(g[0::2][k] - g[1::2][k] for k in range(n))
        n_diff_u += len(set(c.u)) > 1
    assert n_diff_u > 50  # the test visited many different switching vectors


def test_redundancy_rule():
    # Per cell: u = 0 keeps (1,1) or (0,0), from (1,0)/(0,1) it goes to (0,0).
    assert gates_for((0, 0, 0), (1, 1, 0, 0, 1, 0)) == ((1, 1, 0, 0, 0, 0), 1)
    assert gates_for((0, 0, 0), (0, 1, 1, 1, 0, 0)) == ((0, 0, 1, 1, 0, 0), 1)
    assert gates_for((1, -1, 0), (1, 1, 1, 1, 1, 1)) == ((1, 0, 0, 1, 1, 1), 2)
    # Through the controller: unequal cells (no other u gives v_o = 0), zero reference and
    # grid, and a current such that i(k+1) = 0 under the applied state: u = (0, 0, 0) is the
    # unique optimum (J = 0); its gates follow the rule.
    vdc = (30.0, 31.0, 33.0)
    c = ChbFcsMpc(I_ref=0.0, Vdc=vdc)
    applied = (1, 1, 0, 1, 1, 0)  # u = (0, -1, 1), v_o = 2 V
    c.reset(applied)
    a, b = 1 - TS * RF / LF, TS / LF
    i0 = -b * 2.0 / a
    assert c.step(i0, 0.0, 0.0) == (1, 1, 0, 0, 0, 0)
    assert c.u == (0, 0, 0) and c.cost < 1e-28
    # Equal v_o from several cells: fewest commutations, then cell 1 first.
    c = ChbFcsMpc(Rf=0.0, vg_predict="hold")
    t = 0.0
    target = 30.0 * TS / LF  # one level for one sample: i(k+2) = ref wants +1 level
    c.I_ref = target / math.sin(W * 2 * TS)
    assert c.step(0.0, 0.0, t) == (1, 0, 0, 0, 0, 0)
    c.reset((0, 0, 1, 1, 0, 0))  # from here cell 2 costs 1 commutation as well
    assert c.step(0.0, 0.0, t) == (1, 0, 1, 1, 0, 0)


def test_parameters_and_vdc_properties():
    c = ChbFcsMpc()
    assert c.Vdc == (30.0, 30.0, 30.0) and c.Vdc2 == 30.0
    c.Vdc3 = 25.0
    c.validate()
    assert c.Vdc == (30.0, 30.0, 25.0)
    with pytest.raises(AttributeError):
        c.Vdc4
    for cls, kw in [(ChbFcsMpc, dict(ref_instant=1)), (ChbFcsMpc, dict(Lf=0.0)),
                    (ChbFcsMpc, dict(Vdc=(30.0, 30.0))), (ChbFcsMpc, dict(lambda_sw=-1)),
                    (ChbHybrid, dict(lambda_ss=-0.1)), (ChbHybrid, dict(f_c=0.0)),
                    (ChbHybrid, dict(vg_predict="rotate")), (ChbFcsMpc, dict(n=9, Vdc=30.0))]:
        with pytest.raises(ParameterError):
            cls(**kw)
    h = ChbHybrid(n=2, Vdc=40.0)
    assert h.Vdc == (40.0, 40.0) and len(h.candidates) == 9
    before = (h.gates, h.pr.r1, h.pr.e1)
    h.evaluate(1.0, 10.0, 1e-3)
    assert (h.gates, h.pr.r1, h.pr.e1) == before


# --- closed loop with an exact RL + grid plant ---------------------------------------------


def simulate(ctrl, T=0.3, L=LF, R=RF, n=3, vdc=30.0):
    """Exact solution of L di/dt = v_o - R i - VG sin(w t) with v_o held per sample; the gates
    returned at t_k act on [t_k + Ts, t_k + 2 Ts). Returns samples i(t_k) and gates."""
    Z, phi = math.hypot(R, W * L), math.atan2(W * L, R)

    def iss(t, vo):  # steady state for constant v_o
        return vo / R - VG / Z * math.sin(W * t - phi)

    N = int(round(T / TS))
    i, applied = 0.0, (0,) * (2 * n)
    I, G = np.zeros(N), np.zeros((N, 2 * n), int)
    calls = 0.0
    for k in range(N):
        t = k * TS
        I[k] = i
        t0 = time.perf_counter()
        new = ctrl.step(i, VG * math.sin(W * t), t)
        calls += time.perf_counter() - t0
        G[k] = applied
        vo = vdc * sum(applied[2 * c] - applied[2 * c + 1] for c in range(n))
        i = iss(t + TS, vo) + (i - iss(t, vo)) * math.exp(-R * TS / L)
        applied = new
    return I, G, calls / N


def metrics(I, G, cycles=5, Iref=3.0):
    """Fundamental of i(t_k) over the last `cycles` periods vs 3 sin(w t): magnitude error
    (%), phase error (deg, + = leading), and the average switching frequency per
    semiconductor in p.u. of 50 Hz (gate transitions / 2 per signal, averaged)."""
    n = int(round(cycles / (F * TS)))
    t = np.arange(len(I))[-n:] * TS
    c = 2 / n * np.sum(I[-n:] * np.exp(-1j * W * t)) * 1j  # = A e^{j phase} for A sin(wt+ph)
    trans = np.abs(np.diff(G[-n - 1:], axis=0)).sum(axis=0)
    fsw = trans.mean() / 2 / (n * TS)
    return 100 * (abs(c) / Iref - 1), math.degrees(np.angle(c)), fsw / F


@pytest.fixture(scope="module")
def closed_loop():
    res = {}
    for name, ctrl in [("conventional, ref k+2", ChbFcsMpc(ref_instant=2)),
                       ("conventional, ref k", ChbFcsMpc(ref_instant=0)),
                       ("hybrid 5 p.u., ref k+2", ChbHybrid(ref_instant=2)),
                       ("hybrid 5 p.u., ref k", ChbHybrid(ref_instant=0)),
                       ("hybrid 7 p.u., ref k+2", ChbHybrid(f_c=350.0))]:
        I, G, dt = simulate(ctrl)
        res[name] = metrics(I, G) + (dt, G)
        mag, ph, fsw = res[name][:3]
        print(f"\n{name:24s}: magnitude error {mag:+.3f} %, phase error {ph:+.3f} deg, "
              f"ASFS {fsw:.2f} p.u. of 50 Hz, step() {dt * 1e6:.1f} us/call")
    return res


def test_closed_loop_tracking(closed_loop):
    r = closed_loop
    conv2, conv0 = r["conventional, ref k+2"], r["conventional, ref k"]
    for name in ("hybrid 5 p.u., ref k+2", "hybrid 5 p.u., ref k", "hybrid 7 p.u., ref k+2"):
        mag, ph, fsw = r[name][:3]
        # PR resonance: zero 50 Hz error up to the residual of the 0.3 s transient and the
        # DFT of a rippled signal; the paper reports 0.2 % and 0 deg (section IV.A).
        assert abs(ph) < 0.2 and abs(mag) < 0.5
        assert abs(ph) < abs(conv2[1]) and abs(ph) < abs(conv0[1])
        assert fsw < conv2[2] and fsw < conv0[2]
    # Reference not advanced: the two-sample lag (2 Ts = 3.6 deg at 50 Hz) plus the Euler
    # model's bias: the paper's -4.2 deg; with the advanced reference far less.
    assert -5.0 < conv0[1] < -3.0
    assert abs(conv2[1]) < 1.0 and abs(conv2[0]) < 1.0 and abs(conv0[0]) < 1.0
    # Hybrid switching ~ the PWM's: each leg switches at f_c (5 or 7 p.u.), plus MPC overrides.
    assert 4.5 < r["hybrid 5 p.u., ref k+2"][2] < 6.5
    assert 6.5 < r["hybrid 7 p.u., ref k+2"][2] < 8.5
    for name, v in r.items():
        assert v[3] < 1e-3, name  # per-call time, generous bound for slow CI machines


def test_lambda_ss_zero_is_conventional():
    """Fig. 17's change-over: lambda_ss = 0 makes the hybrid choose as the conventional."""
    for ri in (0, 2):
        _, Gc, _ = simulate(ChbFcsMpc(ref_instant=ri), T=0.04)
        _, Gh, _ = simulate(ChbHybrid(ref_instant=ri, lambda_ss=0.0), T=0.04)
        assert np.array_equal(Gc, Gh)
