"""Welch power spectral densities of sampled signals and road profiles (numpy and
``scipy.signal``; no matplotlib)."""

from __future__ import annotations

import math

import numpy as np


def welch_psd(x, fs: float, nperseg: int):
    """One-sided Welch PSD estimate along the last axis of ``x`` (``scipy.signal.welch``).

    Hann window (periodic), 50 % overlap, each segment's mean removed, density scaling:
    ``psd`` has units x^2 / Hz and ``sum(psd) * fs / nperseg`` is the variance of ``x``
    (apart from the window's leakage).

    Returns ``(f, psd)``: frequencies (nperseg // 2 + 1,) in Hz (units of ``fs``) and the
    segment-averaged PSD, shape ``x.shape[:-1] + (nperseg // 2 + 1,)``.
    """
    from scipy import signal

    x = np.asarray(x, dtype=float)
    fs = float(fs)
    n = x.shape[-1]
    if not (math.isfinite(fs) and fs > 0):
        raise ValueError(f"fs must be > 0; got {fs!r}")
    if isinstance(nperseg, bool) or int(nperseg) != nperseg or not 2 <= nperseg <= n:
        raise ValueError(f"nperseg must be an integer in [2, {n}] (the signal length); got {nperseg!r}")
    nperseg = int(nperseg)
    return signal.welch(x, fs, window="hann", nperseg=nperseg, noverlap=nperseg // 2, detrend="constant",
                        scaling="density", axis=-1)


def default_nperseg(n: int) -> int:
    """Welch segment length for a record of n samples: the largest power of two <= n / 4
    (at least 7 half-overlapping segments), but at least 256 samples (or n when shorter)."""
    if n < 256:
        return int(n)
    return int(min(n, max(256, 2 ** int(math.floor(math.log2(n / 4))))))


def road_psd(profiles, speed: float, dt: float, nperseg: int | None = None, axis: int = -1):
    """Spatial PSD of road profiles sampled in time, averaged over all profiles.

    ``profiles`` are heights (m) at t_k = k dt along ``axis`` (use ``axis=1`` for the
    (2, m, n) arrays of ``ehsa_jax.road.profile``) for a vehicle at ``speed`` (m/s).
    Returns ``(n, G)``: spatial frequency n = f / u (cycles/m) and the one-sided displacement
    PSD G(n) = u S(f) (m^3), Welch-averaged over every other index (tracks, seeds).
    """
    x = np.moveaxis(np.asarray(profiles, dtype=float), axis, -1)
    x = x.reshape(-1, x.shape[-1])
    if nperseg is None:
        nperseg = default_nperseg(x.shape[-1])
    f, s = welch_psd(x, 1.0 / dt, nperseg)
    return f / speed, np.mean(s, axis=0) * speed
