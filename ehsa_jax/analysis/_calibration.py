"""The roughness calibration of the report's section 8.3: the Gd at which a seed-averaged
simulated metric equals a measured value (Newton on ln Gd with the exact AD slope)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from .._constants import CALIBRATION_TARGETS, MAX_ITERATIONS
from .._control_variate import AbstractControlVariate, as_control_variate
from .._io import JsonRecord
from .._stats import mean_sem
from .._validate import InputError, check_choice, check_int, check_positive, check_range, check_roughness
from ..dampers import GeneratorDamper
from ..road import classify
from ..solve import RunSpec
from ..vehicle import FullCar, QuarterCar
from ._cv_gradients import evaluate_with_control_variate
from ._parameters import DEFAULT_METRICS, METRICS, metric_points, output_points
from ._problem import analysis_spec, check_point, elasticity, evaluate


@dataclasses.dataclass
class CalibrationResult(JsonRecord):
    """Roughness at which a seed-averaged simulated metric equals a measured value.

    ``gd_m3`` with its Monte-Carlo standard error ``gd_sem_m3`` (the metric's sem carried
    through the slope d ln(metric)/d ln(Gd) = ``elasticity``), the ISO class, the simulated
    value there, the outputs at the solution (``predicted``: mean and sem of mean damper power,
    xi and a_wz per point) and the Newton iterates ``history`` [(Gd, value), ...].
    """

    gd_m3: float
    gd_sem_m3: float
    iso_class: str
    metric: str
    point: str
    target: float
    simulated: float
    simulated_sem: float
    elasticity: float
    iterations: int
    history: list
    predicted: dict
    inputs: dict


def _harvests(vehicle) -> bool:
    """Whether any damper delivers electrical power (a generator damper)."""
    dampers = [getattr(vehicle, n, None) for n in ("damper_front", "damper_rear", "damper")]
    return any(isinstance(d, GeneratorDamper) for d in dampers)


def calibrate(
    vehicle: FullCar | QuarterCar,
    speed: float,
    target: float,
    *,
    metric: str = "damper_velocity_rms_m_s",
    point: str = "front",
    gd0: float = 16e-6,
    seeds: int | Sequence[int] = 32,
    seed: int = 0,
    duration: float | None = None,
    tol: float = 1e-4,
    max_iter: int = 12,
    spec: RunSpec | None = None,
    control_variate: bool | AbstractControlVariate | None = None,
    **kw,
) -> CalibrationResult:
    """Find Gd (m^3) such that the seed mean of ``metric`` at ``point`` equals ``target`` (in
    the metric's unit) at ``speed`` (m/s): Newton's method on ln Gd with the exact AD slope
    d ln(metric)/d ln(Gd) of the seed-averaged metric (forward mode, one tangent), on common
    road seeds so the root is that of a smooth deterministic function. Stops when the relative
    mismatch is below ``tol``. ``metric`` one of ``CALIBRATION_TARGETS`` (positive and growing
    with Gd; ``power_electrical_W`` with generator dampers only). The report's section 8.3: RMS front damper velocity 0.0301 m/s
    at 55.44 km/h. ``spec`` (a ``solve.RunSpec``) and/or its fields as keywords (``duration``
    default 50 s). ``control_variate``: None / False (default) plain; True (``EquivalentLinear()``)
    or a strategy: every iterate's seed mean and slope are control-variate estimates with the
    linear companion on the same seeds (``analysis._cv_gradients``; its c_eq from a pilot at
    ``gd0``, then fixed), so ``gd_sem_m3`` is smaller at equal seeds; an RMS metric at an axle
    is then the RMS over the seeds and the axle's two corners.
    """
    check_point("calibrate", vehicle, speed, None, seeds, seed)
    run = analysis_spec(spec, duration, 50.0, **kw)
    check_choice("metric", metric, METRICS)
    if metric not in CALIBRATION_TARGETS:
        raise InputError(f"metric {metric!r} cannot be calibrated: it is not a positive quantity growing with the "
                         f"roughness (stroke_min_m is negative); use one of {', '.join(CALIBRATION_TARGETS)}")
    if metric == "power_electrical_W" and not _harvests(vehicle):
        raise InputError("metric 'power_electrical_W' cannot be calibrated with passive dampers (it is 0 for every "
                         "roughness): use generator dampers (damper 'ehsa') or another metric")
    check_choice("point", point, metric_points(vehicle, metric))
    check_positive("target", target)
    check_roughness(gd0)
    check_range("tol", tol, 1e-12, 0.5)
    max_iter = check_int("max_iter", max_iter, hi=MAX_ITERATIONS)
    outputs = (metric, point)
    others = tuple(o for o in output_points(vehicle, DEFAULT_METRICS + ("power_rms_W",)) if o != outputs)
    outs = (outputs,) + others
    log_gd, history = math.log(gd0), []
    strategy, coeff = as_control_variate(control_variate), None
    for it in range(1, max_iter + 1):
        gd = math.exp(log_gd)
        if strategy is None:
            ids, y, jac, failed = evaluate(vehicle, speed, gd, ("gd",), outs, "forward", seeds=seeds, seed=seed, spec=run)
            m, m_sem = mean_sem(y[0], failed)
            e = float(elasticity(jac[0, 0], y[0], failed)[0])
        else:
            ids, y, jac, failed, cv = evaluate_with_control_variate(strategy, vehicle, speed, gd, ("gd",), outs, "forward",
                                                                    seeds=seeds, seed=seed, spec=run, coefficients=coeff)
            coeff = cv.coefficients
            m, m_sem, e = float(cv.value[0]), float(cv.value_sem[0]), float(cv.elasticity[0, 0])
        history.append((gd, float(m)))
        if not (np.isfinite(m) and np.isfinite(e) and e > 0):
            raise InputError(f"calibration failed: {metric} at {point} does not grow with Gd (value {m}, slope {e})")
        if abs(m / target - 1.0) < tol:
            break
        log_gd += float(np.clip(math.log(target / m) / e, -3.0, 3.0))  # Newton step, at most x20
    else:
        raise InputError(f"calibration did not converge in max_iter = {max_iter} iterations; last {history[-1]}")
    mu, se = mean_sem(y, failed) if strategy is None else (cv.value, cv.value_sem)
    predicted = {f"{mm}[{pp}]": {"mean": float(a), "sem": float(b)} for (mm, pp), a, b in zip(outs, mu, se)}
    inputs = dict(speed_m_s=float(speed), seeds=int(ids.size), seed=int(ids[0]), duration_s=run.duration,
                  control_variate=None if strategy is None else {
                      "companion": cv.companion, "coefficients": coeff,
                      "plain_gd_sem_m3": gd * float(cv.plain_value_sem[0]) / float(cv.plain_value[0]) / e},
                  **{k: v for k, v in kw.items() if isinstance(v, (int, float, str, bool))})
    return CalibrationResult(gd_m3=gd, gd_sem_m3=gd * float(m_sem) / float(m) / e, iso_class=classify(gd),
                             metric=metric, point=point, target=float(target), simulated=float(m),
                             simulated_sem=float(m_sem), elasticity=e, iterations=it, history=history,
                             predicted=predicted, inputs=inputs)
