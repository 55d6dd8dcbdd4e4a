"""The electromagnetic generator damper (report eqs. 1-4) and the linear damper."""


import numpy as np
import pytest

from ehsa_jax.dampers import (
    GeneratorDamper,
    LinearDamper,
)


def test_generator_equations_1_to_4():
    g = GeneratorDamper(torque_constant=0.2, emf_constant=0.15, internal_resistance=0.4, external_resistance=1.6,
                        inductance=2e-3, pole_pairs=5, transmission_ratio=500.0, efficiency=0.8)
    r = 2.0
    c = 500.0**2 * 0.2 * 0.15 / (r * 0.8)
    assert np.isclose(float(g.low_speed_coefficient), c)
    assert np.isclose(float(g.force(1e-5)) / 1e-5, c, rtol=1e-6)  # eq. (2)-(3) viscous limit
    v = 0.3
    omega = 500.0 * v
    torque = 0.2 * 0.15 * omega / (r * (1 + (5 * omega / (r / 2e-3)) ** 2))  # eq. (1), wp = R/L
    assert np.isclose(float(g.force(v)), 500.0 * torque / 0.8)
    assert np.isclose(float(g.load_fraction()), 0.8 * 1.6 / 2.0)
    # passive viscous dampers deliver nothing to a load
    assert float(LinearDamper(1000.0).load_fraction()) == 0.0
    with pytest.raises(ValueError, match="efficiency"):
        GeneratorDamper(efficiency=1.5)
    with pytest.raises(ValueError, match="damping coefficient"):
        LinearDamper(-1.0)
