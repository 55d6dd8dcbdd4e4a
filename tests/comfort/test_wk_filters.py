"""State-space Wk filters: the continuous realisation and the discrete one-step maps."""

import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.signal

from ehsa_jax.comfort import (
    SCHEMES,
    WK_KINDS,
    WkFilter,
    wk_discrete,
    wk_filter,
    wk_response,
    wk_transfer,
)

TABLE = Path(__file__).resolve().parents[2] / "shared" / "reference" / "iso2631_wk_table.csv"
if not TABLE.exists():
    TABLE = Path("/work/shared/reference/iso2631_wk_table.csv")


F_GRID = np.logspace(np.log10(0.05), np.log10(200.0), 400)


def _mag(kind, f):
    return np.abs(np.asarray(wk_response(kind, np.asarray(f, dtype=np.float64))))


@pytest.mark.parametrize("kind", WK_KINDS)
def test_filter_realisation(kind):
    filt = wk_filter(kind, jnp.float64)
    assert isinstance(filt, WkFilter) and filt.kind == kind
    n = filt.n_states
    assert filt.A.shape == (n, n) and filt.B.shape == (n,) and filt.C.shape == (n,)
    assert n == len(wk_transfer(kind)[1]) - 1
    assert all(jnp.isrealobj(x) for x in (filt.A, filt.B, filt.C))
    np.testing.assert_allclose(np.asarray(filt.response(F_GRID)), np.asarray(wk_response(kind, F_GRID)), rtol=1e-9)
    eig = np.linalg.eigvals(np.asarray(filt.A))
    assert np.all(eig.real < 0)
    np.testing.assert_allclose(float(filt.max_abs_eigenvalue), np.max(np.abs(eig)), rtol=1e-9)
    assert np.allclose(np.triu(np.asarray(filt.A), 2), 0.0)  # cascade: lower block-triangular
    # Default float32 filter: same response to float32 rounding.
    f32 = wk_filter(kind)
    assert f32.A.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(f32.response(F_GRID)), np.asarray(wk_response(kind, F_GRID)), rtol=1e-4)


def test_iso_realisation_is_bidiagonal_cascade():
    filt = wk_filter("iso2631", jnp.float64)
    assert filt.block_sizes == (2, 2, 2, 2)
    A = np.asarray(filt.A)
    for i in range(4):
        for j in range(i - 1):
            assert np.all(A[2 * i : 2 * i + 2, 2 * j : 2 * j + 2] == 0.0)
    np.testing.assert_allclose(float(filt.max_abs_eigenvalue), 2 * np.pi * 100.0, rtol=1e-12)


def test_derivative_and_output_batch_last():
    filt = wk_filter("iso2631", jnp.float64)
    x = jax.random.normal(jax.random.PRNGKey(0), (filt.n_states, 3, 4))
    a = jnp.arange(12.0).reshape(3, 4)
    dx = filt.derivative(x, a)
    assert dx.shape == x.shape
    np.testing.assert_allclose(dx[:, 1, 2], filt.A @ x[:, 1, 2] + filt.B * a[1, 2], rtol=1e-12)
    assert filt.output(x).shape == (3, 4)
    np.testing.assert_allclose(filt.output(x)[2, 3], filt.C @ x[:, 2, 3], rtol=1e-12)


def test_tuple_states_match_the_stacked_array():
    """The simulator's gradient runs carry the states as a tuple (sparse and dense forms)."""
    import dataclasses

    sparse = wk_filter("iso2631", jnp.float64)
    x = jax.random.normal(jax.random.PRNGKey(1), (sparse.n_states, 3, 4))
    a = jnp.arange(12.0).reshape(3, 4)
    for filt in (sparse, dataclasses.replace(sparse, pattern=(), output_mask=())):
        dx = filt.derivative(tuple(x), a)
        assert isinstance(dx, tuple) and len(dx) == filt.n_states
        np.testing.assert_allclose(jnp.stack(dx), filt.derivative(x, a), rtol=1e-12)
        np.testing.assert_allclose(filt.output(tuple(x)), filt.output(x), rtol=1e-12)
        np.testing.assert_allclose(filt.derivative(x, a)[:, 1, 2], filt.A @ x[:, 1, 2] + filt.B * a[1, 2], rtol=1e-12)


@pytest.mark.parametrize("kind", WK_KINDS)
def test_discrete_linear_hold_is_exact(kind):
    """'linear': Phi = expm(A dt) (scipy), and one step equals the ODE's solution for an input
    linear over the step (scipy solve_ivp, tight tolerances)."""
    dt = 2e-3
    filt, disc = wk_filter(kind, jnp.float64), wk_discrete(kind, dt, jnp.float64)
    A, B = np.asarray(filt.A), np.asarray(filt.B)
    np.testing.assert_allclose(disc.phi, scipy.linalg.expm(A * dt), rtol=1e-12, atol=1e-14)
    x0 = np.random.default_rng(3).normal(size=filt.n_states)
    a0, a1 = 0.7, -1.3
    sol = scipy.integrate.solve_ivp(lambda t, x: A @ x + B * (a0 + (a1 - a0) * t / dt), (0.0, dt), x0,
                                    method="DOP853", rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(disc.step(jnp.asarray(x0), a0, a1), sol.y[:, -1], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("kind", WK_KINDS)
def test_discrete_rk4_is_the_rk4_step(kind):
    """'rk4' (what the simulator uses): the classical RK4 step of the continuous filter with the
    four stage inputs, as one linear map; batch-last arrays and tuple states alike."""
    dt = 1e-3
    filt, disc = wk_filter(kind, jnp.float64), wk_discrete(kind, dt, jnp.float64, "rk4")
    key = jax.random.split(jax.random.PRNGKey(4), 5)
    x = jax.random.normal(key[0], (filt.n_states, 3, 4))
    a = [jax.random.normal(k, (3, 4)) for k in key[1:]]
    k1 = filt.derivative(x, a[0])
    k2 = filt.derivative(x + dt / 2 * k1, a[1])
    k3 = filt.derivative(x + dt / 2 * k2, a[2])
    k4 = filt.derivative(x + dt * k3, a[3])
    expected = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(disc.step(x, *a), expected, rtol=1e-12, atol=1e-14)
    out = disc.step(tuple(x), *a)
    assert isinstance(out, tuple) and len(out) == filt.n_states
    np.testing.assert_allclose(jnp.stack(out), expected, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(disc.output(out), filt.output(expected), rtol=1e-12)


def test_discrete_bad_input():
    for kw, word in ((dict(dt=0.0), "dt"), (dict(dt=float("nan")), "dt"), (dict(scheme="zoh"), "scheme")):
        args = dict(kind="iso2631", dt=1e-3) | kw
        with pytest.raises(ValueError, match=word):
            wk_discrete(**args)
    assert set(SCHEMES) == {"linear", "rk4"}
    disc = wk_discrete("iso2631", 1e-3, jnp.float64, "rk4")
    with pytest.raises(ValueError, match="4 inputs"):
        disc.step(jnp.zeros(disc.n_states), 0.0, 1.0)


@pytest.mark.parametrize("kind", WK_KINDS)
def test_rk4_float32_10hz(kind):
    """As the simulator does: the RK4 step map, dt = 1 ms, float32, states batch-last."""
    dt, f0, n = 1e-3, 10.0, 5000
    filt = wk_filter(kind, jnp.float32)
    disc = wk_discrete(kind, dt, jnp.float32, "rk4")
    t = np.arange(n) * dt
    sine = lambda tt: np.sin(2 * np.pi * f0 * tt)[:, None].astype(np.float32)  # (n, batch=1)
    xs = (jnp.asarray(sine(t)), jnp.asarray(sine(t + dt / 2)), jnp.asarray(sine(t + dt)))
    assert float(filt.max_abs_eigenvalue) * dt < 2.78  # RK4 stability limit on the real axis

    def step(x, a):
        a0, ah, a1 = a
        x = disc.step(x, a0, ah, ah, a1)
        return x, disc.output(x)

    x_end, y = jax.lax.scan(step, jnp.zeros((filt.n_states, 1), jnp.float32), xs)
    assert x_end.dtype == jnp.float32 and y.shape == (n, 1)
    amp = math.sqrt(2.0) * float(jnp.sqrt(jnp.mean(y[3000:, 0].astype(jnp.float64) ** 2)))
    assert abs(amp / _mag(kind, f0) - 1.0) < 0.01
