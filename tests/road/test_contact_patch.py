"""The enveloping filter: the contact-patch average of the profile (|sinc|^2 in the PSD)."""

import numpy as np
from scipy.signal import welch

from ehsa_jax import road as R

SPEED = 60 / 3.6


def _spatial_psd(x, speed, nperseg=8192):
    f, p = welch(x, fs=1000.0, nperseg=nperseg, axis=-1)
    return f / speed, p * speed  # one-sided spatial PSD, m^3, vs cycles/m


def test_enveloping_filter_is_the_contact_patch_average():
    length = 0.2
    kw = dict(wheelbase=0.0, cutoff=0.002)
    _, plain, _ = R.profile(np.arange(16), SPEED, 64e-6, 60.0, 1e-3, **kw)
    _, env, _ = R.profile(np.arange(16), SPEED, 64e-6, 60.0, 1e-3, contact_length=length, **kw)
    n, p0 = _spatial_psd(np.concatenate([plain[0].T, plain[1].T]), SPEED, 4096)
    _, p1 = _spatial_psd(np.concatenate([env[0].T, env[1].T]), SPEED, 4096)
    ratio = p1.mean(0) / p0.mean(0)
    for target_n in (1.0, 2.5, 4.0):  # |sinc(n l)|^2 = 0.875, 0.405, 0.0234 at n l = 0.2, 0.5, 0.8
        i = np.argmin(np.abs(n - target_n))
        expected = np.sinc(n[i] * length) ** 2
        assert abs(ratio[i] - expected) < 0.03 + 0.03 * expected, (n[i], ratio[i], expected)
