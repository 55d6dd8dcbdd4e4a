"""The road figure: profile and spatial PSD against ISO 8608 (the report's Figs. 14 and 19)."""

from __future__ import annotations

import numpy as np

from ._psd import road_psd
from ._style import dress, save_figure, subplots

PROFILE_PLOT_MAX_M = 200.0
"""The profile panel shows at most this much road (m)."""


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

    fig, (ax1, ax2) = subplots(2, 1, figsize=(8.0, 8.5))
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
    dress(ax2, "spatial frequency n (cycles/m)", "displacement PSD Gd(n) (m$^3$)",
          "spatial PSD with ISO 8608 classes A-H (dashed: class boundaries)", grid=0.2, loc="lower left")
    return save_figure(fig, path)
