"""Sensitivities by automatic differentiation through the Monte-Carlo simulator, the report's
one-at-a-time sweeps (section 7.2, Figs. 23-27) and the roughness calibration of section 8.3.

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
import math
import time
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from ..comfort import WK_KINDS, wk_discrete
from ..road import DEFAULT_CUTOFF, Road, classify, envelope_steps, history_length, seed_keys
from .._simulate import PER_CORNER, Settings, check_dt, run_batches, run_columns
from .._validate import InputError, check_choice, check_int, check_nonnegative, check_positive, check_roughness
from ..vehicle import FullCar, QuarterCar, check_vehicle, corner_model

ROAD_PARAMETERS = ("speed", "gd")
"""Road inputs that can be differentiated like vehicle parameters (m/s, m^3)."""

DEFAULT_METRICS = ("power_mean_W", "xi_rms", "awz_m_s2")
METRICS = PER_CORNER + ("awz_m_s2",)
MODES = ("auto", "reverse", "forward")
FORWARD_MAX_PARAMETERS = 1.3
"""Forward mode when parameters <= this x outputs: measured costs per tangent and per output
(``benchmarks/bench_gradients.py``, 64 seeds x 22 s: 0.75 s per forward tangent, 0.97 s per
reverse output, against 0.20 s for the forward run)."""
# leaves that do not move the stationary statistics (limits are only checked) or are the
# abscissae of a damper table (its force scale is the "damping" parameter)
_NOT_PARAMETERS = ("stroke_compression_limit", "stroke_extension_limit", "contact_length", "velocity")


# --------------------------------------------------------------------------------------
# parameters and points


def _leaf_names(vehicle) -> list[str]:
    paths = jax.tree_util.tree_flatten_with_path(vehicle)[0]
    return [".".join(str(getattr(k, "name", k)) for k in path) for path, _ in paths]


def parameter_names(vehicle: FullCar | QuarterCar, envelope: bool = False) -> tuple[str, ...]:
    """Names of every parameter the sensitivity covers: the vehicle's physical leaves
    (``damper_front.force_values`` scales a whole damper table) then ``speed`` and ``gd``.

    Stroke limits are left out (they are checked, not felt) and so is ``contact_length`` unless
    ``envelope`` (it only acts through the enveloping filter).
    """
    skip = set(_NOT_PARAMETERS) - ({"contact_length"} if envelope else set())
    names = [n for n in _leaf_names(vehicle) if n.split(".")[-1] not in skip]
    return tuple(names) + ROAD_PARAMETERS


def metric_points(vehicle: FullCar | QuarterCar, metric: str) -> tuple[str, ...]:
    """The points a metric is reported at: ("front", "rear") or ("CoG", "front", "rear") for
    ``awz_m_s2`` on a full car; ("Q",) for a quarter car."""
    if isinstance(vehicle, QuarterCar):
        return ("Q",)
    return ("CoG", "front", "rear") if metric == "awz_m_s2" else ("front", "rear")


def _reduce(m: dict, outputs: tuple[tuple[str, str], ...], full: bool):
    """Per-column metrics (points, n) -> (O, n) at the requested (metric, point) outputs."""
    rows = []
    for name, point in outputs:
        x = m[name]
        if not full:
            rows.append(x[0])
            continue
        off = 1 if name == "awz_m_s2" else 0
        rows.append({"CoG": lambda: x[0], "front": lambda: 0.5 * (x[off] + x[off + 1]),
                     "rear": lambda: 0.5 * (x[off + 2] + x[off + 3])}[point]())
    return jnp.stack(rows)


def _outputs(vehicle, metrics) -> tuple[tuple[str, str], ...]:
    for m in metrics:
        check_choice("metric", m, METRICS)
    return tuple((m, p) for m in metrics for p in metric_points(vehicle, m))


# --------------------------------------------------------------------------------------
# the differentiable column problem


class _Problem(eqx.Module):
    """Everything one compiled batch needs except the parameter offsets (array leaves)."""

    vehicle: FullCar | QuarterCar
    speed: Array
    gd: Array
    keys: Array
    contact: Array
    cutoff: Array
    wk: eqx.Module
    cfg: Settings = eqx.field(static=True)
    env: int = eqx.field(static=True)


def _scaled(problem: _Problem, names: tuple[str, ...], theta):
    """The problem's vehicle, speed and gd with parameter ``names[i]`` multiplied by
    exp(theta[i]) (theta (P, n): one copy per column)."""
    flat, treedef = jax.tree.flatten(problem.vehicle)
    leaf_names = _leaf_names(problem.vehicle)
    speed, gd = problem.speed, problem.gd
    for i, name in enumerate(names):
        f = jnp.exp(theta[i])
        if name == "speed":
            speed = speed * f
        elif name == "gd":
            gd = gd * f
        else:
            j = leaf_names.index(name)
            x = flat[j]
            flat[j] = x[..., None] * f if jnp.ndim(x) else x * f
    flat = [x * jnp.ones_like(problem.speed) if jnp.ndim(x) == 0 else x for x in flat]  # every scalar leaf per column
    return jax.tree.unflatten(treedef, flat), speed, gd


def _column_metrics(problem: _Problem, names, theta):
    """Per-column metrics (points, n) and finite flags (n,) at parameter offsets theta."""
    vehicle, speed, gd = _scaled(problem, names, theta)
    dtype = problem.speed.dtype
    wheelbase = jnp.broadcast_to(jnp.asarray(vehicle.wheelbase, dtype), speed.shape)
    road = Road(speed=speed, gd=gd, cutoff=problem.cutoff, delay=wheelbase / speed,
                contact_length=problem.contact, keys=problem.keys, envelope_steps_max=problem.env)
    m, stats, _ = run_columns(corner_model(vehicle, dtype), problem.wk, road, problem.cfg)
    return m, stats.finite


@eqx.filter_jit
def _jacobian(problem: _Problem, names: tuple[str, ...], outputs: tuple, mode: str):
    """Values (O, n), per-column derivatives d y / d ln p (O, P, n) and finite flags (n,)."""
    n = problem.keys.shape[-1]
    full = isinstance(problem.vehicle, FullCar)
    n_p, n_o = len(names), len(outputs)
    dtype = problem.speed.dtype

    def f(theta):
        m, finite = _column_metrics(problem, names, theta)
        return _reduce(m, outputs, full), finite

    if mode == "reverse":  # one backward pass per output, every column at once
        y, vjp, finite = jax.vjp(f, jnp.zeros((n_p, n), dtype), has_aux=True)
        cot = jnp.broadcast_to(jnp.eye(n_o, dtype=dtype)[:, :, None], (n_o, n_o, n))
        # one after the other: vmapping the backward pass over the outputs puts a leading batch
        # axis on every array of the recomputed forward pass, which is several times slower
        jac = jax.lax.map(lambda c: vjp(c)[0], cot)  # (O, P, n)
        return y, jac, finite

    def g(t):  # one shared offset per parameter: the columns are independent
        return f(jnp.broadcast_to(t[:, None], (n_p, n)))

    def tangent(v):
        y, dy, finite = jax.jvp(g, (jnp.zeros((n_p,), dtype),), (v,), has_aux=True)
        return y, dy, finite

    y, dy, finite = jax.vmap(tangent, out_axes=(None, 0, None))(jnp.eye(n_p, dtype=dtype))
    return y, jnp.moveaxis(dy, 0, 1), finite


def _setup(vehicle, speed, gd, *, seeds, seed, duration, dt, warmup, wk, cutoff, contact_loss, envelope,
           dtype, chunk, forward_mode, scan=True):
    """Validate the inputs of a differentiated run; return (seed ids, cfg, wk filter, dtype, env)."""
    check_vehicle(vehicle)
    check_choice("wk", wk, WK_KINDS)
    check_choice("dtype", dtype, ("float32", "float64"))
    check_positive("speed", speed, "m/s")
    check_roughness(gd)
    check_positive("duration", duration, "s")
    check_positive("dt", dt, "s")
    check_nonnegative("warmup", warmup, "s")
    check_positive("cutoff", cutoff, "cycles/m")
    chunk = check_int("chunk", chunk)
    if np.ndim(speed) or np.ndim(gd):
        raise InputError("speed and gd must be scalars here (one operating point)")
    if isinstance(seeds, (int, np.integer)):
        seed_ids = np.arange(check_int("seed", seed, lo=0), seed + check_int("seeds", seeds, lo=2))
    else:
        seed_ids = np.asarray(seeds)
        if seed_ids.ndim != 1 or seed_ids.size < 2 or np.any(seed_ids < 0) or np.any(seed_ids != np.round(seed_ids)):
            raise InputError(f"seeds must be a count >= 2 or a list of at least 2 integer ids >= 0; got {seeds!r}")
        seed_ids = seed_ids.astype(np.int64)
    n_steps = int(round(duration / dt))
    if n_steps < 1 or not math.isclose(n_steps * dt, duration, rel_tol=1e-9, abs_tol=1e-12):
        raise InputError(f"duration must be a positive multiple of dt = {dt:g} s; got {duration!r}")
    jdt = jnp.float64 if dtype == "float64" else jnp.float32
    with jax.enable_x64(dtype == "float64"):
        wkf = wk_discrete(wk, dt, jdt, "rk4")
        check_dt(corner_model(vehicle, jdt), wkf.filter, dt)
    wheelbase = float(np.asarray(vehicle.wheelbase))
    contact = float(np.asarray(vehicle.contact_length)) if envelope else 0.0
    env = envelope_steps(np.asarray([contact]), float(speed), dt) if envelope else 0
    warm = int(round(warmup / dt))
    # margin for the delay to grow while differentiating w.r.t. speed or wheelbase
    cfg = Settings(dt=float(dt), chunk=min(chunk, n_steps + warm), warm_steps=warm, n_steps=n_steps,
                   history=history_length(1.05 * wheelbase / float(speed), dt, env),
                   contact_loss=bool(contact_loss), record=False, forward_mode=forward_mode, scan=scan)
    return seed_ids, cfg, wkf, jdt, env, contact


def _evaluate(vehicle, speed, gd, names, outputs, mode, *, seeds=32, seed=0, duration=50.0, dt=1e-3,
              warmup=2.0, wk="iso2631", cutoff=DEFAULT_CUTOFF, contact_loss=False, envelope=False,
              dtype="float32", batch_size=128, chunk=1000, workers=None):
    """Values (O, N), derivatives (O, P, N) and failures (N,) over all seeds, in batches."""
    check_choice("mode", mode, MODES)
    seed_ids, cfg, wkf, jdt, env, contact = _setup(
        vehicle, speed, gd, seeds=seeds, seed=seed, duration=duration, dt=dt, warmup=warmup, wk=wk,
        cutoff=cutoff, contact_loss=contact_loss, envelope=envelope, dtype=dtype, chunk=chunk,
        forward_mode=mode == "forward")
    batch_size = check_int("batch_size", batch_size)
    n = seed_ids.size
    width = min(batch_size, n)
    starts = list(range(0, n, width))
    with jax.enable_x64(dtype == "float64"):
        veh = jax.tree.map(lambda x: jnp.asarray(x, jdt), vehicle)

        def problem(start):
            sl = np.arange(start, start + width).clip(max=n - 1)
            return _Problem(vehicle=veh, speed=jnp.full((width,), speed, jdt), gd=jnp.full((width,), gd, jdt),
                            keys=seed_keys(seed_ids[sl]), contact=jnp.full((width,), contact, jdt),
                            cutoff=jnp.asarray(cutoff, jdt), wk=wkf, cfg=cfg, env=env)

        batches = [problem(s) for s in starts]
        static = (tuple(names), tuple(outputs), mode)
        compiled = _jacobian.lower(batches[0], *static).compile()

        def run(i):
            take = slice(0, min(width, n - starts[i]))
            return [np.asarray(x)[..., take] for x in compiled(batches[i], *static)]

        done = run_batches(run, len(starts), workers)
    y, jac, finite = (np.concatenate([d[k] for d in done], axis=-1).astype(float) for k in range(3))
    failed = ~finite.astype(bool) | ~np.all(np.isfinite(jac), axis=(0, 1)) | ~np.all(np.isfinite(y), axis=0)
    return seed_ids, y, jac, failed


def _ratio_stats(num, den, failed):
    """Ratio of seed means mean(num)/mean(den) and its delta-method standard error.

    num (..., N), den (N,) or broadcastable; seeds with ``failed`` are left out."""
    ok = ~failed
    n = int(ok.sum())
    if n < 2:
        raise InputError(f"need at least 2 seeds that did not fail; got {n}")
    num, den = np.asarray(num)[..., ok], np.broadcast_to(den, np.shape(num))[..., ok]
    d = den.mean(-1)
    r = num.mean(-1) / d
    z = (num - r[..., None] * den) / d[..., None]
    return r, z.std(-1, ddof=1) / np.sqrt(n)


def _mean_sem(x, failed):
    x = np.asarray(x)[..., ~failed]
    return x.mean(-1), x.std(-1, ddof=1) / np.sqrt(x.shape[-1])


# --------------------------------------------------------------------------------------
# elasticities


@dataclasses.dataclass
class SensitivityResult:
    """Elasticities d ln(metric) / d ln(parameter) at one operating point.

    ``values[o, s]`` is output o (``outputs[o]`` = (metric, point)) of seed s and
    ``derivatives[o, p, s]`` its derivative d value / d ln(parameter p) (same units as the
    metric). ``elasticity`` / ``elasticity_sem`` (O, P) are seed-averaged with standard errors;
    seeds in ``failed`` are left out. ``nominal`` holds each parameter's value (SI; NaN for a
    whole damper table).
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

    @property
    def mean(self) -> np.ndarray:
        """Seed mean of every output (O,), in the metric's units."""
        return _mean_sem(self.values, self.failed)[0]

    @property
    def sem(self) -> np.ndarray:
        return _mean_sem(self.values, self.failed)[1]

    @property
    def elasticity(self) -> np.ndarray:
        return _ratio_stats(self.derivatives, self.values[:, None, :], self.failed)[0]

    @property
    def elasticity_sem(self) -> np.ndarray:
        return _ratio_stats(self.derivatives, self.values[:, None, :], self.failed)[1]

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
        }

    def rows(self) -> list[dict]:
        """One row per parameter: its nominal value and every output's elasticity +- sem."""
        e, s = self.elasticity, self.elasticity_sem
        out = []
        for j, p in enumerate(self.parameters):
            row = {"parameter": p, "nominal": float(self.nominal[j])}
            for o, (m, pt) in enumerate(self.outputs):
                row[f"{m}[{pt}]"] = float(e[o, j])
                row[f"{m}[{pt}]_sem"] = float(s[o, j])
            out.append(row)
        return out

    def table(self) -> str:
        """A fixed-width text table of the elasticities (rows parameters, columns outputs)."""
        e, s = self.elasticity, self.elasticity_sem
        heads = [f"{_SHORT.get(m, m)}[{pt}]" for m, pt in self.outputs]
        w = max(len(p) for p in self.parameters) + 2
        col = max(18, max(len(h) for h in heads) + 2)
        lines = ["d ln(metric) / d ln(parameter), mean +- sem over seeds",
                 "parameter".ljust(w) + "".join(h.rjust(col) for h in heads)]
        for j, p in enumerate(self.parameters):
            lines.append(p.ljust(w) + "".join(f"{e[o, j]:+.3f}±{s[o, j]:.3f}".rjust(col) for o in range(len(heads))))
        lines.append("value".ljust(w) + "".join(f"{m:.4g}".rjust(col) for m in self.mean))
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
    duration: float = 50.0,
    **kw,
) -> SensitivityResult:
    """Elasticities d ln(metric) / d ln(parameter) of the seed-averaged metrics, by AD.

    **Arguments** (SI): ``vehicle``; ``speed`` (m/s); ``gd`` (Gd(n0), m^3); ``parameters``:
    names from ``parameter_names(vehicle)`` (default all, including ``speed`` and ``gd``);
    ``metrics``: per-corner metric names or ``awz_m_s2`` (see ``ehsa_jax.simulate``);
    ``mode``: "forward" (one tangent per parameter), "reverse" (one backward pass per
    output) or "auto" (default: the cheaper of the two for the requested parameters and
    outputs, from the costs measured in benchmarks/bench_gradients.py); ``seeds``, ``seed``, ``duration`` (s) and the other
    keywords of ``ehsa_jax.simulate`` (dt, warmup, wk, cutoff, contact_loss, envelope, dtype,
    batch_size, chunk, workers).

    Memory is bounded by one chunk of steps whatever the duration (the chunks are
    checkpointed and recomputed in the backward pass).
    """
    names = parameter_names(vehicle, kw.get("envelope", False))
    if parameters is not None:
        for p in parameters:
            check_choice("parameter", p, names)
        names = tuple(parameters)
    outputs = _outputs(vehicle, metrics)
    check_choice("mode", mode, MODES)
    if mode == "auto":
        mode = _auto_mode(len(names), len(outputs))
    t0 = time.perf_counter()
    seed_ids, y, jac, failed = _evaluate(vehicle, speed, gd, names, outputs, mode, seeds=seeds, seed=seed,
                                         duration=duration, **kw)
    nominal = np.array([{"speed": float(speed), "gd": float(gd)}.get(p, np.nan) for p in names])
    leaf = dict(zip(_leaf_names(vehicle), jax.tree.leaves(vehicle)))
    for j, p in enumerate(names):
        if p in leaf and np.ndim(leaf[p]) == 0:
            nominal[j] = float(np.asarray(leaf[p]))
    inputs = dict(speed_m_s=float(speed), gd_m3=float(gd), iso_class=classify(float(gd)), seeds=int(seed_ids.size),
                  seed=int(seed_ids[0]), duration_s=float(duration),
                  model="full" if isinstance(vehicle, FullCar) else "quarter",
                  **{k: v for k, v in kw.items() if isinstance(v, (int, float, str, bool))})
    return SensitivityResult(parameters=names, nominal=nominal, outputs=outputs, values=y, derivatives=jac,
                             seeds=seed_ids, failed=failed, inputs=inputs, mode=mode,
                             seconds=time.perf_counter() - t0)


def _auto_mode(n_parameters: int, n_outputs: int) -> str:
    """Forward mode costs one tangent per parameter, reverse one cotangent per output."""
    return "forward" if n_parameters <= FORWARD_MAX_PARAMETERS * n_outputs else "reverse"


# --------------------------------------------------------------------------------------
# one-at-a-time sweeps (report section 7.2)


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
        r, s = _ratio_stats(np.moveaxis(self.values, 0, 1), self.values[i0][:, None, :], failed)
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


def _with_factor(vehicle, parameter: str, factor: float):
    names = _leaf_names(vehicle)
    flat, treedef = jax.tree.flatten(vehicle)
    j = names.index(parameter)
    flat[j] = jnp.asarray(flat[j]) * factor
    return jax.tree.unflatten(treedef, flat)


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
    duration: float = 50.0,
    gradient: bool = True,
    **kw,
) -> OneAtATimeResult:
    """Scale one parameter (a name of ``parameter_names(vehicle)``) by each factor, all the
    factors and seeds in one vectorised ``simulate`` call on common seeds; with ``gradient``
    also its AD elasticities at the nominal point on the same seeds (the tangent lines).

    ``speed`` m/s, ``gd`` m^3, ``duration`` s; other keywords go to ``simulate``.
    """
    from .._simulate import simulate

    check_choice("parameter", parameter, parameter_names(vehicle, kw.get("envelope", False)))
    f = np.asarray(factors, dtype=float)
    if f.ndim != 1 or f.size < 2 or np.any(f <= 0) or not np.any(np.isclose(f, 1.0)):
        raise InputError(f"factors must be positive, at least 2, and include 1.0; got {list(factors)}")
    outputs = _outputs(vehicle, metrics)
    sp, g = np.full(f.size, float(speed)), np.full(f.size, float(gd))
    if parameter == "speed":
        sp, cars = sp * f, vehicle
    elif parameter == "gd":
        g, cars = g * f, vehicle
    else:
        cars = [_with_factor(vehicle, parameter, x) for x in f]
    res = simulate(cars, sp, g, seeds=seeds, seed=seed, duration=duration, **kw)
    full = isinstance(vehicle, FullCar)
    cols = {k: np.moveaxis(v, -1, 0).reshape(v.shape[-1], -1) for k, v in res.metrics.items()}  # (points, F*N)
    vals = np.asarray(_reduce(cols, outputs, full)).reshape(len(outputs), f.size, -1)
    e = es = None
    if gradient:
        sens = sensitivity(vehicle, speed, gd, parameters=(parameter,), metrics=metrics, seeds=res.seeds,
                           duration=duration, mode="forward", **kw)
        # the same seeds as the ratios: those that finished at every factor
        e, es = _ratio_stats(sens.derivatives[:, 0, :], sens.values, sens.failed | np.any(res.failed, axis=0))
    inputs = dict(res.inputs, speed_m_s=float(speed), gd_m3=float(gd))
    return OneAtATimeResult(parameter=parameter, factors=f, outputs=outputs, values=np.moveaxis(vals, 1, 0),
                       failed=res.failed, elasticity=e, elasticity_sem=es, inputs=inputs)


# --------------------------------------------------------------------------------------
# calibration (report section 8.3)


@dataclasses.dataclass
class CalibrationResult:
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

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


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
    duration: float = 50.0,
    tol: float = 1e-4,
    max_iter: int = 12,
    **kw,
) -> CalibrationResult:
    """Find Gd (m^3) such that the seed mean of ``metric`` at ``point`` equals ``target`` (in
    the metric's unit) at ``speed`` (m/s): Newton's method on ln Gd with the exact AD slope
    d ln(metric)/d ln(Gd) of the seed-averaged metric (forward mode, one tangent), on common
    road seeds so the root is that of a smooth deterministic function. Stops when the relative
    mismatch is below ``tol``. The report's section 8.3: RMS front damper velocity 0.0301 m/s
    at 55.44 km/h.
    """
    check_choice("metric", metric, METRICS)
    check_choice("point", point, metric_points(vehicle, metric))
    check_positive("target", target)
    check_roughness(gd0)
    max_iter = check_int("max_iter", max_iter)
    outputs = (metric, point)
    others = tuple(o for o in _outputs(vehicle, DEFAULT_METRICS + ("power_rms_W",)) if o != outputs)
    outs = (outputs,) + others
    log_gd, history = math.log(gd0), []
    for it in range(1, max_iter + 1):
        gd = math.exp(log_gd)
        ids, y, jac, failed = _evaluate(vehicle, speed, gd, ("gd",), outs, "forward", seeds=seeds, seed=seed,
                                        duration=duration, **kw)
        m, m_sem = _mean_sem(y[0], failed)
        e = float(_ratio_stats(jac[0, 0], y[0], failed)[0])
        history.append((gd, float(m)))
        if not (np.isfinite(m) and np.isfinite(e) and e > 0):
            raise InputError(f"calibration failed: {metric} at {point} does not grow with Gd (value {m}, slope {e})")
        if abs(m / target - 1.0) < tol:
            break
        log_gd += float(np.clip(math.log(target / m) / e, -3.0, 3.0))  # Newton step, at most x20
    else:
        raise InputError(f"calibration did not converge in max_iter = {max_iter} iterations; last {history[-1]}")
    mu, se = _mean_sem(y, failed)
    predicted = {f"{mm}[{pp}]": {"mean": float(a), "sem": float(b)} for (mm, pp), a, b in zip(outs, mu, se)}
    inputs = dict(speed_m_s=float(speed), seeds=int(ids.size), seed=int(ids[0]), duration_s=float(duration),
                  **{k: v for k, v in kw.items() if isinstance(v, (int, float, str, bool))})
    return CalibrationResult(gd_m3=gd, gd_sem_m3=gd * float(m_sem) / float(m) / e, iso_class=classify(gd),
                             metric=metric, point=point, target=float(target), simulated=float(m),
                             simulated_sem=float(m_sem), elasticity=e, iterations=it, history=history,
                             predicted=predicted, inputs=inputs)
