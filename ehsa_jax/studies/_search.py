"""The per-seed root search on x = ln Gd (Gd(n0) in m^3) for the cut-off roughness.

y = ln m (the margin, see ``_margin``) against x; a constraint is broken iff y >= 0. A
safeguarded secant/Newton iteration per (speed, seed) column, a pure function of that
column's history (see ``cutoff_study`` for the steps, the bracket and the closing rule).
"""

from __future__ import annotations

import math

START_GD_M3 = 64e-6
START_SPEED_M_S = 60.0 / 3.6
"""Default first point of the search: Gd0(u) = START_GD_M3 * START_SPEED_M_S / u (m^3, m/s)."""

GD_MIN_M3 = 1e-9
GD_MAX_M3 = 0.5
"""Search range of Gd(n0), m^3 (a seed broken at GD_MIN or unbroken at GD_MAX stops there)."""

SLOPE0 = 0.5
"""First slope of ln m against ln Gd (exact for a linear vehicle)."""
SLOPE_RANGE = (0.05, 5.0)
"""Secant slopes are clipped to this range."""
MAX_STEP = math.log(32.0)
"""Largest step in ln Gd (32x) while the root is not bracketed."""
CLOSE = 0.9
"""Closing steps are placed CLOSE * ln(1 + tol) from a bracket end."""

STATUS = ("converged", "no_break", "broken_at_min", "max_iter")
"""How a column's search ended (``CutoffResult.status`` indexes this; -1: not run)."""


def bracket(xs, ys):
    """(lo, hi) indices into the history: hi = smallest broken x, lo = largest safe x below it."""
    lo = hi = None
    for k, y in enumerate(ys):
        if not y < 0.0 and (hi is None or xs[k] < xs[hi]):  # broken (y >= 0, or NaN/inf: failed)
            hi = k
    for k, y in enumerate(ys):
        if y < 0.0 and (hi is None or xs[k] < xs[hi]) and (lo is None or xs[k] > xs[lo]):
            lo = k
    return lo, hi


def next_log_gd(xs, ys, *, tol: float, x_start: float, slope0: float = SLOPE0,
                x_min: float = math.log(GD_MIN_M3), x_max: float = math.log(GD_MAX_M3), max_iter: int = 30):
    """The next log Gd to simulate for one column, or ``(None, status)`` when it is done.

    ``xs``, ``ys``: the column's history of x = log Gd (natural log, Gd in m^3) and y = log m
    (y >= 0, inf or NaN: broken); ``tol``: relative bracket width in Gd; ``x_start``,
    ``x_min``, ``x_max``: log Gd (m^3) of the first point and the search bounds. Returns ``(x, None)`` or ``(None, status)`` with status one of ``STATUS``. A pure
    function of the history: the search of a seed does not depend on any other seed.
    """
    n = len(xs)
    if n == 0:
        return float(min(max(x_start, x_min), x_max)), None
    L = math.log1p(tol)
    lo, hi = bracket(xs, ys)
    if lo is not None and hi is not None and xs[hi] - xs[lo] <= L:
        return None, "converged"
    if lo is None and xs[hi] <= x_min + 1e-12:
        return None, "broken_at_min"
    if hi is None and xs[lo] >= x_max - 1e-12:
        return None, "no_break"
    if n >= max_iter:
        return None, "max_iter"

    # local slope of log m against log Gd: the two finite points nearest to m = 1
    fin = sorted((k for k in range(n) if math.isfinite(ys[k])), key=lambda k: abs(ys[k]))
    s = slope0
    if len(fin) >= 2:
        k1 = fin[0]
        k2 = next((k for k in fin[1:] if abs(xs[k] - xs[k1]) > 1e-12), None)
        if k2 is not None:
            s = (ys[k1] - ys[k2]) / (xs[k1] - xs[k2])
            s = min(max(s, SLOPE_RANGE[0]), SLOPE_RANGE[1]) if math.isfinite(s) else slope0
    ends = [k for k in (lo, hi) if k is not None and math.isfinite(ys[k])]
    base = min(ends, key=lambda k: abs(ys[k])) if ends else (fin[0] if fin else None)
    if base is None:  # nothing finite yet (every run failed): halve Gd
        return max(min(xs) - math.log(2.0), x_min), None
    x_star = xs[base] - ys[base] / s

    d = CLOSE * L
    if lo is not None and hi is not None:
        x_lo, x_hi = xs[lo], xs[hi]
        width = x_hi - x_lo
        if width <= 2.0 * d:  # the midpoint closes the bracket whatever it gives
            return 0.5 * (x_lo + x_hi), None
        stalled = False
        if n >= 3:  # Brent-style guard: the bracket must halve every two evaluations
            l2, h2 = bracket(xs[:-2], ys[:-2])
            if l2 is not None and h2 is not None and width > 0.5 * (xs[h2] - xs[l2]):
                stalled = True
        if stalled or not (x_lo - d < x_star < x_hi + d):  # the local model is off: bisect
            x_star = 0.5 * (x_lo + x_hi)
        x_star = min(max(x_star, x_lo), x_hi)
        if x_hi - x_star < d:
            return x_hi - d, None
        if x_star - x_lo < d:
            return x_lo + d, None
        return x_star, None
    if lo is not None:  # every point so far is safe: go up
        x_lo = xs[lo]
        x_star = min(max(x_star, x_lo + d), x_lo + MAX_STEP, x_max)
        return x_star, None
    x_hi = xs[hi]  # every point so far is broken: go down
    x_star = max(min(x_star, x_hi - d), x_hi - MAX_STEP, x_min)
    return x_star, None


def root_estimate(x_lo, y_lo, x_hi, y_hi):
    """log Gd where the log-log interpolation between the bracket ends crosses m = 1."""
    if not (math.isfinite(x_lo) and math.isfinite(x_hi)):
        return x_lo if math.isfinite(x_lo) else x_hi
    if not (math.isfinite(y_lo) and math.isfinite(y_hi)) or y_hi <= y_lo:
        return 0.5 * (x_lo + x_hi)
    return x_lo - y_lo * (x_hi - x_lo) / (y_hi - y_lo)
