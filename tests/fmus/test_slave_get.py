"""``CoreSlave``'s bulk getter (:meth:`fmus._slave.CoreSlave._plan`): whatever value
references a host asks for, in any order, with repeats, the values are those of the
variables' own getters, in that order."""
from __future__ import annotations

import itertools
import random
from functools import partial

from fmus._slave import CoreSlave, Integer, Real


class _Core:
    def __init__(self):
        self.ia, self.ib, self.ic = 1.5, -2.25, 0.75
        self.n_on = [11, 12, 13]
        self.n_com = [21, 22, 23]
        self.other = 9.0

    @property
    def power(self):
        return self.ia * 100.0

    def validate(self):
        pass


class _Probe(CoreSlave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        c = self.core = _Core()
        for x in "abc":
            self.output(f"i{x}", "A", "attribute", partial(getattr, c, f"i{x}"))
        self.output("p", "W", "a property", partial(getattr, c, "power"))
        self.output("lam", "1", "a lambda", lambda: c.other + 1.0)
        self.output("gain", "1", "an attribute of another object", partial(getattr, self, "_gain"))
        self._gain = 4.0
        self.switch_counters(c, n=3)
        self.output("mode", None, "an Integer lambda", lambda: 7, kind=Integer)


def _slave():
    return _Probe(instance_name="probe", resources="/tmp", visible=False, logger=None)


def _expected(s, kind, vrs):
    return [s._getters[kind][vr]() for vr in vrs]


def test_every_request_returns_each_getters_value_in_order():
    s = _slave()
    vr = {v.name: v.value_reference for v in s.vars.values()}
    reals = [vr[n] for n in ("ia", "ib", "ic", "p", "lam", "gain")]
    ints = [vr[n] for n in ("n_on_S1", "n_on_S2", "n_on_S3", "n_com_S1", "n_com_S2", "n_com_S3", "mode")]
    rng = random.Random(1)
    cases = [(Real, reals), (Integer, ints), (Integer, ints[::-1]), (Real, reals[::-1]),
             (Integer, [ints[4], ints[0], ints[6], ints[4]]), (Real, [reals[2], reals[0], reals[2]])]
    for kind, pool in ((Real, reals), (Integer, ints)):
        for n in (1, 2, 3, len(pool)):
            for perm in itertools.islice(itertools.permutations(pool, n), 40):
                cases.append((kind, list(perm)))
        for _ in range(50):
            cases.append((kind, [rng.choice(pool) for _ in range(rng.randint(1, 9))]))
    for kind, vrs in cases:
        got = s._get(kind, vrs)
        assert isinstance(got, list)
        assert got == _expected(s, kind, vrs), (kind, vrs)


def test_a_cached_request_sees_new_values():
    s = _slave()
    vr = {v.name: v.value_reference for v in s.vars.values()}
    reals = [vr["ia"], vr["ib"], vr["ic"]]
    ints = [vr["n_on_S2"], vr["n_com_S1"]]
    assert s._get(Real, reals) == [1.5, -2.25, 0.75]
    assert s._get(Integer, ints) == [12, 21]
    s.core.ia, s.core.n_on[1], s.core.n_com[0] = 3.0, 40, 50
    assert s._get(Real, reals) == [3.0, -2.25, 0.75]
    assert s._get(Integer, ints) == [40, 50]
