"""Parameter paths of a vehicle (the leaves that sensitivities and sweeps scale) and the points
a metric is reported at (axle means, the CoG)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .._metrics import BY_NAME, PER_CORNER
from .._validate import InputError, check_choice
from ..vehicle import FullCar, QuarterCar

ROAD_PARAMETERS = ("speed", "gd")
"""Road inputs that can be differentiated like vehicle parameters (m/s, m^3)."""

DEFAULT_METRICS = ("power_mean_W", "xi_rms", "awz_m_s2")
METRICS = PER_CORNER + ("awz_m_s2",)
# leaves that do not move the stationary statistics (limits are only checked) or are the
# abscissae of a damper table (its force scale is the "damping" parameter)
NOT_PARAMETERS = ("stroke_compression_limit", "stroke_extension_limit", "contact_length", "velocity")


def leaf_names(vehicle) -> list[str]:
    """Dotted path of every leaf of a vehicle, in ``jax.tree.leaves`` order."""
    paths = jax.tree_util.tree_flatten_with_path(vehicle)[0]
    return [".".join(str(getattr(k, "name", k)) for k in path) for path, _ in paths]


def parameter_names(vehicle: FullCar | QuarterCar, envelope: bool = False) -> tuple[str, ...]:
    """Names of every parameter the sensitivity covers: the vehicle's physical leaves
    (``damper_front.force_values`` scales a whole damper table) then ``speed`` and ``gd``.

    Stroke limits are left out (they are checked, not felt) and so is ``contact_length`` unless
    ``envelope`` (it only acts through the enveloping filter).
    """
    skip = set(NOT_PARAMETERS) - ({"contact_length"} if envelope else set())
    names = [n for n in leaf_names(vehicle) if n.split(".")[-1] not in skip]
    return tuple(names) + ROAD_PARAMETERS


def metric_points(vehicle: FullCar | QuarterCar, metric: str) -> tuple[str, ...]:
    """The points a metric is reported at: ("front", "rear") or ("CoG", "front", "rear") for
    ``awz_m_s2`` on a full car; ("Q",) for a quarter car."""
    if isinstance(vehicle, QuarterCar):
        return ("Q",)
    return ("CoG", "front", "rear") if metric == "awz_m_s2" else ("front", "rear")


def output_points(vehicle, metrics) -> tuple[tuple[str, str], ...]:
    """(metric, point) outputs of ``metrics`` (names of ``METRICS``, or one name) on ``vehicle``."""
    if isinstance(metrics, str):
        metrics = (metrics,)
    try:
        metrics = tuple(metrics)
    except TypeError:
        raise InputError(f"metrics must be metric names, some of {', '.join(METRICS)}; got {metrics!r}") from None
    if not metrics:
        raise InputError(f"metrics must name at least one of {', '.join(METRICS)}")
    for m in metrics:
        check_choice("metric", m, METRICS)
    return tuple((m, p) for m in metrics for p in metric_points(vehicle, m))


def reduce_outputs(m: dict, outputs: tuple[tuple[str, str], ...], full: bool, quadratic: bool = False):
    """Per-column metrics (points, n) -> (O, n) at the requested (metric, point) outputs.

    An axle point is the mean over its two corners; with ``quadratic`` an RMS metric's axle
    point is their quadratic mean sqrt((r_1^2 + r_2^2) / 2) instead (the RMS over the axle's
    corners: its square is a mean of mean squares, what a control variate works on)."""
    rows = []
    for name, point in outputs:
        x = m[name]
        if not full:
            rows.append(x[0])
            continue
        off = 1 if name == "awz_m_s2" else 0
        if point == "CoG":
            rows.append(x[0])
            continue
        a, b = (x[off], x[off + 1]) if point == "front" else (x[off + 2], x[off + 3])
        rows.append(jnp.sqrt(0.5 * (a * a + b * b)) if quadratic and BY_NAME[name].kind == "rms" else 0.5 * (a + b))
    return jnp.stack(rows)


def with_factor(vehicle, parameter: str, factor: float):
    """The vehicle with leaf ``parameter`` (a dotted name of ``leaf_names``) times ``factor``."""
    names = leaf_names(vehicle)
    flat, treedef = jax.tree.flatten(vehicle)
    j = names.index(parameter)
    flat[j] = jnp.asarray(flat[j]) * factor
    return jax.tree.unflatten(treedef, flat)
