"""``ehsa_jax.plots`` PSD estimates: ``welch_psd`` is ``scipy.signal.welch`` with the documented
normalisation (one-sided density: white noise at 2 sigma^2 / fs, Parseval), its input checks,
and ``road_psd`` recovers the ISO 8608 level of a generated road."""

import jax
import numpy as np
import pytest
from scipy import signal

import ehsa_jax
from ehsa_jax.plots import default_nperseg, road_psd, welch_psd


def test_welch_is_scipy_welch_hann_half_overlap():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((3, 5000)).cumsum(axis=-1)
    for nperseg in (256, 1001):
        f, p = welch_psd(x, 200.0, nperseg)
        f_ref, p_ref = signal.welch(x, 200.0, window="hann", nperseg=nperseg, noverlap=nperseg // 2)
        np.testing.assert_allclose(f, f_ref)
        np.testing.assert_allclose(p, p_ref, rtol=1e-10, atol=1e-14 * p_ref.max())
        assert p.shape == (3, nperseg // 2 + 1)


def test_welch_one_sided_white_noise_level_and_parseval():
    rng = np.random.default_rng(1)
    fs, sigma, nperseg = 50.0, 0.3, 512
    x = sigma * rng.standard_normal(200_000)
    f, p = welch_psd(x, fs, nperseg)
    assert f[0] == 0.0 and f[-1] == pytest.approx(fs / 2)
    assert np.mean(p[5:-5]) == pytest.approx(2 * sigma**2 / fs, rel=0.02)  # one-sided density
    assert np.sum(p) * fs / nperseg == pytest.approx(sigma**2, rel=0.02)  # variance


@pytest.mark.parametrize("nperseg", [1, 101, 2.5, True])
def test_welch_rejects_bad_segment_lengths(nperseg):
    with pytest.raises(ValueError, match="nperseg"):
        welch_psd(np.zeros(100), 10.0, nperseg)


def test_welch_rejects_bad_sampling_rate():
    with pytest.raises(ValueError, match="fs"):
        welch_psd(np.zeros(100), 0.0, 16)


def test_default_nperseg():
    assert default_nperseg(100) == 100
    assert default_nperseg(1000) == 256
    assert default_nperseg(100_000) == 16384


def test_road_psd_recovers_iso_level():
    speed, gd, dt = 20.0, 1024e-6, 2e-3
    with jax.enable_x64(True):
        _, front, _ = ehsa_jax.road.profile(np.arange(4), speed, gd, 40.0, dt)
    n, g = road_psd(front, speed, dt, axis=1)
    assert n[1] == pytest.approx(1.0 / (speed * dt * default_nperseg(front.shape[1])))
    band = (n > 0.1) & (n < 2.0)
    est = np.exp(np.mean(np.log(g[band] * (n[band] / 0.1) ** 2)))
    assert est == pytest.approx(gd, rel=0.15)
