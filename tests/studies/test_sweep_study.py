"""Roughness sweeps (``studies.sweep_study``): damper power linear in Gd and in speed (Fig. 22),
the quarter-car law's order of magnitude, the output files, and a chunk with non-finite power
refused on resume."""

import io

import numpy as np
import pytest
from study_helpers import SMALL, SPEEDS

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
