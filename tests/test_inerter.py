"""The inerter (a generator's rotor and screw, b = J r^2 between body and wheel) and the
transmission efficiency that depends on the direction of power flow (docs/harvester.md)."""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ehsa_jax as ej
from ehsa_jax.dampers import GeneratorDamper, LinearDamper, sunswift_generator
from ehsa_jax.vehicle import RideState, corner_model, linear_matrices, mass_matrix, ride_accelerations
from ehsa_jax.vehicle import ride_forces, stored_energy
from helpers import quarter_car_power

U = 60 / 3.6
GD = 64e-6
B = 50.0  # kg, the example of ../shared/CONVENTIONS.md
FRONT = ej.QuarterCar.from_full(ej.sunswift_vii("linear"))  # Sunswift front corner, c = 4550 N s/m
INERTER = dataclasses.replace(FRONT, damper=LinearDamper(4550.0, B))
FULL = dataclasses.replace(ej.sunswift_vii("linear"), damper_front=LinearDamper(4550.0, B),
                           damper_rear=LinearDamper(6960.0, 30.0))
MC_KEYS = ("power_mean_W", "damper_velocity_rms_m_s", "xi_rms", "awz_m_s2", "power_rms_W")


def _generator(j, power_scale=1.0, efficiency=None, axle="front"):
    g = sunswift_generator(axle)
    return GeneratorDamper(g.torque_constant, g.emf_constant, g.internal_resistance, g.external_resistance,
                           g.inductance, g.pole_pairs, g.transmission_ratio,
                           g.efficiency if efficiency is None else efficiency, rotor_inertia=j,
                           power_scale=power_scale)


J = B / float(sunswift_generator("front").transmission_ratio) ** 2  # kg m^2: b = 50 kg at the damper


@jax.jit
def _forces_and_accelerations(model, ride, zg):
    f = ride_forces(model, ride, zg)
    return f, ride_accelerations(model, f)


def _random_state(model, n, key=0):
    k1, k2, k3 = jax.random.split(jax.random.PRNGKey(key), 3)
    nq = model.n_body + model.n_corners
    q = 0.02 * jax.random.normal(k1, (nq, n), jnp.float64)
    v = 0.3 * jax.random.normal(k2, (nq, n), jnp.float64)
    zg = 0.02 * jax.random.normal(k3, (model.n_corners, n), jnp.float64)
    return RideState(q, v), zg


@pytest.fixture(scope="module")
def quarter_mc():
    return ej.simulate(INERTER, U, GD, seeds=24, duration=6.0, cutoff=1e-3, dtype="float64", control_variate=False)


@pytest.fixture(scope="module")
def full_mc():
    return ej.simulate(FULL, U, GD, seeds=16, duration=5.0, dtype="float64", control_variate=False)


def _agree(mc, exact, n_sem=4.0):
    for name in MC_KEYS:
        m, s, e = mc.mean(name), mc.sem(name), exact.metrics[name]
        assert np.all(np.abs(m - e) <= n_sem * s + 1e-12 * np.abs(e)), (name, m, s, e)


def test_spectral_inerter_agrees_with_monte_carlo_quarter_car(quarter_mc):
    _agree(quarter_mc, ej.spectral(INERTER, U, GD, cutoff=1e-3))


def test_spectral_inerter_agrees_with_monte_carlo_full_car(full_mc):
    _agree(full_mc, ej.spectral(FULL, U, GD))


def test_quarter_car_law_holds_with_an_inerter(quarter_mc):
    """Mean damper power = pi^2 n0^2 Gd u k_t with and without b (exactly in the spectral engine
    on the pure ISO road, within the error bars in Monte Carlo)."""
    law = quarter_car_power(U, GD, float(FRONT.tyre_rate))
    np.testing.assert_allclose(law, 27.614, rtol=2e-5)  # the number of CONVENTIONS.md
    for car in (FRONT, INERTER):
        np.testing.assert_allclose(ej.spectral(car, U, GD, cutoff=0.0).metrics["power_mean_W"], law, rtol=1e-5)
    p, s = quarter_mc.mean("power_mean_W")[0], quarter_mc.sem("power_mean_W")[0]
    assert abs(p - law) <= 3 * s and s < 0.03 * law, (p, s, law)


def _quarter_responses(car, f):
    """Body acceleration and tyre force responses to the road height (numpy, from the linear
    matrices and the full mass matrix): an oracle independent of the spectral engine."""
    model = corner_model(car, np.float64)
    m = np.asarray(mass_matrix(model))[..., 0]
    _, c, k, b = (np.asarray(x)[..., 0] for x in linear_matrices(model))
    w = 2 * np.pi * f
    z = k[None] - w[:, None, None] ** 2 * m[None] + 1j * w[:, None, None] * c[None]
    h = np.linalg.solve(z, np.broadcast_to(b[:, 0].astype(complex), (len(f), 2))[..., None])[..., 0]
    return -(w**2) * h[:, 0], float(car.tyre_rate) * (1 - h[:, 1])


def test_inerter_raises_body_acceleration_and_tyre_force():
    """CONVENTIONS.md: b = 50 kg on the Sunswift front corner raises the RMS body acceleration
    by about 21 % and the RMS tyre force by about 25 % (60 km/h, Gd 64e-6, pure ISO road)."""
    f = np.logspace(-3, 4, 200001)
    rms = {}
    for name, car in (("plain", FRONT), ("inerter", INERTER)):
        acc, ft = _quarter_responses(car, f)
        g = GD * ej.N0**2 * U / f**2
        rms[name] = np.sqrt([np.trapezoid(np.abs(acc) ** 2 * g, f), np.trapezoid(np.abs(ft) ** 2 * g, f)])
        # the spectral engine's tyre force (xi W) agrees with the oracle
        load = float(corner_model(car, np.float64).static_load[0, 0])
        xi = ej.spectral(car, U, GD, cutoff=0.0).metrics["xi_rms"][0]
        np.testing.assert_allclose(xi * load, rms[name][1], rtol=2e-3)
    acc_ratio, ft_ratio = rms["inerter"] / rms["plain"]
    assert abs(acc_ratio - 1.21) < 0.02 and abs(ft_ratio - 1.25) < 0.02, (acc_ratio, ft_ratio)
    s0, s1 = (ej.spectral(c, U, GD).metrics for c in (FRONT, INERTER))
    assert s1["awz_m_s2"][0] > 1.15 * s0["awz_m_s2"][0] and s1["xi_rms"][0] > 1.2 * s0["xi_rms"][0]


def test_full_car_mass_matrix_couples_body_and_wheels():
    """With inerters the accelerations solve M_full a = forces of springs, tyres and the dampers'
    velocity laws; the body DOFs couple with the wheels (off-diagonal mass)."""
    model = corner_model(FULL, jnp.float64)
    ride, zg = _random_state(model, 5)
    f, (ab, au) = _forces_and_accelerations(model, ride, zg)
    m = np.asarray(jnp.broadcast_to(mass_matrix(model), (7, 7, 5)))
    assert np.all(m[:3, 3:] != 0)  # heave, pitch and roll each couple with every wheel
    plain = dataclasses.replace(model, inertance=None)
    _, plain_acc = _forces_and_accelerations(plain, ride, zg)  # springs, tyres and c v alone
    rhs = np.concatenate([np.asarray(x) for x in plain_acc], axis=0)
    rhs = rhs * np.asarray(jnp.concatenate([model.body_inertia, model.unsprung_mass]))
    acc = np.concatenate([np.asarray(ab), np.asarray(au)], axis=0)
    np.testing.assert_allclose(np.einsum("ijn,jn->in", m, acc), rhs, rtol=1e-10, atol=1e-8 * np.abs(rhs).max())


def test_newton_solve_converges_with_the_direction_dependent_efficiency():
    car = dataclasses.replace(ej.sunswift_vii("ehsa"), damper_front=_generator(J), damper_rear=_generator(0.6 * J, axle="rear"))
    model = corner_model(car, jnp.float64)
    ride, zg = _random_state(model, 64, key=3)
    f, (ab, au) = _forces_and_accelerations(model, ride, zg)
    ad = (au - model.corner_motion(ab)) / model.motion_ratio
    np.testing.assert_allclose(f["ad"], ad, rtol=1e-9, atol=1e-9)
    fd, _ = model.inertial_damper_forces(f["vd"], ad)  # the force law at the solved acceleration
    np.testing.assert_allclose(f["fd"], fd, rtol=1e-9, atol=1e-6)
    assert np.any(np.asarray(f["fd"] * f["vd"]) < 0)  # some corners return rotor energy


def test_no_inerter_is_the_old_model_bit_for_bit():
    """Without rotor_inertia the generator has no new leaf and the model takes the path without
    inerters; with rotor_inertia = 0 the inerter path gives the same forces and accelerations
    bit for bit (the inertia terms are exact zeros)."""
    g = sunswift_generator("front")
    assert g.rotor_inertia is None and len(jax.tree.leaves(g)) == 8
    assert corner_model(ej.sunswift_vii("ehsa"), jnp.float64).inertance is None
    assert len(jax.tree.leaves(LinearDamper(1.0))) == 1
    for car, field in ((ej.sunswift_vii("ehsa"), "rotor_inertia"), (ej.sunswift_vii("linear"), "inerter")):
        zero = dataclasses.replace(car, damper_front=dataclasses.replace(car.damper_front, **{field: 0.0}))
        base, new = corner_model(car, jnp.float64), corner_model(zero, jnp.float64)
        assert new.has_inerter and not base.has_inerter
        ride, zg = _random_state(base, 16, key=1)
        (fa, acc_a), (fb, acc_b) = (_forces_and_accelerations(m, ride, zg) for m in (base, new))
        for key in ("fd", "fc", "ft", "pd"):
            np.testing.assert_array_equal(fa[key], fb[key], err_msg=key)
        for x, y in zip(acc_a, acc_b):
            np.testing.assert_array_equal(x, y)
    a = ej.spectral(FRONT, U, GD).metrics
    b = ej.spectral(dataclasses.replace(FRONT, damper=LinearDamper(4550.0, 0.0)), U, GD).metrics
    for k in a:
        np.testing.assert_allclose(a[k], b[k], rtol=1e-12, err_msg=k)


def test_energy_balance_with_the_inerter():
    """Tyre work = damper dissipation (fd vd less the rotor's kinetic-energy rate) + change of
    the kinetic energy (the rotor's 1/2 b vd^2 included) and spring energy; with the rotor's
    kinetic energy left out the balance does not close."""
    car = dataclasses.replace(FRONT, damper=_generator(J))
    dt = 1e-3
    # 1 s (measured: 82.6 J dissipated, error 2.3e-4 of it, the rotor's energy 216 x the error;
    # 2 s gave 176 J, 1.9e-4, 214 x: the same margins to the bounds below)
    r = ej.simulate(car, U, 256e-6, seeds=1, duration=1.0, warmup=0.0, dt=dt, chunk=500, dtype="float64",
                    record=True)
    rec = r.record
    model = corner_model(car, np.float64)
    q, v = rec["q"][0].T, rec["v"][0].T
    e = np.asarray(stored_energy(model, RideState(q, v)))
    rotor = 0.5 * B * rec["vd"][0][:, 0] ** 2
    net = rec["ft"][0][:, 0] * v[1] - rec["power"][0][:, 0]
    work = np.concatenate([[0.0], np.cumsum(0.5 * dt * (net[1:] + net[:-1]))])
    dissipated = np.sum(rec["power"][0]) * dt
    err = np.max(np.abs(e - e[0] - work))
    assert dissipated > 20.0 and err < 2e-3 * dissipated, (err, dissipated)
    assert np.max(np.abs(e - rotor - (e[0] - rotor[0]) - work)) > 20 * err  # the rotor's energy counts
    # the load sees the generator's own power, not the rotor's: less than with eta = 1 would give
    assert np.all(r.metrics["power_electrical_W"] < r.metrics["power_mean_W"])


def test_direction_dependent_efficiency_limits_and_convergence():
    v = jnp.linspace(-0.5, 0.5, 401)[:, None]
    a = jnp.linspace(-60.0, 60.0, 241)[None, :]
    v, a = jnp.broadcast_arrays(v, a)
    exact = _generator(J, power_scale=0.0)
    b, eta = float(exact.inertance()), float(exact.efficiency)
    demand = exact.rotor_force(v) + b * a
    power = np.asarray(demand * v)
    f_exact = np.asarray(exact.inertial_force(v, a)[0])
    want = np.where(power >= 0, demand / eta, eta * demand)
    np.testing.assert_allclose(f_exact, want, rtol=1e-13)
    errors = []
    for ps in (10.0, 1.0, 0.1):
        f, _ = _generator(J, power_scale=ps).inertial_force(v, a)
        err = np.abs(np.asarray(f) - f_exact) * np.abs(np.asarray(v))
        assert np.all(err[power >= 0] == 0)  # forward power flow: the exact law, exactly
        assert err.max() <= (1 / eta - eta) * ps / 2 * (1 + 1e-9), (ps, err.max())
        errors.append(err.max())
        # losses: >= 0 wherever the rotor side draws power or returns more than 2 P_s
        loss = np.asarray(_generator(J, power_scale=ps).transmission_loss(v, a))
        assert np.all(loss[(power >= 0) | (power < -2 * ps)] >= -1e-9)
        assert loss.min() >= -(1 / eta - 1) * ps
    assert errors[1] < 0.2 * errors[0] and errors[2] < 0.2 * errors[1], errors  # O(P_s)
    # dF/da is the effective inertance: in [eta b, b / eta], and the AD derivative of F
    _, slope = _generator(J).inertial_force(v, a)
    assert np.all(np.asarray(slope) >= eta * b * (1 - 1e-12)) and np.all(np.asarray(slope) <= b / eta * (1 + 1e-12))
    grad = jax.vmap(jax.grad(lambda x, y: _generator(J).inertial_force(x, y)[0], argnums=1))(v.ravel(), a.ravel())
    np.testing.assert_allclose(grad, np.asarray(slope).ravel(), rtol=1e-9)
    # eta = 1: no switch at all, F = r T + b a; no inertia: today's law
    one = _generator(J, efficiency=1.0)
    np.testing.assert_array_equal(one.inertial_force(v, a)[0], one.rotor_force(v) + b * a)
    g = sunswift_generator("front")
    np.testing.assert_array_equal(_generator(0.0).inertial_force(v, a)[0], g.force(v))


def test_check_dt_bound_stays_safe_with_inerters():
    """check_dt bounds the stiffest mode with the diagonal masses; an inerter only adds mass
    (b / eta or eta b, both > 0), so the largest |eigenvalue| with it is not larger."""
    from ehsa_jax.solve import max_abs_eigenvalue

    def largest(model, mass):
        _, c, k, _ = (np.asarray(x, float)[..., 0] for x in linear_matrices(model, bound=True))
        mi = np.linalg.inv(mass)
        nq = mass.shape[0]
        a = np.block([[np.zeros((nq, nq)), np.eye(nq)], [-mi @ k, -mi @ c]])
        return np.max(np.abs(np.linalg.eigvals(a)))

    for bf, br in ((1.0, 1.0), (50.0, 30.0), (400.0, 400.0)):
        car = dataclasses.replace(ej.sunswift_vii("ehsa"), damper_front=_generator(bf * J), damper_rear=_generator(br * J, axle="rear"))
        model = corner_model(car, np.float64)
        bound = max_abs_eigenvalue(model)
        for scale in (0.9, 1.0 / 0.9):  # the effective inertance of either direction of power flow
            scaled = dataclasses.replace(model, inertance=model.inertance * scale)
            assert largest(scaled, np.asarray(mass_matrix(scaled))[..., 0]) <= bound * (1 + 1e-9)


@pytest.mark.parametrize("build, name", [
    (lambda: GeneratorDamper(rotor_inertia=-1e-4), "rotor_inertia"),
    (lambda: GeneratorDamper(efficiency=0.0), "efficiency"),
    (lambda: GeneratorDamper(efficiency=1.5), "efficiency"),
    (lambda: GeneratorDamper(rotor_inertia=1e-4, power_scale=-1.0), "power_scale"),
    (lambda: LinearDamper(4550.0, -1.0), "inerter"),
    (lambda: ej.vehicle.check_vehicle(eqx.tree_at(lambda c: c.damper_front.rotor_inertia,
                                           dataclasses.replace(ej.sunswift_vii("ehsa"), damper_front=_generator(J)),
                                           jnp.asarray(-1.0))), "vehicle.damper_front.rotor_inertia"),
])
def test_bad_inertia_and_efficiency_raise_input_error(build, name):
    with pytest.raises(ej.InputError, match=name.replace(".", r"\.")):
        build()
