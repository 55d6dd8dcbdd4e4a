"""The cut-off study (``studies.cutoff_study``): every seed's bracket checked by independent
simulations, the sqrt law of a linear vehicle, the break probability against a direct sweep
of the same seeds, Table 10 and the output files."""

import json
import math

import numpy as np
import pytest
from helpers import optimised
from study_helpers import PNG_MAGIC, SMALL, SPEEDS, margin

import ehsa_jax as ej
from ehsa_jax import studies
from ehsa_jax.road import classify


def test_cutoff_brackets_each_seed(table_car, study):
    """m(Gd*) < 1 <= m(Gd* (1 + tol)) for every seed and speed, in independent simulations."""
    res, _ = study
    assert res.complete and np.all(res.valid)
    tol = res.tol
    sp = np.repeat(SPEEDS, res.seeds.size)
    seeds = np.tile(res.seeds, SPEEDS.size)
    g = res.gd_cutoff.ravel()
    m, _ = margin(table_car, np.tile(sp, 2), np.concatenate([g, g * (1 + tol)]), np.tile(seeds, 2))  # one call
    m_lo, m_hi = m[: g.size], m[g.size:]
    assert np.all(m_lo < 1.0) and np.all(m_hi >= 1.0)
    np.testing.assert_allclose(m_lo, res.margin_lo.ravel(), rtol=1e-12)  # same numbers as in the search
    assert np.all(res.gd_broken <= res.gd_cutoff * (1 + tol) * (1 + 1e-12))
    assert np.all((res.gd_cutoff <= res.gd_root) & (res.gd_root <= res.gd_broken))
    assert np.all(res.n_sims <= 6) and res.sims_per_column() < 4.5
    rows = res.summary()
    assert [r["speed_kmh"] for r in rows] == pytest.approx([20, 60, 140])
    front, rear = res.power_axles()
    for i, r in enumerate(rows):
        g = res.gd_cutoff[i]
        assert r["gd_cutoff_mean_m3"] == pytest.approx(g.mean()) and r["gd_cutoff_p50_m3"] == pytest.approx(np.median(g))
        assert r["gd_cutoff_p5_m3"] <= r["gd_cutoff_p50_m3"] <= r["gd_cutoff_p95_m3"]
        assert r["iso_class"] == classify(r["gd_cutoff_mean_m3"])
        assert sum(r["binding_counts"].values()) == 8 and r["binding"] == "xi"  # the report: always xi
        assert r["power_front_W"] == pytest.approx(front[i].mean()) and r["power_rear_W"] == pytest.approx(rear[i].mean())
        assert r["power_front_sem_W"] == pytest.approx(front[i].std(ddof=1) / math.sqrt(8))
        assert r["report"]["gd_max_iso_m3"] == pytest.approx(2 * r["report"]["gd_max_m3"])
    # the cut-off falls with speed (the road velocity intensity grows like Gd u)
    assert rows[0]["gd_cutoff_mean_m3"] > rows[1]["gd_cutoff_mean_m3"] > rows[2]["gd_cutoff_mean_m3"]
    # the result's arrays are fields, also by name in ``data``
    assert set(res.data) >= {"gd_cutoff", "gd_root", "status", "history_gd"}
    assert all(res.data[k] is getattr(res, k) for k in res.data)


def test_linear_vehicle_converges_in_three_simulations_to_the_sqrt_law():
    car = ej.sunswift_vii("linear")
    g0 = 64e-6
    with optimised():  # as ``margin`` (tests/studies/conftest.py)
        res = studies.cutoff_study(car, SPEEDS, seeds=8, chunk_seeds=4, gd_start=g0, **SMALL)
    assert np.all(res.valid) and np.all(res.n_sims <= 3)
    sp = np.repeat(SPEEDS, 8)
    m0, _ = margin(car, sp, np.full(sp.size, g0), np.tile(res.seeds, 3))
    # m scales with sqrt(Gd) exactly, so the cut-off is Gd0 / m(Gd0)^2
    root = g0 / m0**2
    np.testing.assert_allclose(res.gd_root.ravel(), root, rtol=1e-9)
    # (the Newton step from Gd0 lands on the root itself, to rounding)
    assert np.all(res.gd_cutoff.ravel() <= root * (1 + 1e-9)) and np.all(res.gd_broken.ravel() >= root * (1 - 1e-9))
    # chunk 1 started from chunk 0's median cut-off with its slope (0.5 here)
    np.testing.assert_allclose(res.calibration["slope0"], 0.5, rtol=1e-6)


def test_break_probability_is_the_distribution_of_cutoffs(table_car, study):
    res, _ = study
    grid = np.geomspace(5e-6, 1e-3, 200)
    p, lo, hi, n = res.break_probability(grid)
    assert np.all((p >= 0) & (p <= 1)) and np.all(np.diff(p, axis=1) >= 0)
    assert np.all(p[:, 0] == 0) and np.all(p[:, -1] == 1) and np.all(n == 8)
    assert np.all((lo <= p) & (p <= hi))
    # the same seeds simulated directly on a grid break exactly as the cut-offs say
    gds = np.array([20e-6, 35e-6, 60e-6, 90e-6, 150e-6, 250e-6])
    with optimised():  # compiled as ``study`` (tests/studies/conftest.py)
        sweep = studies.sweep_study(table_car, SPEEDS, gds, seeds=8, chunk_seeds=8, **SMALL)
    direct, *_ = sweep.break_probability()
    from_cutoffs, *_ = res.break_probability(gds)
    inside = np.any((res.gd_cutoff[..., None] < gds) & (gds <= res.gd_broken[..., None]), axis=1)
    assert np.sum(~inside) >= 12
    np.testing.assert_array_equal(direct[~inside], from_cutoffs[~inside])


def test_outputs_written(study, tmp_path):
    res, _ = study
    written = studies.write_cutoff_outputs(res, tmp_path)
    names = {p.name for p in written}
    assert names == {"cutoff.json", "cutoff.csv", "cutoff_seeds.csv", "break_probability.csv", "cutoff.png",
                     "break_probability.png"}
    doc = json.loads((tmp_path / "cutoff.json").read_text())
    assert doc["complete"] and len(doc["speeds"]) == 3 and doc["sims_per_column"] == pytest.approx(res.sims_per_column())
    lines = (tmp_path / "cutoff.csv").read_text().splitlines()
    assert lines[0].split(",") == list(studies.CUTOFF_CSV_COLUMNS) and len(lines) == 4
    assert len((tmp_path / "cutoff_seeds.csv").read_text().splitlines()) == 1 + 3 * 8
    assert (tmp_path / "cutoff.png").read_bytes()[:8] == PNG_MAGIC


def test_report_table10_is_packaged():
    rows = studies.report_table10()
    assert [r["speed_kmh"] for r in rows] == list(studies.REPORT_SPEEDS_KMH)
    assert rows[0]["gd_max_m3"] == pytest.approx(416e-6) and rows[3]["power_front_W"] == pytest.approx(74.94)


def test_run_spec_and_old_keywords_give_one_study(table_car, study):
    """``spec=RunSpec(...)`` and the older keywords (duration=, dtype=, ...) are the same run."""
    res, _ = study
    spec = ej.solve.RunSpec(duration=5.0, dtype="float64", batch_size=12)
    with optimised():  # compiled as ``study`` (tests/studies/conftest.py)
        again = studies.cutoff_study(table_car, SPEEDS, seeds=4, chunk_seeds=4, spec=spec, progress=False)
    # the same searches, bit for bit (a seed's numbers do not depend on the batch layout)
    np.testing.assert_array_equal(again.n_sims, res.n_sims[:, :4])
    np.testing.assert_array_equal(again.gd_cutoff, res.gd_cutoff[:, :4])
    with pytest.raises(ej.InputError, match="unknown run setting"):
        studies.cutoff_study(table_car, SPEEDS, seeds=4, durattion=5.0)
