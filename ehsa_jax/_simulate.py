"""Monte Carlo ride simulation: road -> vehicle -> comfort -> metrics, integrated by RK4.

The work is laid out batch-last: every array carries the columns (road seeds x parameter sets)
on its last axis, which vectorises far better on the CPU than vmap's leading batch axis. A run
is a ``lax.scan`` over chunks of ``chunk_steps`` steps; each chunk draws its road (see
``road/``) and integrates the vehicle, the Wk filters and the metric integrals by the run's
integration strategy (``solve.CheckpointedScan`` by default: the steps of
``solve.MonitoredRK4``, classical RK4 with fixed steps on the road grid, in a ``lax.scan``;
``solve.Diffeqsolve``: the same steps in one ``diffrax.diffeqsolve``;
the linear Wk filters take the same RK4 step as one precomputed linear map of their states and
the four stage body accelerations, ``comfort.DiscreteWk``). Integrals of the metrics are
accumulated beside the state (reset every chunk, so float32 keeps its precision), as are the
extrema and the first constraint crossings. No trajectory is kept unless
``record=True``.

Metrics (per corner unless stated), over the measured window after ``warmup``:

* ``power_mean_W``: mean of F_d v_d, the harvestable mean damper power;
* ``power_rms_W``: sqrt(mean((F_d v_d)^2)), the RMS of the instantaneous power (not a power);
* ``power_electrical_W``: mean power delivered to the electrical load or storage (generator
  dampers: the resistor, the battery behind a bridge, the converter's output);
* ``loss_coil_W``, ``loss_wiring_W``, ``loss_diode_W``, ``loss_converter_W``,
  ``loss_transmission_W``: the generator's loss breakdown (``GeneratorDamper.power_flows``); with
  ``power_electrical_W`` they sum to ``power_mean_W`` at a generator corner (0 at a passive one);
* ``power_drawn_W``, ``storage_voltage_V``, ``storage_energy_J``: a supercapacitor's
  (``dampers.SupercapBridge``, its voltage a state of the run): the mean power its own load draws,
  its voltage at the window's end, the change of its energy over the window (0 elsewhere);
* ``tyre_power_W``: mean power the tyre feeds into the wheel (= road power when stationary);
* ``loss_tyre_W``, ``loss_friction_W``: the power dissipated in the tyre damping c_t and in
  strut friction (losses, not harvestable); ``stop_force_max_N``: the largest bump/rebound stop
  force (0 without them; ``docs/suspension.md``);
* ``damper_velocity_rms_m_s``, ``stroke_rms_m``, ``stroke_min_m``, ``stroke_max_m``;
* ``xi_rms``, ``xi_max``: road-holding index k_T (z_u - z_g) / W (eq. 20);
* ``awz_m_s2``: ISO 2631 weighted RMS vertical acceleration at the CoG and above each corner.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import os
import threading
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._cache import export_cache_dir, exported_key, load_exported, load_value, save_exported, save_value
from ._constants import CONSTRAINTS
from ._control_variate import AbstractControlVariate, ControlVariateEstimate, as_control_variate
from ._control_variate import default_off_reason
from ._control_variate import pool_estimates, run_with_control_variate
from ._sequential import TargetSem, as_target_sem, run_until
from ._metrics import METRIC_NAMES, PER_CORNER, POWER_FLOWS
from .comfort import WE, DiscreteWk, OnlineComfort, online_comfort, wk_discrete
from .road import Road, envelope_steps, history_length, seed_keys
from .solve import AbstractIntegration, CheckpointedScan, GridInput, RunSpec, StepArgs, batch_slices
from .solve import batch_width, check_dt, max_abs_eigenvalue, run_batches, run_spec, seed_ids, seed_mesh, shard
from .solve import compiler_options
from ._limits import check_run, seed_count
from ._validate import InputError, check_finite, check_host_level, check_roughness, check_speed
from .vehicle import CornerModel, FullCar, PointMetrics, QuarterCar, RideState, check_vehicle, corner_model
from .vehicle import equilibrium, ride_accelerations, ride_forces

__all__ = ["PER_CORNER", "check_dt", "max_abs_eigenvalue", "run_batches"]  # re-exported for the old import paths


class Settings(eqx.Module):
    """Static settings of one compiled run (all fields static), derived from a ``RunSpec``
    (``Settings.of``)."""

    dt: float = eqx.field(static=True)
    chunk: int = eqx.field(static=True)
    warm_steps: int = eqx.field(static=True)
    n_steps: int = eqx.field(static=True)
    history: int = eqx.field(static=True)
    contact_loss: bool = eqx.field(static=True)
    record: bool = eqx.field(static=True, default=False)
    integration: AbstractIntegration = eqx.field(static=True, default=CheckpointedScan())
    """How each chunk is integrated and differentiated (default ``solve.CheckpointedScan``; ``solve.Diffeqsolve``,
    ``solve.CheckpointedScan``, ``solve.ForwardMode``)."""

    @classmethod
    def of(cls, spec: RunSpec, history: int, integration: AbstractIntegration = CheckpointedScan(),
           record: bool = False) -> "Settings":
        """The compiled settings of a run of ``spec`` keeping ``history`` road steps."""
        total = spec.n_steps + spec.warm_steps
        n_chunks = -(-total // spec.chunk_steps)
        return cls(dt=spec.dt, chunk=-(-total // n_chunks), warm_steps=spec.warm_steps, n_steps=spec.n_steps,
                   history=history, contact_loss=spec.contact_loss, record=bool(record), integration=integration)

    @property
    def n_chunks(self) -> int:
        """Chunks of the run (warm-up + measured steps), all of ``chunk`` steps: the chunk is
        the run cut into equal parts of at most ``RunSpec.chunk_steps`` steps; the last one
        runs past the end by fewer steps than there are chunks, not measured (one chunk
        program in the compiled run, not a second one for a remainder)."""
        return -(-(self.warm_steps + self.n_steps) // self.chunk)


    def at_run_time(self, chunk_steps: int) -> tuple["Settings", "RunSteps"]:
        """These settings with the step counts taken out of the program (a forward run without
        records): the settings of a program that serves every duration and warm-up (chunks of
        ``chunk_steps``, fewer when the whole run is shorter: the next power of two), and the
        counts it is given at run time. Not for reverse-mode AD (the chunk loop has a run-time
        trip count)."""
        total = self.warm_steps + self.n_steps
        chunk = min(chunk_steps, 1 << max(total - 1, 1).bit_length())
        steps = RunSteps(np.asarray(self.warm_steps, np.int32), np.asarray(self.n_steps, np.int32))
        return dataclasses.replace(self, chunk=chunk, warm_steps=0, n_steps=0), steps


class RunSteps(eqx.Module):
    """The step counts of a run given at run time (int32 scalars): warm-up and measured steps."""

    warm: Array
    measured: Array


def _make_evaluate(dt: float, contact_loss: bool):
    """Vector field of the ride model (time counted in steps; ``args`` a ``solve.StepArgs``)
    and the step-end quantities the monitor and the Wk filters need (``aux["u"]``: heave,
    pitch, roll accelerations). The ride state is split (body, wheels)."""

    def evaluate(t, ride: RideState, args: StepArgs):
        vg = None if args.model.tyre_damping is None else args.road.rate(t) / dt  # the step's road velocity, m/s
        f = ride_forces(args.model, ride, args.road.at(t), contact_loss, vg)
        ab, au = ride_accelerations(args.model, f)
        dx = jax.tree.map(lambda x: dt * x, RideState(q=ride.v, v=(ab, au), e=f.get("de")))
        return dx, dict(f, u=ab, au=au)

    return evaluate


def _update_wk(x, stages, args: StepArgs):
    """Wk filter states one RK4 step on, from the body accelerations of the four ride stages
    (``DiscreteWk``, scheme "rk4": the coupled RK4 step, as one precomputed linear map; with
    ``comfort.OnlineComfort``, the We states and the MTVV running mean squares too)."""
    if isinstance(args.wk, OnlineComfort):
        return args.wk.step(x, stages, args.model.kinematics)
    return args.wk.step(x, *stages)


def _monitor(t, ride: RideState, x, f, args: StepArgs):
    """Step-end outputs folded into the run statistics by ``MonitoredRK4``."""
    model = args.model.with_electrical(ride.e).with_signals(ride)  # the loads at their present state and signals
    p = f["pd"]  # fd vd, less the inerters' kinetic-energy rate (vehicle.ride_forces)
    aw = args.wk.output(x)  # (nb, n) weighted heave, pitch, roll accelerations
    lim_c, lim_e = model.stroke_compression_limit, model.stroke_extension_limit
    out = {
        "sum": dict(
            power=p,
            power_sq=p**2,
            vd_sq=f["vd"] ** 2,
            xi_sq=f["xi"] ** 2,
            stroke_sq=f["stroke"] ** 2,
            tyre_power=f["ft"] * ride.v[1],
            aw=aw[:, None] * aw[None, :],
            **({"power_load": f["fv"] * f["vd"]} if model.has_inerter else {}),
            **_step_flows(model, f),
            **({} if ride.e is None else {"drawn": f["pdraw"]}),
            **{k: f[k] for k in ("pt", "pf") if k in f},  # tyre-damper and friction losses (vehicle.ride_forces)
        ),
        "max": dict(xi=f["xi"], stroke=f["stroke"], **({"stop": jnp.abs(f["fs"])} if "fs" in f else {})),
        "min": dict(stroke=f["stroke"]),
        "first": dict(
            xi=jnp.any(f["xi"] >= 1.0, axis=0),
            stroke=jnp.any((f["stroke"] > lim_c) | (f["stroke"] < -lim_e), axis=0),
        ),
    }
    if isinstance(args.wk, OnlineComfort):  # VDV, peaks, MTVV, rotations (comfort.OnlineComfort)
        sums, maxima = args.wk.monitored(x, args.model.kinematics)
        out["sum"].update(sums)
        out["max"].update(maxima)
    # only the measured window counts: steps before ``start`` (the warm-up) and from ``stop``
    # on (the end of the last chunk, past the run) are masked
    m = t >= args.start
    if args.stop is not None:
        m = m & (t < args.stop)
    masked = {
        "sum": jax.tree.map(lambda x: jnp.where(m, x, 0.0), out["sum"]),
        "max": jax.tree.map(lambda x: jnp.where(m, x, -jnp.inf), out["max"]),
        "min": jax.tree.map(lambda x: jnp.where(m, x, jnp.inf), out["min"]),
        "first": jax.tree.map(lambda x: x & m, out["first"]),
    }
    if ride.e is not None:  # the electrical state at the measured window's ends
        window = jnp.where(m, ride.e, jnp.nan)
        masked.update(initial={"storage": window}, last={"storage": window})
    return masked


def _step_flows(model: CornerModel, f: dict) -> dict:
    """The power flows accumulated at every step: all of them when some damper's shares vary
    (a bridge, an efficiency curve), the transmission's alone with inerters (the direction
    switch on the rotor's torque), none otherwise (constant shares of the mean power)."""
    if not model.constant_shares:
        return model.power_flows(f["vd"], f.get("ad"))
    if model.has_inerter:
        return {"loss_transmission_W": model.power_flows(f["vd"], f["ad"])["loss_transmission_W"]}
    return {}


def _power_flow_metrics(model: CornerModel, a: dict, acc: dict) -> dict:
    """Per-corner means of ``_metrics.POWER_FLOWS`` from the accumulated means ``a``: constant
    shares of the force laws' mean power (with inerters the load sees the force laws' power
    alone, not the rotor's kinetic energy, nor the transmission's loss on it), or the
    accumulated flows; and the storage metrics (``_storage_metrics``; ``acc`` the run's
    accumulator)."""
    storage = _storage_metrics(model, a, acc)
    if not model.constant_shares:
        return {**{k: a[k] for k in POWER_FLOWS}, **storage}
    base = a["power_load" if model.has_inerter else "power"]
    out = {k: base * model.per_corner(lambda d, k=k: d.power_shares()[k]) for k in POWER_FLOWS}
    if model.has_inerter:
        out["loss_transmission_W"] = a["loss_transmission_W"]
    return {**out, **storage}


def _suspension_metrics(a: dict, maxima: dict) -> dict:
    """Per-corner tyre-damper and friction losses (W, means) and the largest stop force (N);
    0 where the model has no such element."""
    zero = jnp.zeros_like(a["power"])
    return {"loss_tyre_W": a.get("pt", zero), "loss_friction_W": a.get("pf", zero),
            "stop_force_max_N": jnp.maximum(maxima["stop"], 0.0) if "stop" in maxima else zero}


def _storage_metrics(model: CornerModel, a: dict, acc: dict) -> dict:
    """Per-corner storage metrics: the mean power the storage's own load draws
    (``power_drawn_W``), the storage voltage at the end of the measured window
    (``storage_voltage_V``) and its energy's change over the window, 1/2 C (V1^2 - V0^2) from
    the voltages at the window's ends (``storage_energy_J``); 0 at a corner without a stateful
    load (and the energy for an infinite C, whose voltage does not move)."""
    zero = jnp.zeros_like(a["power"])
    if "last" not in acc:
        return {"power_drawn_W": zero, "storage_voltage_V": zero, "storage_energy_J": zero}
    v0, v1 = acc["initial"]["storage"], acc["last"]["storage"]
    c = model.storage_capacitance(v1)
    finite = jnp.isfinite(c) & (c > 0)
    energy = jnp.where(finite, 0.5 * jnp.where(finite, c, 0.0) * (v1 - v0) * (v1 + v0), 0.0)
    return {"power_drawn_W": a["drawn"], "storage_voltage_V": v1, "storage_energy_J": energy}


def _make_recorder(evaluate):
    def fn(t, state, args):
        ride, x, _ = state
        args = args.bind(t - 1)  # the step that ends at t (a road velocity: that step's, as in the run)
        _, f = evaluate(t, ride, args)
        whole = ride.joined()
        return dict(
            stroke=f["stroke"], xi=f["xi"], vd=f["vd"], fd=f["fd"], power=f["pd"], zg=args.road.at(t),
            ft=f["ft"], body_acc=f["u"], wheel_acc=f["au"], aw=args.wk.output(x), q=whole.q, v=whole.v,
            **({} if ride.e is None else {"storage_voltage": ride.e}),  # a supercapacitor's V_c, V
            **{k: f[k] for k in ("pt", "pf", "fs") if k in f},  # tyre and friction losses (W), stop force (N)
            **_recorded_rotations(args.wk, x),
        )

    return fn


def _recorded_rotations(wk, z) -> dict:
    """The We-weighted (pitch, roll) accelerations (rad/s^2) of a full car's online comfort state."""
    rot = wk.rotations(z) if isinstance(wk, OnlineComfort) else None
    return {} if rot is None else {"aw_rot": rot}


class _Stats(eqx.Module):
    """Running statistics over the measured window (time in steps after warm-up)."""

    acc: dict
    finite: Array


def _merge(stats: _Stats, acc: dict, offset, finite) -> _Stats:
    """Fold a chunk's accumulator (times in chunk steps) into the run statistics."""
    merged = dict(
        sum=jax.tree.map(jnp.add, stats.acc["sum"], acc["sum"]),
        max=jax.tree.map(jnp.maximum, stats.acc["max"], acc["max"]),
        min=jax.tree.map(jnp.minimum, stats.acc["min"], acc["min"]),
        first=jax.tree.map(lambda a, b: jnp.minimum(a, b + offset), stats.acc["first"], acc["first"]),
    )
    if "initial" in acc:  # the electrical state at the window's ends: the earliest and the latest seen
        merged["initial"] = jax.tree.map(lambda a, b: jnp.where(jnp.isnan(a), b, a), stats.acc["initial"], acc["initial"])
        merged["last"] = jax.tree.map(lambda a, b: jnp.where(jnp.isnan(b), a, b), stats.acc["last"], acc["last"])
    return _Stats(merged, stats.finite & finite)


def _empty_acc(evaluate, ride, x, args) -> dict:
    """The run statistics' initial accumulator (shapes from one monitor evaluation)."""
    shapes = jax.eval_shape(lambda: _monitor(0.0, ride, x, evaluate(0.0, ride, args)[1], args))
    from .solve import MonitoredRK4  # (diffrax: imported when a run is traced)

    return MonitoredRK4.empty(shapes)


def _chunk(carry, k0, length, model, wk, road, cfg: Settings, warm, total):
    """Integrate ``length`` steps from step k0; fold the chunk into the running statistics
    (``warm``: warm-up steps, ``total``: steps of the run; statics or run-time scalars)."""
    (ride, x), rs, stats = carry
    n = jax.tree.leaves(x)[0].shape[-1]
    dtype = jax.tree.leaves(x)[0].dtype
    rs, front, rear = road.advance(rs, k0, length, cfg.dt)
    zg = jnp.stack([(rear if r else front)[tr] for tr, r in zip(model.tracks, model.rear)])
    args = StepArgs(model, wk, GridInput(zg), jnp.asarray(warm - k0, dtype), jnp.asarray(total - k0, dtype))
    evaluate = _make_evaluate(cfg.dt, cfg.contact_loss)
    from .solve import MonitoredRK4

    solver = MonitoredRK4(evaluate, _update_wk, _monitor)
    recorder = _make_recorder(evaluate) if cfg.record else None
    (ride1, x1, acc), ok, rec = cfg.integration.integrate(solver, length, (ride, x, _empty_acc(evaluate, ride, x, args)),
                                                          args, recorder)
    y1 = (ride1, x1)
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(v.reshape(-1, n)), axis=0) for v in jax.tree.leaves(y1)]), axis=0)
    stats = _merge(stats, acc, jnp.asarray(k0 - warm, dtype), finite & ok)
    return (y1, rs, stats), rec


def initial_state(model: CornerModel, wk: DiscreteWk, road: Road, history: int, dt: float):
    """((ride state, Wk states), road state) at step 0: the car at rest in static equilibrium on
    the road its wheels see (the rear wheels on the bridge sample D steps back), the ride state
    split (body, wheels), with the loads' electrical state at its initial value when a load has
    one (a supercapacitor's initial voltage; else None), Wk states zero (n_states, n_body, n);
    ``history`` steps of road kept, step ``dt`` s."""
    dtype = model.tyre_rate.dtype
    n = road.keys.shape[-1]
    rs = road.init(history, dt, dtype)
    d_int = jnp.broadcast_to(road.constants(dt)[3], (n,))
    rear0 = jnp.take_along_axis(rs.bridge, (rs.bridge.shape[1] - 1 - d_int)[None, None, :], axis=1)[:, 0]
    zg0 = jnp.stack([rear0[tr] if r else rs.front[tr, -1] for tr, r in zip(model.tracks, model.rear)])
    if road.replay is not None:  # prescribed heights at step 0 (wheel FL, FR, RL, RR = 2 rear + track)
        zg0 = zg0 + jnp.stack([road.replay[2 * int(r) + tr, 0] for tr, r in zip(model.tracks, model.rear)]).astype(dtype)
    q0 = equilibrium(model, zg0).astype(dtype)
    ride = RideState(q0, jnp.zeros_like(q0), model.initial_electrical(n, dtype)).split(model.n_body)
    if isinstance(wk, OnlineComfort):  # (Wk, We, MTVV mean squares at the comfort points)
        return (ride, wk.zeros(model.n_body, wk.point_matrix(model.kinematics).shape[0], n, dtype)), rs
    return (ride, jnp.zeros((wk.n_states, model.n_body, n), dtype)), rs


def run_columns(model: CornerModel, wk: DiscreteWk, road: Road, cfg: Settings, steps: RunSteps | None = None):
    """Simulate one batch of columns; pure, jit-able and differentiable.

    ``steps`` (forward runs only, see ``Settings.at_run_time``): the step counts given at run
    time, so that one compiled program serves every duration; None: ``cfg``'s (static; what
    the derivatives and records need).

    Returns ``(metrics, stats, record)``: ``metrics[name]`` of shape (points, n) (see the
    module docstring; a_wz points CoG then corners), the raw statistics (extrema, first
    violation steps, ``finite`` flags) and the time histories when ``cfg.record``.
    Each chunk is integrated by ``cfg.integration`` (``solve.CheckpointedScan`` by default,
    for the forward run and for gradients: values and derivatives through a per-step
    checkpointed ``lax.scan``, 5-10x cheaper in reverse mode than ``solve.Diffeqsolve``;
    ``solve.ForwardMode``: ``diffrax.ForwardMode``). The chunks are checkpointed: memory is
    bounded by one chunk. Table dampers are evaluated in hinge form
    (``CornerModel.for_integration``: constants computed once, outside the step loops).
    """
    dtype = model.tyre_rate.dtype
    n = road.keys.shape[-1]
    y, rs = initial_state(model, wk, road, cfg.history, cfg.dt)
    shape_args = StepArgs(model, wk, GridInput(jnp.zeros((model.n_corners, 2, n), dtype)), jnp.zeros((), dtype))
    acc = _empty_acc(_make_evaluate(cfg.dt, cfg.contact_loss), *y, shape_args)
    stats = _Stats(acc, jnp.ones((n,), bool))
    # (scan already prevents CSE between iterations: no optimisation barrier, which made the
    # forward run ~25 % slower)
    stepped = model.for_integration()  # per-run damper constants computed once, outside the loops
    if steps is not None:  # forward only: a run-time number of chunks
        if cfg.record:
            raise ValueError("records need the step counts in the settings (steps=None)")
        warm, total = steps.warm, steps.warm + steps.measured
        n_chunks = (total + cfg.chunk - 1) // cfg.chunk

        def body(i, carry):
            return _chunk(carry, i * cfg.chunk, cfg.chunk, stepped, wk, road, cfg, warm, total)[0]

        stats = jax.lax.fori_loop(0, n_chunks, body, (y, rs, stats))[2]
        return _metrics(model, stats, steps.measured, wk), stats, None
    warm, total = cfg.warm_steps, cfg.warm_steps + cfg.n_steps
    step = jax.checkpoint(lambda carry, i: _chunk(carry, i * cfg.chunk, cfg.chunk, stepped, wk, road, cfg, warm, total),
                          prevent_cse=False)
    carry, rec = jax.lax.scan(step, (y, rs, stats), jnp.arange(cfg.n_chunks))
    stats = carry[2]
    record = None
    if rec is not None:  # keep the measured window
        record = jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:])[warm:total], rec)
    return _metrics(model, stats, cfg.n_steps, wk), stats, record


def _metrics(model: CornerModel, stats: _Stats, n_steps, wk=None) -> dict:
    """Per-point metrics (points, n) from the accumulated statistics (sums over ``n_steps``
    measured steps), in the order of the metric table ``_metrics.METRICS``; the comfort
    metrics beyond a_wz with ``wk`` a ``comfort.OnlineComfort`` (a_wz at its seats too)."""
    n = stats.finite.shape[-1]
    a = jax.tree.map(lambda v: v / jnp.asarray(n_steps, v.dtype), stats.acc["sum"])
    # corner a_wz^2 from the weighted (heave, pitch, roll) second moments
    kin = jnp.broadcast_to(model.kinematics, model.kinematics.shape[:2] + (n,))
    aw_corner = jnp.einsum("cin,ijn,cjn->cn", kin, a["aw"], kin)
    awz2 = jnp.concatenate([a["aw"][0:1, 0], aw_corner], axis=0) if model.n_corners > 1 else aw_corner
    rms = lambda x: jnp.sqrt(jnp.maximum(x, 0.0))  # noqa: E731
    out = {
        "power_mean_W": a["power"],
        "power_rms_W": rms(a["power_sq"]),
        **_power_flow_metrics(model, a, stats.acc),
        "tyre_power_W": a["tyre_power"],
        **_suspension_metrics(a, stats.acc["max"]),
        "damper_velocity_rms_m_s": rms(a["vd_sq"]),
        "stroke_rms_m": rms(a["stroke_sq"]),
        "stroke_min_m": stats.acc["min"]["stroke"],
        "stroke_max_m": stats.acc["max"]["stroke"],
        "xi_rms": rms(a["xi_sq"]),
        "xi_max": stats.acc["max"]["xi"],
    }
    out["awz_m_s2"] = rms(awz2)
    if isinstance(wk, OnlineComfort):  # every comfort point's a_w^2 (the seats' after the corners)
        aw2 = a["aw2"]  # (its own sums: the corners' a_wz above is computed as it always was)
        out["awz_m_s2"] = jnp.concatenate([out["awz_m_s2"], rms(aw2[awz2.shape[0]:])], axis=0)
        out.update(wk.metrics(a, stats.acc["max"], aw2, n_steps))
    return {k: out[k] for k in METRIC_NAMES if k in out}


_run = eqx.filter_jit(run_columns)
_COMPILED: dict = {}
_COMPILE_LOCK = threading.Lock()


def compiled_run(*batch):
    """The compiled ``run_columns`` for batches shaped like ``batch`` (model, wk, road, cfg),
    compiled once per (XLA options in force, ``solve.xla_options``; structure, shapes, dtypes,
    placement, settings) and kept."""
    leaves, treedef = jax.tree.flatten(batch)
    options = compiler_options()
    key = (tuple(sorted((options or {}).items())), treedef, tuple((x.shape, x.dtype, x.sharding) if isinstance(x, jax.Array) else
                          (np.shape(x), np.result_type(x)) if isinstance(x, np.ndarray) else x for x in leaves))
    with _COMPILE_LOCK:
        fn = _COMPILED.get(key)
        if fn is None:
            fn = _COMPILED[key] = _exported_run(batch, options) or _run.lower(*batch).compile(options)
    return fn


def _exported_run(batch, options):
    """``compiled_run`` (XLA ``options``) through the program cache beside the compilation cache (``_cache``),
    keyed by (structure, shapes, dtypes, static settings, package source, jax version, CPU):
    the exported program (``jax.export``) when stored, else ``run_columns`` traced, exported and
    stored, so a later process skips tracing (XLA then comes from the compilation cache; a
    serialised XLA:CPU executable crashed when loaded in another process, so none is kept).
    Every process runs the exported program, so the results are the same whether it was loaded
    or traced. None (trace as before) when the cache is off, on several devices,
    with ``record=True``, or when anything fails (a corrupt or stale file included)."""
    if batch[3].record or export_cache_dir() is None or len(jax.local_devices()) != 1:
        return None
    try:
        arrays, static = eqx.partition(batch, eqx.is_array)
        flat, tree = jax.tree.flatten(arrays)
        specs = [jax.ShapeDtypeStruct(np.shape(x), x.dtype, weak_type=getattr(x, "weak_type", False)) for x in flat]
        key = exported_key("run_columns", str(jax.tree.structure(batch)), repr(jax.tree.leaves(static)),
                           [(s.shape, s.dtype.name, s.weak_type) for s in specs])
        exp = load_exported(key)
        if exp is None:
            def flat_run(*leaves):
                metrics, stats, _ = run_columns(*eqx.combine(jax.tree.unflatten(tree, leaves), static))
                return metrics, stats.acc, stats.finite

            exp = jax.export.export(jax.jit(flat_run))(*specs)
            save_exported(key, exp)
        compiled = jax.jit(exp.call).lower(*specs).compile(options)  # XLA from the compilation cache
    except Exception:  # noqa: BLE001 - the program cache is an optimisation: trace as before
        return None

    def run(*b):
        metrics, acc, finite = compiled(*(x for x in jax.tree.leaves(b) if eqx.is_array(x)))
        return metrics, _Stats(acc, finite), None

    return run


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
    seat_names: tuple[str, ...] = ()
    """The seats' names (``RunSpec.seats``): the comfort points after the corners."""
    control_variate: ControlVariateEstimate | None = None
    """With ``simulate(..., control_variate=...)``: per metric the plain and the control-variate
    means and standard errors and the variance reduction (``metrics`` stay the nonlinear car's
    per-seed values, ``mean``/``sem`` the plain estimates)."""
    stopping: dict | None = None
    """With ``simulate(..., target_sem=...)``: the seeds used, per block, the relative sem
    reached per metric (``rel_sem``; ``plain_rel_sem`` of plain Monte Carlo on the same seeds),
    whether the target was met, and ``seeds_plain``: the seeds plain Monte Carlo would need
    (``ehsa_jax._sequential``)."""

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
            seat_names=self.seat_names,
            control_variate=None if self.control_variate is None else self.control_variate[i],
            stopping=self.stopping,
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
            **({} if self.control_variate is None else {"control_variate": self.control_variate.summary()}),
            **({} if self.stopping is None else {"stopping": self.stopping}),
        }


# --------------------------------------------------------------------------------------
# The entry point: columns, batches, result


def _stack_vehicles(vehicle, speed, gd):
    """(vehicle with a leading parameter-set axis or a single one, P or None): a list of
    vehicles is stacked; a single one is broadcast to the length of ``speed`` / ``gd``."""
    p = None
    if isinstance(vehicle, (list, tuple)):
        if not vehicle:
            raise InputError("vehicle list must not be empty")
        for v in vehicle:
            check_vehicle(v)
        structures = {jax.tree.structure(v) for v in vehicle}
        shapes = {tuple(np.shape(x) for x in jax.tree.leaves(v)) for v in vehicle}
        if len(structures) > 1 or len(shapes) > 1:
            raise InputError("all vehicles of a list must share one structure (model, damper kinds, table sizes)")
        vehicle = jax.tree.map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *vehicle)
        p = len(jax.tree.leaves(vehicle)[0])
    else:
        check_vehicle(vehicle)
    shapes = {np.shape(speed), np.shape(gd)} - {()}
    if p is not None:
        shapes.add((p,))
    if len(shapes) > 1 or any(len(s) != 1 for s in shapes):
        raise InputError(f"speed, gd and the vehicle list must be scalars or share one length P; got shapes {sorted(shapes)}")
    p_sets = next(iter(shapes))[0] if shapes else None
    if p_sets is not None and p is None:
        vehicle = jax.tree.map(lambda x: np.broadcast_to(np.asarray(x), (p_sets,) + np.shape(x)), vehicle)
        p = p_sets
    return vehicle, p


@dataclasses.dataclass(frozen=True)
class _Columns:
    """The run's columns (parameter set x seed, set-major) as host arrays (n_cols,)."""

    n_sets: int
    n_seeds: int
    speed: np.ndarray
    gd: np.ndarray
    seed: np.ndarray
    delay: np.ndarray
    contact: np.ndarray
    set_index: np.ndarray

    @property
    def n(self) -> int:
        return self.speed.size


def _columns(vehicle, p, speed, gd, ids, envelope: bool) -> _Columns:
    n_sets = p or 1
    n_seeds = ids.shape[-1]
    per_set = lambda x: np.broadcast_to(np.asarray(x, dtype=float), (n_sets,)).repeat(n_seeds)  # noqa: E731
    if ids.ndim == 2:  # one row of seed ids per parameter set
        if ids.shape[0] != n_sets:
            raise InputError(f"seeds of shape {ids.shape} needs {ids.shape[0]} parameter sets; got {n_sets}")
        seed_c = ids.reshape(-1)
    else:
        seed_c = np.tile(ids, n_sets)
    if isinstance(vehicle, FullCar):
        wheelbase = per_set(np.asarray(vehicle.l_front, dtype=float) + np.asarray(vehicle.l_rear, dtype=float))
    else:
        wheelbase = np.zeros(n_sets * n_seeds)
    speed_c = per_set(speed)
    contact = per_set(vehicle.contact_length) if envelope else np.zeros_like(speed_c)
    return _Columns(n_sets, n_seeds, speed_c, per_set(gd), seed_c, wheelbase / speed_c, contact,
                    np.arange(n_sets * n_seeds) // n_seeds)


def _batch(vehicle, p, cols: _Columns, take, spec: RunSpec, wkf, jdt, env, steps: tuple, width, replay=None):
    """The inputs of ``run_columns`` for the columns ``take`` of the run (``steps``: its
    settings and, when given at run time, its step counts; ``_run_settings``; ``replay``:
    prescribed wheel heights (4, T, n_cols), m, or None)."""
    veh = vehicle
    if p is not None:
        veh = jax.tree.map(lambda x: np.moveaxis(np.asarray(x)[cols.set_index[take]], 0, -1), vehicle)
    put = lambda x: jax.device_put(np.asarray(x, np.dtype(jdt)))  # noqa: E731 - cast on the host: no eager op
    road = Road(
        speed=put(cols.speed[take]),
        gd=put(cols.gd[take]),
        cutoff=put(spec.road_cutoff),
        delay=put(cols.delay[take]),
        contact_length=put(cols.contact[take]),
        keys=seed_keys(cols.seed[take]),
        envelope_steps_max=env,
        coherence=jax.tree.map(put, spec.coherence),
        events=spec.events,
        replay=None if replay is None else put(replay[..., take]),
        waviness=spec.road_waviness,
    )
    return shard((_corner_model(veh, jdt), wkf, road), width) + steps


_corner_model = eqx.filter_jit(corner_model)


def _set_up(vehicle, p, spec: RunSpec, jdt):
    """The discrete Wk filters and the corner names; checks RK4's stability over every
    parameter set. A passed check is remembered by the parameter values (in the process and
    beside the compilation cache), so a repeated run skips the corner model and the eigenvalues."""
    wkf = _wk_discrete(spec.wk, spec.dt, jdt)
    batch_last = jax.tree.map(lambda x: np.moveaxis(np.asarray(x), 0, -1), vehicle) if p else vehicle
    leaves = [np.asarray(x) for x in jax.tree.leaves(batch_last)]
    key = exported_key("set_up", str(jax.tree.structure(batch_last)), spec.wk, spec.dt, jnp.dtype(jdt).name,
                       *(("we",) if spec.full_comfort else ()),
                       [(x.shape, x.dtype.str, x.tobytes()) for x in leaves])
    corners = _SET_UP.get(key) or load_value(key)
    if not isinstance(corners, list) or not all(isinstance(c, str) for c in corners):
        model = _corner_model(batch_last, jdt)
        check_dt(model, wkf.filter, spec.dt)  # raises when unstable: nothing remembered
        if spec.full_comfort:  # the rotational We too (the online comfort statistics)
            check_dt(model, _wk_discrete(WE, spec.dt, jdt).filter, spec.dt)
        corners = list(model.corners)
        save_value(key, corners)
    if len(_SET_UP) > 256:
        _SET_UP.clear()
    _SET_UP[key] = corners
    return wkf, tuple(corners)


_SET_UP: dict = {}


_WK: dict = {}
_ONLINE: dict = {}


def _online_comfort(wkf: DiscreteWk, seats) -> OnlineComfort:
    """The online comfort statistics of a run (``comfort.OnlineComfort``: We, the seats, MTVV),
    built once per (Wk filters, seats)."""
    key = (wkf.filter.kind, wkf.dt, wkf.phi.dtype.name, wkf.scheme, seats)
    if key not in _ONLINE:
        _ONLINE[key] = online_comfort(wkf, seats)
    return _ONLINE[key]


def _wk_discrete(kind: str, dt: float, jdt):
    key = (kind, dt, jnp.dtype(jdt).name)
    if key not in _WK:
        _WK[key] = wk_discrete(kind, dt, jdt, "rk4")
    return _WK[key]


def simulate(
    vehicle: FullCar | QuarterCar | Sequence[FullCar | QuarterCar],
    speed: Float[ArrayLike, "*p"],
    gd: Float[ArrayLike, "*p"],
    *,
    seeds: int | Sequence[int] = 16,
    seed: int = 0,
    spec: RunSpec | None = None,
    record: bool = False,
    control_variate: bool | AbstractControlVariate | None = None,
    target_sem: float | TargetSem | None = None,
    **keywords,
) -> SimResult:
    """Simulate a vehicle over ISO 8608 roads for many road seeds at once.

    **Arguments** (SI units):

    - ``vehicle``: a ``FullCar`` or ``QuarterCar``, or a list of P of them (parameter sets).
    - ``speed``: vehicle speed, m/s; scalar or (P,).
    - ``gd``: ISO 8608 roughness Gd(n0), m^3; scalar or (P,).
    - ``seeds``: number of road seeds N (seeds ``seed .. seed+N-1``), explicit seed ids (N,),
      or one row of ids per parameter set (P, N) (e.g. a per-seed root search).
    - ``spec``: the run specification (``solve.RunSpec``: duration, dt, warmup, wk,
      road_cutoff, contact_loss, envelope, awz_limit, dtype, batch_size, chunk_steps,
      workers); its fields may also be given as keywords (``duration=``, ``dt=``, ...; the
      older names ``cutoff=`` and ``chunk=`` too), which change those of ``spec``.
    - ``record``: keep time histories.
    - ``control_variate``: None (default): on where it applies (basic comfort, the default
      road, no record, at least 8 seeds per parameter set, table/generator/linear dampers, no
      controlled load, and the car with its companion within the run's limits), else off; ``result.inputs["control_variate"]`` says which and why. True
      (``EquivalentLinear()``: a pilot run of 8 seeds gives c_eq = E[F v] / E[v^2] per axle) or
      a strategy of ``ehsa_jax._control_variate``: on (an InputError where it cannot be). With it
      the linear companion car runs beside the car on the same seeds and
      ``result.control_variate`` holds, per metric, the plain and the control-variate mean and
      sem and the variance reduction (docs/control_variate.md); a linear car is its own exact
      companion (no second car, sem 0). ``result.mean``/``sem`` stay the plain estimates of the
      per-seed ``metrics``. False: plain Monte Carlo.
    - ``target_sem``: seeds on demand: a relative standard error (e.g. 0.01, for mean power)
      or a ``TargetSem(rel, metrics, max_seeds)``: blocks of seeds (the first: ``seeds``) run
      until every point of the named metrics has sem / |mean| <= rel (the control-variate
      sem with ``control_variate``); ``result.stopping`` says how many seeds it took and how
      many plain Monte Carlo would need (``ehsa_jax._sequential``).

    Returns a ``SimResult``. The same seed gives the same road and, bit for bit, the same
    result whatever the batch size, the other seeds and parameter sets of the run, the workers
    and the devices (batches are whole lanes, ``solve.LANES``); ``chunk_steps`` changes results
    at rounding level (the metric integrals are summed per chunk), and with ``envelope=True``
    so does the lowest speed of the run (it sizes the contact window's history).
    """
    check_host_level("simulate", vehicle, speed, gd, seeds, seed, spec, keywords, instead=TRACE_INSTEAD)
    spec = run_spec(spec, **keywords)
    speed = np.asarray(check_speed("speed", speed, "m/s"), dtype=float)
    gd = np.asarray(check_roughness(gd), dtype=float)
    n_seeds = seed_count(seeds, seed)
    rule = as_target_sem(target_sem)
    stacked, p = _stack_vehicles(vehicle, speed, gd)
    if spec.seats and not isinstance(stacked, FullCar):
        raise InputError("seats need a full car (a seat's vertical motion combines heave, pitch and roll)")
    _check_request(stacked, p, speed, n_seeds, spec, record)  # every request, before any run
    if control_variate is None:
        off = default_off_reason(vehicle, n_seeds, spec, record) or _too_large_with_companion(
            stacked, p, speed, n_seeds, spec)
        strategy = as_control_variate(off is None)
        note = "on (default)" if off is None else f"off (default: {off})"
    else:
        strategy = as_control_variate(control_variate)
        note = "off" if strategy is None else "on"
    return _noted(_simulate(vehicle, (stacked, p), speed, gd, seeds, seed, spec, record, strategy, rule), note)


def _too_large_with_companion(stacked, p, speed, n_seeds: int, spec: RunSpec) -> str | None:
    """Why the car and its companion (twice the parameter sets) would not fit the run's limits
    when the car alone does (None: they fit)."""
    try:
        _check_request(stacked, 2 * (p or 1), speed, n_seeds, spec, False)
    except InputError as e:
        return f"the car with its companion would exceed the run's limits ({' '.join(str(e).split())[:120]})"
    return None


def _noted(res: SimResult, note: str) -> SimResult:
    """``res`` with ``inputs["control_variate"]``: whether the control variate ran, and why not."""
    return dataclasses.replace(res, inputs=dict(res.inputs, control_variate=note))


def _simulate(vehicle, checked, speed, gd, seeds, seed, spec, record, strategy, rule) -> SimResult:
    """``simulate`` of a checked request (``checked``: the stacked vehicle and P) with its
    control-variate strategy (None: plain) and seeds-on-demand rule chosen."""
    if strategy is not None and spec.full_comfort:
        raise InputError("control_variate gives the basic metrics: run comfort='full' (or seats) as plain Monte Carlo")
    if strategy is not None and not spec.plain_road:
        raise InputError("control_variate needs the default road (independent tracks, no events, waviness 2): its exact "
                         "means come from the stationary spectral engine; run plain Monte Carlo instead")
    if rule is not None:
        if record:
            raise InputError("target_sem with record=True is not supported; record a plain run")
        res, report = run_until(rule, lambda ids, first: _with_control_variate(
            strategy, vehicle, speed, gd, ids, spec, first), _concat_seeds, seed_ids(seeds, seed))
        return dataclasses.replace(res, stopping=report)
    if strategy is not None:
        if record:
            raise InputError("control_variate with record=True is not supported; record a plain run")
        return _with_control_variate(strategy, vehicle, speed, gd, seed_ids(seeds, seed), spec, None)
    stacked, p = checked
    return _run_checked(stacked, p, speed, gd, seed_ids(seeds, seed), spec, record)


def _run_checked(vehicle, p, speed, gd, ids, spec: RunSpec, record: bool, replay=None) -> SimResult:
    """The checked run of ``simulate`` (and of ``simulate_inputs``, with its ``replay``)."""
    cols = _columns(vehicle, p, speed, gd, ids, spec.envelope)
    with jax.enable_x64(spec.dtype == "float64"):
        jdt = jnp.float64 if spec.dtype == "float64" else jnp.float32
        wkf, corners = _set_up(vehicle, p, spec, jdt)
        if spec.full_comfort:
            wkf = _online_comfort(wkf, spec.seats)
        env, history = _road_window(cols, spec)
        cfg = Settings.of(spec, history, record=record)
        outs, recs = _run_all(vehicle, p, cols, spec, wkf, jdt, env, cfg, replay)
        metrics, failed, viol, tviol = _finish(outs, cfg, spec.awz_limit)
    return _result(vehicle, p, cols, ids, speed, gd, spec, cfg, corners, (metrics, failed, viol, tviol), recs)


def simulate_inputs(
    vehicle: FullCar | QuarterCar,
    inputs: Float[ArrayLike, "4 T n"],
    speed: float,
    *,
    spec: RunSpec | None = None,
    record: bool = False,
    **keywords,
) -> SimResult:
    """The vehicle over prescribed road heights alone (no random road): ``inputs`` (m), the
    heights under the wheels FL, FR, RL, RR (a quarter car: row 0) at t_k = k dt for
    k = 0 .. warm-up + measured steps (T = those + 1), one column per run (n: a measured
    profile's windows; ``road.wheel_inputs`` makes them). ``speed`` (m/s) sets the contact
    window (``envelope=True``) and is reported. The car starts at rest in static equilibrium
    on the heights at t = 0; the metrics are those of ``simulate``, with the columns as seeds
    0 .. n-1. ``spec`` and keywords as for ``simulate``."""
    check_host_level("simulate_inputs", vehicle, inputs, speed, spec, keywords, instead=TRACE_INSTEAD)
    spec = run_spec(spec, **keywords)
    if not spec.plain_road:
        raise InputError("coherence, events and waviness belong to random roads; add them to the prescribed heights instead")
    if isinstance(vehicle, (list, tuple)):
        raise InputError("simulate_inputs takes one vehicle")
    speed = np.asarray(float(check_speed("speed", speed, "m/s")))
    x = np.asarray(inputs, dtype=float)
    steps = spec.warm_steps + spec.n_steps + 1
    if x.ndim != 3 or x.shape[:2] != (4, steps) or x.shape[2] < 1:
        raise InputError(f"inputs must have shape (4, {steps}, n): the four wheels at the {steps} steps of warmup + "
                         f"duration at dt {spec.dt:g} s; got {x.shape}")
    check_finite("inputs", x)
    check_vehicle(vehicle)
    if spec.seats and not isinstance(vehicle, FullCar):
        raise InputError("seats need a full car (a seat's vertical motion combines heave, pitch and roll)")
    _check_request(vehicle, None, speed, x.shape[2], spec, record)
    return _run_checked(vehicle, None, speed, np.asarray(0.0), np.arange(x.shape[2]), spec, record, replay=x)


def _with_control_variate(strategy, vehicle, speed, gd, ids, spec: RunSpec, first: SimResult | None) -> SimResult:
    """``simulate`` of seed ``ids`` with the control variate of ``strategy`` (None: plain); a
    later block of seeds (``first``: the first block's result) keeps its companion."""
    plain = lambda v, u, g, s, sp: simulate(v, u, g, seeds=s, spec=sp, control_variate=False)  # noqa: E731
    if strategy is None:
        return plain(vehicle, speed, gd, ids, spec)
    given = None if first is None else first.control_variate.coefficients
    res, est = run_with_control_variate(strategy, plain, vehicle, speed, gd, ids, spec, coefficients=given)
    return dataclasses.replace(res, control_variate=est)


def _concat_seeds(parts: list[SimResult]) -> SimResult:
    """Results of the same request on disjoint seeds, pooled along the seeds (the control-variate
    estimate over all of them)."""
    a = parts[0]
    cat = lambda xs, axis: np.concatenate(xs, axis=axis)  # noqa: E731
    metrics = {k: cat([p.metrics[k] for p in parts], -2) for k in a.metrics}
    failed = cat([p.failed for p in parts], -1)
    res = dataclasses.replace(a, metrics=metrics, failed=failed, seeds=cat([p.seeds for p in parts], -1),
                              violation=cat([p.violation for p in parts], -1),
                              violation_time_s=cat([p.violation_time_s for p in parts], -1),
                              inputs=dict(a.inputs, seeds=int(failed.shape[-1])))
    if a.control_variate is None:
        return res
    return dataclasses.replace(res, control_variate=pool_estimates([p.control_variate for p in parts], metrics, failed))


_SPEED_FLOOR: contextvars.ContextVar = contextvars.ContextVar("ehsa_jax_speed_floor", default=None)


@contextlib.contextmanager
def speed_floor(speed_m_s: float):
    """Within this context ``simulate`` sizes the road's history and contact window (static
    shapes) for speeds down to ``speed_m_s`` (m/s) too, not only for the lowest speed among the
    call's columns. A study passes its lowest speed, so that its calls compile one program and a
    column's contact-patch average (``envelope=True``: a difference of cumulative sums over the
    window's history, whose rounding depends on its length) does not depend on the other
    columns of the call."""
    token = _SPEED_FLOOR.set(float(speed_m_s))
    try:
        yield
    finally:
        _SPEED_FLOOR.reset(token)


def _lowest_speed(speed) -> float:
    """The lowest speed (m/s) the road window of a run is sized for: the run's, or the
    ``speed_floor`` in force when lower."""
    floor = _SPEED_FLOOR.get()
    u_min = float(np.min(speed))
    return u_min if floor is None else min(u_min, floor)


def _road_window(cols: _Columns, spec: RunSpec) -> tuple[int, int]:
    """(contact-window steps, road history steps) of a run: static shapes, from the run's
    lowest speed (``_lowest_speed``) and longest rear delay."""
    floor = _SPEED_FLOOR.get()
    u_min = _lowest_speed(cols.speed)
    delay = float(np.max(cols.delay))
    if floor is not None:
        delay = max(delay, float(np.max(cols.delay * cols.speed)) / u_min)  # wheelbase / lowest speed
    env = envelope_steps(cols.contact, u_min, spec.dt) if spec.envelope else 0
    return env, history_length(delay, spec.dt, env)


TRACE_INSTEAD = ("for derivatives use ej.sensitivity (AD elasticities over road seeds), or transform the pure "
                 "functions ej.spectral_metrics (exact, linear cars) or ehsa_jax._simulate.run_columns "
                 "(one batch of Monte-Carlo columns)")
"""What to transform instead of a host-level entry point (the message of ``check_host_level``)."""


def _check_request(vehicle, p, speed, n_seeds: int, spec: RunSpec, record: bool) -> None:
    """Refuse a run whose road history or memory would be too large (``_limits.check_run``),
    before the seed ids, columns or buffers are allocated."""
    full = isinstance(vehicle, FullCar)
    wheelbase = float(np.max(np.asarray(vehicle.l_front, float) + np.asarray(vehicle.l_rear, float))) if full else 0.0
    u_min = _lowest_speed(speed)  # (a study's speed floor included, as the road window)
    env = float(np.max(np.asarray(vehicle.contact_length, float))) / u_min / spec.dt + 1 if spec.envelope else 0
    check_run("simulate", spec, n_seeds=n_seeds, n_sets=p or 1, n_points=4 if full else 1,
              delay_max_s=wheelbase / u_min, envelope_steps=env, record=record, speed_min=u_min)


def _run_settings(cfg: Settings, spec: RunSpec) -> tuple:
    """The trailing ``run_columns`` arguments of a run: ``(settings, RunSteps)``, the step counts
    at run time (one program for every duration and warm-up), or ``(cfg,)`` static with records
    (their shapes) and on several devices (the partitioned program with a run-time loop rounds a
    few results differently, 1e-16, from the one-device program; with static counts both are
    bitwise equal to each other and to the run-time counts on one device)."""
    if cfg.record or seed_mesh() is not None:
        return (cfg,)
    return cfg.at_run_time(spec.chunk_steps)


def _run_all(vehicle, p, cols: _Columns, spec: RunSpec, wkf, jdt, env, cfg, replay=None):
    """Every batch of the run, on a pool of threads: (metrics, stats) and records per batch
    (``replay``: prescribed wheel heights (4, T, n_cols), m)."""
    width = batch_width(cols.n, spec.batch_size)
    slices = batch_slices(cols.n, width)
    steps = _run_settings(cfg, spec)
    batches = [_batch(vehicle, p, cols, take, spec, wkf, jdt, env, steps, width, replay) for take, _ in slices]
    compiled = compiled_run(*batches[0])  # XLA:CPU runs one batch on one core:

    def run(i):  # so the batches run on a pool of threads, one per core
        out = compiled(*batches[i])
        return jax.tree.map(lambda x: np.asarray(x)[..., slices[i][1]], out)

    n_dev = len(jax.local_devices())
    done = run_batches(run, len(batches), spec.workers or max(1, (os.cpu_count() or 1) // n_dev))
    return [d[:2] for d in done], [d[2] for d in done if d[2] is not None]


def _result(vehicle, p, cols, ids, speed, gd, spec, cfg, corners, finished, recs) -> SimResult:
    metrics, failed, viol, tviol = finished
    shape = (p, cols.n_seeds) if p else (cols.n_seeds,)
    reshape = lambda x: x.reshape(shape + x.shape[1:])  # noqa: E731
    record_out = None
    if recs:
        record_out = {k: np.concatenate([r[k] for r in recs], axis=-1) for k in recs[0]}
        record_out = {k: np.moveaxis(v, -1, 0).reshape(shape + v.shape[:-1]) for k, v in record_out.items()}
        record_out["t_s"] = (np.arange(1, cfg.n_steps + 1)) * spec.dt
    full = isinstance(vehicle, FullCar)
    inputs = dict(speed_m_s=speed.tolist(), gd_m3=gd.tolist(), seeds=int(cols.n_seeds), seed=int(ids.flat[0]),
                  **spec.to_json(), model="full" if full else "quarter")
    return SimResult(
        metrics={k: reshape(v) for k, v in metrics.items()},
        corners=corners,
        seeds=ids,
        failed=reshape(failed),
        violation=reshape(viol),
        violation_time_s=reshape(tviol),
        inputs=inputs,
        record=record_out,
        seat_names=tuple(name for name, _, _ in spec.seats),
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
