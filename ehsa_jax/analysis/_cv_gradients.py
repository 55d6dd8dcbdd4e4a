"""The control variate of a differentiated column problem (issue 17): the sensitivities and the
calibration with the exact linear car as companion.

The car and its linear companion (``_control_variate.companion``: the same pytree, each
nonlinear damper replaced by its equivalent line) are differentiated on the same seeds, and
the spectral engine gives the companion's exact value mu and, by forward-mode AD through it,
its exact derivatives dmu / d ln p, hence its exact elasticity e_x = (dmu / d ln p) / mu.

* **Values**: ``_control_variate.cv_mean_sem`` of the car's per-seed values with the
  companion's as control (exact mean mu).
* **Elasticities** E = mean(dy) / mean(y): a ratio of seed means, whose error is, to first
  order, the mean of the per-seed pseudo-values z_s = E + (dy_s - E y_s) / mean(y) (the delta
  method of ``_stats.ratio_mean_sem``). The same pseudo-values of the companion have the exact
  mean e_x to that order, and ``cv_mean_sem`` regresses the car's on the companion's (one beta
  per output and parameter, n - 2 degrees of freedom). The companion's derivatives are unbiased
  for dmu (common random numbers: a seed's road does not move with the parameters, so
  E[dx / d ln p] = d E[x] / d ln p).

Which form was chosen, and why (measured, quarter car with the Sunswift front table damper, 60
km/h, Gd 64e-6, 2-s runs, 256 seeds as 32 blocks of 8): regressing the pseudo-values on the
companion's (above) gave block estimates whose spread matched their mean reported sem (e.g.
mean-power elasticity to the sprung mass: spread 0.0059, sem 0.0069); adjusting the values
and the derivatives with a beta each and taking the ratio of the adjusted means gave the same
spread with a sem up to 25 % low for xi_rms, and a regression on both controls at once (value
and derivative deviations) a sem up to 40 % low at 8 seeds. Variance reduction at 256 seeds:
mean power's elasticity to the masses, tyre rate and damper scale 15-24x, xi_rms's 6-11x; to
the speed and the roughness none (1x): the linear companion's elasticity to them is exact on
every seed (its per-seed power is proportional to Gd), so its pseudo-values do not vary, and
the plain ratio estimator is already as good as this companion allows.

RMS metrics work on mean squares (y = rms^2 per seed, dy = 2 rms drms; mu = exact rms^2), as
in ``simulate``'s control variate; their elasticity is half that of the mean square, and an axle
point is the quadratic mean of its corners (``reduce_outputs(quadratic=True)``): the estimate is
the elasticity of the RMS over seeds and corners, sqrt(E[rms^2]), which differs from that of the
mean per-seed RMS (the plain ``SensitivityResult.elasticity``) by O(var / T). Extrema have no
exact companion mean and stay plain. A linear car is its own companion: exact values and
elasticities (the spectral engine's), sem 0, from one run.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from .._control_variate import (AbstractControlVariate, check_companion_possible, companion, cv_host, has_linear_dampers,
                                is_linear_car, pilot_ids, without_suspension)
from .._limits import seed_count
from .._metrics import BY_NAME
from .._simulate import simulate
from .._spectral import spectral_metrics
from .._stats import mean_sem
from .._validate import InputError
from ..dampers import LinearDamper
from ..solve import RunSpec, seed_ids
from ..vehicle import FullCar, QuarterCar
from ._parameters import reduce_outputs
from ._problem import evaluate, scale_parameters

_DAMPERS = ("damper_front", "damper_rear", "damper")


@dataclasses.dataclass
class GradientControlVariate:
    """Control-variate estimates of the outputs and their elasticities (see the module).

    Per output o (``outputs[o]`` = (metric, point)): ``method[o]`` ("control variate",
    "exact (linear car)" or "plain": no exact companion mean); ``value`` / ``value_sem`` and
    ``plain_value`` / ``plain_value_sem`` (O,), in the metric's unit (RMS metrics: sqrt of the
    mean square); per parameter p: ``elasticity`` / ``elasticity_sem`` and
    ``plain_elasticity`` / ``plain_elasticity_sem`` (O, P) of that same quantity from the same
    seeds, ``reduction`` = (plain sem / sem)^2 (the variance reduction at equal seeds);
    ``exact_value`` (O,) / ``exact_elasticity`` (O, P): the companion's; ``coefficients``
    {damper field: c N s/m} (None for a linear car).
    """

    parameters: tuple[str, ...]
    outputs: tuple[tuple[str, str], ...]
    method: tuple[str, ...]
    value: np.ndarray
    value_sem: np.ndarray
    plain_value: np.ndarray
    plain_value_sem: np.ndarray
    elasticity: np.ndarray
    elasticity_sem: np.ndarray
    plain_elasticity: np.ndarray
    plain_elasticity_sem: np.ndarray
    exact_value: np.ndarray
    exact_elasticity: np.ndarray
    coefficients: dict | None
    companion: str

    @property
    def reduction(self) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.elasticity_sem > 0, (self.plain_elasticity_sem / self.elasticity_sem) ** 2, np.inf)

    def of(self, metric: str, point: str, parameter: str) -> tuple[float, float]:
        """(elasticity, standard error) of one output w.r.t. one parameter."""
        if (metric, point) not in self.outputs:
            raise InputError(f"output ({metric}, {point}) not computed; have {list(self.outputs)}")
        if parameter not in self.parameters:
            raise InputError(f"parameter must be one of {', '.join(self.parameters)}; got {parameter!r}")
        o, p = self.outputs.index((metric, point)), self.parameters.index(parameter)
        return float(self.elasticity[o, p]), float(self.elasticity_sem[o, p])

    def to_json(self) -> dict:
        f = lambda a: [None if not np.isfinite(v) else float(v) for v in np.ravel(a)]  # noqa: E731
        out = {}
        for o, (m, pt) in enumerate(self.outputs):
            out[f"{m}[{pt}]"] = {
                "method": self.method[o], "value": float(self.value[o]), "sem": float(self.value_sem[o]),
                "plain_value": float(self.plain_value[o]), "plain_sem": float(self.plain_value_sem[o]),
                "exact_companion": float(self.exact_value[o]),
                "elasticity": {p: dict(zip(("value", "sem", "plain_value", "plain_sem", "reduction", "exact_companion"),
                                           f([self.elasticity[o, j], self.elasticity_sem[o, j],
                                              self.plain_elasticity[o, j], self.plain_elasticity_sem[o, j],
                                              self.reduction[o, j], self.exact_elasticity[o, j]])))
                               for j, p in enumerate(self.parameters)}}
        return {"companion": self.companion, "coefficients": self.coefficients, "outputs": out}


def linear_form(car):
    """The spectral engine's form of a linear companion: every damper as ``LinearDamper`` of its
    slope (a table c v: c; a generator without inductance: its low-speed coefficient) and its
    inertance (a rotor's J r^2), so the exact metrics stay differentiable in the companion's
    leaves; without the friction, stops and progressive tyre that the simulated companion has
    switched off (``_control_variate.linear_suspension``)."""
    return without_suspension(dataclasses.replace(car, **{n: LinearDamper(getattr(car, n).max_slope(),
                                                                          inerter=getattr(car, n).inertance())
                                                          for n in _DAMPERS if hasattr(car, n)}))


def load_fractions(car):
    """The electrical share of the damper power per corner (FL FR RL RR, or Q), differentiable."""
    if isinstance(car, QuarterCar):
        return jnp.reshape(car.damper.load_fraction(), (1,))
    f, r = car.damper_front.load_fraction(), car.damper_rear.load_fraction()
    return jnp.stack([f, f, r, r])


def exact_outputs(sim, speed: float, gd: float, names: tuple[str, ...], outputs, spec: RunSpec):
    """The linear ``sim``'s exact outputs (O,) and their derivatives d / d ln p (O, P) (float64,
    forward-mode AD through the spectral engine); RMS axle points as quadratic means; NaN for
    the outputs the spectral engine does not give (extrema)."""
    rows = [o for o, (m, _) in enumerate(outputs) if BY_NAME[m].spectral]
    value, deriv = np.full((len(outputs),), np.nan), np.full((len(outputs), len(names)), np.nan)
    if not rows:
        return value, deriv
    with jax.enable_x64(True):
        sim64 = jax.tree.map(lambda v: jnp.asarray(v, jnp.float64), sim)
        v, d = _exact(sim64, jnp.float64(speed), jnp.float64(gd), tuple(names), tuple(outputs[o] for o in rows), spec.wk,
                      spec.envelope, jnp.float64(spec.road_cutoff))
        value[rows], deriv[rows] = np.asarray(v, float), np.asarray(d, float)
    return value, deriv


def exact_at(sim, speed, gd, names, factors, outputs, *, wk, cutoff, envelope=False, dtype=jnp.float64):
    """The linear companion ``sim``'s exact ``outputs`` (O,) with parameter ``names[i]`` times
    ``factors[i]`` (traceable and differentiable; RMS axle points as quadratic means)."""
    car, u, g = scale_parameters(sim, speed, gd, names, factors)
    m = spectral_metrics(linear_form(car), u, g, wk=wk, cutoff=cutoff, envelope=envelope, dtype=dtype)
    m["power_electrical_W"] = load_fractions(car) * m["power_mean_W"]
    return reduce_outputs(m, outputs, isinstance(sim, FullCar), quadratic=True)


@functools.partial(jax.jit, static_argnums=(3, 4, 5, 6))
def _exact(sim, speed, gd, names, outputs, wk, envelope, cutoff):
    def f(theta):
        return exact_at(sim, speed, gd, names, jnp.exp(theta), outputs, wk=wk, cutoff=cutoff, envelope=envelope)

    zero = jnp.zeros((len(names),), jnp.float64)
    return f(zero), jax.jacfwd(f)(zero)


def pseudo_values(d, y, ok):
    """Per-seed pseudo-values of the ratio estimator r = mean(d) / mean(y) over the seeds ``ok``
    (d (P, N), y (N,)): r + (d_s - r y_s) / mean(y), whose mean is r and whose spread gives its
    delta-method standard error (``_stats.ratio_mean_sem``)."""
    ybar = np.mean(y[ok])
    r = np.mean(d[:, ok], axis=-1) / ybar
    return r[:, None] + (d - r[:, None] * y) / ybar


def cv_values(outputs, y, x, mu, failed) -> dict:
    """Control-variate estimates of the outputs (``outputs`` (metric, point)) from per-seed values
    y (O, N) of the car and x (O, N) of its companion (RMS axle points as quadratic means), with
    the companion's exact mu (O,): ``mean``, ``sem``, ``plain_mean``, ``plain_sem``, ``beta`` (O,)
    on the metric's scale (RMS metrics regressed on mean squares, then sqrt by the delta method;
    extrema plain)."""
    ok = ~np.asarray(failed, bool)
    out = {k: np.full((len(outputs),), np.nan) for k in ("mean", "sem", "plain_mean", "plain_sem", "beta")}
    for o, (name, _) in enumerate(outputs):
        sq = BY_NAME[name].kind == "rms"
        f = (lambda a: a**2) if sq else (lambda a: a)  # noqa: E731
        spectral = BY_NAME[name].spectral
        est = cv_host(f(y[o]), f(x[o]) if spectral else f(y[o]), f(mu[o]) if spectral else 0.0, ok)
        if not spectral:
            est.update(mean=est["plain_mean"], sem=est["plain_sem"], beta=0.0)
        if sq:
            for m, e in (("mean", "sem"), ("plain_mean", "plain_sem")):
                root = math.sqrt(max(float(est[m]), 0.0))
                est[e], est[m] = (float(est[e]) / (2 * root) if root > 0 else 0.0), root
        for k in out:
            out[k][o] = float(est[k])
    return out


def adjusted_values(y, x, mu, ok):
    """(per-seed values of the control-variate estimate y - beta (x - mu), its mean, its
    regression sem) for y, x (n,) and the exact mu; x None: the plain values, mean and sem."""
    if x is None:
        return (np.asarray(y, float), *mean_sem(y, ~np.asarray(ok, bool)))
    est = cv_host(y, x, mu, ok)
    return np.asarray(y, float) - float(est["beta"]) * (np.asarray(x, float) - mu), float(est["mean"]), float(est["sem"])


def combine(parameters, outputs, y, dy, x, dx, mu, dmu, failed, coefficients, how: str) -> GradientControlVariate:
    """The estimates from per-seed values y (O, N) and derivatives dy (O, P, N) of the car, x
    and dx of its companion (None: the car is linear, its own companion), and the companion's
    exact mu (O,) and dmu (O, P); ``failed`` (N,)."""
    n_o, n_p = dy.shape[:2]
    ok = ~np.asarray(failed, bool)
    n = int(ok.sum())
    if n < 3:
        raise InputError(f"control_variate needs at least 3 seeds that did not fail (a regression on the seeds); got {n}")
    arrays = {k: np.full((n_o,), np.nan) for k in ("value", "value_sem", "plain_value", "plain_value_sem")}
    arrays.update({k: np.full((n_o, n_p), np.nan) for k in ("elasticity", "elasticity_sem", "plain_elasticity",
                                                            "plain_elasticity_sem")})
    exact_e = np.full((n_o, n_p), np.nan)
    methods = []
    for o, (name, _) in enumerate(outputs):
        sq = BY_NAME[name].kind == "rms"
        k = 0.5 if sq else 1.0  # d ln rms = d ln rms^2 / 2
        Y, D = (y[o] ** 2, 2.0 * y[o] * dy[o]) if sq else (y[o], dy[o])
        zy = pseudo_values(D, Y, ok)
        ep_mean, ep_sem = mean_sem(zy, failed)
        plain_v, plain_s = mean_sem(Y, failed)
        arrays["plain_elasticity"][o], arrays["plain_elasticity_sem"][o] = k * ep_mean, k * ep_sem
        if not BY_NAME[name].spectral:
            methods.append("plain")
            value, value_s, e, s = plain_v, plain_s, k * ep_mean, k * ep_sem
        else:
            M, DM = (mu[o] ** 2, 2.0 * mu[o] * dmu[o]) if sq else (mu[o], dmu[o])
            with np.errstate(divide="ignore", invalid="ignore"):
                exact_e[o] = k * DM / M
            if x is None:
                methods.append("exact (linear car)")
                value, value_s, e, s = M, 0.0, k * DM / M, np.zeros(n_p)
            else:
                methods.append("control variate")
                X, DX = (x[o] ** 2, 2.0 * x[o] * dx[o]) if sq else (x[o], dx[o])
                ev = cv_host(Y, X, M, ok)
                ee = cv_host(zy, pseudo_values(DX, X, ok), DM / M, ok)
                value, value_s, e, s = ev["mean"], ev["sem"], k * ee["mean"], k * ee["sem"]
        if sq:  # mean square -> RMS (delta method)
            with np.errstate(divide="ignore", invalid="ignore"):
                root, proot = math.sqrt(max(float(value), 0.0)), math.sqrt(max(float(plain_v), 0.0))
                value_s, plain_s = (value_s / (2 * root) if root > 0 else 0.0), (plain_s / (2 * proot) if proot > 0 else 0.0)
                value, plain_v = root, proot
        arrays["value"][o], arrays["value_sem"][o] = value, value_s
        arrays["plain_value"][o], arrays["plain_value_sem"][o] = plain_v, plain_s
        arrays["elasticity"][o], arrays["elasticity_sem"][o] = e, s
    return GradientControlVariate(parameters=tuple(parameters), outputs=tuple(outputs), method=tuple(methods),
                                  exact_value=np.asarray(mu, float), exact_elasticity=exact_e, coefficients=coefficients,
                                  companion=how, **arrays)


def evaluate_with_control_variate(strategy: AbstractControlVariate, vehicle, speed, gd, names, outputs, mode, *,
                                  seeds, seed, spec: RunSpec, coefficients: dict | None = None):
    """``_problem.evaluate`` of the car (RMS axle points as quadratic means) and the control-
    variate estimate with its linear companion on the same seeds: (seed ids, values (O, N),
    derivatives (O, P, N), failures (N,), ``GradientControlVariate``). ``coefficients``: the
    companion's c_eq from an earlier call (no pilot run). With contact loss the companion runs
    without it (a second compiled program; same seeds, same road noise)."""
    check_companion_possible(vehicle)
    if seed_count(seeds, seed) < 3:
        raise InputError(f"control_variate needs seeds >= 3 (a regression on the seeds); got {seeds!r}")
    names, outputs = tuple(names), tuple(outputs)
    ids = seed_ids(seeds, seed, minimum=2)
    if is_linear_car(vehicle) and not spec.contact_loss:
        ids, y, dy, failed = evaluate(vehicle, speed, gd, names, outputs, mode, seeds=seeds, seed=seed, spec=spec,
                                      quadratic=True)
        mu, dmu = exact_outputs(vehicle, speed, gd, names, outputs, spec)
        est = combine(names, outputs, y, dy, None, None, mu, dmu, failed, None, "the car itself (linear: exact, sem 0)")
        return ids, y, dy, failed, est
    if spec.contact_loss:
        ids, y, dy, failed = evaluate(vehicle, speed, gd, names, outputs, mode, seeds=seeds, seed=seed, spec=spec,
                                      quadratic=True)
    if coefficients is None:
        coefficients = {} if has_linear_dampers(vehicle) else strategy.coefficients(
            vehicle, lambda k: simulate(vehicle, speed, gd, seeds=pilot_ids(ids, k), spec=spec,
                                        control_variate=False))
    sim, _ = companion(vehicle, coefficients)
    if spec.contact_loss:  # the companion keeps its linear tyre: another program
        _, x, dx, failed_x = evaluate(sim, speed, gd, names, outputs, mode, seeds=ids, seed=seed,
                                      spec=spec.replace(contact_loss=False), quadratic=True)
    else:  # the same program: the companion's batches run beside the car's (see above for the car's)
        ids, y, dy, failed, [(x, dx, failed_x)] = evaluate(vehicle, speed, gd, names, outputs, mode, seeds=seeds,
                                                           seed=seed, spec=spec, quadratic=True, others=(sim,))
    mu, dmu = exact_outputs(sim, speed, gd, names, outputs, spec)
    how = (f"{type(strategy).__name__}: dampers replaced by c_eq v"
           + (", run without contact loss" if spec.contact_loss else "") + ", same seeds")
    est = combine(names, outputs, y, dy, x, dx, mu, dmu, failed | failed_x, dict(coefficients), how)
    return ids, y, dy, failed | failed_x, est
