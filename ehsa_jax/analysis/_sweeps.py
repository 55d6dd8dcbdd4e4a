"""The report's one-at-a-time sweeps (section 7.2, Figs. 23-27): one parameter scaled by a
list of factors on common road seeds, with the AD tangent at the nominal point."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from .._simulate import simulate
from .._stats import ratio_mean_sem
from .._constants import MAX_SCAN_POINTS
from .._validate import InputError, check_choice, check_finite
from ..solve import RunSpec
from ..vehicle import FullCar, QuarterCar
from ._parameters import DEFAULT_METRICS, output_points, parameter_names, reduce_outputs, with_factor
from ._problem import analysis_spec, check_point, elasticity
from ._sensitivity import sensitivity


@dataclasses.dataclass
class OneAtATimeResult:
    """One parameter scaled by ``factors`` with everything else nominal, on common road seeds.

    ``ratio[f, o]`` = mean over seeds of output o at factor f / its mean at factor 1, with its
    paired (common-seed) standard error ``ratio_sem``; ``values`` (F, O, N) per seed.
    ``elasticity`` / ``elasticity_sem`` (O,) are the AD elasticities at factor 1 on the same
    seeds: the tangent of the ratio curve there is 1 + E (factor - 1).
    """

    parameter: str
    factors: np.ndarray
    outputs: tuple[tuple[str, str], ...]
    values: np.ndarray
    failed: np.ndarray
    elasticity: np.ndarray | None
    elasticity_sem: np.ndarray | None
    inputs: dict

    @property
    def ratio(self) -> np.ndarray:
        return self._ratio()[0]

    @property
    def ratio_sem(self) -> np.ndarray:
        return self._ratio()[1]

    def _ratio(self):
        i0 = int(np.argmin(np.abs(self.factors - 1.0)))
        failed = np.any(self.failed, axis=0)
        r, s = ratio_mean_sem(np.moveaxis(self.values, 0, 1), self.values[i0][:, None, :], failed)
        return r.T, s.T

    def at(self, factor: float, metric: str, point: str) -> tuple[float, float]:
        """(ratio, sem) at a swept factor."""
        i = np.flatnonzero(np.isclose(self.factors, factor))
        if i.size == 0:
            raise InputError(f"factor {factor} was not swept; have {self.factors.tolist()}")
        o = self.outputs.index((metric, point))
        return float(self.ratio[i[0], o]), float(self.ratio_sem[i[0], o])

    def to_json(self) -> dict:
        r, s = self.ratio, self.ratio_sem
        doc = {"inputs": self.inputs, "parameter": self.parameter, "factors": self.factors.tolist(),
               "ratio": {f"{m}[{p}]": {"mean": r[:, o].tolist(), "sem": s[:, o].tolist()}
                         for o, (m, p) in enumerate(self.outputs)}}
        if self.elasticity is not None:
            doc["elasticity_at_nominal"] = {f"{m}[{p}]": {"value": float(self.elasticity[o]), "sem": float(self.elasticity_sem[o])}
                                            for o, (m, p) in enumerate(self.outputs)}
        return doc


def one_at_a_time(
    vehicle: FullCar | QuarterCar,
    parameter: str,
    speed: float,
    gd: float,
    *,
    factors: Sequence[float] = (0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6),
    metrics: Sequence[str] = DEFAULT_METRICS,
    seeds: int = 32,
    seed: int = 0,
    duration: float | None = None,
    gradient: bool = True,
    spec: RunSpec | None = None,
    **kw,
) -> OneAtATimeResult:
    """Scale one parameter (a name of ``parameter_names(vehicle)``) by each factor, all the
    factors and seeds in one vectorised ``simulate`` call on common seeds; with ``gradient``
    also its AD elasticities at the nominal point on the same seeds (the tangent lines).

    ``speed`` m/s, ``gd`` m^3; ``spec`` (a ``solve.RunSpec``) and/or its fields as keywords
    (``duration`` default 50 s), as ``simulate`` takes them.
    """
    check_point("one_at_a_time", vehicle, speed, gd, seeds, seed)
    run = analysis_spec(spec, duration, 50.0, **kw)
    check_choice("parameter", parameter, parameter_names(vehicle, run.envelope))
    f = np.asarray(check_finite("factors", factors), dtype=float)
    if f.ndim != 1 or f.size < 2 or np.any(f <= 0) or not np.any(np.isclose(f, 1.0)):
        raise InputError(f"factors must be positive, at least 2, and include 1.0; got {list(np.atleast_1d(f))}"[:300])
    if f.size > MAX_SCAN_POINTS:
        raise InputError(f"factors must be at most {MAX_SCAN_POINTS} points; got {f.size}")
    outputs = output_points(vehicle, metrics)
    sp, g = np.full(f.size, float(speed)), np.full(f.size, float(gd))
    if parameter == "speed":
        sp, cars = sp * f, vehicle
    elif parameter == "gd":
        g, cars = g * f, vehicle
    else:
        cars = [with_factor(vehicle, parameter, x) for x in f]
    res = simulate(cars, sp, g, seeds=seeds, seed=seed, spec=run, control_variate=False)
    full = isinstance(vehicle, FullCar)
    cols = {k: np.moveaxis(v, -1, 0).reshape(v.shape[-1], -1) for k, v in res.metrics.items()}  # (points, F*N)
    vals = np.asarray(reduce_outputs(cols, outputs, full)).reshape(len(outputs), f.size, -1)
    e = es = None
    if gradient:
        sens = sensitivity(vehicle, speed, gd, parameters=(parameter,), metrics=metrics, seeds=res.seeds,
                           mode="forward", spec=run)
        # the same seeds as the ratios: those that finished at every factor
        e, es = elasticity(sens.derivatives[:, 0, :], sens.values, sens.failed | np.any(res.failed, axis=0))
    inputs = dict(res.inputs, speed_m_s=float(speed), gd_m3=float(gd))
    return OneAtATimeResult(parameter=parameter, factors=f, outputs=outputs, values=np.moveaxis(vals, 1, 0),
                       failed=res.failed, elasticity=e, elasticity_sem=es, inputs=inputs)
