"""Figures of the sensitivities: elasticities by AD and the one-at-a-time sweeps (the report's Figs. 23-27)."""

from __future__ import annotations

import math

import numpy as np

from .._metrics import LABELS
from ._style import POINT_COLOURS, save_figure, subplots

_METRIC_COLOURS = {"power_mean_W": "C0", "xi_rms": "C3", "awz_m_s2": "C2"}


def plot_sensitivity(result, path):
    """Elasticities d ln(metric) / d ln(parameter) of a ``gradients.SensitivityResult`` as
    horizontal bars with standard-error whiskers: one panel per metric, one row per parameter,
    one bar per point (CoG / front / rear), dimensionless. Saves to ``path`` and returns it."""
    e, s = np.asarray(result.elasticity, dtype=float), np.asarray(result.elasticity_sem, dtype=float)
    params = list(result.parameters)
    metrics = list(dict.fromkeys(m for m, _ in result.outputs))
    n_p = len(params)
    fig, axes = subplots(1, len(metrics), figsize=(3.6 * len(metrics) + 1.6, 0.32 * n_p + 1.8), sharey=True, squeeze=False)
    y = np.arange(n_p)
    for ax, m in zip(axes[0], metrics):
        idx = [o for o, (mm, _) in enumerate(result.outputs) if mm == m]
        h = 0.8 / len(idx)
        for k, o in enumerate(idx):
            pt = result.outputs[o][1]
            ax.barh(y - 0.4 + h * (k + 0.5), e[o], height=h, xerr=s[o], color=POINT_COLOURS.get(pt, f"C{k}"),
                    error_kw=dict(lw=0.8, capsize=1.5), label=pt)
        ax.axvline(0.0, color="k", lw=0.7)
        for v in (-1.0, 1.0):
            ax.axvline(v, color="0.6", lw=0.6, ls=":")
        ax.set_title(LABELS.get(m, m) + f"\n({m})", fontsize=9)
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
    return save_figure(fig, path)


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
    fig, axes = subplots(1, len(points), figsize=(5.6 * len(points), 4.6), sharey=True,
                             squeeze=False)
    ff = np.linspace(f.min(), f.max(), 50)
    for ax, pt in zip(axes[0], points):
        for m in ("power_mean_W", "xi_rms", "awz_m_s2"):
            if (m, pt) not in result.outputs:
                continue
            o = result.outputs.index((m, pt))
            c = _METRIC_COLOURS.get(m, "C4")
            ax.errorbar(f, r[:, o], yerr=s[:, o], fmt="o-", ms=4, capsize=2, color=c, label=LABELS.get(m, m))
            if result.elasticity is not None:
                ax.plot(ff, 1.0 + float(result.elasticity[o]) * (ff - 1.0), "--", lw=1, color=c,
                        label=f"AD tangent, E = {float(result.elasticity[o]):+.3f}")
        if ("awz_m_s2", "CoG") in result.outputs:
            o = result.outputs.index(("awz_m_s2", "CoG"))
            ax.plot(f, r[:, o], ":", marker=".", lw=1, color="0.4", label="a_wz at the CoG")
        shown = [q for q in report or () if q[2] == pt]
        for k, (fac, m, p, val) in enumerate(shown):
            ax.plot([fac], [val], "kx", ms=8, mew=1.5, label="report (section 7.2)" if k == 0 else None)
            ax.annotate(f"{LABELS.get(m, m).split(' (')[0]} {val:g}", (fac, val), fontsize=7,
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
    return save_figure(fig, path)
