"""Numbers for people: ``mean ± sem`` printouts."""

from __future__ import annotations

import math


def format_pm(mean, sem) -> str:
    """``mean ± sem`` with the sem to two significant digits and the mean to the same place."""
    if mean is None or not math.isfinite(mean):
        return "n/a"
    if sem is None or not math.isfinite(sem) or sem <= 0:
        return f"{mean:.4g}"
    scale = max(abs(mean), sem)
    if scale >= 1e5 or scale < 1e-3:  # shared exponent keeps the columns short
        e = int(math.floor(math.log10(scale)))
        m, s = mean / 10.0**e, sem / 10.0**e
        d = max(0, 1 - int(math.floor(math.log10(s))))
        return f"({m:.{d}f} ± {s:.{d}f})e{e:+03d}"
    d = max(0, 1 - int(math.floor(math.log10(sem))))
    return f"{mean:.{d}f} ± {sem:.{d}f}"
