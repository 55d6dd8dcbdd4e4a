"""Sensitivities by automatic differentiation through the Monte-Carlo simulator.

Every quantity is differentiated *per road seed*: the parameters are given one copy per column
(seed), so one reverse pass (or one forward pass per parameter) yields d metric_s / d ln p for
every seed s at once, from which the seed-averaged elasticity and its standard error follow:

    E = d ln M / d ln p,  M = mean_s m_s,  E = mean_s(dm_s/d ln p) / M,

with the standard error of this ratio estimator from the per-seed terms
z_s = (dm_s/d ln p - E m_s) / M (delta method). All seeds share their roads across parameter
values (common random numbers), so finite differences of the same simulator agree with these
derivatives to integration accuracy, not to Monte-Carlo accuracy.

Metrics are reduced to axle points: ``front`` / ``rear`` are the means over the two corners of
an axle (the car is left-right symmetric in distribution), ``CoG`` is the a_wz at the centre of
gravity; a quarter car has the single point ``Q``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import jax
import numpy as np

from .._control_variate import AbstractControlVariate, as_control_variate
from .._stats import mean_sem
from .._validate import InputError, check_choice
from ..road import classify
from ..solve import RunSpec
from ..vehicle import FullCar, QuarterCar
from ._cv_gradients import GradientControlVariate, evaluate_with_control_variate
from ._parameters import DEFAULT_METRICS, leaf_names, output_points, parameter_names
from ._problem import MODES, analysis_spec, check_point, elasticity, evaluate

FORWARD_MAX_PARAMETERS = 1.3
"""Forward mode when parameters <= this x outputs: measured costs per tangent and per output
(``benchmarks/bench_gradients.py``, 64 seeds x 22 s: 0.75 s per forward tangent, 0.97 s per
reverse output, against 0.20 s for the forward run)."""


@dataclasses.dataclass
class SensitivityResult:
    """Elasticities d ln(metric) / d ln(parameter) at one operating point.

    ``values[o, s]`` is output o (``outputs[o]`` = (metric, point)) of seed s and
    ``derivatives[o, p, s]`` its derivative d value / d ln(parameter p) (same units as the
    metric). ``elasticity`` / ``elasticity_sem`` (O, P) are seed-averaged with standard errors;
    seeds in ``failed`` are left out. ``nominal`` holds each parameter's value (SI; NaN for a
    whole damper table). With ``control_variate``, read the elasticities there (the plain ones
    here are kept).
    """

    parameters: tuple[str, ...]
    nominal: np.ndarray
    outputs: tuple[tuple[str, str], ...]
    values: np.ndarray
    derivatives: np.ndarray
    seeds: np.ndarray
    failed: np.ndarray
    inputs: dict
    mode: str
    seconds: float
    control_variate: GradientControlVariate | None = None
    """The control-variate estimates (``sensitivity(control_variate=...)``), else None; with it,
    ``values`` / ``derivatives`` of an RMS metric at an axle point are the per-seed quadratic
    mean of its two corners."""

    @property
    def mean(self) -> np.ndarray:
        """Seed mean of every output (O,), in the metric's units."""
        return mean_sem(self.values, self.failed)[0]

    @property
    def sem(self) -> np.ndarray:
        return mean_sem(self.values, self.failed)[1]

    @property
    def elasticity(self) -> np.ndarray:
        return elasticity(self.derivatives, self.values[:, None, :], self.failed)[0]

    @property
    def elasticity_sem(self) -> np.ndarray:
        return elasticity(self.derivatives, self.values[:, None, :], self.failed)[1]

    def index(self, metric: str, point: str) -> int:
        try:
            return self.outputs.index((metric, point))
        except ValueError:
            raise InputError(f"output ({metric}, {point}) not computed; have {list(self.outputs)}") from None

    def of(self, metric: str, point: str, parameter: str) -> tuple[float, float]:
        """(elasticity, standard error) of one metric at one point w.r.t. one parameter."""
        if parameter not in self.parameters:
            raise InputError(f"parameter must be one of {', '.join(self.parameters)}; got {parameter!r}")
        o, p = self.index(metric, point), self.parameters.index(parameter)
        return float(self.elasticity[o, p]), float(self.elasticity_sem[o, p])

    def to_json(self) -> dict:
        e, s = self.elasticity, self.elasticity_sem
        return {
            "inputs": self.inputs,
            "mode": self.mode,
            "seconds": self.seconds,
            "n_seeds": int(self.failed.size),
            "n_failed": int(self.failed.sum()),
            "parameters": {p: (None if not np.isfinite(v) else float(v)) for p, v in zip(self.parameters, self.nominal)},
            "metrics": {f"{m}[{pt}]": {"mean": float(mu), "sem": float(se)}
                        for (m, pt), mu, se in zip(self.outputs, self.mean, self.sem)},
            "elasticity": {f"{m}[{pt}]": {p: {"value": float(e[o, j]), "sem": float(s[o, j])}
                                          for j, p in enumerate(self.parameters)}
                           for o, (m, pt) in enumerate(self.outputs)},
            "control_variate": None if self.control_variate is None else self.control_variate.to_json(),
        }

    def rows(self) -> list[dict]:
        """One row per parameter: its nominal value and every output's elasticity +- sem (with a
        control variate also its estimate, ``..._cv`` and ``..._cv_sem``)."""
        e, s = self.elasticity, self.elasticity_sem
        cv = self.control_variate
        out = []
        for j, p in enumerate(self.parameters):
            row = {"parameter": p, "nominal": float(self.nominal[j])}
            for o, (m, pt) in enumerate(self.outputs):
                row[f"{m}[{pt}]"] = float(e[o, j])
                row[f"{m}[{pt}]_sem"] = float(s[o, j])
                if cv is not None:
                    row[f"{m}[{pt}]_cv"] = float(cv.elasticity[o, j])
                    row[f"{m}[{pt}]_cv_sem"] = float(cv.elasticity_sem[o, j])
            out.append(row)
        return out

    def table(self) -> str:
        """A fixed-width text table of the elasticities (rows parameters, columns outputs): the
        control-variate estimates when there are any."""
        cv = self.control_variate
        e, s = (self.elasticity, self.elasticity_sem) if cv is None else (cv.elasticity, cv.elasticity_sem)
        heads = [f"{_SHORT.get(m, m)}[{pt}]" for m, pt in self.outputs]
        w = max(len(p) for p in self.parameters) + 2
        col = max(18, max(len(h) for h in heads) + 2)
        title = "d ln(metric) / d ln(parameter), mean +- sem over seeds"
        if cv is not None:
            title += (" (control variate: exact linear companion on the same seeds; RMS metrics: RMS over seeds and "
                      "corners)")
        lines = [title,
                 "parameter".ljust(w) + "".join(h.rjust(col) for h in heads)]
        for j, p in enumerate(self.parameters):
            lines.append(p.ljust(w) + "".join(f"{e[o, j]:+.3f}±{s[o, j]:.3f}".rjust(col) for o in range(len(heads))))
        lines.append("value".ljust(w) + "".join(f"{m:.4g}".rjust(col) for m in (self.mean if cv is None else cv.value)))
        if cv is not None:
            def reduction(o):  # the median over the parameters of the variance reduction
                r = cv.reduction[o][np.isfinite(cv.reduction[o])]
                return {"plain": "plain", "control variate": f"1/{np.median(r):.3g}" if r.size else "-"}.get(
                    cv.method[o], "exact")

            lines.append("var/plain".ljust(w) + "".join(reduction(o).rjust(col) for o in range(len(heads))))
        return "\n".join(lines)


_SHORT = {"power_mean_W": "P", "xi_rms": "xi", "awz_m_s2": "awz", "damper_velocity_rms_m_s": "vd",
          "power_electrical_W": "Pel", "power_rms_W": "Prms", "tyre_power_W": "Ptyre", "stroke_rms_m": "stroke",
          "xi_max": "ximax", "stroke_min_m": "strokemin", "stroke_max_m": "strokemax"}


def sensitivity(
    vehicle: FullCar | QuarterCar,
    speed: float,
    gd: float,
    *,
    parameters: Sequence[str] | None = None,
    metrics: Sequence[str] = DEFAULT_METRICS,
    mode: str = "auto",
    seeds: int | Sequence[int] = 32,
    seed: int = 0,
    duration: float | None = None,
    spec: RunSpec | None = None,
    control_variate: bool | AbstractControlVariate | None = None,
    **kw,
) -> SensitivityResult:
    """Elasticities d ln(metric) / d ln(parameter) of the seed-averaged metrics, by AD.

    **Arguments** (SI): ``vehicle``; ``speed`` (m/s); ``gd`` (Gd(n0), m^3); ``parameters``:
    names from ``parameter_names(vehicle)`` (default all, including ``speed`` and ``gd``);
    ``metrics``: per-corner metric names or ``awz_m_s2`` (see ``ehsa_jax.simulate``);
    ``mode``: "forward" (one tangent per parameter), "reverse" (one backward pass per
    output) or "auto" (default: the cheaper of the two for the requested parameters and
    outputs, from the costs measured in benchmarks/bench_gradients.py); ``seeds``, ``seed``;
    ``spec`` (a ``solve.RunSpec``) and/or its fields as keywords, as ``ehsa_jax.simulate``
    takes them (``duration`` default 50 s); ``control_variate``: None / False (default) plain,
    True (``EquivalentLinear()``, a pilot of 8 seeds) or a strategy: the linear companion is
    differentiated on the same seeds and ``result.control_variate`` holds the control-variate
    elasticities (``analysis._cv_gradients``: the exact spectral gradient of the companion
    corrects the per-seed AD gradients; RMS metrics as RMS over seeds and corners).

    Memory is bounded by one chunk of steps whatever the duration (the chunks are
    checkpointed and recomputed in the backward pass).
    """
    check_point("sensitivity", vehicle, speed, gd, seeds, seed)
    run = analysis_spec(spec, duration, 50.0, **kw)
    names = parameter_names(vehicle, run.envelope)
    if parameters is not None:
        if isinstance(parameters, str):
            parameters = (parameters,)
        for p in parameters:
            check_choice("parameter", p, names)
        if not parameters:
            raise InputError(f"parameters must name at least one of {', '.join(names)}")
        names = tuple(parameters)
    outputs = output_points(vehicle, metrics)
    check_choice("mode", mode, MODES)
    if mode == "auto":
        mode = auto_mode(len(names), len(outputs))
    t0 = time.perf_counter()
    strategy = as_control_variate(control_variate)
    cv = None
    if strategy is None:
        seed_ids, y, jac, failed = evaluate(vehicle, speed, gd, names, outputs, mode, seeds=seeds, seed=seed, spec=run)
    else:
        seed_ids, y, jac, failed, cv = evaluate_with_control_variate(strategy, vehicle, speed, gd, names, outputs, mode,
                                                                     seeds=seeds, seed=seed, spec=run)
    nominal = np.array([{"speed": float(speed), "gd": float(gd)}.get(p, np.nan) for p in names])
    leaf = dict(zip(leaf_names(vehicle), jax.tree.leaves(vehicle)))
    for j, p in enumerate(names):
        if p in leaf and np.ndim(leaf[p]) == 0:
            nominal[j] = float(np.asarray(leaf[p]))
    inputs = dict(speed_m_s=float(speed), gd_m3=float(gd), iso_class=classify(float(gd)), seeds=int(seed_ids.size),
                  seed=int(seed_ids[0]), duration_s=run.duration,
                  model="full" if isinstance(vehicle, FullCar) else "quarter",
                  **{k: v for k, v in kw.items() if isinstance(v, (int, float, str, bool))})
    return SensitivityResult(parameters=names, nominal=nominal, outputs=outputs, values=y, derivatives=jac,
                             seeds=seed_ids, failed=failed, inputs=inputs, mode=mode,
                             seconds=time.perf_counter() - t0, control_variate=cv)


def auto_mode(n_parameters: int, n_outputs: int) -> str:
    """Forward mode costs one tangent per parameter, reverse one cotangent per output."""
    return "forward" if n_parameters <= FORWARD_MAX_PARAMETERS * n_outputs else "reverse"
