"""The Wk weighting filters (the report's Fig. 18)."""

from __future__ import annotations

import numpy as np

from ._style import dress, save_figure, subplots

WK_PLOT_RANGE_HZ = (0.1, 400.0)
"""Frequency range (Hz) of the Wk figure: the ISO 2631-1 band range."""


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
    fig, ax = subplots(figsize=(7.5, 4.8))
    for kind, style in zip(WK_KINDS, ("-", "--", ":")):
        mag = np.abs(np.asarray(wk_response(kind, f)))
        ax.loglog(f, mag, ls=style, lw=1.5, label=labels.get(kind, kind))
    ax.set_xlim(*f_range)
    dress(ax, "frequency f (Hz)", "|Wk(j 2 pi f)| (-)", "ISO 2631-1 vertical weighting Wk")
    return save_figure(fig, path)
