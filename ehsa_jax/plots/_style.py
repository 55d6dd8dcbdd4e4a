"""The one figure style: matplotlib with the non-interactive Agg backend (no display needed),
one figure saver (one dpi) and the axes dressing every figure shares."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

DPI = 120
"""Resolution of every saved figure, dots per inch."""

POINT_COLOURS = {"CoG": "0.45", "front": "C0", "rear": "C1", "Q": "C0"}
"""Colour of each metric point (CoG, axles, the quarter car)."""


def subplots(*args, **kw):
    """``plt.subplots`` with constrained layout: ``(figure, axes)``."""
    return plt.subplots(*args, constrained_layout=True, **kw)


def dress(ax, xlabel=None, ylabel=None, title=None, *, grid: float | None = 0.25, which: str = "both",
          axis: str = "both", legend: float | None = 8, **legend_kw):
    """Axis labels, title, a light grid (alpha ``grid``; None: none) and a legend (font size
    ``legend``; None: none) on ``ax``; returns ``ax``."""
    if xlabel is not None:
        ax.set_xlabel(xlabel)
    if ylabel is not None:
        ax.set_ylabel(ylabel)
    if title is not None:
        ax.set_title(title)
    if grid is not None:
        ax.grid(True, which=which, axis=axis, alpha=grid)
    if legend is not None:
        ax.legend(fontsize=legend, **legend_kw)
    return ax


def save_figure(fig, path) -> str:
    """Save ``fig`` to ``path`` (format from the suffix, normally PNG) at ``DPI``, close it and
    return the path."""
    path = os.fspath(path)
    try:
        fig.savefig(path, dpi=DPI)
    finally:
        plt.close(fig)
    return path
