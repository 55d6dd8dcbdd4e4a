"""Tests for ehsa_jax.comfort (ISO 2631-1 Wk weighting)."""

import math
from pathlib import Path

import jax


import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.signal

from ehsa_jax.comfort._wk import (
    COMFORT_LIMIT_M_S2,
    COMFORT_RATINGS,
    WK_KINDS,
    SCHEMES,
    WkFilter,
    awz_from_psd,
    awz_from_signal,
    comfort_rating,
    weight_signal,
    wk_discrete,
    wk_filter,
    wk_response,
    wk_transfer,
)

TABLE = Path(__file__).resolve().parents[1] / "shared" / "reference" / "iso2631_wk_table.csv"
if not TABLE.exists():
    TABLE = Path("/work/shared/reference/iso2631_wk_table.csv")

REPORT = {
    "eq17": ([87.72, 1138, 11336, 5453, 5509], [1, 92.6854, 2549.83, 25969, 81057, 79783]),
    "eq16": ([50, 500], [1, 50, 1200]),
}
F_GRID = np.logspace(np.log10(0.05), np.log10(200.0), 400)


def _mag(kind, f):
    return np.abs(np.asarray(wk_response(kind, np.asarray(f, dtype=np.float64))))


def test_iso_matches_table():
    tab = np.loadtxt(TABLE, delimiter=",", comments="#", skiprows=2)
    f, wk = tab[:, 0], tab[:, 1]
    err = np.abs(_mag("iso2631", f) / wk - 1.0)
    # Measured: max 0.28 % (at 80 Hz) over 0.1-80 Hz; 0.28 % over the whole table 0.1-400 Hz.
    assert np.max(err[f <= 80.0]) < 0.01
    assert np.max(err) < 0.004


@pytest.mark.parametrize("kind", ["eq16", "eq17"])
def test_report_rational_functions(kind):
    num, den = REPORT[kind]
    s = 2j * np.pi * F_GRID
    ref = np.polyval(num, s) / np.polyval(den, s)
    np.testing.assert_allclose(np.asarray(wk_response(kind, F_GRID)), ref, rtol=1e-12)
    n2, d2 = wk_transfer(kind)
    np.testing.assert_array_equal(n2, num)
    np.testing.assert_array_equal(d2, den)


def test_iso_transfer_polynomials():
    num, den = wk_transfer("iso2631")
    assert num.dtype == den.dtype == np.float64
    assert len(num) == 6 and len(den) == 9 and den[0] == 1.0  # 5 zeros, 8 poles
    s = 2j * np.pi * F_GRID
    ref = np.asarray(wk_response("iso2631", F_GRID))
    np.testing.assert_allclose(np.polyval(num, s) / np.polyval(den, s), ref, rtol=1e-9)
    assert np.all(np.roots(den).real < 0)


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


def test_response_dtype_and_gradient():
    assert wk_response("iso2631", np.float32(4.0)).dtype == jnp.complex64
    assert wk_response("eq17", jnp.ones(3, jnp.float32)).dtype == jnp.complex64
    assert wk_response("iso2631", np.ones((2, 3))).shape == (2, 3)
    assert wk_response("iso2631", np.ones((2, 3))).dtype == jnp.complex128
    for kind in WK_KINDS:
        g = jax.grad(lambda f: jnp.abs(wk_response(kind, f)) ** 2)(5.0)
        h = 1e-6
        fd = (_mag(kind, 5.0 + h) ** 2 - _mag(kind, 5.0 - h) ** 2) / (2 * h)
        np.testing.assert_allclose(float(g), float(fd), rtol=1e-5)


@pytest.mark.parametrize("kind", WK_KINDS)
@pytest.mark.parametrize("f0", [1.0, 5.0, 20.0])
def test_weight_signal_sine(kind, f0):
    dt = 1e-3
    t = np.arange(int(15.0 / dt)) * dt
    a = np.sin(2 * np.pi * f0 * t)
    aw = np.asarray(weight_signal(a, dt, kind))
    assert aw.shape == a.shape
    expected = _mag(kind, f0) / math.sqrt(2.0)
    rms = np.sqrt(np.mean(aw[int(5.0 / dt) :] ** 2))
    assert abs(rms / expected - 1.0) < 0.005
    assert abs(float(awz_from_signal(a, dt, kind, skip_s=5.0)) / expected - 1.0) < 0.005


def test_weight_signal_offset_and_batch():
    dt = 2e-3
    t = np.arange(5000) * dt
    g = 9.81 * np.ones_like(t)
    # Zero DC gain and steady-state start: a constant (gravity) offset gives no output at all.
    np.testing.assert_allclose(np.asarray(weight_signal(g, dt, "iso2631")), 0.0, atol=1e-9)
    a = np.stack([np.sin(2 * np.pi * 3.0 * t), 0.5 * np.sin(2 * np.pi * 8.0 * t)])
    both = np.asarray(weight_signal(a, dt))
    assert both.shape == a.shape
    np.testing.assert_allclose(both[1], np.asarray(weight_signal(a[1], dt)), atol=1e-12)
    np.testing.assert_allclose(np.asarray(weight_signal(a + 9.81, dt)), both, atol=1e-9)
    assert weight_signal(a.astype(np.float32), dt).dtype == jnp.float32
    assert awz_from_signal(a, dt).shape == (2,)
    with pytest.raises(ValueError, match="skip_s"):
        awz_from_signal(a, dt, skip_s=100.0)


def test_weight_signal_vs_scipy_lsim():
    """Independent check: scipy lsim (linear interpolation = first-order hold) on white noise."""
    dt = 1e-3
    rng = np.random.default_rng(1)
    a = rng.standard_normal(4000)
    t = np.arange(a.size) * dt
    for kind in WK_KINDS:
        num, den = wk_transfer(kind)
        _, y, _ = scipy.signal.lsim(scipy.signal.lti(num, den).to_ss(), a - a[0], t, interp=True)
        aw = np.asarray(weight_signal(a - a[0], dt, kind))
        np.testing.assert_allclose(aw, y, atol=1e-7 * np.max(np.abs(y)))


def test_awz_from_psd_white_vs_scipy():
    f = np.logspace(-3, 4, 20001)
    g0 = 0.37  # m^2/s^4/Hz, one-sided
    for kind in WK_KINDS:
        num, den = wk_transfer(kind)
        _, h = scipy.signal.freqs(num, den, worN=2 * np.pi * f)
        ref = np.sqrt(scipy.integrate.trapezoid(np.abs(h) ** 2 * g0, f))
        np.testing.assert_allclose(float(awz_from_psd(f, g0 * np.ones_like(f), kind)), ref, rtol=1e-9)
    # iso2631 over 0..inf via the Lyapunov equation: white noise of two-sided intensity g0 / 2.
    ss = scipy.signal.lti(*wk_transfer("iso2631")).to_ss()
    p = scipy.linalg.solve_continuous_lyapunov(ss.A, -0.5 * g0 * ss.B @ ss.B.T)
    ref = math.sqrt((ss.C @ p @ ss.C.T).item())
    np.testing.assert_allclose(float(awz_from_psd(f, g0 * np.ones_like(f), "iso2631")), ref, rtol=1e-4)
    # Batched PSDs on the last axis.
    two = awz_from_psd(f, np.stack([np.ones_like(f), 4 * np.ones_like(f)]))
    np.testing.assert_allclose(np.asarray(two)[1] / np.asarray(two)[0], 2.0, rtol=1e-12)


def test_eq17_and_eq16_vs_iso():
    f_lo = np.linspace(0.2, 30.0, 3000)
    r_lo = _mag("eq17", f_lo) / _mag("iso2631", f_lo)
    # Measured: 0.964 .. 1.041 (within 4.1 %) from 0.2 to 30 Hz.
    assert np.max(np.abs(r_lo - 1.0)) < 0.05
    assert np.max(np.abs(r_lo - 1.0)) > 0.03
    f_hi = np.linspace(40.0, 80.0, 3000)
    r_hi = _mag("eq17", f_hi) / _mag("iso2631", f_hi)
    # Measured: eq17 is high by 7.97 % at 40 Hz rising monotonically to 30.9 % at 80 Hz.
    assert np.all(np.diff(r_hi) > 0)
    assert 1.075 < r_hi[0] < 1.085 and 1.305 < r_hi[-1] < 1.315
    # eq16 is much coarser: +246 % at 0.2 Hz, -36 % at 16 Hz, +22 % at 1.6-2.5 Hz.
    r16 = _mag("eq16", [0.2, 2.0, 16.0]) / _mag("iso2631", [0.2, 2.0, 16.0])
    assert r16[0] > 3.0 and r16[1] > 1.2 and r16[2] < 0.7


def test_comfort_rating():
    assert COMFORT_LIMIT_M_S2 == 1.6
    assert len(COMFORT_RATINGS) == 6 and COMFORT_RATINGS[-1][1] == math.inf
    cases = {
        0.0: "not uncomfortable",
        0.3149: "not uncomfortable",
        0.315: "a little uncomfortable",
        0.4: "a little uncomfortable",
        0.5: "a little uncomfortable / fairly uncomfortable",
        0.55: "a little uncomfortable / fairly uncomfortable",
        0.63: "fairly uncomfortable",
        0.8: "fairly uncomfortable / uncomfortable",
        1.0: "uncomfortable",
        1.3: "uncomfortable / very uncomfortable",
        1.6: "very uncomfortable",
        2.0: "very uncomfortable / extremely uncomfortable",
        2.5: "extremely uncomfortable",
        30.0: "extremely uncomfortable",
    }
    for x, label in cases.items():
        assert comfort_rating(x) == label, x
    assert comfort_rating(jnp.asarray(0.55)) == cases[0.55]
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValueError, match="a_wz"):
            comfort_rating(bad)


def test_bad_kind():
    for fn in (lambda: wk_filter("iso"), lambda: wk_response("Wk", 1.0), lambda: wk_transfer("eq15")):
        with pytest.raises(ValueError, match=r"wk.*iso2631.*eq17.*eq16"):
            fn()
    with pytest.raises(ValueError, match="wk"):
        weight_signal(np.zeros(10), 1e-3, "bad")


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
