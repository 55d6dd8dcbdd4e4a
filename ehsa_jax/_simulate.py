"""Monte Carlo ride simulation: road -> vehicle -> comfort -> metrics, integrated with diffrax.

The work is laid out batch-last: every array carries the columns (road seeds x parameter sets)
on its last axis, which vectorises far better on the CPU than vmap's leading batch axis. A run
is a ``lax.scan`` over chunks of ``chunk`` steps; each chunk draws its road (see ``road.py``)
and integrates the vehicle, the Wk filters and the metric integrals with one
``diffrax.diffeqsolve`` (``solver.MonitoredRK4``: classical RK4, fixed steps on the road grid;
the linear Wk filters take the same RK4 step as one precomputed linear map of their states and
the four stage body accelerations, ``comfort.DiscreteWk``). Integrals of the metrics are
accumulated beside the state (reset every chunk, so float32 keeps its precision), as are the
extrema and the first constraint crossings. No trajectory is kept unless
``record=True``.

Metrics (per corner unless stated), over the measured window after ``warmup``:

* ``power_mean_W``: mean of F_d v_d, the harvestable mean damper power;
* ``power_rms_W``: sqrt(mean((F_d v_d)^2)), the RMS of the instantaneous power (not a power);
* ``power_electrical_W``: mean power delivered to the electrical load (generator dampers);
* ``tyre_power_W``: mean power the tyre feeds into the wheel (= road power when stationary);
* ``damper_velocity_rms_m_s``, ``stroke_rms_m``, ``stroke_min_m``, ``stroke_max_m``;
* ``xi_rms``, ``xi_max``: road-holding index k_T (z_u - z_g) / W (eq. 20);
* ``awz_m_s2``: ISO 2631 weighted RMS vertical acceleration at the CoG and above each corner.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .comfort import COMFORT_LIMIT_M_S2, WK_KINDS, DiscreteWk, WkFilter, wk_discrete
from .road import DEFAULT_CUTOFF, Road, envelope_steps, history_length, seed_keys
from .solve import MonitoredRK4
from ._validate import (
    InputError,
    check_choice,
    check_int,
    check_nonnegative,
    check_positive,
    check_roughness,
    rk4_stable_dt,
)
from .vehicle import (
    CornerModel,
    PointMetrics,
    FullCar,
    QuarterCar,
    RideState,
    body_wheel,
    check_vehicle,
    corner_model,
    equilibrium,
    linear_matrices,
    ride_accelerations,
    ride_forces,
)

PER_CORNER = (
    "power_mean_W",
    "power_rms_W",
    "power_electrical_W",
    "tyre_power_W",
    "damper_velocity_rms_m_s",
    "stroke_rms_m",
    "stroke_min_m",
    "stroke_max_m",
    "xi_rms",
    "xi_max",
)
CONSTRAINTS = ("none", "xi", "stroke", "awz")


class Settings(eqx.Module):
    """Static settings of one compiled run (all fields static)."""

    dt: float = eqx.field(static=True)
    chunk: int = eqx.field(static=True)
    warm_steps: int = eqx.field(static=True)
    n_steps: int = eqx.field(static=True)
    history: int = eqx.field(static=True)
    contact_loss: bool = eqx.field(static=True)
    record: bool = eqx.field(static=True)
    forward_mode: bool = eqx.field(static=True, default=False)
    """True: integrate with ``diffrax.ForwardMode`` (for ``jax.jvp``/``jacfwd``); False: a
    checkpointed reverse-mode adjoint (for ``jax.grad``/``vjp``), memory bounded by one chunk."""
    scan: bool = eqx.field(static=True, default=False)
    """True (differentiated runs): values from ``diffeqsolve``'s loop, derivatives through the
    same solver steps in a ``lax.scan`` with per-step checkpoints (see ``_integrate``)."""

    @property
    def n_chunks(self) -> int:
        """Whole chunks of the run (warm-up + measured steps)."""
        return (self.warm_steps + self.n_steps) // self.chunk

    @property
    def remainder(self) -> int:
        return (self.warm_steps + self.n_steps) % self.chunk


def _lerp(road, t):
    """Road heights at time t (in steps) from ``road = (zg, origin)``: grid values zg
    (nc, m, n) at steps origin, origin+1, ..., or a pair (zg at origin, zg at origin + 1)."""
    zg, origin = road
    t = t - origin
    if isinstance(zg, tuple):  # the two samples bracketing one step (the scan's steps)
        z0, z1 = zg
        return z0 + t.astype(z0.dtype) * (z1 - z0)
    i = jnp.clip(jnp.floor(t).astype(jnp.int32), 0, zg.shape[1] - 2)
    frac = (t - i).astype(zg.dtype)
    z0 = jax.lax.dynamic_index_in_dim(zg, i, axis=1, keepdims=False)
    z1 = jax.lax.dynamic_index_in_dim(zg, i + 1, axis=1, keepdims=False)
    return z0 + frac * (z1 - z0)


def _make_evaluate(dt: float, contact_loss: bool):
    """Vector field of the ride model (time counted in steps) and the step-end quantities the
    monitor and the Wk filters need (``aux["u"]``: heave, pitch, roll accelerations)."""

    def evaluate(t, ride: RideState, args):
        model, _, zg, _ = args
        f = ride_forces(model, ride, _lerp(zg, t), contact_loss)
        ab, au = ride_accelerations(model, f)
        accel = (ab, au) if isinstance(ride.v, tuple) else jnp.concatenate([ab, au], axis=0)
        dx = jax.tree.map(lambda x: dt * x, RideState(q=ride.v, v=accel))
        return dx, dict(f, u=ab, au=au)

    return evaluate


def _update_wk(x, stages, args):
    """Wk filter states one RK4 step on, from the body accelerations of the four ride stages
    (``DiscreteWk``, scheme "rk4": the coupled RK4 step, as one precomputed linear map)."""
    return args[1].step(x, *stages)


def _monitor(t, ride: RideState, x, f, args):
    """Step-end outputs folded into the run statistics by ``MonitoredRK4``."""
    model, wk, _, start = args
    p = f["fd"] * f["vd"]
    aw = wk.output(x)  # (nb, n) weighted heave, pitch, roll accelerations
    lim_c, lim_e = model.stroke_compression_limit, model.stroke_extension_limit
    out = {
        "sum": dict(
            power=p,
            power_sq=p**2,
            vd_sq=f["vd"] ** 2,
            xi_sq=f["xi"] ** 2,
            stroke_sq=f["stroke"] ** 2,
            tyre_power=f["ft"] * body_wheel(ride.v, model.n_body)[1],
            aw=aw[:, None] * aw[None, :],
        ),
        "max": dict(xi=f["xi"], stroke=f["stroke"]),
        "min": dict(stroke=f["stroke"]),
        "first": dict(
            xi=jnp.any(f["xi"] >= 1.0, axis=0),
            stroke=jnp.any((f["stroke"] > lim_c) | (f["stroke"] < -lim_e), axis=0),
        ),
    }
    # only the measured window counts: steps before ``start`` (the warm-up) are masked
    m = t >= start
    return {
        "sum": jax.tree.map(lambda x: jnp.where(m, x, 0.0), out["sum"]),
        "max": jax.tree.map(lambda x: jnp.where(m, x, -jnp.inf), out["max"]),
        "min": jax.tree.map(lambda x: jnp.where(m, x, jnp.inf), out["min"]),
        "first": jax.tree.map(lambda x: x & m, out["first"]),
    }


def _make_recorder(evaluate):
    def fn(t, state, args):
        ride, x, _ = state
        _, f = evaluate(t, ride, args)
        return dict(
            stroke=f["stroke"], xi=f["xi"], vd=f["vd"], fd=f["fd"], power=f["fd"] * f["vd"], zg=_lerp(args[2], t),
            ft=f["ft"], body_acc=f["u"], wheel_acc=f["au"], aw=args[1].output(x), q=ride.q, v=ride.v,
        )

    return fn


class _Stats(eqx.Module):
    """Running statistics over the measured window (time in steps after warm-up)."""

    acc: dict
    finite: Array


def _merge(stats: _Stats, acc: dict, offset) -> _Stats:
    """Fold a chunk's accumulator (times in chunk steps) into the run statistics."""
    merged = dict(
        sum=jax.tree.map(jnp.add, stats.acc["sum"], acc["sum"]),
        max=jax.tree.map(jnp.maximum, stats.acc["max"], acc["max"]),
        min=jax.tree.map(jnp.minimum, stats.acc["min"], acc["min"]),
        first=jax.tree.map(lambda a, b: jnp.minimum(a, b + offset), stats.acc["first"], acc["first"]),
    )
    return _Stats(merged, stats.finite)


def _chunk(carry, k0, length, model, wk, road, cfg: Settings):
    """Integrate ``length`` steps from step k0; fold the chunk into the running statistics."""
    (ride, x), rs, stats = carry
    n = ride.q.shape[-1]
    rs, front, rear = road.advance(rs, k0, length, cfg.dt)
    zg = jnp.stack([(rear if r else front)[tr] for tr, r in zip(model.tracks, model.rear)])
    start = jnp.asarray(cfg.warm_steps - k0, ride.q.dtype)
    args = (model, wk, (zg, 0), start)
    evaluate = _make_evaluate(cfg.dt, cfg.contact_loss)
    acc0 = _empty_acc(evaluate, ride, x, args)
    solver = MonitoredRK4(evaluate, _update_wk, _monitor)
    if cfg.scan and not cfg.record:
        ride1, x1, acc = _integrate(solver, length, (ride, x, acc0), model, wk, zg, start)
        y1 = (ride1, x1)
        ok = jnp.asarray(True)
    else:
        if cfg.record:
            saveat = diffrax.SaveAt(subs=[diffrax.SubSaveAt(t1=True), diffrax.SubSaveAt(steps=True, fn=_make_recorder(evaluate))])
        else:
            saveat = diffrax.SaveAt(t1=True)
        adjoint = diffrax.ForwardMode() if cfg.forward_mode else diffrax.RecursiveCheckpointAdjoint(checkpoints=length)
        sol = _solve(solver, length, (ride, x, acc0), args, saveat, adjoint)
        ys = sol.ys[0] if cfg.record else sol.ys
        ride1, x1, acc = jax.tree.map(lambda v: v[0], ys)
        y1 = (ride1, x1)
        ok = sol.result == diffrax.RESULTS.successful
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(v.reshape(-1, n)), axis=0) for v in jax.tree.leaves(y1)]), axis=0)
    finite = finite & ok
    offset = jnp.asarray(k0 - cfg.warm_steps, ride.q.dtype)
    stats = _merge(stats, acc, offset)
    stats = _Stats(stats.acc, stats.finite & finite)
    return (y1, rs, stats), (sol.ys[1] if cfg.record else None)


def _solve(solver, length: int, y0, args, saveat, adjoint):
    """``length`` unit steps of ``solver`` from y0 with ``diffrax.diffeqsolve``."""
    return diffrax.diffeqsolve(
        solver.term(), solver, t0=0.0, t1=float(length), dt0=1.0, y0=y0, args=args, saveat=saveat,
        stepsize_controller=diffrax.ConstantStepSize(), adjoint=adjoint, max_steps=length, throw=False,
    )


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1))
def _integrate(solver, length: int, y0, model, wk, zg, start):
    """The chunk's steps, (ride, x, acc) at its end: values from ``diffeqsolve``'s loop (the
    fastest forward run), derivatives from the same steps in the checkpointed scan
    (``_scan_steps``, 5-10x cheaper in reverse mode). Under the chunk checkpoint of
    ``run_columns`` the forward pass then runs ``diffeqsolve`` and the backward pass recomputes
    the chunk in the scan."""
    ride, x, acc = y0
    split = isinstance(x, tuple)  # the scan's Wk states are a tuple: diffeqsolve is fastest on one array
    sol = _solve(solver, length, (ride, jnp.stack(x) if split else x, acc), (model, wk, (zg, 0), start),
                 diffrax.SaveAt(t1=True), diffrax.RecursiveCheckpointAdjoint(checkpoints=length))
    ride1, x1, acc1 = jax.tree.map(lambda v: v[0], sol.ys)
    return ride1, tuple(x1) if split else x1, acc1


@_integrate.defjvp
def _integrate_jvp(solver, length, primals, tangents):
    _, dout = jax.jvp(functools.partial(_scan_steps, solver, length), primals, tangents)
    return _integrate(solver, length, *primals), dout


def _empty_acc(evaluate, ride, x, args) -> dict:
    """The run statistics' initial accumulator (shapes from one monitor evaluation)."""
    shapes = jax.eval_shape(lambda: _monitor(0.0, ride, x, evaluate(0.0, ride, args)[1], args))
    return MonitoredRK4.empty(shapes)


def _scan_steps(solver, length: int, y0, model, wk, zg, start):
    """The chunk's ``length`` steps of ``solver`` in a ``lax.scan``, one checkpoint per step.

    Same arithmetic as ``diffeqsolve`` with constant unit steps. Reverse-mode AD of
    ``diffeqsolve``'s loop adds a cotangent of the whole chunk road ``zg`` at every step
    (O(length^2) per chunk) on top of its per-step bookkeeping; here each step reads its two
    road samples as scan inputs, whose cotangents are stacked, and recomputes one step in
    the backward pass. Memory: one carry per step of the chunk. Returns (ride, x, acc).
    """
    term = solver.term()
    pairs = (jnp.moveaxis(zg[:, :-1], 1, 0), jnp.moveaxis(zg[:, 1:], 1, 0))  # each (L, nc, n)
    k = jnp.arange(length)
    # the ride state split into body and wheel arrays: the transposed steps then need no pads
    # of slices (~20 % fewer kernels per backward step)
    ride, x, acc = y0
    y0 = (ride.split(model.n_body), x, acc)

    def args_at(kk, pair):
        return (model, wk, (pair, kk.astype(pair[0].dtype)), start)

    state = solver.init(term, 0.0, 1.0, y0, args_at(k[0], (zg[:, 0], zg[:, 1])))

    @functools.partial(jax.checkpoint, prevent_cse=False)
    def body(carry, xs):
        y, st = carry
        kk, pair = xs
        t0 = kk.astype(pair[0].dtype)
        y, _, _, st, _ = solver.step(term, t0, t0 + 1, y, args_at(kk, pair), st, False)
        return (y, st), None

    ((ride1, x1, acc1), _), _ = jax.lax.scan(body, (y0, state), (k, pairs))
    return ride1.joined(), x1, acc1


def initial_state(model: CornerModel, wk: DiscreteWk, road: Road, history: int, dt: float):
    """((ride state, Wk states), road state) at step 0: the car at rest in static equilibrium on
    the road its wheels see (the rear wheels on the bridge sample D steps back), Wk states
    zero (n_states, n_body, n); ``history`` steps of road kept, step ``dt`` s."""
    dtype = model.tyre_rate.dtype
    n = road.keys.shape[-1]
    rs = road.init(history, dt, dtype)
    d_int = jnp.broadcast_to(road.constants(dt)[3], (n,))
    rear0 = jnp.take_along_axis(rs.bridge, (rs.bridge.shape[1] - 1 - d_int)[None, None, :], axis=1)[:, 0]
    zg0 = jnp.stack([rear0[tr] if r else rs.front[tr, -1] for tr, r in zip(model.tracks, model.rear)])
    q0 = equilibrium(model, zg0).astype(dtype)
    return (RideState(q0, jnp.zeros_like(q0)), jnp.zeros((wk.n_states, model.n_body, n), dtype)), rs


def run_columns(model: CornerModel, wk: DiscreteWk, road: Road, cfg: Settings):
    """Simulate one batch of columns; pure, jit-able and differentiable.

    Returns ``(metrics, stats, record)``: ``metrics[name]`` of shape (points, n) (see the
    module docstring; a_wz points CoG then corners), the raw statistics (extrema, first
    violation steps, ``finite`` flags) and the time histories when ``cfg.record``.
    Gradients flow through the diffrax solver (checkpointed per chunk, memory bounded by one
    chunk): with ``cfg.scan`` (what ``ehsa_jax.gradients`` uses) the forward pass runs
    ``diffeqsolve`` and the derivatives come from the solver's steps in a checkpointed
    ``lax.scan`` with the Wk states as a tuple of arrays, 5-10x cheaper in reverse mode than
    differentiating ``diffeqsolve``'s loop (see ``benchmarks/bench_gradients.py``); ``jax.jvp``
    goes through the same scan, or through ``diffeqsolve`` with ``diffrax.ForwardMode`` when
    ``cfg.forward_mode`` without ``cfg.scan``. Table dampers are evaluated in hinge form
    (``CornerModel.for_integration``: constants computed once, outside the step loops).
    """
    dtype = model.tyre_rate.dtype
    n = road.keys.shape[-1]
    (ride0, x), rs = initial_state(model, wk, road, cfg.history, cfg.dt)
    # Wk states: one array (the fastest forward run) or, for gradients, a tuple of per-state
    # arrays: no slicing, so the derivative passes stay elementwise (forward-mode Jacobian 1.6x,
    # reverse a_wz gradients ~1.1x cheaper; benchmarks/bench_gradients.py)
    y = (ride0, tuple(x) if cfg.scan else x)
    zg0b = jnp.zeros((model.n_corners, 2, n), dtype)  # shapes only
    acc = _empty_acc(_make_evaluate(cfg.dt, cfg.contact_loss), *y, (model, wk, (zg0b, 0), 0.0))
    stats = _Stats(acc, jnp.ones((n,), bool))
    # (scan already prevents CSE between iterations: no optimisation barrier, which made the
    # forward run ~25 % slower)
    stepped = model.for_integration()  # per-run damper constants computed once, outside the loops
    step = jax.checkpoint(lambda carry, i: _chunk(carry, i * cfg.chunk, cfg.chunk, stepped, wk, road, cfg), prevent_cse=False)
    carry, rec = jax.lax.scan(step, (y, rs, stats), jnp.arange(cfg.n_chunks))
    recs = [] if rec is None else [jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), rec)]
    if cfg.remainder:
        k0 = cfg.n_chunks * cfg.chunk
        carry, rec = _chunk(carry, jnp.asarray(k0), cfg.remainder, stepped, wk, road, cfg)
        if rec is not None:
            recs.append(rec)
    stats = carry[2]
    record = None
    if recs:  # keep the measured window
        record = jax.tree.map(lambda *xs: jnp.concatenate(xs, axis=0)[cfg.warm_steps :], *recs)
    return _metrics(model, stats, cfg), stats, record


def _metrics(model: CornerModel, stats: _Stats, cfg: Settings) -> dict:
    """Per-point metrics (points, n) from the accumulated statistics (sums are in steps)."""
    n = stats.finite.shape[-1]
    a = jax.tree.map(lambda v: v / cfg.n_steps, stats.acc["sum"])
    # corner a_wz^2 from the weighted (heave, pitch, roll) second moments
    kin = jnp.broadcast_to(model.kinematics, model.kinematics.shape[:2] + (n,))
    aw_corner = jnp.einsum("cin,ijn,cjn->cn", kin, a["aw"], kin)
    awz2 = jnp.concatenate([a["aw"][0:1, 0], aw_corner], axis=0) if model.n_corners > 1 else aw_corner
    rms = lambda x: jnp.sqrt(jnp.maximum(x, 0.0))  # noqa: E731
    return {
        "power_mean_W": a["power"],
        "power_rms_W": rms(a["power_sq"]),
        "power_electrical_W": a["power"] * model.per_corner(lambda d: d.load_fraction()),
        "tyre_power_W": a["tyre_power"],
        "damper_velocity_rms_m_s": rms(a["vd_sq"]),
        "stroke_rms_m": rms(a["stroke_sq"]),
        "stroke_min_m": stats.acc["min"]["stroke"],
        "stroke_max_m": stats.acc["max"]["stroke"],
        "xi_rms": rms(a["xi_sq"]),
        "xi_max": stats.acc["max"]["xi"],
        "awz_m_s2": rms(awz2),
    }


_run = eqx.filter_jit(run_columns)


# --------------------------------------------------------------------------------------
# Public entry point


@dataclasses.dataclass
class SimResult(PointMetrics):
    """Per-column metrics of a Monte Carlo run.

    ``metrics[name]`` has shape ``batch_shape + (n_seeds, n_corners)`` for per-corner
    metrics and ``batch_shape + (n_seeds, 1 + n_corners)`` for ``awz_m_s2`` (CoG first),
    where ``batch_shape`` is () for one parameter set or (P,) for P sets. ``failed`` marks
    seeds whose state became non-finite; their metrics are NaN and every summary omits them.
    ``violation`` names the first constraint broken ("none", "xi", "stroke", "awz") and
    ``violation_time_s`` when (s after warm-up; the end of the run for a_wz, which is an
    RMS over the run; inf when none).
    """

    metrics: dict[str, np.ndarray]
    corners: tuple[str, ...]
    seeds: np.ndarray
    failed: np.ndarray
    violation: np.ndarray
    violation_time_s: np.ndarray
    inputs: dict
    record: dict | None = None

    def mean(self, name: str) -> np.ndarray:
        """Mean over the seeds that did not fail, shape batch_shape + (points,)."""
        x = self.metrics[name]
        ok = ~self.failed[..., None]
        n = np.sum(ok, axis=-2)
        with np.errstate(invalid="ignore"):
            return np.where(n > 0, np.sum(np.where(ok, x, 0.0), axis=-2) / np.maximum(n, 1), np.nan)

    def sem(self, name: str) -> np.ndarray:
        """Standard error of the mean over the seeds that did not fail (0 for one seed)."""
        x = self.metrics[name]
        ok = ~self.failed[..., None]
        n = np.sum(ok, axis=-2)
        mu = self.mean(name)
        var = np.sum(np.where(ok, (x - mu[..., None, :]) ** 2, 0.0), axis=-2) / np.maximum(n - 1, 1)
        return np.where(n > 0, np.sqrt(var / np.maximum(n, 1)) * (n > 1), np.nan)

    def summary(self) -> dict:
        """``{metric: {point: {"mean": m, "sem": s}}}`` (one parameter set), JSON-ready."""
        if self.failed.ndim != 1:
            raise ValueError("summary() is for a single parameter set; index the result first")
        return super().summary()

    def __getitem__(self, i) -> "SimResult":
        """The result of parameter set i of a batched run."""
        return SimResult(
            metrics={k: v[i] for k, v in self.metrics.items()},
            corners=self.corners,
            seeds=self.seeds,
            failed=self.failed[i],
            violation=self.violation[i],
            violation_time_s=self.violation_time_s[i],
            inputs=self.inputs,
            record=None if self.record is None else {k: v[i] for k, v in self.record.items()},
        )

    def to_json(self) -> dict:
        """The JSON document written by the CLI: inputs, summary, failures, violations."""
        viol = {c: int(np.sum((self.violation == c) & ~self.failed)) for c in CONSTRAINTS}
        return {
            "inputs": self.inputs,
            "metrics": self.summary(),
            "n_seeds": int(self.failed.size),
            "n_failed": int(np.sum(self.failed)),
            "first_violation_counts": viol,
        }


def _as_columns(vehicle, n_sets: int):
    """Stack a list of vehicles into one Module with a leading batch axis (or keep one)."""
    if isinstance(vehicle, (list, tuple)):
        if not vehicle:
            raise InputError("vehicle list must not be empty")
        for v in vehicle:
            check_vehicle(v)
        structures = {jax.tree.structure(v) for v in vehicle}
        shapes = {tuple(np.shape(x) for x in jax.tree.leaves(v)) for v in vehicle}
        if len(structures) > 1 or len(shapes) > 1:
            raise InputError("all vehicles of a list must share one structure (model, damper kinds, table sizes)")
        return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *vehicle), len(vehicle)
    check_vehicle(vehicle)
    return vehicle, None


def _shard(x, mesh, width: int):
    """Place a leaf on the mesh: split its trailing column axis, replicate it otherwise.

    The mesh axis must be of type Auto: diffrax's loops reject jax's default Explicit axes.
    """
    from jax.sharding import NamedSharding, PartitionSpec

    if not isinstance(x, jax.Array):
        return x
    if x.ndim >= 1 and x.shape[-1] == width:
        spec = PartitionSpec(*([None] * (x.ndim - 1)), "seeds")
    else:
        spec = PartitionSpec()
    return jax.device_put(x, NamedSharding(mesh, spec))


def max_abs_eigenvalue(model: CornerModel) -> float:
    """Largest |eigenvalue| (rad/s) of the linearised ride model over all columns.

    Nonlinear dampers enter with their largest slope, the stiffest case.
    """
    m, c, k, _ = linear_matrices(model, bound=True)
    m, c, k = (np.asarray(x, dtype=np.float64) for x in (m, c, k))
    nq, n = m.shape[0], max(m.shape[-1], c.shape[-1], k.shape[-1])
    out = 0.0
    for j in range(n):
        mi = 1.0 / m[:, min(j, m.shape[-1] - 1)]
        a = np.block(
            [[np.zeros((nq, nq)), np.eye(nq)],
             [-mi[:, None] * k[:, :, min(j, k.shape[-1] - 1)], -mi[:, None] * c[:, :, min(j, c.shape[-1] - 1)]]]
        )
        out = max(out, float(np.max(np.abs(np.linalg.eigvals(a)))))
    return out


def check_dt(model: CornerModel, wk: WkFilter, dt: float) -> None:
    """Raise InputError unless RK4 with step ``dt`` (s) is stable for the stiffest mode."""
    lam = max(max_abs_eigenvalue(model), float(wk.max_abs_eigenvalue))
    if dt > rk4_stable_dt(lam):
        raise InputError(
            f"dt = {dt:g} s is too large for the stiffest mode (|lambda| = {lam:.4g} rad/s, "
            f"{lam / (2 * np.pi):.4g} Hz): RK4 needs dt <= {rk4_stable_dt(lam):.3g} s"
        )


def run_batches(fn, n: int, workers: int | None = None) -> list:
    """``[fn(i) for i in range(n)]`` on a pool of threads (XLA:CPU runs one batch on one core)."""
    n_workers = min(max(1, workers or os.cpu_count() or 1), n)
    if n_workers == 1:
        return [fn(i) for i in range(n)]
    with ThreadPoolExecutor(n_workers) as pool:
        return list(pool.map(fn, range(n)))


def simulate(
    vehicle: FullCar | QuarterCar | Sequence[FullCar | QuarterCar],
    speed: Float[ArrayLike, "*p"],
    gd: Float[ArrayLike, "*p"],
    *,
    seeds: int | Sequence[int] = 16,
    seed: int = 0,
    duration: float = 100.0,
    dt: float = 1e-3,
    warmup: float = 2.0,
    wk: str = "iso2631",
    cutoff: float = DEFAULT_CUTOFF,
    contact_loss: bool = False,
    envelope: bool = False,
    awz_limit: float = COMFORT_LIMIT_M_S2,
    dtype: str = "float32",
    batch_size: int = 128,
    chunk: int = 1000,
    record: bool = False,
    workers: int | None = None,
) -> SimResult:
    """Simulate a vehicle over ISO 8608 roads for many road seeds at once.

    **Arguments** (SI units):

    - ``vehicle``: a ``FullCar`` or ``QuarterCar``, or a list of P of them (parameter sets).
    - ``speed``: vehicle speed, m/s; scalar or (P,).
    - ``gd``: ISO 8608 roughness Gd(n0), m^3; scalar or (P,).
    - ``seeds``: number of road seeds N (seeds ``seed .. seed+N-1``), explicit seed ids (N,),
      or one row of ids per parameter set (P, N) (e.g. a per-seed root search).
    - ``duration``: measured time per run, s (a multiple of ``dt``), after ``warmup`` s that
      are simulated but not measured; ``dt``: step, s (the road grid; RK4 stability is
      checked against the stiffest mode).
    - ``wk``: Wk filter for a_wz, one of ``WK_KINDS``; ``cutoff``: shape-filter cut-off,
      cycles/m; ``contact_loss``: the tyre cannot pull; ``envelope``: average the profile over
      the tyre contact length; ``awz_limit``: comfort limit, m/s^2, for the constraint check.
    - ``dtype``: "float32" (default) or "float64"; ``batch_size``: columns per compiled
      batch (128 keeps a batch's state in the CPU caches); ``chunk``: steps per chunk;
      ``record``: keep time histories; ``workers``: threads running batches in parallel
      (default: the CPU count).

    Returns a ``SimResult``. The same seed gives the same road and result whatever the
    batch, chunk and number of seeds.
    """
    check_choice("wk", wk, WK_KINDS)
    check_choice("dtype", dtype, ("float32", "float64"))
    check_positive("duration", duration, "s")
    check_positive("dt", dt, "s")
    check_nonnegative("warmup", warmup, "s")
    check_positive("cutoff", cutoff, "cycles/m")
    check_positive("awz_limit", awz_limit, "m/s^2")
    batch_size = check_int("batch_size", batch_size)
    chunk = check_int("chunk", chunk)
    speed = np.asarray(check_positive("speed", speed, "m/s"), dtype=float)
    gd = np.asarray(check_roughness(gd), dtype=float)
    if isinstance(seeds, (int, np.integer)):
        n_seeds = check_int("seeds", seeds)
        seed = check_int("seed", seed, lo=0)
        seed_ids = np.arange(seed, seed + n_seeds)
    else:
        seed_ids = np.asarray(seeds)
        if seed_ids.ndim not in (1, 2) or seed_ids.size == 0 or np.any(seed_ids < 0) or np.any(seed_ids != np.round(seed_ids)):
            raise InputError(f"seeds must be a positive count or a list of integer ids >= 0; got {seeds!r}")
        seed_ids = seed_ids.astype(np.int64)
    n_seeds = seed_ids.shape[-1]
    n_steps = int(round(duration / dt))
    if n_steps < 1 or not math.isclose(n_steps * dt, duration, rel_tol=1e-9, abs_tol=1e-12):
        raise InputError(f"duration must be a positive multiple of dt = {dt:g} s; got {duration!r}")

    vehicle, p = _as_columns(vehicle, None)
    shapes = {np.shape(speed), np.shape(gd)} - {()}
    if p is not None:
        shapes.add((p,))
    if len(shapes) > 1 or any(len(s) != 1 for s in shapes):
        raise InputError(f"speed, gd and the vehicle list must be scalars or share one length P; got shapes {sorted(shapes)}")
    p_sets = next(iter(shapes))[0] if shapes else None
    if p_sets is not None and p is None:
        vehicle = jax.tree.map(lambda x: jnp.broadcast_to(jnp.asarray(x), (p_sets,) + jnp.shape(x)), vehicle)
        p = p_sets

    if isinstance(vehicle, FullCar):
        wheelbase_p = np.asarray(vehicle.l_front, dtype=float) + np.asarray(vehicle.l_rear, dtype=float)
    else:
        wheelbase_p = np.zeros(np.shape(vehicle.sprung_mass))
    with jax.enable_x64(dtype == "float64"):
        jdt = jnp.float64 if dtype == "float64" else jnp.float32
        wkf = wk_discrete(wk, dt, jdt, "rk4")
        probe = corner_model(jax.tree.map(lambda x: x[0], vehicle) if p else vehicle, jdt)
        batch_last = jax.tree.map(lambda x: jnp.moveaxis(jnp.asarray(x), 0, -1), vehicle) if p else vehicle
        check_dt(corner_model(batch_last, jdt), wkf.filter, dt)
        n_sets = p or 1
        n_cols = n_sets * n_seeds
        speed_c = np.broadcast_to(speed, (n_sets,)).repeat(n_seeds)
        gd_c = np.broadcast_to(gd, (n_sets,)).repeat(n_seeds)
        if seed_ids.ndim == 2:  # one row of seed ids per parameter set
            if seed_ids.shape[0] != n_sets:
                raise InputError(f"seeds of shape {seed_ids.shape} needs {seed_ids.shape[0]} parameter sets; got {n_sets}")
            seed_c = seed_ids.reshape(-1)
        else:
            seed_c = np.tile(seed_ids, n_sets)
        wheelbase = np.broadcast_to(wheelbase_p, (n_sets,)).repeat(n_seeds)
        contact = np.broadcast_to(np.asarray(vehicle.contact_length, dtype=float), (n_sets,)).repeat(n_seeds)
        if not envelope:
            contact = np.zeros_like(contact)
        env = envelope_steps(contact, float(np.min(speed_c)), dt) if envelope else 0
        hist = history_length(float(np.max(wheelbase / speed_c)), dt, env)
        chunk_eff = min(chunk, n_steps + int(round(warmup / dt)))
        cfg = Settings(
            dt=float(dt), chunk=chunk_eff, warm_steps=int(round(warmup / dt)), n_steps=n_steps,
            history=hist, contact_loss=bool(contact_loss), record=bool(record),
        )
        devices = jax.local_devices()  # this process's devices (several with jax.distributed)
        mesh = None
        if len(devices) > 1:  # the seed (column) axis is sharded over all devices
            mesh = jax.make_mesh((len(devices),), ("seeds",), axis_types=(jax.sharding.AxisType.Auto,))
        width = batch_size * len(devices)
        width = min(width, -(-n_cols // len(devices)) * len(devices))

        def inputs(start):
            sl = np.arange(start, start + width).clip(max=n_cols - 1)  # pad the last batch
            veh = vehicle
            if p is not None:
                veh = jax.tree.map(lambda x: jnp.moveaxis(jnp.asarray(x)[np.minimum(sl // n_seeds, n_sets - 1)], 0, -1), vehicle)
            road = Road(
                speed=jnp.asarray(speed_c[sl], jdt),
                gd=jnp.asarray(gd_c[sl], jdt),
                cutoff=jnp.asarray(cutoff, jdt),
                delay=jnp.asarray(wheelbase[sl] / speed_c[sl], jdt),
                contact_length=jnp.asarray(contact[sl], jdt),
                keys=seed_keys(seed_c[sl]),
                envelope_steps_max=env,
            )
            args = (corner_model(veh, jdt), wkf, road)
            if mesh is not None:
                args = jax.tree.map(lambda x: _shard(x, mesh, width), args)
            return args + (cfg,)

        starts = list(range(0, n_cols, width))
        batches = [inputs(st) for st in starts]
        compiled = _run.lower(*batches[0]).compile()  # XLA:CPU runs one batch on one core:

        def run(i):  # so the batches run on a pool of threads, one per core
            out = compiled(*batches[i])
            take = slice(0, min(width, n_cols - starts[i]))
            return jax.tree.map(lambda x: np.asarray(x)[..., take], out)

        done = run_batches(run, len(starts), workers or max(1, (os.cpu_count() or 1) // len(devices)))
        outs = [d[:2] for d in done]
        recs = [d[2] for d in done if d[2] is not None]
        metrics, failed, viol, tviol = _finish(outs, cfg, awz_limit)
    shape = (p, n_seeds) if p else (n_seeds,)
    reshape = lambda x: x.reshape(shape + x.shape[1:])  # noqa: E731
    record_out = None
    if recs:
        record_out = {k: np.concatenate([r[k] for r in recs], axis=-1) for k in recs[0]}
        record_out = {k: np.moveaxis(v, -1, 0).reshape(shape + v.shape[:-1]) for k, v in record_out.items()}
        record_out["t_s"] = (np.arange(1, cfg.n_steps + 1)) * dt
    inputs = dict(
        speed_m_s=speed.tolist(), gd_m3=gd.tolist(), seeds=int(n_seeds), seed=int(seed_ids.flat[0]),
        duration_s=float(duration), dt_s=float(dt), warmup_s=float(cfg.warm_steps * dt), wk=wk,
        cutoff_cycles_m=float(cutoff), contact_loss=bool(contact_loss), envelope=bool(envelope),
        awz_limit_m_s2=float(awz_limit), dtype=dtype, model="full" if isinstance(vehicle, FullCar) else "quarter",
    )
    return SimResult(
        metrics={k: reshape(v) for k, v in metrics.items()},
        corners=probe.corners,
        seeds=seed_ids,
        failed=reshape(failed),
        violation=reshape(viol),
        violation_time_s=reshape(tviol),
        inputs=inputs,
        record=record_out,
    )


def _finish(outs, cfg: Settings, awz_limit: float):
    """Per-column metrics (columns first), failures and first violations of the batches."""
    metrics, stats = (jax.tree.map(lambda *xs: np.concatenate(xs, axis=-1), *[o[i] for o in outs]) for i in (0, 1))
    failed = ~np.asarray(stats.finite)
    m = {k: np.where(failed[None], np.nan, np.asarray(v, dtype=float)).T for k, v in metrics.items()}
    T = cfg.n_steps * cfg.dt
    t_xi = np.asarray(stats.acc["first"]["xi"], dtype=float) * cfg.dt
    t_st = np.asarray(stats.acc["first"]["stroke"], dtype=float) * cfg.dt
    t_aw = np.where(m["awz_m_s2"][:, 0] > awz_limit, T, np.inf)
    times = np.stack([t_xi, t_st, t_aw])
    first = np.argmin(times, axis=0)
    tmin = np.min(times, axis=0)
    names = np.array(CONSTRAINTS[1:])
    viol = np.where(np.isfinite(tmin), names[first], "none")
    viol = np.where(failed, "failed", viol)
    return m, failed, viol, np.where(failed, np.nan, tmin)
