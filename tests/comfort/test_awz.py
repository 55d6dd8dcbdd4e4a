"""a_wz from signals and PSDs, and the comfort ratings (report Table 7)."""

import math
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.signal

from ehsa_jax.comfort import (
    COMFORT_LIMIT_M_S2,
    COMFORT_RATINGS,
    WK_KINDS,
    awz_from_psd,
    awz_from_signal,
    comfort_rating,
    weight_signal,
    wk_response,
    wk_transfer,
)

TABLE = Path(__file__).resolve().parents[2] / "shared" / "reference" / "iso2631_wk_table.csv"
if not TABLE.exists():
    TABLE = Path("/work/shared/reference/iso2631_wk_table.csv")


def _mag(kind, f):
    return np.abs(np.asarray(wk_response(kind, np.asarray(f, dtype=np.float64))))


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
