"""Roughness sweeps (``studies.sweep_study``): damper power linear in Gd and in speed (Fig. 22),
the quarter-car law's order of magnitude, the output files, and a chunk with non-finite power
refused on resume."""

import io

import numpy as np
import pytest
from study_helpers import SMALL, SPEEDS

import ehsa_jax as ej
from ehsa_jax import studies


def test_sweep_power_grows_like_gd_and_speed(table_car, tmp_path):
    gds = np.array([8e-6, 16e-6])
    res = studies.sweep_study(table_car, SPEEDS, gds, seeds=4, chunk_seeds=2, out=tmp_path / "s", **SMALL)
    assert res.complete and res.run["chunks_computed"] == 2
    (pf, pf_se), (pr, pr_se) = res.axle_stats()
    assert np.all(pf > 0) and np.all(pf_se > 0) and np.all(pr > 0)
    ratio = pf[:, 1] / pf[:, 0]
    assert np.all(np.abs(ratio - 2.0) < 0.15)  # nearly linear in Gd on smooth roads
    k, r2 = res.speed_fits()["front"]
    assert np.all(r2 > 0.98)  # proportional to speed (Fig. 22)
    kt = float(table_car.tyre_rate_front)  # the quarter-car law is the right order of magnitude
    assert np.all(np.abs(k / (studies.quarter_car_power(1.0, gds, kt)) - 1) < 0.5)
    rows = res.rows()
    assert len(rows) == 6 and rows[0]["iso_class"] == "A" and rows[0]["p_broken"] == 0.0
    assert set(res.data) == {"power_mean", "power_rms", "xi_max", "awz", "terms", "violation", "failed"}
    written = studies.write_sweep_outputs(res, tmp_path / "s")
    assert {p.name for p in written} >= {"sweep.json", "sweep.csv", "power_front_vs_roughness.png", "power_vs_speed.png"}
    # resumed: nothing recomputed; a chunk whose power is not finite (and the run did not fail) is refused
    again = studies.sweep_study(table_car, SPEEDS, gds, seeds=4, chunk_seeds=2, out=tmp_path / "s", **SMALL)
    assert again.run["chunks_computed"] == 0
    np.testing.assert_array_equal(again.power_mean, res.power_mean)
    path = tmp_path / "s" / "chunks" / "chunk_00001.npz"
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    data["power_mean"][0, 0, 0, 0] = np.inf
    buf = io.BytesIO()
    np.savez(buf, **data)
    path.write_bytes(buf.getvalue())
    with pytest.raises(studies.StudyError, match=r"chunk_00001\.npz: power_mean has 1 non-finite"):
        studies.sweep_study(table_car, SPEEDS, gds, seeds=4, chunk_seeds=2, out=tmp_path / "s", **SMALL)


def test_sweep_with_the_control_variate(tmp_path):
    """One linear companion for the grid (c_eq from a pilot at the middle point): the per-seed
    values of the car are those of the plain sweep on the same seeds, the control-variate mean
    power per damper agrees with the plain one and with the quarter-car law (a passive damper),
    with a much smaller sem; resumed from its chunk files; a linear car is exact (sem 0)."""
    car = ej.QuarterCar.from_full(ej.sunswift_vii("table"), "front")
    gds = np.array([16e-6, 64e-6])
    kw = dict(seeds=16, chunk_seeds=8, **dict(SMALL, duration=2.0, warmup=1.0, batch_size=32))
    plain = studies.sweep_study(car, SPEEDS[:2], gds, **kw)
    res = studies.sweep_study(car, SPEEDS[:2], gds, control_variate=True, out=tmp_path / "cv", **kw)
    assert res.complete and res.args["control_variate"]["coefficients"]["damper"] > 1000.0
    np.testing.assert_allclose(res.power_mean, plain.power_mean, rtol=1e-9)  # same seeds, same car
    (cv_m, cv_s), _ = res.axle_stats()
    (pl_m, pl_s), _ = res.axle_stats(plain=True)
    np.testing.assert_allclose(pl_m, plain.axle_stats()[0][0], rtol=1e-9)
    assert np.all(np.abs(cv_m - pl_m) <= 4 * pl_s)  # measured 1.9 sem (16 seeds, correlated over the grid)
    assert np.all(cv_s < pl_s / 2)  # measured sem ratio 0.07-0.30
    law = studies.quarter_car_power(SPEEDS[:2, None], gds[None, :], float(car.tyre_rate))
    assert np.all(np.abs(res.companion_exact_power[..., 0] / law - 1) < 2e-3)  # the companion's exact power
    assert np.all(np.abs(cv_m - res.companion_exact_power[..., 0]) <= 4 * cv_s + 2e-3 * law)  # passive: same law
    row = res.rows()[0]
    assert row["power_estimate"] == "control variate" and row["power_front_sem_W"] < row["power_front_plain_sem_W"]
    again = studies.sweep_study(car, SPEEDS[:2], gds, control_variate=True, out=tmp_path / "cv", **kw)
    assert again.run["chunks_computed"] == 0
    np.testing.assert_array_equal(again.axle_stats()[0][0], cv_m)
    lin = ej.QuarterCar.from_full(ej.sunswift_vii("linear"), "front")
    exact = studies.sweep_study(lin, SPEEDS[:2], gds, control_variate=True, **kw)
    (m, s), _ = exact.axle_stats()
    np.testing.assert_allclose(m, exact.companion_exact_power[..., 0], rtol=1e-12)
    assert np.all(s == 0.0)
