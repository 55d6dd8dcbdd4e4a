"""Property-based tests over random valid vehicles and road settings (hypothesis)."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ehsa_jax as ej
from ehsa_jax.dampers import LinearDamper, TableDamper

@st.composite
def vehicles(draw, symmetric=False):
    f = lambda lo, hi: jnp.asarray(draw(st.floats(lo, hi)))  # noqa: E731
    car = ej.sunswift_vii("table")
    l_left = f(0.6, 0.9)
    # a passive, monotone table: positive slopes, scaled per axle (ranges chosen so that
    # dt = 1 ms stays RK4-stable: the steepest table segment over the lightest wheel, c/m,
    # must stay below 2.5/dt; simulate rejects anything stiffer)
    scale_f, scale_r = draw(st.floats(0.5, 1.5)), draw(st.floats(0.5, 1.5))
    return eqx.tree_at(
        lambda c: (c.body_mass, c.pitch_inertia, c.roll_inertia, c.unsprung_mass_front, c.unsprung_mass_rear,
                   c.spring_rate_front, c.spring_rate_rear, c.tyre_rate_front, c.tyre_rate_rear,
                   c.l_front, c.l_rear, c.l_left, c.l_right, c.damper_front, c.damper_rear),
        car,
        (f(400, 1500), f(500, 2000), f(150, 600), f(15, 50), f(15, 50), f(15e3, 80e3), f(15e3, 80e3),
         f(150e3, 350e3), f(150e3, 350e3), f(1.0, 1.8), f(1.0, 1.8), l_left,
         l_left if symmetric else f(0.6, 0.9),
         TableDamper(car.damper_front.velocity, car.damper_front.force_values * scale_f),
         TableDamper(car.damper_rear.velocity, car.damper_rear.force_values * scale_r)),
    )


# Each property is checked on the same number of random examples as before (6, 3, 6, 3), but
# the examples are drawn at once and simulated as one batch of parameter sets (one compiled
# program per property instead of one per example): hypothesis draws the list, the assertions
# hold for every member.
ONCE = settings(max_examples=1, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@ONCE
@given(cases=st.lists(st.tuples(vehicles(), st.sampled_from([30.0, 80.0]), st.floats(4e-6, 256e-6)),
                      min_size=6, max_size=6))
def test_passive_damper_power_nonnegative_and_metrics_finite(cases):
    cars, speeds_kmh, gds = zip(*cases)
    r = ej.simulate(list(cars), np.array(speeds_kmh) / 3.6, np.array(gds), seeds=3, duration=2.0, warmup=0.5)
    assert r.failed.shape == (6, 3) and not np.any(r.failed)
    for name, x in r.metrics.items():
        assert np.all(np.isfinite(x)), name
    assert np.all(r.metrics["power_mean_W"] >= 0)  # F(v) v >= 0 at every instant
    assert np.all(r.metrics["power_rms_W"] >= r.metrics["power_mean_W"])
    assert np.all(r.metrics["xi_max"] >= 0) and np.all(r.metrics["stroke_min_m"] <= r.metrics["stroke_max_m"])


@ONCE
@given(cases=st.lists(st.tuples(vehicles(symmetric=True), st.floats(16e-6, 128e-6)), min_size=3, max_size=3))
def test_symmetric_vehicle_has_symmetric_left_right_statistics(cases):
    cars, gds = zip(*cases)
    r = ej.simulate(list(cars), np.full(3, 60 / 3.6), np.array(gds), seeds=24, duration=10.0, control_variate=False)
    for name in ("power_mean_W", "damper_velocity_rms_m_s", "xi_rms"):
        for m, s in zip(r.mean(name), r.sem(name)):  # each car
            for left, right in ((0, 1), (2, 3)):  # FL vs FR, RL vs RR
                diff = abs(m[left] - m[right])
                assert diff < 4 * np.hypot(s[left], s[right]) + 1e-12, (name, m, s)


@ONCE
@given(cases=st.lists(st.tuples(st.floats(500.0, 8000.0), st.floats(500.0, 8000.0), st.floats(4e-6, 256e-6)),
                      min_size=6, max_size=6))
def test_linear_metrics_scale_exactly_with_roughness(cases):
    base = ej.sunswift_vii("linear")
    cars = [eqx.tree_at(lambda c: (c.damper_front, c.damper_rear), base, (LinearDamper(cf), LinearDamper(cr)))
            for cf, cr, _ in cases]
    gd = np.array([g for _, _, g in cases])
    # the six cars on gd and on 9 gd in one batch: the same seeds (the same roads) in every column
    r = ej.simulate(cars + cars, np.full(12, 50 / 3.6), np.concatenate([gd, 9 * gd]), seeds=2, duration=2.0,
                    dtype="float64")
    a = {k: v[:6] for k, v in r.metrics.items()}
    b = {k: v[6:] for k, v in r.metrics.items()}
    np.testing.assert_allclose(b["power_mean_W"], 9 * a["power_mean_W"], rtol=1e-9)
    np.testing.assert_allclose(b["awz_m_s2"], 3 * a["awz_m_s2"], rtol=1e-9)


@ONCE
@given(cases=st.lists(st.tuples(st.floats(1000.0, 6000.0), st.floats(1000.0, 8000.0), st.floats(500.0, 1200.0),
                                st.sampled_from([40.0, 90.0])), min_size=3, max_size=3))
def test_spectral_equals_monte_carlo_for_random_linear_cars(cases):
    base = ej.sunswift_vii("linear")
    cars = [eqx.tree_at(lambda c: (c.damper_front, c.damper_rear, c.body_mass), base,
                        (LinearDamper(cf), LinearDamper(cr), jnp.asarray(mass))) for cf, cr, mass, _ in cases]
    speeds = np.array([v for *_, v in cases]) / 3.6
    mc = ej.simulate(cars, speeds, np.full(3, 64e-6), seeds=32, duration=30.0, dtype="float64", control_variate=False)
    for i, (car, speed) in enumerate(zip(cars, speeds)):
        exact = ej.spectral(car, float(speed), 64e-6)
        for name in ("power_mean_W", "damper_velocity_rms_m_s", "xi_rms", "awz_m_s2"):
            m, s, e = mc.mean(name)[i], mc.sem(name)[i], np.asarray(exact.metrics[name])
            assert np.all(np.abs(m - e) <= 4 * s + 1e-3 * np.abs(e)), (name, m, s, e)
