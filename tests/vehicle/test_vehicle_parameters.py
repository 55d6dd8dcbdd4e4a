"""Vehicle parameters: the Table 1 preset, motion ratios, static loads, the quarter car."""


import jax.numpy as jnp
import numpy as np
import pytest

import ehsa_jax as ej
from ehsa_jax.vehicle import GRAVITY, corner_model, linear_matrices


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
