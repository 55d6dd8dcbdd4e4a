"""Monte-Carlo statistics over road seeds (one implementation for the whole package).

Seeds are on the last axis; ``failed`` (bool, the seed axis) marks seeds left out of every
summary (their state became non-finite).
"""

from __future__ import annotations

import math

import numpy as np


def mean_sem(x, failed=None, axis: int = -1):
    """Mean over the seeds that did not fail and its standard error s / sqrt(n) (ddof 1).

    Non-finite values are left out too. With one seed the error is 0; with none both are NaN.
    Returns arrays of ``x``'s shape without ``axis`` (floats for a 1-D ``x``).
    """
    x = np.moveaxis(np.asarray(x, dtype=float), axis, -1)
    ok = np.isfinite(x)
    if failed is not None:
        ok &= ~np.broadcast_to(np.asarray(failed, bool), x.shape)
    n = ok.sum(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, np.where(ok, x, 0.0).sum(-1) / np.maximum(n, 1), np.nan)
        var = np.where(ok, (x - mean[..., None]) ** 2, 0.0).sum(-1) / np.maximum(n - 1, 1)
        sem = np.where(n > 0, np.sqrt(var / np.maximum(n, 1)) * (n > 1), np.nan)
    if mean.ndim == 0:
        return float(mean), float(sem)
    return mean, sem


def ratio_mean_sem(num, den, failed=None):
    """mean(num) / mean(den) over the seeds (last axis) and its delta-method standard error,
    from the per-seed terms z = (num - r den) / mean(den)."""
    num = np.asarray(num, dtype=float)
    den = np.broadcast_to(np.asarray(den, dtype=float), num.shape)
    ok = np.ones(num.shape[-1], bool) if failed is None else ~np.asarray(failed, bool)
    num, den = num[..., ok], den[..., ok]
    d = den.mean(-1)
    r = num.mean(-1) / d
    z = (num - r[..., None] * den) / d[..., None]
    n = num.shape[-1]
    return r, (z.std(-1, ddof=1) / math.sqrt(n) if n > 1 else np.zeros_like(r))


def wilson_interval(k, n, z: float = 1.96):
    """Wilson score interval of a binomial proportion k / n (arrays), (lo, hi), probabilities
    in [0, 1]; ``z`` the normal quantile (1.96: 95 %). NaN where n = 0."""
    k, n = np.asarray(k, dtype=float), np.asarray(n, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / n
        den = 1 + z**2 / n
        centre = (p + z**2 / (2 * n)) / den
        half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / den
    return np.where(n > 0, np.clip(centre - half, 0, 1), np.nan), np.where(n > 0, np.clip(centre + half, 0, 1), np.nan)
