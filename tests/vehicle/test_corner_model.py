"""The corner model as the simulator steps it: merged hinge dampers, split ride state."""


import jax.numpy as jnp
import numpy as np

import ehsa_jax as ej
from ehsa_jax.vehicle import corner_model


def eqx_replace(module, **kw):
    import equinox as eqx

    return eqx.tree_at(lambda m: [getattr(m, k) for k in kw], module, list(kw.values()))


def test_integration_model_merges_hinge_dampers():
    """for_integration turns the front and rear tables (different knot counts, one of them per
    column) into one hinge over all four corners with the same forces; other damper kinds
    stay as they are."""
    from ehsa_jax.dampers import HingeDamper, TableDamper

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
    from ehsa_jax.vehicle import RideState, ride_forces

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
