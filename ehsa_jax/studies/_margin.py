"""The margin of one run: how close it came to breaking a constraint (dimensionless).

    m = max( max_corner xi_max,  a_wz(CoG) / awz_limit,
             max_corner stroke_max / compression limit,  max_corner -stroke_min / extension limit )

A constraint is broken iff m >= 1 (xi >= 1 is wheel lift-off; these are the checks of
``simulate``).
"""

from __future__ import annotations

import numpy as np

from .._constants import COMFORT_LIMIT_M_S2

MARGIN_TERMS = ("xi", "awz", "stroke_compression", "stroke_extension")
"""The constraint terms of the margin m, in this order."""


def margins(metrics: dict, vehicle, awz_limit: float = COMFORT_LIMIT_M_S2) -> np.ndarray:
    """The constraint terms of the margin (``MARGIN_TERMS``), shape batch + (4,).

    ``metrics`` are ``SimResult.metrics`` (per corner: (..., corners); ``awz_m_s2``: CoG
    first). m = max over the last axis; a constraint is broken iff m >= 1. NaN for failed runs.
    The terms are dimensionless: xi_max, a_wz(CoG) / ``awz_limit`` (m/s^2), and the largest
    compression / extension stroke (m) over the vehicle's stroke limits (m).
    """
    lim_c = float(np.asarray(vehicle.stroke_compression_limit))
    lim_e = float(np.asarray(vehicle.stroke_extension_limit))
    return np.stack(
        [
            np.max(metrics["xi_max"], axis=-1),
            metrics["awz_m_s2"][..., 0] / float(awz_limit),
            np.max(metrics["stroke_max_m"], axis=-1) / lim_c,
            np.max(-metrics["stroke_min_m"], axis=-1) / lim_e,
        ],
        axis=-1,
    )


def axle_means(x):
    """(..., 4) corners FL, FR, RL, RR -> front, rear means (..., ); quarter car (..., 1):
    both the one corner."""
    x = np.asarray(x, dtype=float)
    if x.shape[-1] == 4:
        return 0.5 * (x[..., 0] + x[..., 1]), 0.5 * (x[..., 2] + x[..., 3])
    return x[..., 0], x[..., 0]
