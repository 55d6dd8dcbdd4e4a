"""Figures of the studies (``ehsa_jax.studies``): the report's Table 10 and Figs. 20-22."""

from __future__ import annotations

import math

import numpy as np

from ._style import dress, save_figure, subplots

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
    fig, (ax1, ax2) = subplots(2, 1, figsize=(8.0, 8.5), sharex=True)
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
    return save_figure(fig, path)


def plot_break_probability(speeds_m_s, gd, p, lo, hi, path, *, markers: bool = False):
    """Probability that a constraint is broken within the run against Gd(n0), one curve per
    speed, with the Wilson 95 % band; ISO classes shaded. ``speeds_m_s`` in m/s (labelled in
    km/h), ``gd`` the roughness grid Gd(n0) in m^3; ``p``, ``lo``, ``hi``: probabilities (0-1),
    (n_speeds, len(gd)); ``markers``: points joined by lines (a measured grid) instead of
    steps (an empirical distribution). Saves to ``path`` and returns it."""
    u = np.asarray(speeds_m_s, dtype=float) * 3.6
    gd = np.asarray(gd, dtype=float)
    fig, ax = subplots(figsize=(8.0, 5.0))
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
    dress(ax, "roughness Gd(n0) (m$^3$, ISO 8608)", "P(a constraint is broken within the run)",
          "break probability over road seeds (band: Wilson 95 %)", ncol=2, loc="lower right")
    return save_figure(fig, path)


def plot_power_vs_roughness(speeds_m_s, gd, mean, sem, path, *, axle: str = "front", cutoff_gd=None):
    """The report's Fig. 20 (front) / 21 (rear): mean power per damper against Gd(n0), log-log,
    one curve per speed with standard-error bars, ISO 8608 classes shaded. ``speeds_m_s`` in
    m/s (labelled in km/h), ``gd`` in m^3; ``mean``, ``sem``: (n_speeds, len(gd)) W. ``cutoff_gd`` (optional, per speed, m^3): points above it are drawn
    faint (the report's curves end at the cut-off). Saves to ``path`` and returns it."""
    u = np.asarray(speeds_m_s, dtype=float) * 3.6
    gd = np.asarray(gd, dtype=float)
    mean, sem = np.asarray(mean, dtype=float), np.asarray(sem, dtype=float)
    fig, ax = subplots(figsize=(8.0, 5.5))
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
    dress(ax, "roughness Gd(n0) (m$^3$, ISO 8608)", f"mean power per {axle} damper (W)",
          f"power dissipated in each {axle} damper against roughness (mean ± sem over seeds)", ncol=2, loc="upper left")
    return save_figure(fig, path)


def plot_power_vs_speed(speeds_m_s, gd, front, rear, fits, path):
    """The report's Fig. 22: mean power per damper against speed for each roughness, with the
    least-squares proportional fit P = k u. ``speeds_m_s`` in m/s (drawn in km/h), ``gd`` in
    m^3; ``front``, ``rear``: (mean, sem), each
    (n_speeds, len(gd)) W; ``fits``: (k_front, k_rear), each (len(gd),) W/(m/s). Saves to
    ``path`` and returns it."""
    from ..road import classify

    u = np.asarray(speeds_m_s, dtype=float)
    gd = np.asarray(gd, dtype=float)
    fig, axes = subplots(1, 2, figsize=(11.0, 4.8), sharey=True)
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
    return save_figure(fig, path)
