"""The tyre module: linear tyre force, contact loss and the road-holding index xi (eq. 20),
against hand numbers, and the corner model's use of it in ride_forces."""

import jax.numpy as jnp
import numpy as np

import ehsa_jax as ej
from ehsa_jax.vehicle import (
    GRAVITY,
    RideState,
    contact_force,
    corner_model,
    linear_tyre_force,
    ride_forces,
    road_holding_index,
    tyre_forces,
)

K_T = 262300.0  # N/m, the Sunswift VII front tyre
LOAD = 3000.0  # N, static wheel load


def test_hand_numbers():
    zu = jnp.asarray([0.0, 0.01, -0.004, 0.02])  # wheel heights, m
    zg = jnp.zeros(4)
    f = linear_tyre_force(K_T, zg, zu)
    np.testing.assert_allclose(f, [0.0, -2623.0, 1049.2, -5246.0], rtol=1e-12)
    xi = road_holding_index(f, LOAD)
    np.testing.assert_allclose(xi, [0.0, 2623.0 / 3000.0, -1049.2 / 3000.0, 5246.0 / 3000.0], rtol=1e-12)
    # contact loss: the tyre cannot pull the wheel down by more than its static load
    np.testing.assert_allclose(contact_force(f, LOAD), [0.0, -2623.0, 1049.2, -3000.0], rtol=1e-12)
    ft, xi2 = tyre_forces(K_T, LOAD, zg, zu, contact_loss=True)
    np.testing.assert_array_equal(ft, contact_force(f, LOAD))
    np.testing.assert_array_equal(xi2, xi)  # xi is that of the linear tyre, lifted off or not
    assert float(xi[3]) > 1.0  # the fourth wheel is off the ground
    ft_lin, _ = tyre_forces(K_T, LOAD, zg, zu)
    np.testing.assert_array_equal(ft_lin, f)


def test_ride_forces_use_the_tyre_module():
    car = ej.sunswift_vii("linear")
    model = corner_model(car, jnp.float64)
    rng = np.random.default_rng(2)
    state = RideState(jnp.asarray(rng.normal(0, 0.02, (7, 3))), jnp.asarray(rng.normal(0, 0.3, (7, 3))))
    zg = jnp.asarray(rng.normal(0, 0.05, (4, 3)))
    for loss in (False, True):
        f = ride_forces(model, state, zg, contact_loss=loss)
        ft, xi = tyre_forces(model.tyre_rate, model.static_load, zg, state.q[3:], loss)
        np.testing.assert_array_equal(f["ft"], ft)
        np.testing.assert_array_equal(f["xi"], xi)
    # static load of the front-left wheel (hand number, standard gravity)
    front_left = (786.0 * 1.348 / 3.12 / 2 + 9.0) * GRAVITY
    assert np.isclose(float(model.static_load[0, 0]), front_left, rtol=1e-12)
    assert GRAVITY == 9.80665
