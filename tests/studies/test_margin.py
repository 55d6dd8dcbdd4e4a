"""The constraint margin m of a run (``studies.margins``): broken iff simulate reports a
violation, and monotone in Gd (what the probability view of the cut-offs needs)."""

import numpy as np
from study_helpers import SPEEDS, margin


def test_margin_broken_iff_simulate_reports_a_violation(table_car):
    gds = np.array([10e-6, 40e-6, 80e-6, 160e-6, 320e-6, 640e-6])
    sp = np.repeat(SPEEDS, gds.size)
    gg = np.tile(gds, SPEEDS.size)
    m, viol = margin(table_car, sp, gg, np.arange(sp.size) % 3)
    assert np.any(m >= 1) and np.any(m < 1)
    np.testing.assert_array_equal(m >= 1.0, viol != "none")


def test_margin_is_monotone_in_gd(table_car, study):
    """The probability view reads P(broken | Gd) off the per-seed cut-offs: that needs m
    non-decreasing in Gd, checked here on a fine grid around the cut-off of a few seeds."""
    res, _ = study
    factors = np.geomspace(0.6, 1.6, 15)
    cols = [(i, j) for i in range(SPEEDS.size) for j in range(2)]  # all in one simulate call
    g = np.concatenate([res.gd_root[i, j] * factors for i, j in cols])
    sp = np.repeat([SPEEDS[i] for i, _ in cols], factors.size)
    seeds = np.repeat([res.seeds[j] for _, j in cols], factors.size)
    m, _ = margin(table_car, sp, g, seeds)
    for k, col in enumerate(m.reshape(len(cols), factors.size)):
        assert np.all(np.diff(col) > 0), (cols[k], col)
