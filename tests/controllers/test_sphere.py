"""N-best sphere decoder (paper 003, eq. 34-38, Alg. 1-2): exhaustive equality, ties, nodes."""
import itertools
import math
import time

import numpy as np
import pytest

from controllers import sphere
from controllers.sphere import (
    TIE_REL, difference_matrices, exhaustive_nbest, lsq_costs, quadratic_to_lsq,
    sphere_nbest, sphere_nbest_repeated, tracking_qp,
)

N_BESTS = (1, 4, 5, 10)

# --- instances ---------------------------------------------------------------------------

# Power-invariant Clarke (2 x 3): the common mode is invisible in the prediction.
K = math.sqrt(2 / 3) * np.array([[1, -0.5, -0.5], [0, math.sqrt(3) / 2, -math.sqrt(3) / 2]])


def mpc_xi(N_h, theta, Ts=50e-6, R=0.1379, L=0.019, Vdc=700.0, w=353.4):
    """Xi of eq. 22a for a dq current model (003 Table I machine side, 1125 rpm, p = 3),
    C = I, frozen over the horizon; inputs are the phase levels in units of Vdc/2."""
    P = np.array([[np.cos(theta), np.sin(theta)], [-np.sin(theta), np.cos(theta)]])
    A = np.eye(2) + Ts * np.array([[-R / L, w], [-w, -R / L]])
    B = Ts / L * Vdc / 2 * P @ K
    Xi = np.zeros((2 * N_h, 3 * N_h))
    for r in range(N_h):
        for c in range(r + 1):
            Xi[2 * r:2 * r + 2, 3 * c:3 * c + 3] = np.linalg.matrix_power(A, r - c) @ B
    return Xi


def mpc_instance(rng, N_h, lam=0.1, noise=0.2, u_prev=None):
    """MPC-like (H, ubar, u_prev): reachable reference plus noise, costs in A^2 as in 003."""
    Xi = mpc_xi(N_h, rng.uniform(0, 2 * np.pi))
    g = -(Xi @ rng.uniform(-1, 1, 3 * N_h)) - noise * rng.normal(size=2 * N_h)
    S, E = difference_matrices(3, N_h)
    if u_prev is None:
        u_prev = rng.integers(-1, 2, 3)
    Q, f, c = tracking_qp(Xi, g, lam, S, E, u_prev)
    H, ubar, _ = quadratic_to_lsq(Q, f, c)
    return H, ubar, u_prev


def random_instance(rng, n):
    A = rng.normal(size=(n, n))
    Q = A.T @ A + rng.uniform(0.01, 1.0) * np.eye(n)
    H, ubar, _ = quadratic_to_lsq(Q, 2.0 * rng.normal(size=n))
    return H, ubar


def cyclic_tie_instance(rng, N_h, lam=0.1):
    """Exact ties by construction: zero tracking error and u_prev = (s, s, s). Q and f are
    then invariant under the same cyclic phase permutation of every step (a 120 deg
    rotation commutes with the dq model), and with s = 0 under U -> -U as well."""
    s = int(rng.integers(-1, 2))
    Xi = mpc_xi(N_h, rng.uniform(0, 2 * np.pi))
    S, E = difference_matrices(3, N_h)
    u_prev = np.array([s, s, s])
    Q, f, c = tracking_qp(Xi, np.zeros(2 * N_h), lam, S, E, u_prev)
    H, ubar, _ = quadratic_to_lsq(Q, f, c)
    return H, ubar, u_prev


def integer_instance(rng, n):
    """Integer H and half-integer ubar: every cost is exact, ties are bitwise."""
    H = np.triu(rng.integers(-2, 3, size=(n, n))).astype(float)
    H[np.diag_indices(n)] = rng.integers(1, 3, size=n)
    return H, rng.integers(-3, 4, size=n) / 2.0


def check(H, ubar, u_prev, n_best=N_BESTS, repeated=True):
    """Both sphere forms equal exhaustive enumeration for every n_best."""
    ex_s, ex_c, _ = exhaustive_nbest(H, ubar, max(n_best), u_prev=u_prev)
    for nb in n_best:
        s, c, _ = sphere_nbest(H, ubar, nb, u_prev=u_prev)
        np.testing.assert_array_equal(s, ex_s[:nb])
        np.testing.assert_array_equal(c, ex_c[:nb])
        if repeated:
            s, c, _ = sphere_nbest_repeated(H, ubar, nb, u_prev=u_prev)
            np.testing.assert_array_equal(s, ex_s[:nb])
            np.testing.assert_array_equal(c, ex_c[:nb])
    return ex_s, ex_c


def tied_pairs(costs):
    return int(np.sum(np.diff(costs) <= TIE_REL * (1 + costs[:-1])))


# --- problem construction ----------------------------------------------------------------

def test_difference_matrices_eq_24():
    rng = np.random.default_rng(0)
    S, E = difference_matrices(3, 4)
    U = rng.integers(-1, 2, 12)
    u_prev = rng.integers(-1, 2, 3)
    steps = np.vstack([u_prev, U.reshape(4, 3)])
    np.testing.assert_array_equal(S @ U - E @ u_prev, np.diff(steps, axis=0).reshape(-1))


def test_quadratic_to_lsq_equals_direct_cost():
    rng = np.random.default_rng(1)
    for n in (1, 3, 6, 15):
        A = rng.normal(size=(n, n))
        Q = A.T @ A + 0.1 * np.eye(n)
        f, c = rng.normal(size=n), rng.normal()
        H, ubar, cp = quadratic_to_lsq(Q, f, c)
        assert np.allclose(np.tril(H, -1), 0.0) and np.all(np.diag(H) > 0)
        np.testing.assert_allclose(H.T @ H, Q, rtol=1e-12, atol=1e-12)
        u_unc = -np.linalg.solve(Q, f)
        np.testing.assert_allclose(ubar, H @ u_unc, rtol=1e-9, atol=1e-12)
        U = rng.integers(-1, 2, size=(50, n)).astype(float)
        direct = np.einsum("ki,ij,kj->k", U, Q, U) + 2 * U @ f + c
        np.testing.assert_allclose(lsq_costs(H, ubar, U) + cp, direct, rtol=1e-10,
                                   atol=1e-10 * (1 + abs(c) + ubar @ ubar))


def test_tracking_qp_equals_eq_26():
    rng = np.random.default_rng(2)
    N_h, lam = 3, 0.1
    Xi = mpc_xi(N_h, 0.3)
    g = rng.normal(size=2 * N_h)
    S, E = difference_matrices(3, N_h)
    u_prev = np.array([1, 0, -1])
    Q, f, c = tracking_qp(Xi, g, lam, S, E, u_prev)
    H, ubar, cp = quadratic_to_lsq(Q, f, c)
    for U in rng.integers(-1, 2, size=(20, 3 * N_h)):
        J = np.sum((Xi @ U + g) ** 2) + lam * np.sum((S @ U - E @ u_prev) ** 2)
        assert U @ Q @ U + 2 * f @ U + c == pytest.approx(J, rel=1e-12)
        assert lsq_costs(H, ubar, U)[0] + cp == pytest.approx(J, rel=1e-9, abs=1e-9)


def lsq_costs_loop(H, ubar, U):
    """The canonical cost as the docstring states it, one float at a time."""
    out = []
    for u in U.tolist():
        total = 0.0
        for i in range(len(u)):
            r = -ubar[i] + H[i, i] * u[i]
            for j in range(i + 1, len(u)):
                r = r + H[i, j] * u[j]
            total = total + r * r
        out.append(total)
    return np.array(out)


def test_lsq_costs_is_the_canonical_formula_bitwise():
    """Both evaluation paths (few and many sequences) are the loop of the docstring."""
    rng = np.random.default_rng(12)
    for n in (1, 2, 3, 7, 15):
        for k in (1, 2, 9, 200):
            H = np.triu(rng.normal(size=(n, n))) * 10.0 ** rng.integers(-3, 4)
            ubar = rng.normal(size=n) * 10.0 ** rng.integers(-3, 4)
            ubar[rng.random(n) < 0.2] = 0.0
            U = rng.integers(-1, 2, size=(k, n)).astype(float)
            expect = lsq_costs_loop(H, ubar, U)
            np.testing.assert_array_equal(lsq_costs(H, ubar, U), expect)
            junk = H + np.tril(rng.normal(size=(n, n)), -1)      # the lower part is unused
            np.testing.assert_array_equal(lsq_costs(junk, ubar, U), expect)
            np.testing.assert_array_equal(lsq_costs(H, ubar, U[0]), expect[:1])


def test_quadratic_to_lsq_rejects_non_finite():
    with pytest.raises(ValueError):
        quadratic_to_lsq(np.eye(2), np.array([np.nan, 1.0]))
    H, ubar, cp = quadratic_to_lsq(np.zeros((0, 0)), np.zeros(0), 2.0)
    assert H.shape == (0, 0) and ubar.shape == (0,) and cp == 2.0


# --- equality with exhaustive enumeration ------------------------------------------------

def test_matches_exhaustive_random_instances():
    """>= 1000 instances at N_h = 1, 2 (27 and 729 sequences), n_best in {1, 4, 5, 10}."""
    rng = np.random.default_rng(3)
    count = 0
    for N_h in (1, 2):
        for k in range(250):
            H, ubar = random_instance(rng, 3 * N_h)
            check(H, ubar, rng.integers(-1, 2, 3) if k % 2 else None)
            H, ubar, u_prev = mpc_instance(rng, N_h, lam=(0.1, 0.01, 1.0)[k % 3])
            check(H, ubar, u_prev)
            count += 2
    assert count >= 1000


def test_matches_exhaustive_with_exact_ties():
    rng = np.random.default_rng(4)
    ties = 0
    for N_h in (1, 2):
        for _ in range(100):
            H, ubar, u_prev = cyclic_tie_instance(rng, N_h, lam=rng.choice([0.1, 0.01]))
            _, c = check(H, ubar, u_prev)
            ties += tied_pairs(c)
            H, ubar = integer_instance(rng, 3 * N_h)
            u_prev = rng.integers(-1, 2, 3)
            _, c = check(H, ubar, u_prev)
            ties += tied_pairs(c)
    assert ties > 500  # the tie rule is exercised


def test_tie_rule_independently():
    """Brute force in plain Python: sort by (cost group, commutations, lexicographic)."""
    rng = np.random.default_rng(5)
    for _ in range(30):
        H, ubar = integer_instance(rng, 3)
        u_prev = tuple(int(x) for x in rng.integers(-1, 2, 3))
        seqs = list(itertools.product((-1, 0, 1), repeat=3))
        cost = {U: float(np.sum((H @ np.array(U) - ubar) ** 2)) for U in seqs}
        expect = sorted(seqs, key=lambda U: (cost[U], sum(abs(a - b) for a, b in
                                                          zip(U, u_prev)), U))
        s, c, _ = sphere_nbest(H, ubar, 10, u_prev=u_prev)
        assert [tuple(r) for r in s] == expect[:10]
        s, c, _ = sphere_nbest_repeated(H, ubar, 10, u_prev=u_prev)
        assert [tuple(r) for r in s] == expect[:10]


def test_matches_exhaustive_horizon_3():
    rng = np.random.default_rng(6)
    for k in range(4):
        check(*mpc_instance(rng, 3))
        check(*cyclic_tie_instance(rng, 3), n_best=(10,))
    H, ubar = random_instance(rng, 9)
    check(H, ubar, None, n_best=(5,))


def test_other_levels_and_radius():
    rng = np.random.default_rng(7)
    for levels in ((0, 1), (-2, -1, 0, 1, 2), (3, -1, 7)):
        for _ in range(10):
            H, ubar = random_instance(rng, 4)
            ubar = ubar * 2
            ex, exc, _ = exhaustive_nbest(H, ubar, 7, levels, m=2, u_prev=(0, 1))
            s, c, _ = sphere_nbest(H, ubar, 7, levels, m=2, u_prev=(0, 1))
            np.testing.assert_array_equal(s, ex)
            s, c, _ = sphere_nbest_repeated(H, ubar, 7, levels, m=2, u_prev=(0, 1))
            np.testing.assert_array_equal(s, ex)
    for _ in range(20):
        H, ubar, u_prev = mpc_instance(rng, 2)
        _, allc, _ = exhaustive_nbest(H, ubar, 729, u_prev=u_prev)
        i = 3 + int(np.argmax(np.diff(allc[3:]) > 1e-6 * allc[4:]))
        r2 = 0.5 * (allc[i] + allc[i + 1])   # i + 1 sequences within the initial radius
        ex, exc, _ = exhaustive_nbest(H, ubar, 10, u_prev=u_prev, radius2=r2)
        assert len(ex) == min(i + 1, 10)
        for fn in (sphere_nbest, sphere_nbest_repeated):
            s, c, _ = fn(H, ubar, 10, radius2=r2, u_prev=u_prev)
            np.testing.assert_array_equal(s, ex)
        s, c, v = sphere_nbest(H, ubar, 3, radius2=-1.0)
        assert len(s) == 0 and v == 1   # the first child is outside: its siblings are not


def test_visited_definition():
    H, ubar = np.array([[1.0]]), np.array([0.2])
    s, c, v = sphere_nbest(H, ubar, 1)
    # children in order 0 (0.04), 1 (0.64), -1 (1.44): 0 accepted, 1 tested and pruned
    assert s.tolist() == [[0]] and c[0] == pytest.approx(0.04) and v == 2
    # n_best = all leaves: nothing is pruned, every node of the tree is tested once
    rng = np.random.default_rng(8)
    H, ubar = random_instance(rng, 3)
    s, c, v = sphere_nbest(H, ubar, 27)
    assert len(s) == 27 and v == 3 + 9 + 27
    ex, exc, _ = exhaustive_nbest(H, ubar, 27)
    np.testing.assert_array_equal(s, ex)


def test_fast_search_is_the_reference_tree():
    """The (-1, 0, 1) form (_search3) against the general one (_search): the same
    candidates, visited count and runner-up costs (up to the rounding of the centres), on
    MPC-like, random, tied and integer instances, with and without removed leaves."""
    rng = np.random.default_rng(13)
    makers = (lambda N_h: mpc_instance(rng, N_h)[:2],
              lambda N_h: cyclic_tie_instance(rng, N_h)[:2],
              lambda N_h: mpc_instance(rng, N_h, lam=0.01)[:2],
              lambda N_h: random_instance(rng, 3 * N_h),
              lambda N_h: integer_instance(rng, 3 * N_h))
    cases = 0
    for N_h in (1, 2, 3, 4):
        for k in range(15 if N_h < 4 else 5):
            H, ubar = makers[k % 5](N_h)
            n = 3 * N_h
            win = tuple(float(x) for x in exhaustive_nbest(H, ubar, 1)[0][0]) \
                if N_h < 4 else (0.0,) * n
            for nb in (1, 5, 10):
                for thr, excl in ((math.inf, None), (math.inf, set()),
                                  (sphere._margin(3.0), set()), (math.inf, {win})):
                    ref = sphere._search(H, ubar, n, nb, sphere._LEVELS3, thr, excl)
                    got = sphere._search3(H, ubar, n, nb, thr, excl)
                    assert sorted(got[0]) == sorted(ref[0]) and got[2] == ref[2]
                    if excl is not None:   # round-off of the accumulated distances
                        assert [d for d, _ in got[1]] == \
                            pytest.approx([d for d, _ in ref[1]], rel=1e-12, abs=1e-15)
                    cases += 1
    assert cases == 600


def test_default_levels_other_lengths():
    """n not a multiple of 3 takes the general search: still exhaustive equality."""
    rng = np.random.default_rng(14)
    for n in (1, 2, 4, 5, 7):
        for _ in range(10):
            H, ubar = random_instance(rng, n)
            for nb in (1, 4):
                ex, exc, _ = exhaustive_nbest(H, ubar, nb)
                for fn in (sphere_nbest, sphere_nbest_repeated):
                    s, c, _ = fn(H, ubar, nb)
                    np.testing.assert_array_equal(s, ex)
                    np.testing.assert_array_equal(c, exc)


def test_invalid_arguments():
    H, ubar = np.eye(3), np.zeros(3)
    with pytest.raises(ValueError):
        sphere_nbest(np.ones((3, 3)), ubar)          # not triangular
    with pytest.raises(ValueError):
        sphere_nbest(H, ubar, 0)
    with pytest.raises(ValueError):
        sphere_nbest(H, ubar, levels=(0, 0.5))
    with pytest.raises(ValueError):
        sphere_nbest(H, ubar, u_prev=(0, 0))
    with pytest.raises(ValueError):
        sphere_nbest(-H, ubar)
    with pytest.raises(np.linalg.LinAlgError):
        quadratic_to_lsq(-np.eye(2), np.zeros(2))


# --- visited nodes (Fig. 7) --------------------------------------------------------------

def test_visited_nodes_table(capsys):
    """Mean/max visited nodes on MPC-like instances, single search vs repeated calls."""
    rng = np.random.default_rng(9)
    rows = []
    for N_h in range(1, 6):
        inst = [mpc_instance(rng, N_h) for _ in range(30 if N_h < 5 else 12)]
        for nb in (1, 5, 10):
            vs, vr, ts, tr = [], [], [], []
            for H, ubar, u_prev in inst:
                t0 = time.perf_counter()
                s1, _, v1 = sphere_nbest(H, ubar, nb, u_prev=u_prev)
                t1 = time.perf_counter()
                s2, _, v2 = sphere_nbest_repeated(H, ubar, nb, u_prev=u_prev)
                t2 = time.perf_counter()
                np.testing.assert_array_equal(s1, s2)
                vs.append(v1), vr.append(v2), ts.append(t1 - t0), tr.append(t2 - t1)
            rows.append((N_h, nb, np.mean(vs), max(vs), np.mean(vr), max(vr),
                         1e3 * np.mean(ts), 1e3 * np.mean(tr)))
            if nb == 1:
                assert vs == vr          # one call: the same search
            else:
                assert np.mean(vs) < np.mean(vr)
            if N_h >= 3:
                assert np.mean(vs) < 27 ** N_h / 20 and max(vs) < 27 ** N_h / 5
    with capsys.disabled():
        print("\nN_h n_best | single mean max | repeated mean max | ms single repeated")
        for r in rows:
            print("%3d %6d | %8.1f %6d | %10.1f %6d | %6.2f %6.2f" % r)
