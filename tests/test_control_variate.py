"""Control-variate Monte Carlo with the exact linear car as companion (issue 17,
``ehsa_jax._control_variate``): the estimator, the companion, coverage of its intervals over
independent seed blocks, the variance reduction, ``simulate(..., control_variate=...)`` and the
command line."""

from __future__ import annotations

import dataclasses
import json

import jax
import numpy as np
import pytest
from scipy import stats

import ehsa_jax as ej
import ehsa_jax._control_variate as CV
from ehsa_jax._metrics import FULL_COMFORT
from ehsa_jax.cli import _main as cli
from helpers import SIM, optimised, quarter, quarter_car_power

U, GD = 60.0 / 3.6, 64e-6  # the operating point (class B, 60 km/h)
RUN = dict(duration=2.0, warmup=1.0, dtype="float64", batch_size=16)  # batches of 8 or 16 columns: few programs
BLOCKS, PER_BLOCK = 400, 8  # coverage: 400 independent estimates of 8 seeds each
BIG = dict(RUN, batch_size=128)  # the coverage runs (3200 seeds): batches of 128 columns run 4x faster than 16
CV_NAMES = ("power_mean_W", "damper_velocity_rms_m_s", "xi_rms", "awz_m_s2", "tyre_power_W", "stroke_rms_m")


def table_quarter() -> ej.QuarterCar:
    return ej.QuarterCar.from_full(ej.sunswift_vii("table"), "front")


# --------------------------------------------------------------------------------------
# The estimator alone


def test_estimator_on_a_known_regression():
    """y = 2 + 3 x + e with E[x] = mu known: m_cv is the least-squares line at mu, the sem
    the regression one (n - 2 degrees of freedom), and it is jit-able."""
    rng = np.random.default_rng(0)
    x = rng.normal(1.0, 1.0, (3, 50))
    y = 2.0 + 3.0 * x + rng.normal(0.0, 0.5, (3, 50))
    with jax.enable_x64(True):
        est = {k: np.asarray(v) for k, v in jax.jit(ej.cv_mean_sem)(y, x, np.ones(3)).items()}
    for i in range(3):
        fit = stats.linregress(x[i], y[i])
        np.testing.assert_allclose(est["beta"][i], fit.slope, rtol=1e-12)
        np.testing.assert_allclose(est["mean"][i], fit.intercept + fit.slope * 1.0, rtol=1e-12)
        resid = y[i] - fit.intercept - fit.slope * x[i]
        s2 = resid @ resid / 48
        sem = np.sqrt(s2 * (1 / 50 + (x[i].mean() - 1.0) ** 2 / np.sum((x[i] - x[i].mean()) ** 2)))
        np.testing.assert_allclose(est["sem"][i], sem, rtol=1e-12)
        np.testing.assert_allclose(est["plain_sem"][i], y[i].std(ddof=1) / np.sqrt(50), rtol=1e-12)
        np.testing.assert_allclose(est["rho"][i], np.corrcoef(x[i], y[i])[0, 1], rtol=1e-12)
    assert np.all(est["dof"] == 48)
    # a seed left out is left out; x == y: the exact mean, sem 0
    ok = np.ones(50, bool)
    ok[7] = False
    a = CV.cv_host(y, x, np.ones(3), ok)
    b = CV.cv_host(np.delete(y, 7, -1), np.delete(x, 7, -1), np.ones(3), None)
    np.testing.assert_allclose(a["mean"], b["mean"], rtol=1e-13)
    same = CV.cv_host(y, y, np.full(3, 4.0), None)
    np.testing.assert_allclose(same["mean"], 4.0, rtol=1e-13)
    np.testing.assert_allclose(same["sem"], 0.0, atol=1e-13)


def test_the_companion_has_the_cars_structure_and_a_straight_line():
    car = ej.sunswift_vii("table")
    sim, exact = CV.companion(car, {"damper_front": 3000.0, "damper_rear": 5000.0})
    assert jax.tree.structure(sim) == jax.tree.structure(car)
    assert [np.shape(a) for a in jax.tree.leaves(sim)] == [np.shape(a) for a in jax.tree.leaves(car)]
    v = np.linspace(-1.0, 1.0, 11)
    np.testing.assert_allclose(np.asarray(sim.damper_front.force(v)), 3000.0 * v, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(np.asarray(sim.damper_rear.force(v)), 5000.0 * v, rtol=1e-12, atol=1e-9)
    assert CV.is_linear_car(exact) and not CV.is_linear_car(sim)
    c = CV.equivalent_coefficients(car, np.array([[2.0, 2.0, 3.0, 3.0]]), np.array([[0.1, 0.1, 0.1, 0.1]]),
                                   np.array([False]))
    assert c == pytest.approx({"damper_front": 200.0, "damper_rear": 300.0})


# --------------------------------------------------------------------------------------
# A linear car: its own companion


def test_linear_car_is_exact_and_simulated_once(monkeypatch):
    calls = []
    run_all = SIM._run_all
    monkeypatch.setattr(SIM, "_run_all", lambda *a: calls.append(1) or run_all(*a))
    car = quarter()
    res = ej.simulate(car, U, GD, seeds=4, control_variate=True, **RUN)
    assert len(calls) == 1  # one run: the car is its own companion
    exact = ej.spectral(car, U, GD).metrics
    cv = res.control_variate
    for name, value in exact.items():
        np.testing.assert_allclose(cv.mean(name), value, rtol=1e-12, err_msg=name)
        assert np.all(cv.sem(name) == 0.0), name
        assert cv.estimates[name]["method"] == "exact (linear car)"
    assert cv.estimates["xi_max"]["method"] == "plain"
    np.testing.assert_allclose(cv.estimates["xi_max"]["mean"], res.mean("xi_max"), rtol=1e-12)
    plain = cv.estimates["power_mean_W"]
    np.testing.assert_allclose(plain["plain_mean"], res.mean("power_mean_W"), rtol=1e-12)  # the plain one is kept


# --------------------------------------------------------------------------------------
# Coverage and variance reduction: a quarter car with its table damper


@pytest.fixture(scope="module")
def blocks():
    """A pilot (16 seeds of its own) gives c_eq; then one batched run of the table car and its
    companion on BLOCKS x PER_BLOCK seeds (the same seed ids, hence the same road noise)."""
    car = table_quarter()
    pilot = ej.simulate(car, U, GD, seeds=np.arange(10**6, 10**6 + 16), control_variate=False, **RUN)
    c = CV.equivalent_coefficients(car, pilot.metrics["power_mean_W"], pilot.metrics["damper_velocity_rms_m_s"],
                                   pilot.failed)
    sim, exact_car = CV.companion(car, c)
    with optimised():  # a long Monte-Carlo run: XLA's default level (conftest.py)
        res = ej.simulate([car, sim], U, GD, seeds=BLOCKS * PER_BLOCK, control_variate=False, **BIG)
    assert not res.failed.any()
    exact = ej.spectral(exact_car, U, GD).metrics
    return res, exact, c


def _scale(name, y, x, mu):
    """The estimator's scale: mean squares for RMS metrics."""
    return (y**2, x**2, mu**2) if name in CV.RMS_METRICS else (y, x, mu)


def _coverage(name, y, x, mu, bounds=(0.92, 0.98)):
    """Per block of PER_BLOCK seeds the CV estimate and its 95 % t interval (lo, hi); asserts
    that the fraction covering the pooled CV estimate of the other blocks lies in ``bounds``
    and that the mean error is within 3 sem of zero."""
    y, x, mu = _scale(name, y, x, mu)
    yb, xb = y.reshape(BLOCKS, PER_BLOCK), x.reshape(BLOCKS, PER_BLOCK)
    est = CV.cv_host(yb, xb, np.full(BLOCKS, mu), None)
    others = ~np.eye(BLOCKS, dtype=bool).repeat(PER_BLOCK, axis=1)  # (block, seed): every seed but the block's
    ref = CV.cv_host(np.broadcast_to(y, others.shape), np.broadcast_to(x, others.shape), np.full(BLOCKS, mu), others)["mean"]
    lo, hi = CV.interval(est["mean"], est["sem"], est["dof"])
    covered = np.mean((lo <= ref) & (ref <= hi))
    err = est["mean"] - ref
    z = err.mean() / (err.std(ddof=1) / np.sqrt(BLOCKS))
    print(f"{name}: coverage {covered:.3f}, mean error {z:+.2f} sem, rho {np.corrcoef(y, x)[0, 1]:.4f}")
    assert bounds[0] <= covered <= bounds[1], (name, covered, bounds)
    assert abs(z) <= 3.0, (name, z)
    return lo, hi


@pytest.mark.parametrize("name", CV_NAMES)
def test_coverage_over_independent_blocks(blocks, name):
    """Each block of 8 seeds gives m_cv and a 95 % t interval (6 dof); the reference for block
    b is the pooled control-variate estimate over the other blocks (independent of block b; its
    own sem is 1/20 of a block's, which lowers the nominal coverage to 94.9 %). The fraction of
    intervals that cover it lies in [0.92, 0.98] and the mean error is within 3 sem of zero."""
    res, exact, _ = blocks
    lo, hi = _coverage(name, res.metrics[name][0, :, 0], res.metrics[name][1, :, 0], exact[name][0])
    if name in ("power_mean_W", "tyre_power_W"):  # a reference from outside the run: the quarter-car law, with
        # the road cut-off's correction of the linear companion (exact / law = 0.99926; the law assumes a white
        # road velocity, the shape filter takes some of it below n_c u)
        law = quarter_car_power(U, GD, float(table_quarter().tyre_rate))
        law *= exact["power_mean_W"][0] / quarter_car_power(U, GD, float(table_quarter().tyre_rate))
        on_law = np.mean((lo <= law) & (law <= hi))
        print(f"{name}: coverage of the quarter-car law {on_law:.3f}")
        assert 0.92 <= on_law <= 0.98, (name, on_law)


# the generator damper (its companion: the generator without inductance, Kt scaled to c_eq) and
# contact loss (class C at 60 km/h: xi_max 1.2-2 per 2-s seed; the companion, which keeps its
# linear tyre, runs in a second call without contact loss on the same seed ids)
OTHER_CASES = {
    "generator": (lambda: ej.QuarterCar.from_full(ej.sunswift_vii("ehsa"), "front"), U, GD, False),
    "contact loss": (table_quarter, U, 256e-6, True),
}


@pytest.fixture(scope="module", params=list(OTHER_CASES))
def other_blocks(request):
    make, u, gd, loss = OTHER_CASES[request.param]
    car = make()
    kw = dict(RUN, contact_loss=loss)
    pilot = ej.simulate(car, u, gd, seeds=np.arange(10**6, 10**6 + 16), control_variate=False, **kw)
    c = CV.equivalent_coefficients(car, pilot.metrics["power_mean_W"], pilot.metrics["damper_velocity_rms_m_s"],
                                   pilot.failed)
    sim, exact_car = CV.companion(car, c)
    with optimised():  # long Monte-Carlo runs: XLA's default level (conftest.py)
        y = ej.simulate(car, u, gd, seeds=BLOCKS * PER_BLOCK, control_variate=False, **dict(BIG, contact_loss=loss))
        x = ej.simulate(sim, u, gd, seeds=BLOCKS * PER_BLOCK, control_variate=False, **BIG)
    assert not (y.failed.any() or x.failed.any())
    if loss:  # the case is one with contact loss: most seeds lift the wheel off at least once
        assert np.mean(y.metrics["xi_max"] > 1.0) > 0.5
    exact = dict(ej.spectral(exact_car, u, gd).metrics)
    exact["power_electrical_W"] = CV.load_fractions(sim) * exact["power_mean_W"]
    return request.param, y, x, exact


# A known limit (docs/control_variate.md, "When the interval under-covers"): the generator's
# softening law (eq. (1): the force falls as p Omega L / R grows) makes a few seeds' damper
# velocity and stroke much larger than the linear companion's (y/x of the mean squares up to
# 1.37, residual excess kurtosis 11-12), and the regression interval then covers 0.87-0.89
# (measured with 8, 16 and 32 seeds per estimate; an HC3 sandwich sem: 0.89-0.92). Pinned here,
# so that a change either way fails and the docs are updated.
UNDER_COVERED = {("generator", "damper_velocity_rms_m_s"): (0.82, 0.92), ("generator", "stroke_rms_m"): (0.82, 0.92)}


@pytest.mark.parametrize("name", CV_NAMES + ("power_electrical_W",))
def test_coverage_with_the_generator_and_with_contact_loss(other_blocks, name):
    """As ``test_coverage_over_independent_blocks``, for the generator damper (its electrical
    power too) and for a table damper with contact loss (a passive damper: electrical power 0,
    the estimator's degenerate case)."""
    case, y, x, exact = other_blocks
    yv, xv = y.metrics[name][:, 0], x.metrics[name][:, 0]
    if name == "power_electrical_W" and case == "contact loss":  # passive: 0 exactly, both cars
        assert np.all(yv == 0.0) and np.all(xv == 0.0) and exact[name][0] == 0.0
        return
    print(case, end=": ")
    _coverage(name, yv, xv, exact[name][0], UNDER_COVERED.get((case, name), (0.92, 0.98)))


# variance / plain MC at equal seeds, pooled over every seed of the run (measured ~1/8 to ~1/900;
# see docs/control_variate.md): conservative floors
FLOORS = {"power_mean_W": 20.0, "damper_velocity_rms_m_s": 4.0, "xi_rms": 4.0, "awz_m_s2": 4.0, "tyre_power_W": 20.0,
          "stroke_rms_m": 1.5}


@pytest.mark.parametrize("name", CV_NAMES)
def test_variance_reduction(blocks, name):
    res, exact, _ = blocks
    y, x, mu = _scale(name, res.metrics[name][0, :, 0], res.metrics[name][1, :, 0], exact[name][0])
    est = CV.cv_host(y, x, mu, None)
    reduction = (est["plain_sem"] / est["sem"]) ** 2
    # the companion's own Monte Carlo mean agrees with its exact mean (same dt, warm-up, road)
    x_mean, x_sem = x.mean(), x.std(ddof=1) / np.sqrt(x.size)
    print(f"{name}: rho {est['rho']:.4f}, variance reduction {reduction:.1f}, companion MC - exact "
          f"{(x_mean - mu) / x_sem:+.2f} sem ({(x_mean - mu) / mu:+.2e} relative)")
    assert reduction > FLOORS[name], (name, reduction)
    # so the coverage test's reference (pooled CV) agrees with plain Monte Carlo of all the seeds
    assert abs(x_mean - mu) <= 4.0 * x_sem, (name, x_mean, mu, x_sem)
    assert abs(est["mean"] - est["plain_mean"]) <= 4.0 * est["plain_sem"], (name, est["mean"], est["plain_mean"])
    if name in ("power_mean_W", "tyre_power_W"):  # and the quarter-car law (any passive damper), with the road
        # cut-off's correction of the linear companion (see the coverage test; 2e-4 for its being approximate)
        law = quarter_car_power(U, GD, float(table_quarter().tyre_rate))
        cut = exact["power_mean_W"][0] / law
        print(f"{name}: CV {est['mean']:.4f} +- {est['sem']:.4f} W, quarter-car law {law:.4f} W x {cut:.5f}")
        law *= cut
        assert abs(est["mean"] - law) <= 4.0 * est["sem"] + 2e-4 * law, (name, est["mean"], est["sem"], law)


# --------------------------------------------------------------------------------------
# simulate(..., control_variate=...) and the command line


def test_simulate_with_the_control_variate():
    car = table_quarter()
    res = ej.simulate(car, U, GD, seeds=6, control_variate=True, **RUN)
    plain = ej.simulate(car, U, GD, seeds=6, **RUN)
    for name in res.metrics:  # the car's metrics: as without the companion (to the last bit or so: the batch differs)
        np.testing.assert_allclose(res.metrics[name], plain.metrics[name], rtol=1e-13, err_msg=name)
    cv = res.control_variate
    assert set(cv.coefficients) == {"damper"} and 1000.0 < cv.coefficients["damper"] < 20000.0
    for name in CV.PLAIN_METRICS:
        if name in FULL_COMFORT:  # (comfort="full" only; the control variate refuses it)
            assert name not in res.metrics and name not in cv.estimates
            continue
        assert cv.estimates[name]["method"] == "plain"
    for name in CV.MEAN_METRICS + CV.RMS_METRICS:
        if name in ("power_electrical_W", "loss_tyre_W"):  # a passive damper, no tyre damping: 0, exactly, both ways
            assert np.all(res.metrics[name] == 0.0), name
            continue
        e = cv.estimates[name]
        assert e["method"] == "control variate", name
        if name != "stroke_rms_m":  # (rho ~0.7: the table's asymmetry shifts the mean stroke; the lever term wins)
            assert np.all(e["sem"] < e["plain_sem"]), name
    # the quarter-car law holds for any passive damper: 6 seeds of 2 s get within 3 % of it
    law = quarter_car_power(U, GD, float(car.tyre_rate))
    assert abs(cv.mean("power_mean_W")[0] / law - 1.0) < 0.03, (cv.mean("power_mean_W"), law)
    doc = res.to_json()
    assert doc["control_variate"]["metrics"]["xi_max"]["method"] == "plain"
    json.dumps(doc)
    # a given companion: FixedLinear (the report's 4550 N s/m), no pilot
    fixed = ej.simulate(car, U, GD, seeds=6, control_variate=ej.FixedLinear(4550.0), **RUN)
    assert fixed.control_variate.coefficients == {"damper": 4550.0}
    # contact loss: the companion keeps its linear tyre (a second call, same seeds)
    lift = ej.simulate(car, U, GD, seeds=6, control_variate=ej.FixedLinear(4550.0), contact_loss=True, **RUN)
    assert lift.control_variate.estimates["power_mean_W"]["method"] == "control variate"
    assert "without contact loss" in lift.control_variate.companion
    np.testing.assert_allclose(lift.metrics["power_mean_W"],
                                  ej.simulate(car, U, GD, seeds=6, contact_loss=True, **RUN).metrics["power_mean_W"])
    with pytest.raises(ej.InputError, match="control_variate must be"):
        ej.simulate(car, U, GD, seeds=6, control_variate="yes", **RUN)


def test_cli_control_variate(tmp_path, capsys):
    base = ["simulate", "--model", "quarter", "--iso-class", "B", "--speed-kmh", "60", "--seeds", "4",
            "--duration", "1", "--warmup", "1", "--float64"]
    path = tmp_path / "cv.json"
    assert cli.main(base + ["--control-variate", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert "control variate mean ± sem" in out and "plain MC (no exact companion mean)" in out
    doc = json.loads(path.read_text())
    assert doc["control_variate"]["metrics"]["power_mean_W"]["method"] == "control variate"
    assert doc["inputs"]["control_variate"] == "on"
    assert cli.main(base) == 0  # the default: off below 8 seeds, and it says so
    assert "control variate: off (default: 4 seeds, fewer than 8); --control-variate to ask for it" in capsys.readouterr().out
    assert cli.main(base[:8] + ["2", "--control-variate", "--check"]) == 2
    assert "--seeds >= 3" in capsys.readouterr().err


def test_generator_damper_companion():
    """The EHSA generator damper: the companion is the generator without inductance (viscous,
    c_eq), with the same load fraction, so the electrical power has an exact companion mean."""
    car = ej.QuarterCar.from_full(ej.sunswift_vii("ehsa"), "front")
    sim, exact_car = CV.companion(car, {"damper": 3000.0})
    v = np.linspace(-1.0, 1.0, 9)
    np.testing.assert_allclose(np.asarray(sim.damper.force(v)), 3000.0 * v, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(sim.damper.load_fraction()), np.asarray(car.damper.load_fraction()))
    res = ej.simulate(car, U, GD, seeds=6, control_variate=True, **RUN)
    e = res.control_variate.estimates["power_electrical_W"]
    assert e["method"] == "control variate"
    assert np.all(e["mean"] > 0) and np.all(e["sem"] < e["plain_sem"]), e
    np.testing.assert_allclose(e["mean"] / res.control_variate.mean("power_mean_W"),
                               np.asarray(car.damper.load_fraction()), rtol=1e-10)


def test_generator_with_rotor_inertia_companion():
    """With a rotor inertia J the companion keeps the inerter b = J r^2 and runs at efficiency 1
    (the direction-dependent transmission switched off), so its force is exactly c v + b a and
    its exact form is ``LinearDamper(c, inerter=b)``; the control-variate mean then agrees with
    the plain one."""
    full = ej.sunswift_vii("ehsa")
    car = ej.QuarterCar.from_full(full, "front")
    car = dataclasses.replace(car, damper=dataclasses.replace(car.damper, rotor_inertia=1.27e-4, efficiency=0.8))
    sim, exact_car = CV.companion(car, {"damper": 3000.0})
    b = float(car.damper.inertance())
    assert b > 10.0 and float(sim.damper.efficiency) == 1.0 and float(exact_car.damper.inerter) == pytest.approx(b)
    v, a = np.linspace(-1.0, 1.0, 9), np.linspace(20.0, -20.0, 9)
    force, slope = sim.damper.inertial_force(v, a)
    np.testing.assert_allclose(np.asarray(force), 3000.0 * v + b * a, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(slope), b, rtol=1e-12)
    res = ej.simulate(car, U, GD, seeds=8, control_variate=True, **RUN)
    for name in ("power_mean_W", "xi_rms"):
        e = res.control_variate.estimates[name]
        assert e["method"] == "control variate" and np.all(e["rho"] > 0.9), (name, e["rho"])
        assert np.all(np.abs(e["mean"] - e["plain_mean"]) < 4 * e["plain_sem"]), (name, e)


def test_generator_with_non_resistive_load_companion():
    """A generator behind a diode bridge or a converter: the companion keeps the load's kind (the
    pytree structure, so car and companion stack in one call) at its resistive limit (bridge
    V = V_d = 0, converter efficiency 1), Kt scaled to c_eq: exactly c v; its exact electrical
    power is its load fraction times its mean power (0 behind the bridge); the estimate runs."""
    from ehsa_jax.dampers import BatteryBridge, EmulatedResistance

    car = ej.QuarterCar.from_full(ej.sunswift_vii("ehsa"), "front")
    v = np.linspace(-1.0, 1.0, 9)
    for load, fraction in ((BatteryBridge(6.0, 0.7), 0.0), (EmulatedResistance(0.85), None)):
        loaded = dataclasses.replace(car, damper=dataclasses.replace(car.damper, load=load))
        sim, exact_car = CV.companion(loaded, {"damper": 3000.0})
        assert jax.tree.structure(sim) == jax.tree.structure(loaded) and type(sim.damper.load) is type(load)
        assert float(exact_car.damper.coefficient) == 3000.0
        np.testing.assert_allclose(np.asarray(sim.damper.force(v)), 3000.0 * v, rtol=1e-6)
        want = float(car.damper.load_fraction()) if fraction is None else fraction
        assert float(sim.damper.load_fraction()) == pytest.approx(want, rel=1e-6)
    res = ej.simulate(loaded, U, GD, seeds=8, control_variate=True, **RUN)
    for name in ("power_mean_W", "power_electrical_W"):
        e = res.control_variate.estimates[name]
        assert e["method"] == "control variate" and np.all(e["rho"] > 0.9), (name, e["rho"])
        assert np.all(e["sem"] < e["plain_sem"]) and np.all(e["mean"] > 0), (name, e)
    e = res.control_variate.estimates["power_mean_W"]  # the quarter-car law holds for any damper
    law = quarter_car_power(U, GD, float(car.tyre_rate))
    assert np.all(np.abs(e["mean"] - law) < 4 * e["sem"] + 0.02 * law), (e["mean"], e["sem"], law)


def test_parameter_sets():
    """A list of P cars: one companion each (its own pilot), all 2P sets in one call; set i
    gives what a call with car i alone gives."""
    car = table_quarter()
    both = ej.simulate([car, car], np.array([U, 0.8 * U]), GD, seeds=4, control_variate=True, **RUN)
    alone = ej.simulate(car, 0.8 * U, GD, seeds=4, control_variate=True, **RUN)
    assert both.metrics["power_mean_W"].shape == (2, 4, 1) and both.inputs["speed_m_s"] == [U, 0.8 * U]
    one = both[1].control_variate
    assert one.coefficients == pytest.approx(alone.control_variate.coefficients, rel=1e-12)
    for name in ("power_mean_W", "xi_rms", "awz_m_s2", "xi_max"):
        np.testing.assert_allclose(one.mean(name), alone.control_variate.mean(name), rtol=1e-10, err_msg=name)
        np.testing.assert_allclose(one.sem(name), alone.control_variate.sem(name), rtol=1e-8, err_msg=name)
    assert both[1].to_json()["control_variate"]["metrics"]["power_mean_W"]["method"] == "control variate"


# --------------------------------------------------------------------------------------
# Seeds on demand: simulate(..., target_sem=...) and --target-rel-sem


def test_target_sem_with_the_control_variate():
    """Blocks of 8 seeds until sem/|mean| <= 0.3 % for mean power and xi_rms: met, the pooled
    estimate is the estimator on every seed with one companion, its car metrics are those of one
    call on the same seeds, and the mean power agrees with the (cut-off corrected) quarter-car law."""
    car = table_quarter()
    res = ej.simulate(car, U, GD, seeds=8, control_variate=True,
                      target_sem=ej.TargetSem(0.003, ("power_mean_W", "xi_rms")), **RUN)
    st, cv = res.stopping, res.control_variate
    assert st["met"] and st["control_variate"] and st["block"] == 8 and st["seeds"] % 8 == 0
    assert st["checked_at"][0] == 8 and st["checked_at"][-1] == st["seeds"] == res.failed.size > 8
    assert all(cv.sem(m)[0] / abs(cv.mean(m)[0]) <= 0.003 for m in ("power_mean_W", "xi_rms"))
    assert st["seeds_plain"] > 10 * st["seeds"]  # the control variate saved seeds (measured ~100x)
    # the estimate over the pooled seeds, from the per-seed values of the car and its companion
    again = CV.estimate_metrics(res.metrics, cv.companion_metrics, cv.exact, res.failed)
    for name in ("power_mean_W", "xi_rms", "awz_m_s2", "xi_max"):
        np.testing.assert_allclose(again[name]["mean"], cv.mean(name), rtol=1e-12, err_msg=name)
        np.testing.assert_allclose(again[name]["sem"], cv.sem(name), rtol=1e-12, err_msg=name)
    one = ej.simulate(car, U, GD, seeds=res.seeds, control_variate=False, **RUN)  # the same seeds in one call (another batch layout)
    np.testing.assert_allclose(res.metrics["power_mean_W"], one.metrics["power_mean_W"], rtol=1e-9)
    pilot = np.arange(2**32 - 8, 2**32)  # the pilot's seeds are none of the estimate's
    assert not np.isin(res.seeds, pilot).any()
    # the quarter-car law holds for any passive damper: the companion's exact mean is the law x the
    # road cut-off's correction (0.99926 above), and the table car's mean power must agree with it
    law = cv.exact["power_mean_W"][0]
    assert abs(law / quarter_car_power(U, GD, float(car.tyre_rate)) - 1) < 1e-3
    m, s = cv.mean("power_mean_W")[0], cv.sem("power_mean_W")[0]
    assert abs(m - law) <= 4 * s + 2e-4 * law, (m, s, law)
    assert res.to_json()["stopping"]["seeds"] == st["seeds"]


def test_target_sem_plain_linear_and_limits():
    car = table_quarter()
    with pytest.warns(UserWarning, match="target_sem: relative sem"):
        capped = ej.simulate(car, U, GD, seeds=8, target_sem=ej.TargetSem(1e-4, max_seeds=24), control_variate=False,
                             **RUN)
    st = capped.stopping
    assert not st["met"] and st["seeds"] == 24 and not st["control_variate"]
    assert st["rel_sem"] == st["plain_rel_sem"] and st["rel_sem"]["power_mean_W"] > 1e-4
    np.testing.assert_allclose(st["rel_sem"]["power_mean_W"], capped.sem("power_mean_W")[0] / capped.mean("power_mean_W")[0])
    # a linear car with the control variate: exact, sem 0, met after the first block
    lin = quarter()
    exact = ej.simulate(lin, U, GD, seeds=8, control_variate=True, target_sem=1e-6, **RUN)
    assert exact.stopping["met"] and exact.stopping["seeds"] == 8 and exact.stopping["checked_at"] == [8]
    for bad, match in [(0.0, "target_sem must be in"), ("1%", "relative standard error")]:
        with pytest.raises(ej.InputError, match=match):
            ej.simulate(car, U, GD, seeds=8, target_sem=bad, **RUN)
    with pytest.raises(ej.InputError, match="target_sem metrics must be some of"):
        ej.TargetSem(0.01, ("power",))
    with pytest.raises(ej.InputError, match="max_seeds"):
        ej.simulate(car, U, GD, seeds=8, target_sem=ej.TargetSem(0.01, max_seeds=4), **RUN)
    with pytest.raises(ej.InputError, match="record=True"):
        ej.simulate(car, U, GD, seeds=8, target_sem=0.01, record=True, **RUN)
    with pytest.raises(ej.InputError, match="one row of seed ids"):
        ej.simulate([car, car], U, GD, seeds=[[0, 1, 2], [3, 4, 5]], target_sem=0.01, **RUN)


def test_simulate_default_is_on_where_it_applies():
    """``control_variate=None`` (simulate's default): from 8 seeds, with the basic metrics on the
    default road, the same estimate as ``control_variate=True``; a linear car exact; off (and
    saying why) below 8 seeds, with a record, the full comfort set, a non-default road or a
    damper without a companion; ``False`` plain."""
    car = table_quarter()
    default = ej.simulate(car, U, GD, seeds=8, **RUN)
    asked = ej.simulate(car, U, GD, seeds=8, control_variate=True, **RUN)
    assert default.inputs["control_variate"] == "on (default)" and asked.inputs["control_variate"] == "on"
    assert default.control_variate.coefficients == asked.control_variate.coefficients
    for name in CV.MEAN_METRICS + CV.RMS_METRICS:
        for f in ("mean", "sem", "plain_mean", "plain_sem"):
            np.testing.assert_array_equal(default.control_variate.estimates[name][f],
                                          asked.control_variate.estimates[name][f], err_msg=(name, f))
    for name in default.metrics:  # the per-seed values and their plain means: as a plain run's
        np.testing.assert_allclose(default.metrics[name], asked.metrics[name], rtol=0, atol=0, err_msg=name)
    assert default.control_variate.estimates["power_mean_W"]["sem"] < default.sem("power_mean_W")
    exact = ej.simulate(quarter(), U, GD, seeds=8, **RUN).control_variate
    assert exact.estimates["power_mean_W"]["method"] == "exact (linear car)" and np.all(exact.sem("xi_rms") == 0.0)
    few = ej.simulate(car, U, GD, seeds=4, **RUN)
    assert few.control_variate is None and few.inputs["control_variate"] == "off (default: 4 seeds, fewer than 8)"
    off = ej.simulate(car, U, GD, seeds=8, control_variate=False, **RUN)
    assert off.control_variate is None and off.inputs["control_variate"] == "off"
    spec = ej.solve.run_spec(None, **RUN)
    reasons = {
        "record=True": (car, spec, True),
        "comfort='full'": (car, spec.replace(comfort="full"), False),
        "waviness != 2": (car, spec.replace(waviness=2.5), False),
        "ControlledResistance": (None, spec, False),
    }
    for want, (vehicle, sp, record) in reasons.items():
        if vehicle is None:  # a controlled converter has no linear companion here
            gen = ej.QuarterCar.from_full(ej.sunswift_vii("ehsa"), "front")
            vehicle = ej.analysis.controlled_car(gen, ej.dampers.Skyhook(1000.0), (0.05, 20.0))
        why = CV.default_off_reason(vehicle, 8, sp, record)
        assert why is not None and want.split("=")[0] in why, (want, why)
    assert CV.default_off_reason(car, 8, spec, False) is None


def test_cli_target_rel_sem(tmp_path, capsys):
    base = ["simulate", "--model", "quarter", "--iso-class", "B", "--speed-kmh", "60", "--seeds", "8",
            "--duration", "2", "--warmup", "1", "--float64"]
    path = tmp_path / "t.json"
    assert cli.main(base + ["--control-variate", "--target-rel-sem", "0.005", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert "seeds on demand: target sem/|mean| <= 0.005 (control-variate sem) for power_mean_W: met" in out
    assert "plain Monte Carlo would need about" in out
    doc = json.loads(path.read_text())
    assert doc["stopping"]["met"] and doc["n_seeds"] == doc["stopping"]["seeds"]
    for argv, text in [(["--target-rel-sem", "0"], "--target-rel-sem"), (["--target-rel-sem", "0.01", "--max-seeds", "4"],
                                                                        "exceeds --max-seeds 4"),
                       (["--target-rel-sem", "0.01", "--target-metric", "power"], "--target-metric"),
                       (["--max-seeds", "64"], "--max-seeds needs --target-rel-sem")]:
        assert cli.main(base + argv + ["--check"]) == 2
        assert text in capsys.readouterr().err


def test_enveloping_companion():
    """With the contact-patch (enveloping) filter the companion runs enveloped too and its exact
    mean is the spectral engine's enveloped one: on 256 seeds the companion's own Monte-Carlo
    mean agrees with it, and the CV estimate with the plain one (measured: companion MC - exact
    within 0.2 sem on 512 seeds, every metric)."""
    car = table_quarter()
    res = ej.simulate(car, U, GD, seeds=np.arange(1000, 1256), control_variate=ej.FixedLinear(4700.0), envelope=True,
                      **dict(RUN, batch_size=64))
    cv = res.control_variate
    plain = ej.spectral(CV.companion(car, {"damper": 4700.0})[1], U, GD).metrics
    assert cv.exact["power_mean_W"][0] < plain["power_mean_W"][0]  # enveloping takes power away
    for name in ("power_mean_W", "xi_rms", "awz_m_s2", "damper_velocity_rms_m_s", "tyre_power_W"):
        x, mu = cv.companion_metrics[name][:, 0], cv.exact[name][0]
        x, mu = (x**2, mu**2) if name in CV.RMS_METRICS else (x, mu)
        z = (x.mean() - mu) / (x.std(ddof=1) / np.sqrt(x.size))
        assert abs(z) < 3.5, (name, z)
        e = cv.estimates[name]
        assert abs(e["mean"][0] - e["plain_mean"][0]) < 4 * e["plain_sem"][0], (name, e["mean"], e["plain_mean"])
    assert cv.estimates["power_mean_W"]["reduction"][0] > 20
