"""The road generator: ISO 8608 spectrum, cut-off, stationarity, independent tracks, rear delay, seeds."""

import numpy as np
import pytest
from scipy.signal import welch

from ehsa_jax import road as R

SPEED = 60 / 3.6


@pytest.fixture(scope="module")
def long_profiles():
    # 32 seeds x 120 s at 1 kHz, small cut-off so the ISO n^-2 law holds down to 0.05 cycles/m
    return R.profile(np.arange(32), SPEED, 64e-6, 120.0, 1e-3, wheelbase=3.12, cutoff=0.002)


def _spatial_psd(x, speed, nperseg=8192):
    f, p = welch(x, fs=1000.0, nperseg=nperseg, axis=-1)
    return f / speed, p * speed  # one-sided spatial PSD, m^3, vs cycles/m


def test_psd_matches_iso_8608_within_5_percent(long_profiles):
    _, front, _ = long_profiles
    x = np.concatenate([front[0].T, front[1].T])  # both tracks, all seeds
    n, p = _spatial_psd(x, SPEED)
    p = p.mean(axis=0)
    edges = np.geomspace(0.05, 5.0, 9)
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (n >= lo) & (n < hi)
        ratio = p[m].mean() / np.mean(np.asarray(R.iso_psd(n[m], 64e-6)))
        assert abs(ratio - 1) < 0.05, (lo, hi, ratio)


def test_cutoff_shapes_the_low_end_as_the_filter_formula():
    t, front, _ = R.profile(np.arange(16), SPEED, 64e-6, 200.0, 1e-3, cutoff=0.02)
    n, p = _spatial_psd(np.concatenate([front[0].T, front[1].T]), SPEED, nperseg=32768)
    p = p.mean(axis=0)
    m = (n > 0.005) & (n < 0.03)  # below and at the cut-off: far under the pure n^-2 law
    ratio = p[m].mean() / np.mean(np.asarray(R.filter_psd(n[m], 64e-6, 0.02)))
    assert abs(ratio - 1) < 0.08, ratio
    assert np.mean(np.asarray(R.iso_psd(n[m], 64e-6))) > 3 * p[m].mean()


def test_stationary_variance(long_profiles):
    _, front, _ = long_profiles
    _, _, sigma = R.shape_filter(SPEED, 64e-6, 0.002)
    # OU increments are independent: the normalised one-step increments are N(0, 1)
    a = np.exp(-2 * np.pi * 0.002 * SPEED * 1e-3)
    s = float(sigma) * np.sqrt(1 - a * a)
    e = (front[:, 1:] - a * front[:, :-1]) / s
    assert abs(e.std() - 1) < 0.005 and abs(e.mean()) < 0.005


def test_left_right_uncorrelated(long_profiles):
    _, front, _ = long_profiles
    dl, dr = np.diff(front[0], axis=0).ravel(), np.diff(front[1], axis=0).ravel()
    r = np.corrcoef(dl, dr)[0, 1]
    assert abs(r) < 5 / np.sqrt(dl.size), r


def test_rear_is_front_delayed_exactly_for_integer_delay():
    dt, speed = 1e-3, 12.5
    wheelbase = 0.25 * speed  # 250 steps
    t, front, rear = R.profile([7], speed, 64e-6, 5.0, dt, wheelbase=wheelbase)
    d = 250
    sigma = float(R.shape_filter(speed, 64e-6)[2])
    assert np.max(np.abs(rear[:, d:] - front[:, :-d])) < 1e-6 * sigma
    assert np.max(np.abs(rear[:, d:] - front[:, d:])) > 0.1 * sigma  # and it is not the front


def test_rear_is_an_exact_bridge_sample_of_the_front_path():
    dt, speed, wheelbase = 1e-3, 16.0, 3.1234  # delay 195.2125 steps
    t, front, rear = R.profile(np.arange(8), speed, 64e-6, 20.0, dt, wheelbase=wheelbase)
    road = R.Road(
        speed=np.float64(speed), gd=np.float64(64e-6), cutoff=np.float64(R.DEFAULT_CUTOFF),
        delay=np.float64(wheelbase / speed), contact_length=np.float64(0.0), keys=R.seed_keys([0]),
    )
    a, s, sigma, d_int, a1, a2 = (np.asarray(x) for x in road.constants(dt))
    d = int(d_int)
    z_prev, z_next = front[:, : -d - 1], front[:, 1:-d]  # bracket the point tau before step k
    br = rear[:, d + 1 :]
    den = 1 - (a1 * a2) ** 2
    mean = (a1 * (1 - a2**2) * z_prev + a2 * (1 - a1**2) * z_next) / den
    std = sigma * np.sqrt((1 - a1**2) * (1 - a2**2) / den)
    e = (br - mean) / std
    assert abs(e.std() - 1) < 0.01 and abs(e.mean()) < 0.01


def test_same_seed_same_road_regardless_of_batch():
    _, f1, r1 = R.profile([5], SPEED, 16e-6, 2.0, wheelbase=3.12)
    _, f2, r2 = R.profile([1, 5, 9], SPEED, 16e-6, 2.0, wheelbase=3.12)
    # identical up to the last bit of float64 (XLA may fuse multiply-adds differently per width)
    np.testing.assert_allclose(f1[..., 0], f2[..., 1], rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(r1[..., 0], r2[..., 1], rtol=1e-13, atol=1e-18)
    assert not np.allclose(f2[..., 0], f2[..., 1])
