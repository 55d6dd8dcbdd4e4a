"""The control variate of the differentiated runs (issue 17): sensitivities and calibration with
the exact linear car as companion (``ehsa_jax/analysis/_cv_gradients.py``).

Oracles: for a linear car, the spectral engine's elasticities by central finite differences
(the control-variate estimate must be them, sem 0, from one run); for a nonlinear car, the
quarter-car law P = pi^2 n0^2 Gd u k_t (exact for any passive damper on a white road velocity:
mean damper power proportional to Gd and k_t, independent of the masses and the damping),
through the companion's exact elasticity, which carries the road cut-off's small correction."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
from helpers import quarter, quarter_car_power

import ehsa_jax as ej
from ehsa_jax.cli import main

U, GD = ej.kmh(60), 64e-6
RUN = dict(duration=2.0, warmup=1.0, dtype="float64")
PARAMS = ("sprung_mass", "tyre_rate", "damper.force_values", "gd")


@pytest.fixture(scope="module")
def table_quarter():
    return quarter(damper=ej.sunswift_vii("table").damper_front)


@pytest.fixture(scope="module")
def table_sens(table_quarter):
    return ej.sensitivity(table_quarter, U, GD, parameters=PARAMS, metrics=("power_mean_W", "xi_rms", "xi_max"),
                          mode="forward", seeds=16, control_variate=True, **RUN)


def test_linear_car_is_exact_from_one_run():
    car = quarter()
    res = ej.sensitivity(car, U, GD, parameters=("sprung_mass", "tyre_rate", "damper.coefficient", "speed"),
                         metrics=("power_mean_W", "xi_rms", "awz_m_s2"), mode="forward", seeds=4, control_variate=True,
                         **RUN)
    cv = res.control_variate
    assert cv.method == ("exact (linear car)",) * 3 and cv.coefficients is None
    assert np.all(cv.elasticity_sem == 0) and np.all(cv.value_sem == 0)
    # central differences of the spectral engine (float64), an independent path to the same numbers
    h = 1e-4
    for j, p in enumerate(res.parameters):
        def metrics(f):
            if p == "speed":
                return ej.spectral(car, U * f, GD).metrics
            return ej.spectral(ej.analysis.with_factor(car, p, f), U, GD).metrics
        up, dn = metrics(np.exp(h)), metrics(np.exp(-h))
        for o, name in enumerate(("power_mean_W", "xi_rms", "awz_m_s2")):
            fd = (np.log(up[name][0]) - np.log(dn[name][0])) / (2 * h)
            assert cv.elasticity[o, j] == pytest.approx(fd, abs=2e-6), (name, p)
    exact = ej.spectral(car, U, GD).metrics
    assert cv.value == pytest.approx([exact["power_mean_W"][0], exact["xi_rms"][0], exact["awz_m_s2"][0]], rel=1e-12)


def test_table_car_against_the_quarter_car_law(table_sens):
    cv = table_sens.control_variate
    assert cv.method == ("control variate", "control variate", "plain")
    assert 3000 < cv.coefficients["damper"] < 7000  # c_eq of the Sunswift front table near 60 km/h
    o = cv.outputs.index(("power_mean_W", "Q"))
    law = {"sprung_mass": 0.0, "tyre_rate": 1.0, "damper.force_values": 0.0, "gd": 1.0}
    for j, p in enumerate(cv.parameters):
        # the companion's exact elasticity is the law's with the road cut-off's correction
        assert cv.exact_elasticity[o, j] == pytest.approx(law[p], abs=2e-3)
        assert abs(cv.elasticity[o, j] - cv.exact_elasticity[o, j]) < 3.5 * cv.elasticity_sem[o, j] + 2e-3, p
    # the variance of the vehicle-parameter elasticities falls (measured at 16 seeds: 10-20x);
    # to Gd the linear companion's per-seed elasticity is exact (P ∝ Gd per seed): no reduction
    for p in ("sprung_mass", "tyre_rate", "damper.force_values"):
        assert cv.reduction[o, cv.parameters.index(p)] > 4.0, p
    assert 0.6 < cv.reduction[o, cv.parameters.index("gd")] < 1.6
    # the value: the law with the road cut-off's correction, which the companion's exact value
    # carries (it is the law to 0.1 %)
    assert cv.exact_value[o] == pytest.approx(quarter_car_power(U, GD, 262300.0), rel=1e-3)
    assert abs(cv.value[o] - cv.exact_value[o]) < 3.5 * cv.value_sem[o] + 2e-4 * cv.exact_value[o]
    assert cv.value_sem[o] < cv.plain_value_sem[o] / 3


def test_table_car_rms_and_extremes(table_sens):
    cv = table_sens.control_variate
    o = cv.outputs.index(("xi_rms", "Q"))
    # the same quantity as the plain estimate beside it (RMS over seeds): the two agree
    both = np.hypot(cv.plain_elasticity_sem[o], cv.elasticity_sem[o])
    assert np.all(np.abs(cv.elasticity[o] - cv.plain_elasticity[o]) < 3.5 * both)
    assert cv.reduction[o, cv.parameters.index("sprung_mass")] > 3.0
    assert cv.value[o] == pytest.approx(np.sqrt(np.mean(table_sens.values[o] ** 2)), rel=0.05)
    # extrema have no exact companion mean: plain, equal to the plain ratio estimator
    m = cv.outputs.index(("xi_max", "Q"))
    np.testing.assert_allclose(cv.elasticity[m], table_sens.elasticity[m], rtol=1e-12)
    np.testing.assert_allclose(cv.elasticity_sem[m], table_sens.elasticity_sem[m], rtol=1e-12)
    doc = table_sens.to_json()["control_variate"]
    assert doc["outputs"]["xi_max[Q]"]["method"] == "plain"
    assert doc["outputs"]["power_mean_W[Q]"]["elasticity"]["gd"]["value"] == pytest.approx(cv.elasticity[0, 3])
    assert "var/plain" in table_sens.table()


def test_calibration_with_the_control_variate(table_quarter):
    # target: the law's power at Gd 64e-6 with the companion's cut-off correction; Newton must
    # land within 3.5 sem of 64e-6, the sem well below the plain one from the same seeds
    corr = ej.spectral(quarter(c=4700.0), U, GD).metrics["power_mean_W"][0] / quarter_car_power(U, GD, 262300.0)
    target = quarter_car_power(U, GD, 262300.0) * corr
    res = ej.calibrate(table_quarter, U, target, metric="power_mean_W", point="Q", seeds=16, control_variate=True,
                       **RUN)
    cv = res.inputs["control_variate"]
    assert abs(res.gd_m3 - GD) < 3.5 * res.gd_sem_m3 and res.gd_sem_m3 < cv["plain_gd_sem_m3"] / 3
    assert abs(res.simulated / target - 1) < 1e-4 and 0.95 < res.elasticity < 1.05


def _main(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def test_cli_sensitivity_control_variate(tmp_path):
    out = tmp_path / "sens"
    rc, stdout, stderr = _main(["sensitivity", "--speed-kmh", "60", "--iso-class", "B", "--seeds", "4", "--duration", "1",
                                "--warmup", "0.5", "--parameters", "tyre_rate_front", "body_mass", "--metrics",
                                "power_mean_W", "--control-variate", "--out", str(out)])
    assert rc == 0, stderr
    doc = json.loads((out / "sensitivity.json").read_text())
    cv = doc["control_variate"]
    assert set(cv["coefficients"]) == {"damper_front", "damper_rear"}
    e = cv["outputs"]["power_mean_W[front]"]["elasticity"]["tyre_rate_front"]
    assert e["sem"] > 0 and abs(e["value"] - e["exact_companion"]) < 4 * e["sem"] + 0.02
    assert "var/plain" in stdout and "control variate" in stdout
    assert "tyre_rate_front" in (out / "sensitivity.csv").read_text().splitlines()[1]
    assert "power_mean_W[front]_cv_sem" in (out / "sensitivity.csv").read_text().splitlines()[0]


@pytest.mark.parametrize("command", [
    ["sensitivity", "--speed-kmh", "60", "--iso-class", "B", "--out", "{d}/x"],
    ["calibrate", "--speed-kmh", "55", "--value", "0.03"],
    ["design", "--speed-kmh", "60", "--iso-class", "B", "--out", "{d}/x"],
])
def test_cli_control_variate_needs_three_seeds(command, tmp_path, capsys):
    argv = [a.replace("{d}", str(tmp_path)) for a in command] + ["--seeds", "2", "--control-variate"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("--control-variate needs --seeds >= 3 (a regression on the seeds); got 2") and "\n" not in err


def test_api_bad_control_variate(table_quarter):
    with pytest.raises(ej.InputError, match="control_variate must be True, False, None"):
        ej.sensitivity(table_quarter, U, GD, parameters=("gd",), seeds=4, control_variate="yes", **RUN)
    with pytest.raises(ej.InputError, match="control_variate needs seeds >= 3"):
        ej.calibrate(table_quarter, U, 20.0, metric="power_mean_W", point="Q", seeds=2, control_variate=True, **RUN)
    with pytest.raises(ej.InputError, match="control_variate must be True, False, None"):
        ej.optimise_ehsa(ej.sunswift_vii("ehsa"), U, GD, seeds=4, control_variate=1.5, duration=2.0, n_scan=2)
