"""Figures of the command line tool: road profile and spatial PSD (the report's Fig. 14/19)
and the Wk weighting filters (Fig. 18). Also a small numpy Welch PSD estimator.

Everything here works on numpy arrays; matplotlib is imported with the non-interactive Agg
backend, so the functions work without a display. Each ``plot_*`` saves one figure (format
from the file suffix, normally PNG) and returns the path.
"""

from __future__ import annotations

import math
import os

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["welch_psd", "road_psd", "default_nperseg", "plot_road", "plot_wk", "WK_PLOT_RANGE_HZ"]

WK_PLOT_RANGE_HZ = (0.1, 400.0)
"""Frequency range (Hz) of the Wk figure: the ISO 2631-1 band range."""

PROFILE_PLOT_MAX_M = 200.0
"""The profile panel shows at most this much road (m)."""


def welch_psd(x, fs: float, nperseg: int):
    """One-sided Welch PSD estimate along the last axis of ``x``.

    Hann window (periodic), 50 % overlap, each segment's mean removed, density scaling:
    ``psd`` has units x^2 / Hz and ``sum(psd) * fs / nperseg`` is the variance of ``x``
    (apart from the window's leakage). The same estimate as ``scipy.signal.welch(x, fs,
    window="hann", nperseg=nperseg, noverlap=nperseg // 2)``.

    Returns ``(f, psd)``: frequencies (nperseg // 2 + 1,) in Hz (units of ``fs``) and the
    segment-averaged PSD, shape ``x.shape[:-1] + (nperseg // 2 + 1,)``.
    """
    x = np.asarray(x, dtype=float)
    fs = float(fs)
    n = x.shape[-1]
    if not (math.isfinite(fs) and fs > 0):
        raise ValueError(f"fs must be > 0; got {fs!r}")
    if isinstance(nperseg, bool) or int(nperseg) != nperseg or not 2 <= nperseg <= n:
        raise ValueError(f"nperseg must be an integer in [2, {n}] (the signal length); got {nperseg!r}")
    nperseg = int(nperseg)
    step = nperseg - nperseg // 2
    n_seg = 1 + (n - nperseg) // step
    k = np.arange(nperseg)
    window = 0.5 - 0.5 * np.cos(2.0 * np.pi * k / nperseg)  # periodic Hann
    scale = 1.0 / (fs * np.sum(window**2))
    acc = np.zeros(x.shape[:-1] + (nperseg // 2 + 1,))
    for i in range(n_seg):  # one segment at a time: memory stays O(x)
        seg = x[..., i * step : i * step + nperseg]
        seg = seg - seg.mean(axis=-1, keepdims=True)
        acc += np.abs(np.fft.rfft(seg * window, axis=-1)) ** 2
    psd = acc * (scale / n_seg)
    if nperseg % 2:
        psd[..., 1:] *= 2.0
    else:
        psd[..., 1:-1] *= 2.0  # the Nyquist bin has no negative-frequency twin
    f = np.fft.rfftfreq(nperseg, 1.0 / fs)
    return f, psd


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


def _save(fig, path):
    path = os.fspath(path)
    try:
        fig.savefig(path, dpi=120)
    finally:
        plt.close(fig)
    return path


def plot_road(t, front, rear, speed: float, gd: float, path, *, wheelbase: float | None = None, nperseg: int | None = None):
    """The report's Fig. 14/19: road profile and its spatial PSD against ISO 8608.

    ``t`` (m,) s; ``front``, ``rear`` (2, m, n) m, track 0 left, 1 right, n seeds (as
    returned by ``ehsa_jax.road.profile``); ``speed`` m/s; ``gd`` the target Gd(n0), m^3.
    Top: the first seed's left and right front-wheel profiles and the rear-left input (the
    left track delayed by wheelbase / speed) against distance. Bottom: the spatial PSD
    (Welch, averaged over both tracks and all seeds), the target Gd(n) = gd (n / 0.1)^-2 and
    the ISO 8608 class boundaries A-H. Saves to ``path`` and returns it.
    """
    from .road import ISO_CLASSES, N0, classify

    t = np.asarray(t, dtype=float)
    front = np.asarray(front, dtype=float)
    rear = np.asarray(rear, dtype=float)
    if front.ndim != 3 or front.shape[0] != 2 or front.shape[1] != t.size:
        raise ValueError(f"front must have shape (2, {t.size}, n_seeds); got {front.shape}")
    speed, gd = float(speed), float(gd)
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    x = speed * t

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8.0, 8.5), constrained_layout=True)
    show = x <= x[0] + PROFILE_PLOT_MAX_M
    ax1.plot(x[show], 1e3 * front[0, show, 0], lw=0.9, label="front left")
    ax1.plot(x[show], 1e3 * front[1, show, 0], lw=0.9, alpha=0.8, label="front right")
    delay = "" if not wheelbase else f", delayed {wheelbase:.3g} m / {wheelbase / speed:.3g} s"
    has_rear = rear.shape == front.shape and not np.allclose(rear, front, rtol=0.0, atol=1e-12)
    if has_rear if wheelbase is None else wheelbase > 0:
        ax1.plot(x[show], 1e3 * rear[0, show, 0], lw=0.9, ls="--", label=f"rear left{delay}")
    ax1.set_xlabel("distance travelled x = u t (m)")
    ax1.set_ylabel("road elevation (mm)")
    ax1.set_title(
        f"ISO 8608 road, Gd(n0) = {gd:.3g} m$^3$ (class {classify(gd)}), u = {speed * 3.6:.4g} km/h"
        + (" (first %.0f m)" % PROFILE_PLOT_MAX_M if not show.all() else "")
    )
    ax1.grid(True, alpha=0.3)
    ax1.legend(loc="upper right", fontsize=8)

    n, g = road_psd(front, speed, dt, nperseg, axis=1)
    keep = n > 0
    n, g = n[keep], g[keep]
    lo, hi = n[0], n[-1]
    ax2.loglog(n, g, lw=1.0, color="C0", label=f"Welch estimate ({front.shape[0] * front.shape[2]} profiles)")
    nn = np.geomspace(lo, hi, 200)
    for letter, (lower, _, _) in ISO_CLASSES.items():
        if lower > 0:
            ax2.loglog(nn, lower * (nn / N0) ** -2, color="0.6", lw=0.7, ls="--")
    x_lab = lo * (hi / lo) ** 0.04 if hi > lo else lo  # class letters mid-band, near the left edge
    for letter, (_, mid, _) in ISO_CLASSES.items():
        ax2.text(
            x_lab, mid * (x_lab / N0) ** -2, letter, color="0.3", fontsize=9, ha="center", va="center",
            bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8), clip_on=True,
        )
    ax2.loglog(nn, gd * (nn / N0) ** -2, color="C3", lw=1.6, label="target Gd(n) = Gd(n0) (n / 0.1)$^{-2}$")
    ax2.set_xlim(lo, hi)
    ymin = max(np.min(g[g > 0]) if np.any(g > 0) else gd * 1e-6, 1e-16)
    ax2.set_ylim(ymin / 3.0, max(np.max(g), ISO_CLASSES["H"][1] * (lo / N0) ** -2) * 3.0)
    ax2.set_xlabel("spatial frequency n (cycles/m)")
    ax2.set_ylabel("displacement PSD Gd(n) (m$^3$)")
    ax2.set_title("spatial PSD with ISO 8608 classes A-H (dashed: class boundaries)")
    ax2.grid(True, which="both", alpha=0.2)
    ax2.legend(loc="lower left", fontsize=8)
    return _save(fig, path)


def plot_wk(path, f_range=WK_PLOT_RANGE_HZ, n_points: int = 600):
    """The report's Fig. 18: |Wk| of the three weighting filters, log-log, against frequency.

    Saves to ``path`` and returns it.
    """
    from .comfort import WK_KINDS, wk_response

    labels = {
        "iso2631": "ISO 2631-1 Annex A (exact)",
        "eq17": "report eq. (17), 5th order",
        "eq16": "report eq. (16), 2nd order",
    }
    f = np.geomspace(f_range[0], f_range[1], n_points)
    fig, ax = plt.subplots(figsize=(7.5, 4.8), constrained_layout=True)
    for kind, style in zip(WK_KINDS, ("-", "--", ":")):
        mag = np.abs(np.asarray(wk_response(kind, f)))
        ax.loglog(f, mag, ls=style, lw=1.5, label=labels.get(kind, kind))
    ax.set_xlabel("frequency f (Hz)")
    ax.set_ylabel("|Wk(j 2 pi f)| (-)")
    ax.set_title("ISO 2631-1 vertical weighting Wk")
    ax.set_xlim(*f_range)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=8)
    return _save(fig, path)
