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
    from ..road import ISO_CLASSES, N0, classify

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
    """The report's Fig. 18: |Wk| of the three weighting filters (dimensionless), log-log,
    against frequency in Hz over ``f_range`` (Hz), ``n_points`` log-spaced points.

    Saves to ``path`` and returns it.
    """
    from ..comfort import WK_KINDS, wk_response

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


# --------------------------------------------------------------------------------------
# Figures of the studies (ehsa_jax.studies): the report's Table 10 and Figs. 20-22.

__all__ += ["plot_cutoff", "plot_break_probability", "plot_power_vs_roughness", "plot_power_vs_speed"]

_BAND_COLOURS = ("#d9f0d3", "#fff7bc", "#fee0b6", "#fcbba1", "#e7d4e8", "#d1e5f0", "#f0f0f0", "#e0e0e0")


def _shade_iso_bands(ax, lo: float, hi: float, axis: str = "x"):
    """Shade the ISO 8608 classes A-H that overlap [lo, hi] (Gd(n0), m^3) and label them."""
    from ..road import ISO_CLASSES

    for k, (letter, (lower, mid, upper)) in enumerate(ISO_CLASSES.items()):
        a, b = max(lower, lo), min(upper, hi)
        if not a < b:
            continue
        span = ax.axvspan if axis == "x" else ax.axhspan
        span(a, b, color=_BAND_COLOURS[k % len(_BAND_COLOURS)], alpha=0.6, lw=0, zorder=0)
        centre = math.sqrt(a * b)
        if axis == "x":
            ax.text(centre, 0.97, letter, transform=ax.get_xaxis_transform(), ha="center", va="top", fontsize=10,
                    color="0.35", zorder=1)
        else:
            ax.text(0.01, centre, letter, transform=ax.get_yaxis_transform(), ha="left", va="center", fontsize=10,
                    color="0.35", zorder=1)


def plot_cutoff(speeds_m_s, rows, path):
    """Cut-off roughness and damper power at the cut-off against speed (the report's Table 10).

    ``speeds_m_s`` in m/s (drawn in km/h); ``rows``: ``CutoffResult.summary()`` (Gd in m^3,
    power in W). Top: median cut-off Gd(n0) per speed with the 5-95 %
    range over seeds and the mean, ISO classes shaded, and the report's one-seed values (as
    printed, and x2 for its PSD convention). Bottom: mean power per front and rear damper at
    the cut-off (error bars: standard error) and the report's. Saves to ``path``, returns it.
    """
    u = np.asarray(speeds_m_s, dtype=float) * 3.6
    get = lambda k: np.array([np.nan if r.get(k) is None else r[k] for r in rows], dtype=float)  # noqa: E731
    p5, p50, p95, mean = get("gd_cutoff_p5_m3"), get("gd_cutoff_p50_m3"), get("gd_cutoff_p95_m3"), get("gd_cutoff_mean_m3")
    rep = [r.get("report") for r in rows]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8.0, 8.5), constrained_layout=True, sharex=True)
    ax1.set_yscale("log")
    finite = np.concatenate([x[np.isfinite(x) & (x > 0)] for x in (p5, p95)] + [np.array([r["gd_max_m3"] * 2 for r in rep if r])])
    lo, hi = (finite.min() / 2, finite.max() * 2) if finite.size else (1e-6, 1e-3)
    _shade_iso_bands(ax1, lo, hi, axis="y")
    ax1.fill_between(u, p5, p95, color="C0", alpha=0.25, label="5-95 % of seeds")
    ax1.plot(u, p50, "o-", color="C0", label="median over seeds")
    ax1.plot(u, mean, "s--", color="C0", ms=4, lw=0.8, label="mean")
    if any(rep):
        ur = np.array([x for x, r in zip(u, rep) if r])
        gr = np.array([r["gd_max_m3"] for r in rep if r])
        ax1.plot(ur, gr, "kx", ms=8, label="report Table 10 (one seed, its eq. 13 convention)")
        ax1.plot(ur, 2 * gr, "k+", ms=9, label="report x 2 (ISO 8608 convention)")
    ax1.set_ylim(lo, hi)
    ax1.set_ylabel("cut-off roughness Gd(n0) (m$^3$)")
    ax1.set_title("largest roughness with no constraint broken during the run")
    ax1.grid(True, which="both", alpha=0.25)
    ax1.legend(fontsize=8, loc="upper right")
    for name, colour in (("front", "C0"), ("rear", "C3")):
        ax2.errorbar(u, get(f"power_{name}_W"), yerr=get(f"power_{name}_sem_W"), fmt="o-", color=colour, capsize=3,
                     label=f"{name} damper (mean ± sem over seeds)")
        if any(rep):
            ax2.plot([x for x, r in zip(u, rep) if r], [r[f"power_{name}_W"] for r in rep if r], "x", color=colour, ms=8,
                     label=f"report, {name}")
    ax2.set_xlabel("speed u (km/h)")
    ax2.set_ylabel("mean damper power at the cut-off (W)")
    ax2.set_ylim(bottom=0)
    ax2.grid(True, alpha=0.25)
    ax2.legend(fontsize=8)
    return _save(fig, path)


def plot_break_probability(speeds_m_s, gd, p, lo, hi, path, *, markers: bool = False):
    """Probability that a constraint is broken within the run against Gd(n0), one curve per
    speed, with the Wilson 95 % band; ISO classes shaded. ``speeds_m_s`` in m/s (labelled in
    km/h), ``gd`` the roughness grid Gd(n0) in m^3; ``p``, ``lo``, ``hi``: probabilities (0-1),
    (n_speeds, len(gd)); ``markers``: points joined by lines (a measured grid) instead of
    steps (an empirical distribution). Saves to ``path`` and returns it."""
    u = np.asarray(speeds_m_s, dtype=float) * 3.6
    gd = np.asarray(gd, dtype=float)
    fig, ax = plt.subplots(figsize=(8.0, 5.0), constrained_layout=True)
    ax.set_xscale("log")
    _shade_iso_bands(ax, gd.min(), gd.max())
    for i, ui in enumerate(u):
        c = f"C{i % 10}"
        ax.fill_between(gd, lo[i], hi[i], color=c, alpha=0.15, lw=0, step=None if markers else "post")
        if markers:
            ax.plot(gd, p[i], "o-", color=c, ms=3, label=f"{ui:.4g} km/h")
        else:
            ax.step(gd, p[i], where="post", color=c, label=f"{ui:.4g} km/h")
    ax.set_xlim(gd.min(), gd.max())
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("roughness Gd(n0) (m$^3$, ISO 8608)")
    ax.set_ylabel("P(a constraint is broken within the run)")
    ax.set_title("break probability over road seeds (band: Wilson 95 %)")
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=8, ncol=2, loc="lower right")
    return _save(fig, path)


def plot_power_vs_roughness(speeds_m_s, gd, mean, sem, path, *, axle: str = "front", cutoff_gd=None):
    """The report's Fig. 20 (front) / 21 (rear): mean power per damper against Gd(n0), log-log,
    one curve per speed with standard-error bars, ISO 8608 classes shaded. ``speeds_m_s`` in
    m/s (labelled in km/h), ``gd`` in m^3; ``mean``, ``sem``: (n_speeds, len(gd)) W. ``cutoff_gd`` (optional, per speed, m^3): points above it are drawn
    faint (the report's curves end at the cut-off). Saves to ``path`` and returns it."""
    u = np.asarray(speeds_m_s, dtype=float) * 3.6
    gd = np.asarray(gd, dtype=float)
    mean, sem = np.asarray(mean, dtype=float), np.asarray(sem, dtype=float)
    fig, ax = plt.subplots(figsize=(8.0, 5.5), constrained_layout=True)
    ax.set_xscale("log")
    ax.set_yscale("log")
    _shade_iso_bands(ax, gd.min() / 1.2, gd.max() * 1.2)
    for i, ui in enumerate(u):
        c = f"C{i % 10}"
        keep = np.ones(gd.size, bool) if cutoff_gd is None else gd <= np.asarray(cutoff_gd, dtype=float)[i]
        ax.errorbar(gd[keep], mean[i, keep], yerr=sem[i, keep], fmt="o-", ms=3, capsize=2, color=c, label=f"{ui:.4g} km/h")
        if not keep.all():
            ax.plot(gd[~keep], mean[i, ~keep], "o:", ms=2, color=c, alpha=0.4)
    ax.set_xlim(gd.min() / 1.2, gd.max() * 1.2)
    ax.set_xlabel("roughness Gd(n0) (m$^3$, ISO 8608)")
    ax.set_ylabel(f"mean power per {axle} damper (W)")
    ax.set_title(f"power dissipated in each {axle} damper against roughness (mean ± sem over seeds)")
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=8, ncol=2, loc="upper left")
    return _save(fig, path)


def plot_power_vs_speed(speeds_m_s, gd, front, rear, fits, path):
    """The report's Fig. 22: mean power per damper against speed for each roughness, with the
    least-squares proportional fit P = k u. ``speeds_m_s`` in m/s (drawn in km/h), ``gd`` in
    m^3; ``front``, ``rear``: (mean, sem), each
    (n_speeds, len(gd)) W; ``fits``: (k_front, k_rear), each (len(gd),) W/(m/s). Saves to
    ``path`` and returns it."""
    from ..road import classify

    u = np.asarray(speeds_m_s, dtype=float)
    gd = np.asarray(gd, dtype=float)
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.8), constrained_layout=True, sharey=True)
    uu = np.linspace(0.0, u.max() * 1.05, 50)
    for ax, (mu, se), k, name in zip(axes, (front, rear), fits, ("front", "rear")):
        mu, se, k = np.asarray(mu, dtype=float), np.asarray(se, dtype=float), np.asarray(k, dtype=float)
        for j, g in enumerate(gd):
            c = f"C{j % 10}"
            ax.errorbar(u * 3.6, mu[:, j], yerr=se[:, j], fmt="o", ms=4, capsize=2, color=c,
                        label=f"Gd = {g:.3g} m$^3$ (class {classify(g)}): P = {k[j]:.3g} u")
            if np.isfinite(k[j]):
                ax.plot(uu * 3.6, k[j] * uu, "-", lw=1, color=c)
        ax.set_xlabel("speed u (km/h)")
        ax.set_title(f"each {name} damper")
        ax.set_xlim(0, u.max() * 3.6 * 1.05)
        ax.set_ylim(bottom=0)
        ax.grid(True, alpha=0.25)
        ax.legend(fontsize=7, loc="upper left")
    axes[0].set_ylabel("mean damper power (W)")
    fig.suptitle("power against speed at constant roughness, with the proportional fit P = k u (u in m/s)")
    return _save(fig, path)


def plot_log(analysis, path):
    """Logged-data figure (report Figs. 33-36) of a ``measured.Analysis``: damper velocity
    (m/s) and power (W) against time (s), and histograms of the damper velocity (m/s) and
    force (N) per corner. Saves to ``path`` and returns it."""
    t, s = analysis.t, analysis.series
    corners = list(analysis.summary["corners"])
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    for c in corners:
        axes[0, 0].plot(t, s[f"vd_{c}"], lw=0.6, label=c)
        axes[0, 1].plot(t, s[f"power_{c}"], lw=0.6, label=f"{c}: mean {analysis.summary['corners'][c]['power_mean_W']:.3g} W")
        axes[1, 0].hist(s[f"vd_{c}"], bins=60, histtype="step", label=c)
        axes[1, 1].hist(s[f"fd_{c}"], bins=60, histtype="step", label=c)
    axes[0, 0].set(xlabel="time (s)", ylabel="damper velocity (m/s)", title="Damper velocity")
    axes[0, 1].set(xlabel="time (s)", ylabel="damper power F v (W)", title="Instantaneous damper power")
    axes[1, 0].set(xlabel="damper velocity (m/s)", ylabel="samples", title="Velocity histogram")
    axes[1, 1].set(xlabel="damper force (N)", ylabel="samples", title="Force histogram")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        if corners:
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------------------
# Figures of the gradients and the EHSA design (ehsa_jax.gradients, ehsa_jax.design): the
# report's Figs. 23-27 (one-at-a-time sweeps) and the elasticities behind them.

__all__ += ["plot_sensitivity", "plot_one_at_a_time", "plot_design"]

_METRIC_LABELS = {
    "power_mean_W": "mean damper power",
    "power_rms_W": "RMS damper power",
    "power_electrical_W": "electrical power",
    "xi_rms": "RMS road holding xi",
    "xi_max": "max xi",
    "awz_m_s2": "a_wz (ISO 2631)",
    "damper_velocity_rms_m_s": "RMS damper velocity",
    "stroke_rms_m": "RMS stroke",
}
_METRIC_COLOURS = {"power_mean_W": "C0", "xi_rms": "C3", "awz_m_s2": "C2"}
_POINT_COLOURS = {"CoG": "0.45", "front": "C0", "rear": "C1", "Q": "C0"}


def plot_sensitivity(result, path):
    """Elasticities d ln(metric) / d ln(parameter) of a ``gradients.SensitivityResult`` as
    horizontal bars with standard-error whiskers: one panel per metric, one row per parameter,
    one bar per point (CoG / front / rear), dimensionless. Saves to ``path`` and returns it."""
    e, s = np.asarray(result.elasticity, dtype=float), np.asarray(result.elasticity_sem, dtype=float)
    params = list(result.parameters)
    metrics = list(dict.fromkeys(m for m, _ in result.outputs))
    n_p = len(params)
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.6 * len(metrics) + 1.6, 0.32 * n_p + 1.8),
                             sharey=True, constrained_layout=True, squeeze=False)
    y = np.arange(n_p)
    for ax, m in zip(axes[0], metrics):
        idx = [o for o, (mm, _) in enumerate(result.outputs) if mm == m]
        h = 0.8 / len(idx)
        for k, o in enumerate(idx):
            pt = result.outputs[o][1]
            ax.barh(y - 0.4 + h * (k + 0.5), e[o], height=h, xerr=s[o], color=_POINT_COLOURS.get(pt, f"C{k}"),
                    error_kw=dict(lw=0.8, capsize=1.5), label=pt)
        ax.axvline(0.0, color="k", lw=0.7)
        for v in (-1.0, 1.0):
            ax.axvline(v, color="0.6", lw=0.6, ls=":")
        ax.set_title(_METRIC_LABELS.get(m, m) + f"\n({m})", fontsize=9)
        ax.set_xlabel("d ln(metric) / d ln(parameter) (-)")
        ax.grid(axis="x", alpha=0.3)
        ax.legend(fontsize=7, loc="best", framealpha=0.9)
    axes[0, 0].set_yticks(y, params, fontsize=8)
    axes[0, 0].set_ylim(n_p - 0.5, -0.5)  # first parameter on top
    inp = result.inputs
    n_ok = int(np.sum(~np.asarray(result.failed)))
    fig.suptitle(f"elasticities by AD at {inp.get('speed_m_s', math.nan) * 3.6:.4g} km/h, Gd(n0) = "
                 f"{inp.get('gd_m3', math.nan):.3g} m$^3$ (class {inp.get('iso_class', '?')}); mean ± sem over "
                 f"{n_ok} seeds x {inp.get('duration_s', math.nan):g} s", fontsize=10)
    return _save(fig, path)


def plot_one_at_a_time(result, path, *, mark=None, title=None, report=None):
    """One-at-a-time sweep (the report's Figs. 23-27) of a ``gradients.OneAtATimeResult``:
    a panel per axle (front, rear; the quarter car: one) with metric / nominal against
    parameter / nominal for mean damper power, RMS xi and a_wz above that axle (mean ± sem
    over common road seeds; thin dotted: a_wz at the CoG) and, dashed, the AD tangents
    1 + E (f - 1) at 1. ``mark``: a factor (or (factor, label)) drawn as a vertical line, e.g.
    (0.67, "empty car"); ``report``: [(factor, metric, point, ratio), ...] drawn as crosses.
    Saves to ``path`` and returns it."""
    f = np.asarray(result.factors, dtype=float)
    r, s = np.asarray(result.ratio, dtype=float), np.asarray(result.ratio_sem, dtype=float)
    points = [p for p in ("front", "rear", "Q") if any(pt == p for _, pt in result.outputs)]
    fig, axes = plt.subplots(1, len(points), figsize=(5.6 * len(points), 4.6), sharey=True, constrained_layout=True,
                             squeeze=False)
    ff = np.linspace(f.min(), f.max(), 50)
    for ax, pt in zip(axes[0], points):
        for m in ("power_mean_W", "xi_rms", "awz_m_s2"):
            if (m, pt) not in result.outputs:
                continue
            o = result.outputs.index((m, pt))
            c = _METRIC_COLOURS.get(m, "C4")
            ax.errorbar(f, r[:, o], yerr=s[:, o], fmt="o-", ms=4, capsize=2, color=c, label=_METRIC_LABELS.get(m, m))
            if result.elasticity is not None:
                ax.plot(ff, 1.0 + float(result.elasticity[o]) * (ff - 1.0), "--", lw=1, color=c,
                        label=f"AD tangent, E = {float(result.elasticity[o]):+.3f}")
        if ("awz_m_s2", "CoG") in result.outputs:
            o = result.outputs.index(("awz_m_s2", "CoG"))
            ax.plot(f, r[:, o], ":", marker=".", lw=1, color="0.4", label="a_wz at the CoG")
        shown = [q for q in report or () if q[2] == pt]
        for k, (fac, m, p, val) in enumerate(shown):
            ax.plot([fac], [val], "kx", ms=8, mew=1.5, label="report (section 7.2)" if k == 0 else None)
            ax.annotate(f"{_METRIC_LABELS.get(m, m).split(' (')[0]} {val:g}", (fac, val), fontsize=7,
                        xytext=(6, 10 - 11 * k), textcoords="offset points", color=_METRIC_COLOURS.get(m, "k"))
        if mark is not None:
            fac, lab = mark if isinstance(mark, (tuple, list)) else (mark, f"{mark:g}")
            ax.axvline(fac, color="k", lw=0.8, ls="-.", label=f"{lab} ({fac:g})")
        ax.axhline(1.0, color="k", lw=0.5)
        ax.axvline(1.0, color="k", lw=0.5)
        ax.set_xlabel("parameter / nominal (-)")
        ax.set_title({"front": "front suspension", "rear": "rear suspension", "Q": "quarter car"}[pt])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0, 0].set_ylabel("metric / nominal (-)")
    inp = result.inputs
    n_ok = int(np.sum(~np.any(np.asarray(result.failed), axis=0)))
    head = title or f"one-at-a-time: {result.parameter}"
    fig.suptitle(f"{head}\n{inp.get('speed_m_s', math.nan) * 3.6:.4g} km/h, Gd(n0) = {inp.get('gd_m3', math.nan):.3g} m$^3$; "
                 f"mean ± sem over {n_ok} common road seeds", fontsize=10)
    return _save(fig, path)


def plot_design(result, path):
    """The EHSA design of a ``design.DesignResult``: against the external load resistance (ohm,
    log axis) of its scan, the total electrical power of the four generator dampers (W; dashed:
    mechanical power), a_wz (m/s^2) and RMS xi (-), with the constraint limits as horizontal
    lines and the optimum marked (star: its value ± sem). Saves to ``path`` and returns it."""
    sc, inp = result.scan, result.inputs
    rs = np.asarray(sc["external_resistance_ohm"], dtype=float)
    opt_r = [v for k, v in result.optimum.items() if k.startswith("external_resistance")]
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(7.5, 9.0), sharex=True, constrained_layout=True)
    a1.semilogx(rs, sc["power_electrical_W"], "o-", color="C0", label="electrical power (to the load)")
    a1.semilogx(rs, sc["power_mechanical_W"], "s--", ms=3, color="0.5", label="mechanical power (damper F v)")
    pe = result.power_electrical_W
    a1.set_ylabel("total power, 4 dampers (W)")
    a1.set_ylim(bottom=0)
    lims = {"awz_m_s2": inp.get("awz_limit_m_s2"), "xi_rms": inp.get("xi_rms_max")}
    for ax, m, unit in ((a2, "awz_m_s2", "a_wz (m/s$^2$)"), (a3, "xi_rms", "RMS xi (-)")):
        for k, pt in enumerate(("CoG", "front", "rear")):
            key = f"{m}[{pt}]"
            if key in sc:
                bound = key in result.constraints
                ax.semilogx(rs, sc[key], "o-" if bound else ".:", ms=4 if bound else 3, color=_POINT_COLOURS[pt],
                            lw=1.5 if bound else 0.8, label=f"{pt}" + (" (constrained)" if bound else ""))
            c = result.constraints.get(key)
            if c is not None and opt_r:
                ax.errorbar([opt_r[0]], [c["value"]], yerr=[c["sem"]], fmt="*", ms=11, color=_POINT_COLOURS[pt], mec="k")
        if lims[m] is not None:
            ax.axhline(lims[m], color="C3", lw=1.2, ls="--", label=f"limit {lims[m]:.3g}")
        ax.set_ylabel(unit)
        ax.set_ylim(bottom=0)
    for ax in (a1, a2, a3):
        for v in opt_r:
            ax.axvline(v, color="k", lw=0.8, ls="-.")
        ax.grid(True, which="both", alpha=0.25)
    if opt_r:
        a1.errorbar([opt_r[0]], [pe["mean"]], yerr=[pe["sem"]], fmt="*", ms=13, color="C3", mec="k",
                    label=f"optimum: {pe['mean']:.4g} W")
    a1.legend(fontsize=8)
    a2.legend(fontsize=8)
    a3.legend(fontsize=8)
    a3.set_xlabel("external load resistance R_e (ohm)")
    opt = ", ".join(f"{k} = {v:.4g}" for k, v in result.optimum.items())
    a1.set_title(f"EHSA design at {inp.get('speed_m_s', math.nan) * 3.6:.4g} km/h, Gd(n0) = {inp.get('gd_m3', math.nan):.3g} m$^3$ "
                 f"(class {inp.get('iso_class', '?')}), {inp.get('seeds', '?')} seeds x {inp.get('duration_s', math.nan):g} s\n"
                 f"optimum {opt}", fontsize=9)
    return _save(fig, path)
