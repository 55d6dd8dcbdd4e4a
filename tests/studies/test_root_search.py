"""The per-seed root search on ln Gd (``studies.next_log_gd``) on synthetic margins: power
laws, kinks, noise, failed runs, the search limits and a non-monotone margin (no simulation)."""

import math

import numpy as np
import pytest

from ehsa_jax import studies
from ehsa_jax.studies._search import bracket


def _search(f, x_start, tol=0.01, slope0=0.5, max_iter=30):
    xs, ys = [], []
    while True:
        x, status = studies.next_log_gd(xs, ys, tol=tol, x_start=x_start, slope0=slope0, max_iter=max_iter)
        if x is None:
            return xs, ys, status
        xs.append(x)
        ys.append(f(x))


@pytest.mark.parametrize("slope", [0.3, 0.5, 0.56, 0.8, 1.5])
@pytest.mark.parametrize("start", [-3.0, 0.0, 2.5])
def test_search_brackets_power_laws(slope, start):
    root = math.log(50e-6)  # x = log Gd
    xs, ys, status = _search(lambda x: slope * (x - root), root + start)
    assert status == "converged"
    lo, hi = bracket(xs, ys)
    assert ys[lo] < 0 <= ys[hi] and xs[hi] - xs[lo] <= math.log(1.01) + 1e-12
    assert xs[lo] < root <= xs[hi]
    assert len(xs) <= (3 if slope == 0.5 else 8)  # sqrt law: start, exact Newton step, closing step


def test_search_with_kinks_noise_and_failures():
    rng = np.random.default_rng(1)
    for trial in range(200):
        root = rng.uniform(math.log(1e-6), math.log(1e-3))
        s1, s2 = rng.uniform(0.3, 0.8, 2)
        kink = root + rng.uniform(-0.3, 0.3)
        blow = root + rng.uniform(0.5, 3.0)  # runs above this Gd "fail" (non-finite state)

        def f(x):
            if x > blow:
                return math.inf
            y = s1 * (x - kink) if x < kink else s2 * (x - kink)
            return y - (s1 * (root - kink) if root < kink else s2 * (root - kink))

        xs, ys, status = _search(f, root + rng.uniform(-4, 4), tol=0.01)
        assert status == "converged", (trial, xs, ys)
        lo, hi = bracket(xs, ys)
        assert ys[lo] < 0 <= ys[hi] and xs[hi] - xs[lo] <= math.log(1.01) + 1e-12
        assert len(xs) <= 14


def test_search_limits_and_non_monotone():
    # never broken: stops at the upper bound; always broken: at the lower bound
    x0 = math.log(50e-6)
    xs, ys, status = _search(lambda x: -1.0, x0)
    assert status == "no_break" and math.isclose(max(xs), math.log(studies.GD_MAX_M3))
    xs, ys, status = _search(lambda x: 1.0, x0)
    assert status == "broken_at_min" and math.isclose(min(xs), math.log(studies.GD_MIN_M3))
    # a safe point above a broken one (m not monotone) is ignored: the bracket stays below the break
    xs, ys = [x0 - 1.0, x0 + 1.0, x0 + 2.0], [-0.5, 0.5, -0.1]
    lo, hi = bracket(xs, ys)
    assert (lo, hi) == (0, 1)
    x, _ = studies.next_log_gd(xs, ys, tol=0.01, x_start=x0)
    assert x0 - 1.0 < x < x0 + 1.0
    # max_iter is respected
    xs, ys, status = _search(lambda x: 0.5 * (x - x0), x0 + 5.0, tol=1e-6, max_iter=2)
    assert status == "max_iter" and len(xs) == 2
