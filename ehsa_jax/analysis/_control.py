"""Controlled regenerative suspension: a feedback law for the generators' emulated resistance
(``dampers.ControlledResistance``), optimised by gradient through the Monte Carlo
(``docs/control.md``).

    maximise   P_el = sum over the dampers of E[power into storage]                  (W)
    subject to a_wz(CoG) <= awz_limit, xi_rms <= xi_rms_max at each axle
               (optionally stroke_rms <= stroke_rms_max)

over the policy's parameters (its array leaves, one copy per axle), as the design does it
(``analysis.optimise_ehsa``): seed means over common training seeds (a deterministic
sample-average problem), a log barrier -ln P_el - mu sum_j ln(1 - g_j / limit_j) minimised by
``optimistix.BFGS`` for decreasing mu, reverse-mode gradients through the checkpointed scan of
the column problem (``_problem.column_metrics``). The policy starts where it is given (it must
meet the constraints there); the start and the optimum are then evaluated on **held-out
seeds** (ids disjoint from the training ones), with standard errors and the paired difference
optimum - start on the same held-out seeds.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jax.flatten_util import ravel_pytree

from .._constants import MAX_ITERATIONS
from .._limits import seed_count
from .._stats import mean_sem
from .._validate import InputError, check_choice, check_int, check_positive, check_range
from ..comfort import COMFORT_LIMIT_M_S2
from ..dampers import AbstractPolicy, GeneratorDamper, controlled_generator, is_controlled
from ..road import Route, classify
from ..solve import RunSpec, compiler_options, run_spec
from ..vehicle import FullCar, QuarterCar
from ._design import XI_RMS_MAX
from ._parameters import reduce_outputs
from ._problem import check_point, column_metrics, set_up


def damper_fields(car) -> tuple[str, ...]:
    """The fields of ``car`` that hold its dampers: ("damper",) or ("damper_front", "damper_rear")."""
    return ("damper",) if isinstance(car, QuarterCar) else ("damper_front", "damper_rear")


def controlled_car(car: FullCar | QuarterCar, policy: AbstractPolicy, resistance_range=(0.05, 20.0), efficiency=1.0,
                   lag=0.0, accel_filter=None):
    """``car`` with every generator damper behind a ``dampers.ControlledResistance`` of
    ``policy`` (one copy per axle) within ``resistance_range`` (ohm), converter ``efficiency``,
    actuator ``lag`` (s) and wheel-accelerometer filter ``accel_filter`` (s; None: the
    converter's default, 2 ms; for a policy that reads the wheel acceleration); dampers already
    controlled are kept."""
    if not isinstance(car, (FullCar, QuarterCar)):
        raise InputError(f"vehicle must be a FullCar or QuarterCar; got {type(car).__name__}")
    if not isinstance(policy, AbstractPolicy):
        raise InputError(f"policy must be a dampers.AbstractPolicy; got {type(policy).__name__}")
    out = car
    for f in damper_fields(car):
        d = getattr(car, f)
        if is_controlled(d):
            continue
        if not isinstance(d, GeneratorDamper):
            raise InputError(f"vehicle must have generator dampers (damper 'ehsa') to control; {f} is {type(d).__name__}")
        out = eqx.tree_at(lambda c, f=f: getattr(c, f), out,
                          controlled_generator(d, policy, resistance_range, efficiency, lag,
                                               accel_filter=accel_filter))
    return out


def policy_filter(car):
    """The ``eqx.partition`` filter of a controlled car's policy parameters (its policies'
    array leaves)."""
    spec = jax.tree.map(lambda _: False, car)
    fields = damper_fields(car)
    return eqx.tree_at(lambda c: [getattr(c, f).load.policy for f in fields], spec,
                       [jax.tree.map(eqx.is_array, getattr(car, f).load.policy) for f in fields])


def _accel_filter(car) -> float | None:
    """The wheel-accelerometer filter's tau_a (s) of a controlled car whose policy reads the
    wheel acceleration, else None."""
    loads = [getattr(car, f).load for f in damper_fields(car)]
    return next((float(ld.accel_filter) for ld in loads if ld.reads_acceleration), None)


def _points(vehicle, speed, gd, route, seeds, seed):
    """(speeds (P,), gds (P,), time weights (P,), labels or None), checked."""
    if route is not None:
        if speed is not None or gd is not None:
            raise InputError("give speed and gd (one operating point) or route, not both")
        if not isinstance(route, Route):
            raise InputError(f"route must be a road.Route (road.read_route reads a file); got {type(route).__name__}")
        speeds = np.array([s.speed for s in route.segments])
        gds = np.array([s.gd for s in route.segments])
        times = np.array([s.duration for s in route.segments])
        labels = [s.name or f"segment {i + 1}" for i, s in enumerate(route.segments)]
    else:
        if speed is None or gd is None:
            raise InputError("give speed (m/s) and gd (m^3), or a route")
        speeds, gds, times, labels = np.array([float(speed)]), np.array([float(gd)]), np.ones(1), None
    for u, g in zip(speeds, gds):
        check_point("optimise_control", vehicle, float(u), float(g), seeds, seed)
    return speeds, gds, times / times.sum(), labels


@dataclasses.dataclass
class ControlResult:
    """The optimised policy and its held-out evaluation (``optimise_control``).

    ``policy`` {axle: the optimised ``dampers.AbstractPolicy``}; ``parameters`` {axle: {leaf:
    values}} (JSON); ``training`` the seed means on the training seeds at the start and the
    optimum; ``held_out`` {"start", "optimum": {output: (mean, sem)}, "difference": {output:
    (mean, sem)} of optimum - start, paired on the same held-out seeds}, outputs
    ``power_electrical_W`` (total of all dampers, W) and the constraints; ``constraints``
    {name: limit}; ``feasible_held_out``: every constraint's held-out mean <= limit + its sem;
    ``iterations`` per barrier weight; ``timing_s`` (compile, solve, evaluation);
    ``inputs``."""

    policy: dict
    parameters: dict
    training: dict
    held_out: dict
    constraints: dict
    feasible_held_out: bool
    iterations: list
    timing_s: dict
    inputs: dict

    def to_json(self) -> dict:
        out = dataclasses.asdict(self)
        out.pop("policy")
        return out


def _outputs(car, stroke: bool):
    """(outputs ((metric, point), ...), power corner weights, constraint names)."""
    if isinstance(car, QuarterCar):
        power = (("power_electrical_W", "Q"),)
        cons = (("awz_m_s2", "CoG"), ("xi_rms", "Q")) + ((("stroke_rms_m", "Q"),) if stroke else ())
        return power + cons, np.array([1.0]), cons
    power = (("power_electrical_W", "front"), ("power_electrical_W", "rear"))
    cons = (("awz_m_s2", "CoG"), ("xi_rms", "front"), ("xi_rms", "rear"))
    if stroke:
        cons += (("stroke_rms_m", "front"), ("stroke_rms_m", "rear"))
    return power + cons, np.array([2.0, 2.0]), cons


def control_outputs(problem, static, unravel, x, outs, n_points: int, n_seeds: int):
    """Per-seed outputs (O, P, n) of the column problem ``problem`` with the policy parameters
    ``unravel(x)`` combined into its vehicle's ``static`` part (the differentiable map of
    ``optimise_control``)."""
    car = eqx.combine(unravel(x), static)
    p = eqx.tree_at(lambda q: q.vehicle, problem, car)
    cols = problem.keys.shape[-1]
    m, _ = column_metrics(p, (), jnp.zeros((0, cols), problem.speed.dtype))
    return reduce_outputs(m, outs, isinstance(car, FullCar)).reshape(len(outs), n_points, n_seeds)


def _names(unravel, x, car_params) -> dict:
    """{axle: {leaf path: values}} of the policy parameters at x."""
    params = unravel(x)
    out = {}
    for f in damper_fields(car_params):
        pol = getattr(params, f).load.policy
        paths = jax.tree_util.tree_flatten_with_path(pol)[0]
        out[f] = {".".join(str(getattr(k, "name", getattr(k, "idx", k))) for k in path): np.asarray(v).tolist()
                  for path, v in paths}
    return out


def optimise_control(
    car: FullCar | QuarterCar,
    policy: AbstractPolicy,
    speed: float | None = None,
    gd: float | None = None,
    *,
    route: Route | None = None,
    resistance_range: tuple[float, float] = (0.05, 20.0),
    efficiency: float = 1.0,
    lag: float = 0.0,
    accel_filter: float | None = None,
    awz_limit: float = COMFORT_LIMIT_M_S2,
    xi_rms_max: float = XI_RMS_MAX,
    stroke_rms_max: float | None = None,
    seeds: int = 8,
    held_out_seeds: int = 8,
    seed: int = 0,
    duration: float = 10.0,
    barrier: Sequence[float] = (1e-2, 1e-3),
    rtol: float = 1e-5,
    max_steps: int = 30,
    dtype: str = "float64",
    spec: RunSpec | None = None,
    **kw,
) -> ControlResult:
    """Optimise the feedback ``policy`` (``dampers.AbstractPolicy``: its array leaves, one copy
    per axle) of the generator dampers of ``car`` (full or quarter car, damper "ehsa"), each
    behind a ``dampers.ControlledResistance`` within ``resistance_range`` (R_min, R_max) ohm of
    converter ``efficiency``, actuator ``lag`` (s) and, for a policy that reads the wheel
    acceleration (``dampers.AbstractPolicy.reads_acceleration``), wheel-accelerometer filter
    ``accel_filter`` tau_a (s; None: 2 ms), to maximise the electrical power into
    storage at ``speed`` (m/s) and ``gd`` (m^3), or its time-weighted mean over ``route``,
    subject to a_wz(CoG) <= ``awz_limit`` (m/s^2), RMS xi <= ``xi_rms_max`` at each axle (and
    RMS stroke <= ``stroke_rms_max``, m, when given) on every point; ``seeds`` training seeds
    (ids seed ..) and ``held_out_seeds`` evaluation seeds (the next ids) x ``duration`` s.

    The policy must meet the constraints where it starts (``dampers.make_policy`` gives the
    passive law of the car's own resistance). Contact loss and the tyre envelope are off, as
    in the design. ``spec`` and/or its fields as keywords set the run.
    """
    check_choice("dtype", dtype, ("float32", "float64"))
    spec = run_spec(spec, duration=duration, dtype=dtype, **kw).replace(contact_loss=False, envelope=False)
    n_train = seed_count(seeds, seed)
    n_held = check_int("held_out_seeds", held_out_seeds, lo=2, hi=100000)
    if n_train < 2:
        raise InputError(f"seeds must be a count >= 2; got {seeds!r}")
    max_steps = check_int("max_steps", max_steps, hi=MAX_ITERATIONS)
    check_range("rtol", rtol, 1e-15, 0.1)
    barrier = np.atleast_1d(np.asarray(check_positive("barrier", barrier), float)).ravel().tolist()
    check_positive("awz_limit", awz_limit, "m/s^2")
    check_positive("xi_rms_max", xi_rms_max)
    if stroke_rms_max is not None:
        check_positive("stroke_rms_max", stroke_rms_max, "m")
    vehicle = controlled_car(car, policy, resistance_range, efficiency, lag, accel_filter)
    speeds, gds, weights, labels = _points(vehicle, speed, gd, route, seeds, seed)
    n_p = speeds.size
    outs, corners, cons = _outputs(vehicle, stroke_rms_max is not None)
    limits = np.array([{"awz_m_s2": awz_limit, "xi_rms": xi_rms_max, "stroke_rms_m": stroke_rms_max or 0.0}[m]
                       for m, _ in cons])
    n_power = len(corners)
    train_ids = np.arange(seed, seed + n_train)
    held_ids = np.arange(seed + n_train, seed + n_train + n_held)
    setup = set_up(vehicle, float(speeds.min()), float(gds.max()), seeds=train_ids.tolist(), seed=0, spec=spec,
                   n_sets=n_p, entry="optimise_control")
    held = set_up(vehicle, float(speeds.min()), float(gds.max()), seeds=held_ids.tolist(), seed=0, spec=spec,
                  n_sets=n_p, entry="optimise_control")
    jdt = setup.jdt
    timing = {}
    with jax.enable_x64(dtype == "float64"):
        problem = setup.problem(vehicle, speeds, gds)
        held_problem = held.problem(vehicle, speeds, gds)
        params, static = eqx.partition(problem.vehicle, policy_filter(problem.vehicle))
        x0_raw, unravel_raw = ravel_pytree(params)
        leaves = jax.tree.leaves(params)
        scale = jnp.concatenate([jnp.full((np.size(v),), max(float(jnp.max(jnp.abs(v))), 1e-3) if np.size(v) and
                                          float(jnp.max(jnp.abs(v))) > 0 else 1.0, jdt) for v in leaves])

        def unravel(x):
            return unravel_raw(x * scale)

        x0 = (x0_raw / scale).astype(jdt)
        weights_j, corners_j, lim_j = (jnp.asarray(v, jdt) for v in (weights, corners, limits))

        @eqx.filter_jit
        def per_seed(x, prob, n):  # (O, P, n)
            return control_outputs(prob, static, unravel, x, outs, n_p, n)

        def means(x, prob, n):
            return jnp.mean(control_outputs(prob, static, unravel, x, outs, n_p, n), axis=-1)

        def total_power(y):  # (O, P, ...) -> total electrical power, time-weighted over the points
            return jnp.tensordot(weights_j, jnp.tensordot(corners_j, y[:n_power], axes=1), axes=1)

        def objective(x, args):
            prob, mu = args
            y = means(x, prob, n_train)
            slack = 1.0 - y[n_power:] / lim_j[:, None]
            return -jnp.log(total_power(y)) - mu * jnp.sum(jnp.log(jnp.where(slack > 0, slack, jnp.nan)))

        solver = optx.BFGS(rtol=rtol, atol=rtol)

        @eqx.filter_jit
        def solve(x, prob, mu):
            sol = optx.minimise(objective, solver, x, args=(prob, mu), max_steps=max_steps, throw=False)
            return sol.value, sol.stats["num_steps"], sol.result == optx.RESULTS.successful, means(sol.value, prob, n_train)

        t0 = time.perf_counter()
        y_start = np.asarray(per_seed(x0, problem, n_train)).mean(axis=-1)
        bad = ~(y_start[n_power:] < limits[:, None])
        if np.any(bad) or not np.all(np.isfinite(y_start)):
            i = int(np.argmax(np.max(y_start[n_power:] / limits[:, None], axis=1)))
            m, p = cons[i]
            raise InputError(f"the starting policy does not meet the constraints on the training seeds: {m}[{p}] = "
                             f"{float(np.max(y_start[n_power + i])):.4g} > {limits[i]:.4g} (start from a feasible "
                             f"policy, e.g. dampers.make_policy('passive', generator, R) at a feasible R, or loosen it)")
        compiled = solve.lower(x0, problem, jnp.asarray(barrier[0], jdt)).compile(compiler_options())
        timing["compile"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        x, history = x0, []
        for mu in barrier:
            x_new, steps, ok, y = compiled(x, problem, jnp.asarray(mu, jdt))
            y = np.asarray(y)
            accepted = bool(np.all(np.isfinite(y)) and np.all(y[n_power:] < limits[:, None]))
            if accepted:
                x = x_new
            history.append({"barrier": float(mu), "steps": int(steps), "converged": bool(ok), "accepted": accepted,
                            "power_electrical_W": float(total_power(jnp.asarray(y)))})
        timing["solve"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        y_opt_train = np.asarray(per_seed(x, problem, n_train)).mean(axis=-1)
        ys = {k: np.asarray(per_seed(v, held_problem, n_held)) for k, v in (("start", x0), ("optimum", x))}
        timing["held_out"] = time.perf_counter() - t0
        names = _names(unravel, x, params)
        optimum = eqx.combine(unravel(x), static)
    optimum_policies = {f: getattr(optimum, f).load.policy for f in damper_fields(optimum)}

    def label(m, p, j):
        return f"{m}[{p}]" if labels is None else f"{m}[{p}] @ {labels[j]}"

    def summary(y):  # per-seed (O, P, n) -> {output: (mean, sem)}
        total = np.tensordot(weights, np.tensordot(corners, y[:n_power], axes=1), axes=1)
        out = {"power_electrical_W": tuple(float(v) for v in mean_sem(total))}
        for i, (m, p) in enumerate(cons):
            for j in range(n_p):
                out[label(m, p, j)] = tuple(float(v) for v in mean_sem(y[n_power + i, j]))
        return out

    def train_summary(y):
        out = {"power_electrical_W": float(np.tensordot(weights, np.tensordot(corners, y[:n_power], axes=1), axes=1))}
        for i, (m, p) in enumerate(cons):
            for j in range(n_p):
                out[label(m, p, j)] = float(y[n_power + i, j])
        return out

    held_out = {k: summary(v) for k, v in ys.items()}
    held_out["difference"] = summary(ys["optimum"] - ys["start"])
    held_out["difference"].pop("power_electrical_W")
    diff_power = (np.tensordot(weights, np.tensordot(corners, ys["optimum"][:n_power] - ys["start"][:n_power], axes=1),
                               axes=1))
    held_out["difference"]["power_electrical_W"] = tuple(float(v) for v in mean_sem(diff_power))
    constraints = {label(m, p, j): float(limits[i]) for i, (m, p) in enumerate(cons) for j in range(n_p)}
    feasible = all(held_out["optimum"][k][0] <= lim + held_out["optimum"][k][1] for k, lim in constraints.items())
    point = (dict(speed_m_s=float(speeds[0]), gd_m3=float(gds[0]), iso_class=classify(float(gds[0]))) if route is None
             else dict(route=route.name, speed_m_s=speeds.tolist(), gd_m3=gds.tolist(), time_share=weights.tolist()))
    inputs = dict(**point, policy=type(policy).__name__, car=type(car).__name__, training_seeds=train_ids.tolist(),
                  held_out_seeds=held_ids.tolist(), duration_s=float(spec.duration), dt_s=float(spec.dt),
                  resistance_range_ohm=[float(v) for v in resistance_range], efficiency=float(efficiency),
                  lag_s=float(lag), accel_filter_s=_accel_filter(vehicle), awz_limit_m_s2=float(awz_limit),
                  xi_rms_max=float(xi_rms_max),
                  stroke_rms_max_m=None if stroke_rms_max is None else float(stroke_rms_max), dtype=dtype,
                  barrier=barrier)
    return ControlResult(
        policy=optimum_policies,
        parameters=names,
        training={"start": train_summary(y_start), "optimum": train_summary(y_opt_train)},
        held_out=held_out,
        constraints=constraints,
        feasible_held_out=bool(feasible),
        iterations=history,
        timing_s=timing,
        inputs=inputs,
    )
