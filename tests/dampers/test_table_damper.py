"""Table 6 dynamometer dampers: interpolation, linear extrapolation, checks, batches, the hinge form."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ehsa_jax.dampers import (
    SUNSWIFT_FRONT_TABLE,
    SUNSWIFT_REAR_TABLE,
    GeneratorDamper,
    LinearDamper,
    TableDamper,
    sunswift_table,
)


@pytest.mark.parametrize("table", [SUNSWIFT_FRONT_TABLE, SUNSWIFT_REAR_TABLE])
def test_table_interpolates_and_extrapolates_linearly(table):
    v = np.asarray(table[0]) / 100
    f = np.asarray(table[1])
    d = TableDamper(v, f)
    np.testing.assert_allclose(d.force(jnp.asarray(v)), f, atol=1e-9)
    x = np.linspace(v[0], v[-1], 1001)
    np.testing.assert_allclose(d.force(jnp.asarray(x)), np.interp(x, v, f), atol=1e-9)
    # beyond the tested +-55 cm/s: the end segments continue with the same gradient
    s_lo = (f[1] - f[0]) / (v[1] - v[0])
    s_hi = (f[-1] - f[-2]) / (v[-1] - v[-2])
    assert np.isclose(float(d.force(v[0] - 0.3)), f[0] - 0.3 * s_lo)
    assert np.isclose(float(d.force(v[-1] + 0.5)), f[-1] + 0.5 * s_hi)


def test_table_rejects_bad_tables():
    with pytest.raises(ValueError, match="strictly increasing"):
        TableDamper([0.0, 0.1, 0.1], [0, 1, 2])
    with pytest.raises(ValueError, match="at least 2"):
        TableDamper([0.0], [0.0])
    with pytest.raises(ValueError, match="finite"):
        TableDamper([0.0, np.nan], [0, 1])


def test_table_batch_last_and_gradient():
    d = sunswift_table("front")
    batched = TableDamper.__new__(TableDamper)
    object.__setattr__(batched, "velocity", jnp.stack([d.velocity] * 3, axis=-1))
    object.__setattr__(batched, "force_values", jnp.stack([d.force_values * s for s in (1, 2, 3)], axis=-1))
    v = jnp.full((2, 3), 0.1)
    out = np.asarray(batched.force(v))
    np.testing.assert_allclose(out[0], float(d.force(0.1)) * np.array([1, 2, 3]))
    g = jax.grad(lambda fv: TableDamper(d.velocity, fv).force(jnp.asarray(0.1)))(d.force_values)
    assert np.isclose(float(jnp.sum(g)), 1.0)  # force is linear in the table values


def test_for_integration_keeps_the_force_law():
    """The simulator evaluates a table as hinges (constants once per run): same forces, per
    column tables too; linear and generator dampers are already in that form."""
    from ehsa_jax.dampers import HingeDamper

    d = sunswift_table("rear")
    h = d.for_integration()
    assert isinstance(h, HingeDamper) and h.knots.shape == (len(SUNSWIFT_REAR_TABLE[0]) - 2,)
    v = jnp.linspace(-1.0, 1.0, 201)
    f, vk = np.asarray(SUNSWIFT_REAR_TABLE[1]), np.asarray(SUNSWIFT_REAR_TABLE[0]) / 100
    inside = (v >= vk[0]) & (v <= vk[-1])
    np.testing.assert_allclose(np.asarray(h.force(v))[inside], np.interp(np.asarray(v)[inside], vk, f), atol=1e-9)
    per_column = TableDamper.__new__(TableDamper)  # batch-last table values, as the sensitivity builds them
    object.__setattr__(per_column, "velocity", jnp.stack([d.velocity] * 2, axis=-1))
    object.__setattr__(per_column, "force_values", d.force_values[:, None] * jnp.array([1.0, 2.0]))
    np.testing.assert_allclose(per_column.for_integration().force(jnp.full((3, 2), 0.2)),
                               np.outer(np.ones(3), [1.0, 2.0]) * float(d.force(0.2)), rtol=1e-12)
    two_point = TableDamper([-1.0, 1.0], [-5.0, 5.0]).for_integration()
    assert two_point.knots.shape == (0,) and np.isclose(float(two_point.force(0.3)), 1.5)
    for lin in (LinearDamper(4550.0), GeneratorDamper()):
        assert lin.for_integration() is lin
