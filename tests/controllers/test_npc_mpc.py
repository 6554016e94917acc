"""Sequential multistep MPC of the 3L-NPC back-to-back PMSG (paper 003): subproblems vs
brute force, pair selection vs brute force, closed loop with the plant, visited nodes."""
import itertools
import math

import numpy as np
import pytest

from controllers.npc_mpc import SequentialMpc
from plants.npc_b2b import NpcBackToBack

Ts = 50e-6
# Independent model constants (Table I), written out again here.
Rs, Ls, PSI, P, Rg, Lg, E, WG, C = 0.1379, 0.019, 0.42675, 3, 0.156, 0.020, 250.0, \
    100 * math.pi, 1100e-6
KC = math.sqrt(2 / 3) * np.array([[1, -0.5, -0.5], [0, math.sqrt(3) / 2, -math.sqrt(3) / 2]])
ALL27 = [np.array(s) for s in itertools.product((-1, 0, 1), repeat=3)]


def vexact(s, V1, V2):
    s = np.asarray(s)
    return KC @ np.where(s == 1, V1, np.where(s == -1, -V2, 0.0))


def random_meas(rng):
    th = rng.uniform(0, 2 * np.pi)
    ph = rng.uniform(0, 2 * np.pi)
    im = KC.T @ rng.normal(0, 8, 2)
    ig = KC.T @ rng.normal(0, 8, 2)
    vg = E * np.cos(ph - 2 * np.pi * np.arange(3) / 3)
    return dict(ia_m=im[0], ib_m=im[1], ic_m=im[2], theta_e=th,
                omega_m=rng.uniform(60, 130), ia_g=ig[0], ib_g=ig[1], ic_g=ig[2],
                v_ga=vg[0], v_gb=vg[1], v_gc=vg[2], Vdc1=350 + rng.normal(0, 3),
                Vdc2=350 + rng.normal(0, 3), Te_ref=rng.uniform(-25, 25))


def brute_force(meas, um0, ug0, P_ref, lam=0.1, id_ref=0.0, Q_ref=0.0):
    """Per-state machine and grid costs (27 each) and the V_O(k+2) of every pair (27x27),
    N_h = 1, straight from the model (one-sample delay, Euler)."""
    m = meas
    V1, V2 = m["Vdc1"], m["Vdc2"]
    Vdc = V1 + V2
    th, we = m["theta_e"], P * m["omega_m"]
    im_abc = np.array([m["ia_m"], m["ib_m"], m["ic_m"]])
    ig_abc = np.array([m["ia_g"], m["ib_g"], m["ic_g"]])
    im, ig = KC @ im_abc, KC @ ig_abc
    eg = KC @ np.array([m["v_ga"], m["v_gb"], m["v_gc"]])

    def emf(a):
        return we * PSI * np.array([-np.sin(a), np.cos(a)])

    def rot(v, a):
        return np.array([np.cos(a) * v[0] - np.sin(a) * v[1], np.sin(a) * v[0] + np.cos(a) * v[1]])

    im1 = im + Ts / Ls * (emf(th) - Rs * im - vexact(um0, V1, V2))
    ig1 = ig + Ts / Lg * (vexact(ug0, V1, V2) - Rg * ig - eg)
    VO1 = V1 - V2 + Ts / C * (np.abs(um0) @ im_abc - np.abs(ug0) @ ig_abc)
    th2 = th + 2 * we * Ts
    iq_ref = m["Te_ref"] / (P * PSI)
    ref_ab = np.array([np.cos(th2) * id_ref - np.sin(th2) * iq_ref,
                       np.sin(th2) * id_ref + np.cos(th2) * iq_ref])
    eg1, eg2 = rot(eg, WG * Ts), rot(eg, 2 * WG * Ts)
    Sb = math.sqrt(1.5) * E
    Jm, Jn = np.zeros(27), np.zeros(27)
    for n, s in enumerate(ALL27):
        i2 = im1 + Ts / Ls * (emf(th + we * Ts) - Rs * im1 - Vdc / 2 * KC @ s)
        Jm[n] = np.sum((i2 - ref_ab) ** 2) + lam * np.sum((s - um0) ** 2)
        g2 = ig1 + Ts / Lg * (Vdc / 2 * KC @ s - Rg * ig1 - eg1)
        Pp = eg2[0] * g2[0] + eg2[1] * g2[1]
        Qp = eg2[1] * g2[0] - eg2[0] * g2[1]
        Jn[n] = ((Pp - P_ref) ** 2 + (Qp - Q_ref) ** 2) / Sb ** 2 + lam * np.sum((s - ug0) ** 2)
    a1m, a1g = KC.T @ im1, KC.T @ ig1
    VO2 = np.array([[VO1 + Ts / C * (np.abs(sm) @ a1m - np.abs(sg) @ a1g) for sg in ALL27]
                    for sm in ALL27])
    return Jm, Jn, VO2


def seeded_controller(meas, rng, **kw):
    c = SequentialMpc(Ts=Ts, N_h=1, Kp_v=0.0, Ki_v=0.0, **kw)
    c.u_app_m = tuple(int(x) for x in rng.integers(-1, 2, 3))
    c.u_app_g = tuple(int(x) for x in rng.integers(-1, 2, 3))
    return c


def tie_key(s, u_prev):
    return (int(np.abs(np.asarray(s) - u_prev).sum()), tuple(int(x) for x in s))


@pytest.mark.parametrize("seed", range(6))
def test_subproblems_equal_exhaustive_27(seed):
    rng = np.random.default_rng(seed)
    meas = random_meas(rng)
    c = seeded_controller(meas, rng, N_k=27, N_l=27)
    um0, ug0 = np.array(c.u_app_m), np.array(c.u_app_g)
    c.step(meas, 0.0)
    assert c.P_ref == pytest.approx(meas["omega_m"] * meas["Te_ref"])
    Jm, Jn, _ = brute_force(meas, um0, ug0, c.P_ref)
    for cand, J, ref, u0 in ((c.cand_machine, c.cand_J_m, Jm, um0),
                             (c.cand_grid, c.cand_J_n, Jn, ug0)):
        assert cand.shape == (27, 3)
        assert len({tuple(r) for r in cand}) == 27
        idx = [ALL27_INDEX[tuple(r)] for r in cand]
        np.testing.assert_allclose(J, ref[idx], rtol=1e-9, atol=1e-9)
        assert np.all(np.diff(ref[idx]) >= -1e-9 * (1 + ref.max()))
        # the best one: exhaustive argmin, ties by fewest commutations, then lexicographic
        best = min(range(27), key=lambda n: (round(ref[n], 9),) + tie_key(ALL27[n], u0))
        assert ref[idx[0]] == pytest.approx(ref[best], rel=1e-10, abs=1e-10)
    # the standard method returns the exhaustive minimisers
    c2 = SequentialMpc(Ts=Ts, N_h=1, Kp_v=0.0, Ki_v=0.0, method="standard")
    c2.u_app_m, c2.u_app_g = tuple(um0), tuple(ug0)
    sm, sg = c2.step(meas, 0.0)
    assert Jm[ALL27_INDEX[sm]] == pytest.approx(Jm.min(), rel=1e-10, abs=1e-10)
    assert Jn[ALL27_INDEX[sg]] == pytest.approx(Jn.min(), rel=1e-10, abs=1e-10)


ALL27_INDEX = {tuple(int(x) for x in s): n for n, s in enumerate(ALL27)}


@pytest.mark.parametrize("seed", range(6))
def test_sequential_pair_is_brute_force_optimum(seed):
    rng = np.random.default_rng(100 + seed)
    meas = random_meas(rng)
    meas["Vdc1"] += 4.0                      # an imbalance to correct
    c = seeded_controller(meas, rng, N_k=27, N_l=27, lam_V=0.5)
    um0, ug0 = np.array(c.u_app_m), np.array(c.u_app_g)
    sm, sg = c.step(meas, 0.0)
    Jm, Jn, VO2 = brute_force(meas, um0, ug0, c.P_ref)
    total = Jm[:, None] + Jn[None, :] + 0.5 * VO2 ** 2
    got = total[ALL27_INDEX[sm], ALL27_INDEX[sg]]
    assert got == pytest.approx(total.min(), rel=1e-9, abs=1e-9)
    assert c.J_total == pytest.approx(got, rel=1e-9)
    assert c.V_O_pred[0] == pytest.approx(VO2[ALL27_INDEX[sm], ALL27_INDEX[sg]], abs=1e-9)
    # literal eq. 33 (least |V_O|, then least J_m + J_n)
    rng2 = np.random.default_rng(100 + seed)
    random_meas(rng2)
    c3 = seeded_controller(meas, rng2, N_k=27, N_l=27, stage2="vo")
    sm3, sg3 = c3.step(meas, 0.0)
    vo = np.abs(VO2)
    assert vo[ALL27_INDEX[sm3], ALL27_INDEX[sg3]] == pytest.approx(vo.min(), abs=1e-9)
    near = vo <= vo.min() + 1e-9
    tr = np.where(near, Jm[:, None] + Jn[None, :], np.inf)
    assert tr[ALL27_INDEX[sm3], ALL27_INDEX[sg3]] == pytest.approx(tr.min(), rel=1e-9)


def closed_loop(method, T=0.04, N_h=1, Nk=5, T_drive=20.0, rpm=1125.0, **kw):
    pl = NpcBackToBack(h_int=10e-6, omega_m0=rpm * 2 * math.pi / 60)
    c = SequentialMpc(Ts=Ts, N_h=N_h, N_k=Nk, N_l=Nk, method=method, **kw)
    applied = ((0, 0, 0), (0, 0, 0))
    rows, vis = [], []
    for k in range(int(round(T / Ts))):
        t = k * Ts
        meas = pl.outputs()
        meas["Te_ref"] = T_drive
        new = c.step(meas, t)
        vis.append((c.visited, c.visited_machine, c.visited_grid))
        pl.step(applied[0], applied[1], T_drive, t, Ts)   # one-sample delay
        applied = new
        o = pl.outputs()
        rows.append((o["t"], o["Vdc"], o["V_O"], o["Te"], o["i_d"], o["P"], o["Q"]))
    r = np.array(rows)
    fsw_m = sum(pl.n_on[:12]) / 12 / T
    return r, np.array(vis), fsw_m


@pytest.fixture(scope="module")
def loops():
    return {m: closed_loop(m) for m in ("standard", "sequential", "linearised")}


@pytest.mark.parametrize("method", ["standard", "sequential", "linearised"])
def test_closed_loop_tracks(loops, method):
    r, _, fsw = loops[method]
    late = r[:, 0] > 0.02
    Te, i_d, Vdc, Q = r[late, 3], r[late, 4], r[late, 1], r[late, 6]
    assert abs(Te.mean() - 20.0) < 0.5
    assert np.sqrt(np.mean((Te - 20.0) ** 2)) < 1.0
    assert np.sqrt(np.mean(i_d ** 2)) < 1.0
    assert np.all(np.abs(r[:, 1] - 700.0) < 10.0)         # start-up transient included
    assert np.all(np.abs(Vdc - 700.0) < 2.0)
    assert np.sqrt(np.mean(Q ** 2)) < 300.0
    # the grid takes the machine power (~ omega_m Te = 2.36 kW minus losses)
    assert 2000 < r[late, 5].mean() < 2400
    assert 300 < fsw < 5000


def test_sequential_holds_neutral_point(loops):
    vo = {m: np.abs(loops[m][0][:, 2]).max() for m in loops}
    assert vo["standard"] > 10.0            # no balancing: the NP drifts
    assert vo["sequential"] < 0.4 * vo["standard"]
    assert vo["linearised"] < vo["standard"]
    r, _, _ = closed_loop("sequential", T=0.02, stage2="vo")
    assert np.abs(r[:, 2]).max() < 1.0      # eq. 33 as printed: inside Fig. 8's +-1 V


def test_visited_nodes(loops):
    for m, (_, vis, _) in loops.items():
        assert np.all(vis[:, 0] == vis[:, 1] + vis[:, 2])
        assert np.all(vis[:, 1:] >= 3)                       # at least one root-to-leaf path
        assert np.all(vis[:, 1:] <= 3 + 9 + 27)              # the full tree, N_h = 1
    assert loops["sequential"][1][:, 0].mean() > loops["standard"][1][:, 0].mean()
    rng = np.random.default_rng(7)
    meas = random_meas(rng)
    c = SequentialMpc(N_h=2, N_k=27, N_l=27)
    c.step(meas, 0.0)
    assert c.visited_machine >= 27 + 9 + 3                   # the 27 best leaves at least
    rep = SequentialMpc(N_h=2, N_k=27, N_l=27, search="repeated")
    rep.step(meas, 0.0)
    np.testing.assert_array_equal(rep.cand_machine, c.cand_machine)
    np.testing.assert_array_equal(rep.cand_grid, c.cand_grid)
    assert rep.visited > c.visited


def test_multistep_machine_best_equals_exhaustive():
    """N_h = 2: the machine-side best of 729 sequences, predicted independently."""
    rng = np.random.default_rng(3)
    meas = random_meas(rng)
    c = SequentialMpc(N_h=2, N_k=3, method="sequential")
    c.u_app_m = (1, 0, -1)
    c.step(meas, 0.0)
    m = meas
    V1, V2 = m["Vdc1"], m["Vdc2"]
    th, we = m["theta_e"], P * m["omega_m"]
    im = KC @ np.array([m["ia_m"], m["ib_m"], m["ic_m"]])
    emf = lambda a: we * PSI * np.array([-np.sin(a), np.cos(a)])  # noqa: E731
    iq = m["Te_ref"] / (P * PSI)
    ref = lambda a: np.array([-np.sin(a) * iq, np.cos(a) * iq])  # noqa: E731
    u0 = np.array([1, 0, -1])
    i1 = im + Ts / Ls * (emf(th) - Rs * im - vexact(u0, V1, V2))
    costs = {}
    for s1 in ALL27:
        i2 = i1 + Ts / Ls * (emf(th + we * Ts) - Rs * i1 - (V1 + V2) / 2 * KC @ s1)
        for s2 in ALL27:
            i3 = i2 + Ts / Ls * (emf(th + 2 * we * Ts) - Rs * i2 - (V1 + V2) / 2 * KC @ s2)
            J = (np.sum((i2 - ref(th + 2 * we * Ts)) ** 2) + np.sum((i3 - ref(th + 3 * we * Ts)) ** 2)
                 + 0.1 * (np.sum((s1 - u0) ** 2) + np.sum((s2 - s1) ** 2)))
            costs[tuple(s1) + tuple(s2)] = J
    best3 = sorted(costs.values())[:3]
    np.testing.assert_allclose(c.cand_J_m, best3, rtol=1e-9)
    for row, J in zip(c.cand_machine, c.cand_J_m):
        assert costs[tuple(int(x) for x in row)] == pytest.approx(J, rel=1e-9)


def test_validation_and_meas_forms():
    with pytest.raises(ValueError):
        SequentialMpc(method="bogus")
    with pytest.raises(ValueError):
        SequentialMpc(N_h=0)
    with pytest.raises(ValueError):
        SequentialMpc(Ts=-1.0)
    rng = np.random.default_rng(1)
    meas = random_meas(rng)
    keys = ("ia_m", "ib_m", "ic_m", "theta_e", "omega_m", "ia_g", "ib_g", "ic_g",
            "v_ga", "v_gb", "v_gc", "Vdc1", "Vdc2", "Te_ref")
    a, b = SequentialMpc(), SequentialMpc()
    assert a.step(meas, 0.0) == b.step(tuple(meas[k] for k in keys), 0.0)
    d = dict(meas)
    d["iq_ref"] = d.pop("Te_ref") / (P * PSI)
    fresh = SequentialMpc()
    assert fresh.step(d, 0.0) == SequentialMpc().step(meas, 0.0)
    fresh.reset()
    assert fresh.u_app_m == (0, 0, 0) and fresh.integ == 0.0


def test_warm_start_same_trajectory_fewer_nodes():
    """The warm start's radius holds N_k feasible sequences: the same choices at every
    step (so the same trajectory, bit for bit), never more nodes."""
    cold, vis_c, f_c = closed_loop("sequential", T=0.01, N_h=2, Nk=5)
    warm, vis_w, f_w = closed_loop("sequential", T=0.01, N_h=2, Nk=5, warm_start=True)
    np.testing.assert_array_equal(cold, warm)
    assert f_c == f_w
    assert vis_w[:, 0].sum() <= vis_c[:, 0].sum()
