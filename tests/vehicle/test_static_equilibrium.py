"""Static verification (report Fig. 12): the equilibrium on raised wheels."""


import jax.numpy as jnp
import numpy as np

import ehsa_jax as ej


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
