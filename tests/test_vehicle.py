"""Vehicle parameters, presets, TOML files, static verification (report Fig. 12)."""

import tomllib

import jax.numpy as jnp
import numpy as np
import pytest

import ehsa_jax as ej
from ehsa_jax.vehicle._vehicle import GRAVITY, corner_model, linear_matrices, vehicle_from_dict


def test_static_verification_fig12():
    car = ej.sunswift_vii("table")
    q = np.asarray(ej.static_equilibrium(car, jnp.array([0.5, 0.0, 0.5, 0.0])))[:, 0]
    heave, pitch, roll = q[:3]
    assert np.isclose(heave, 0.25, atol=1e-12)
    assert np.isclose(roll, 0.5 / (0.81 + 0.81), atol=1e-12)
    assert abs(pitch) < 1e-12
    np.testing.assert_allclose(q[3:], [0.5, 0.0, 0.5, 0.0], atol=1e-12)


def test_static_verification_asymmetric_and_pitch():
    car = ej.sunswift_vii("linear")
    car = eqx_replace(car, l_left=jnp.asarray(0.6), l_right=jnp.asarray(1.0))
    q = np.asarray(ej.static_equilibrium(car, jnp.array([0.5, 0.0, 0.5, 0.0])))[:, 0]
    assert np.isclose(q[0], 0.5 * 1.0 / 1.6) and np.isclose(q[2], 0.5 / 1.6)
    q = np.asarray(ej.static_equilibrium(car, jnp.array([0.0, 0.0, 0.3, 0.3])))[:, 0]  # rear lifted
    assert np.isclose(q[1], 0.3 / 3.12) and np.isclose(q[0], 0.3 * 1.772 / 3.12)


def eqx_replace(module, **kw):
    import equinox as eqx

    return eqx.tree_at(lambda m: [getattr(m, k) for k in kw], module, list(kw.values()))


def test_preset_is_table_1():
    car = ej.sunswift_vii("table")
    assert float(car.l_front) == 1.772 and float(car.l_rear) == 1.348
    assert float(car.l_left) == 0.81 == float(car.l_right)
    assert float(car.body_mass) == 786.0 == 572 + 280 - 2 * 9 - 2 * 24
    assert float(car.pitch_inertia) == 982.3 and float(car.roll_inertia) == 245.2
    assert float(car.spring_rate_rear) == 72000.0 and float(car.motion_ratio_rear) == 1.09
    assert float(car.tyre_rate_front) == 262300.0 and float(car.tyre_rate_rear) == 255200.0
    lin = ej.sunswift_vii("linear")
    assert float(lin.damper_front.coefficient) == 4550.0 and float(lin.damper_rear.coefficient) == 6960.0


def test_motion_ratio_and_static_loads():
    car = ej.sunswift_vii("linear")
    m = corner_model(car, jnp.float64)
    np.testing.assert_allclose(np.asarray(m.wheel_rate)[:, 0], [31600, 31600, 72000 / 1.09**2, 72000 / 1.09**2])
    total = (786 + 2 * 9 + 2 * 24) * GRAVITY
    assert np.isclose(float(np.sum(m.static_load)), total)
    # sprung share from the CoG position: front axle carries L_B / (L_F + L_B)
    front = float(m.static_load[0, 0] + m.static_load[1, 0]) - 2 * 9 * GRAVITY
    assert np.isclose(front, 786 * GRAVITY * 1.348 / 3.12)
    _, c, _, _ = linear_matrices(m)
    assert np.isclose(float(c[-1, -1, 0]), 6960 / 1.09**2)  # damper at the wheel c / MR^2


def test_quarter_car_from_full():
    car = ej.sunswift_vii("table")
    q = ej.QuarterCar.from_full(car, "rear")
    assert np.isclose(float(q.sprung_mass), 786 * 1.772 / 3.12 / 2)
    assert float(q.unsprung_mass) == 24.0 and q.damper is car.damper_rear
    with pytest.raises(ValueError, match="corner"):
        ej.QuarterCar.from_full(car, "middle")


def test_toml_round_trip_and_errors(tmp_path):
    data = tomllib.loads(ej.preset_text("sunswift-vii"))
    car = vehicle_from_dict(data, damper="ehsa")
    assert np.isclose(float(car.damper_front.low_speed_coefficient), 4550.0, rtol=1e-4)
    assert np.isclose(float(car.damper_rear.low_speed_coefficient), 6960.0, rtol=1e-4)
    p = tmp_path / "car.toml"
    p.write_text(ej.preset_text("sunswift-vii").replace("mass = 786.0", "mass = 500.0"))
    assert float(ej.load_vehicle(p).body_mass) == 500.0
    p.write_text(ej.preset_text("sunswift-vii").replace("pitch_inertia = 982.3", ""))
    with pytest.raises(ValueError, match="body.pitch_inertia"):
        ej.load_vehicle(p)
    p.write_text(ej.preset_text("sunswift-vii").replace("tyre_rate = 262300.0", "tyre_rate = -1.0"))
    with pytest.raises(ValueError, match="tyre_rate_front"):
        ej.load_vehicle(p)
    p.write_text("this is [ not toml")
    with pytest.raises(ValueError, match="malformed TOML"):
        ej.load_vehicle(p)
    with pytest.raises(ValueError, match="vehicle must be one of"):
        ej.load_vehicle("no-such-car")
    with pytest.raises(ValueError, match="damper must be one of"):
        ej.load_vehicle("sunswift-vii", damper="magic")


def test_integration_model_merges_hinge_dampers():
    """for_integration turns the front and rear tables (different knot counts, one of them per
    column) into one hinge over all four corners with the same forces; other damper kinds
    stay as they are."""
    from ehsa_jax.dampers._dampers import HingeDamper, TableDamper

    car = ej.sunswift_vii("table")
    front = car.damper_front
    per_column = TableDamper.__new__(TableDamper)  # batch-last values, as the sensitivity builds them
    object.__setattr__(per_column, "velocity", jnp.stack([front.velocity] * 3, axis=-1))
    object.__setattr__(per_column, "force_values", front.force_values[:, None] * jnp.array([1.0, 1.5, 0.5]))
    model = corner_model(eqx_replace(car, damper_front=per_column), jnp.float64)
    stepped = model.for_integration()
    assert len(stepped.dampers) == 1 and isinstance(stepped.dampers[0], HingeDamper)
    assert stepped.damper_corners == ((0, 4),)
    assert car.damper_front.velocity.shape != car.damper_rear.velocity.shape  # padding is exercised
    vd = jnp.asarray(np.random.default_rng(0).uniform(-0.6, 0.6, (4, 3)))
    np.testing.assert_allclose(stepped.damper_forces(vd), model.damper_forces(vd), rtol=1e-12, atol=1e-9)
    two_point = TableDamper([-1.0, 1.0], [-5.0, 5.0])  # tables without inner knots: no hinges at all
    flat = corner_model(eqx_replace(car, damper_front=two_point, damper_rear=two_point), jnp.float64).for_integration()
    assert flat.dampers[0].knots.shape[0] == 0
    np.testing.assert_allclose(flat.damper_forces(vd), 5.0 * vd, rtol=1e-12)
    generator = corner_model(ej.sunswift_vii("ehsa"))
    assert generator.for_integration().dampers == generator.dampers


def test_split_ride_state_same_forces():
    """The (body, wheels) split form of the ride state, which the derivative passes step, gives
    bit-identical forces and joins back to the stacked state."""
    from ehsa_jax.vehicle._vehicle import RideState, ride_forces

    model = corner_model(ej.sunswift_vii("table"), jnp.float64).for_integration()
    rng = np.random.default_rng(1)
    state = RideState(jnp.asarray(rng.normal(0, 0.01, (7, 5))), jnp.asarray(rng.normal(0, 0.2, (7, 5))))
    zg = jnp.asarray(rng.normal(0, 0.01, (4, 5)))
    split = state.split(model.n_body)
    assert split.q[0].shape == (3, 5) and split.v[1].shape == (4, 5)
    a, b = ride_forces(model, state, zg), ride_forces(model, split, zg)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    np.testing.assert_array_equal(split.joined().q, state.q)
    np.testing.assert_array_equal(split.joined().v, state.v)
