"""The generic corner model: a rigid body on n_c corners (the full car's four, the quarter
car's one), batch-last, as the simulator and the spectral engine use it."""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._constants import FULL_CORNERS, GRAVITY
from .._metrics import POWER_FLOWS
from ..dampers import AbstractDamper, GeneratorDamper, HingeDamper, Signals, controlled_at, is_controlled
from .._validate import InputError
from ._parameters import FullCar, QuarterCar, Vehicle
from ._suspension import FRICTION_VELOCITY, friction_force, stop_force, tyre_table_hinges
from ._state import body_wheel


class CornerModel(eqx.Module):
    """A rigid body on n_c corners: everything the equations of motion need, batch-last.

    Every array has a trailing batch axis of length 1 or n (columns = seeds x parameter
    sets). Body DOFs: (heave, pitch, roll) for the full car, (heave,) for the quarter car.
    ``kinematics[c, j]`` maps body DOF j to vertical motion above corner c.
    """

    body_inertia: Float[Array, "nb n"]
    kinematics: Float[Array, "nc nb n"]
    unsprung_mass: Float[Array, "nc n"]
    wheel_rate: Float[Array, "nc n"]
    motion_ratio: Float[Array, "nc n"]
    tyre_rate: Float[Array, "nc n"]
    static_load: Float[Array, "nc n"]
    stroke_compression_limit: Float[Array, "nc n"]
    stroke_extension_limit: Float[Array, "nc n"]
    dampers: tuple[AbstractDamper, ...]
    inertance: Float[Array, "nc n"] | None
    """Inertance b (kg, at the damper) of each corner's damper, or None when no damper has an
    inerter (``AbstractDamper.inertance``): then the mass matrix is diagonal."""
    damper_corners: tuple[tuple[int, int], ...] = eqx.field(static=True)
    tracks: tuple[int, ...] = eqx.field(static=True)
    rear: tuple[bool, ...] = eqx.field(static=True)
    corners: tuple[str, ...] = eqx.field(static=True)
    tyre_damping: Float[Array, "nc n"] | None = None
    """Tyre damping c_t (N s/m) of each corner, or None when no axle has any."""
    tyre_progression: tuple[Float[Array, "nc n"], Float[Array, "nc n"]] | None = None
    """(k_2 N/m^2, k_3 N/m^3) of progressive tyres, or None when every tyre is linear."""
    tyre_table: tuple[Float[Array, "nc n"], Float[Array, "nc k n"], Float[Array, "nc k n"]] | None = None
    """Force-deflection tables in hinge form (slope N/m, knots m, kinks N/m; ``_tyre.table_tyre_force``):
    an axle without one has slope k_t and no kinks; None when no axle has a table."""
    friction: tuple[Float[Array, "nc n"], Float[Array, "nc n"]] | None = None
    """(Coulomb force F_c N, velocity scale v_s m/s) at each corner's damper, or None."""
    stops: tuple[Float[Array, "nc n"], ...] | None = None
    """(bump k_1 N/m, bump k_3 N/m^3, rebound k_1, rebound k_3) at each corner's damper, or None."""

    def suspension_extras(self, stroke, vd):
        """(friction force, stop force), each (nc, n) N at the damper (compression +), or None
        where the model has none (``vehicle._suspension``)."""
        ff = None if self.friction is None else friction_force(*self.friction, vd)
        fs = None if self.stops is None else stop_force(self.stops, self.stroke_compression_limit,
                                                        self.stroke_extension_limit, stroke)
        return ff, fs

    @property
    def n_corners(self) -> int:
        """Number of corners n_c (4 for the full car, 1 for the quarter car)."""
        return len(self.corners)

    @property
    def n_body(self) -> int:
        """Number of body DOFs n_b (3: heave m, pitch rad, roll rad; quarter car 1: heave m)."""
        return self.body_inertia.shape[0]

    def corner_motion(self, body):
        """Vertical motion (m, m/s, ...) of the body above each corner from body DOFs (nb, n)."""
        return jnp.sum(self.kinematics * body[None], axis=1)

    def damper_forces(self, vd):
        """Damper force (N, at the damper) of each corner for damper velocities vd (nc, n)."""
        parts = [d.force(vd[a:b]) for d, (a, b) in zip(self.dampers, self.damper_corners)]
        return jnp.concatenate(parts, axis=0)

    def per_corner(self, fn):
        """(nc, n) array of a per-damper quantity ``fn(damper)`` ((), (1,) or (n,))."""
        parts = [jnp.atleast_1d(fn(d)) for d in self.dampers]
        width = max(x.shape[-1] for x in parts)
        return jnp.concatenate(
            [jnp.broadcast_to(x.reshape(1, -1), (hi - lo, width)) for x, (lo, hi) in zip(parts, self.damper_corners)],
            axis=0,
        )

    @property
    def has_inerter(self) -> bool:
        """True when some damper has an inerter: the mass matrix couples body and wheels."""
        return self.inertance is not None

    def inertial_damper_forces(self, vd, ad):
        """(F, dF/da) (each (nc, n)) of every corner's damper at damper velocities ``vd`` (m/s)
        and accelerations ``ad`` (m/s^2), the inerters included
        (``AbstractDamper.inertial_force``)."""
        parts = [d.inertial_force(vd[a:b], ad[a:b]) for d, (a, b) in zip(self.dampers, self.damper_corners)]
        return tuple(jnp.concatenate([p[i] for p in parts], axis=0) for i in (0, 1))

    @property
    def constant_shares(self) -> bool:
        """True when every damper splits its force law's power in constant shares
        (``AbstractDamper.power_shares``): the power flows are then fractions of the mean
        power, not accumulated at every step."""
        return all(d.power_shares() is not None for d in self.dampers)

    def power_flows(self, vd, ad=None) -> dict:
        """Every corner's power flows (``AbstractDamper.power_flows``, W, each (nc, n)) at damper
        velocities ``vd`` and accelerations ``ad`` (None: without inerters)."""
        parts = [d.power_flows(vd[a:b], None if ad is None else ad[a:b]) for d, (a, b) in zip(self.dampers, self.damper_corners)]
        return {k: jnp.concatenate([jnp.broadcast_to(p[k], vd[a:b].shape) for p, (a, b) in zip(parts, self.damper_corners)],
                                   axis=0) for k in POWER_FLOWS}

    @property
    def has_state(self) -> bool:
        """True when some damper's load has a state of its own (a supercapacitor, a controlled
        load's lagged R or filtered wheel acceleration): the ride state then carries the
        electrical state ``RideState.e``, (nc, n)."""
        return any(_stateful(d) for d in self.dampers)

    def _stateful_parts(self, fn, like):
        """(nc, n) of ``fn(damper, lo, hi)`` at the corners of stateful dampers, 0 elsewhere
        (``like``: an (nc, n) array giving shape and dtype)."""
        parts = [jnp.broadcast_to(fn(d, a, b), like[a:b].shape) if _stateful(d) else jnp.zeros_like(like[a:b])
                 for d, (a, b) in zip(self.dampers, self.damper_corners)]
        return jnp.concatenate(parts, axis=0)

    def initial_electrical(self, n: int, dtype):
        """The electrical state at the start of a run, (nc, n) (V; 0 at a corner without a
        stateful load), or None without stateful loads."""
        if not self.has_state:
            return None
        like = jnp.zeros((self.n_corners, n), dtype)
        return self._stateful_parts(lambda d, a, b: jnp.asarray(d.load.initial_state(), dtype), like)

    def with_electrical(self, e) -> "CornerModel":
        """The model with every stateful load at its corners' present state ``e`` (nc, n)
        (``GeneratorDamper.with_state``); None: the model as is."""
        if e is None or not self.has_state:
            return self
        dampers = tuple(d.with_state(e[a:b]) if _stateful(d) else d for d, (a, b) in zip(self.dampers, self.damper_corners))
        return eqx.tree_at(lambda m: m.dampers, self, dampers)

    def with_signals(self, state) -> "CornerModel":
        """The model with every controlled load (``dampers.ControlledResistance``) at the signals
        measured in the ride ``state`` (``dampers.controlled_at``: damper, body and wheel
        velocities and the stroke at its corners); the model as is without one."""
        if not any(is_controlled(d) for d in self.dampers):
            return self
        (qb, zu), (vb, vu) = body_wheel(state.q, self.n_body), body_wheel(state.v, self.n_body)
        mr = self.motion_ratio
        zc, vc = self.corner_motion(qb), self.corner_motion(vb)
        sig = Signals(relative=(vu - vc) / mr, body=vc / mr, wheel=vu / mr, stroke=(zu - zc) / mr)
        dampers = tuple(controlled_at(d, sig.rows(a, b)) for d, (a, b) in zip(self.dampers, self.damper_corners))
        return eqx.tree_at(lambda m: m.dampers, self, dampers)

    @property
    def has_accelerometer(self) -> bool:
        """True when some controlled load's policy reads the filtered wheel acceleration
        (``dampers.ControlledResistance.reads_acceleration``): its state is the filter's output."""
        return any(is_controlled(d) and d.load.reads_acceleration for d in self.dampers)

    def with_wheel_acceleration(self, au) -> "CornerModel":
        """The model with every wheel accelerometer (``has_accelerometer``) reading the wheel
        accelerations ``au`` (nc, n; m/s^2, up positive) of the present state, referred to the
        damper (a_u / MR): the filters' input for ``electrical_rates``; the model as is without one."""
        if not self.has_accelerometer:
            return self
        aw = au / self.motion_ratio
        dampers = tuple(eqx.tree_at(lambda g: g.load, d, d.load.measure(aw[a:b])) if is_controlled(d) else d
                        for d, (a, b) in zip(self.dampers, self.damper_corners))
        return eqx.tree_at(lambda m: m.dampers, self, dampers)

    def electrical_rates(self, vd):
        """d e / dt (nc, n; V/s, 0 at a corner without a stateful load) at damper velocities
        ``vd`` (m/s), on a model whose loads are bound (``with_electrical``; the wheel
        accelerometers also ``with_wheel_acceleration``)."""
        return self._stateful_parts(lambda d, a, b: d.state_rate(vd[a:b]), vd)

    def storage_drawn(self, like):
        """The power (W, (nc, n)) each storage's own load draws from it (``AbstractLoad.drawn``)
        on a bound model; 0 at a corner without a stateful load."""
        return self._stateful_parts(lambda d, a, b: d.load.drawn(), like)

    def storage_capacitance(self, like):
        """The capacitance (F, (nc, n)) of each corner's stateful load, 0 elsewhere."""
        return self._stateful_parts(lambda d, a, b: d.load.storage_capacitance(), like)

    def electrical_rate_bound(self) -> float:
        """The stiffest rate of the electrical state, 1/s, over all columns (0 without one):
        what RK4's step must resolve beside the mechanical modes (``solve.check_dt``)."""
        rates = [np.max(np.asarray(d.state_rate_bound(), float)) for d in self.dampers if _stateful(d)]
        return float(max(rates, default=0.0))

    def is_linear(self) -> bool:
        """True when every damper is linear and there is no friction, no stop and no progressive
        tyre (the spectral engine applies; tyre damping is linear)."""
        extras = self.friction is None and self.stops is None and self.tyre_progression is None
        return extras and all(d.is_linear for d in self.dampers)

    def for_integration(self) -> "CornerModel":
        """The model with every damper in the form evaluated at each RK4 stage
        (``AbstractDamper.for_integration``); same forces. Hinge dampers on different corners
        become one hinge over all corners (the shorter tables padded with zero kinks): one
        evaluation per stage instead of one per damper and a concatenation."""
        model = eqx.tree_at(lambda m: m.dampers, self, tuple(d.for_integration() for d in self.dampers))
        if len(model.dampers) < 2 or not all(isinstance(d, HingeDamper) for d in model.dampers):
            return model
        k = max(d.knots.shape[0] for d in model.dampers)
        row = lambda x, j: x[j] if j < x.shape[0] else jnp.zeros(x.shape[1:], x.dtype)  # noqa: E731
        offset, slope = model.per_corner(lambda d: d.offset), model.per_corner(lambda d: d.slope)
        knots, kinks = (
            jnp.stack([model.per_corner(lambda d, j=j: row(getattr(d, name), j)) for j in range(k)])
            if k else jnp.zeros((0,) + offset.shape, offset.dtype)
            for name in ("knots", "kinks")
        )
        hinge = HingeDamper(knots=knots, offset=offset, slope=slope, kinks=kinks)
        return dataclasses.replace(model, dampers=(hinge,), damper_corners=((0, self.n_corners),))


def _stateful(d) -> bool:
    return isinstance(d, GeneratorDamper) and d.has_state


def _col(x, dtype):
    """Leaf -> batch-last column array: () -> (1,), (n,) stays (n,)."""
    return jnp.reshape(jnp.asarray(x, dtype), (-1,))


def _inertance(dampers, corners, dtype):
    """(nc, n) inertance per corner from dampers covering ``corners`` [(lo, hi)], or None."""
    values = [d.inertance() for d in dampers]
    if all(b is None for b in values):
        return None
    cols = [jnp.zeros((1,), dtype) if b is None else _col(b, dtype) for b in values]
    width = max(x.shape[0] for x in cols)
    return jnp.concatenate([jnp.broadcast_to(x[None], (hi - lo, width)) for x, (lo, hi) in zip(cols, corners)], axis=0)


def _optional(values, corners, dtype, fill=0.0):
    """(nc, n) of per-axle optional leaves ``values`` (None: ``fill`` on that axle), or None
    when every one is None."""
    if all(v is None for v in values):
        return None
    cols = [jnp.full((1,), fill, dtype) if v is None else _col(v, dtype) for v in values]
    width = max(x.shape[0] for x in cols)
    return jnp.concatenate([jnp.broadcast_to(x[None], (hi - lo, width)) for x, (lo, hi) in zip(cols, corners)], axis=0)


def _rows(x, dtype):
    """A table leaf (m,) or batch-last (m, n) as (m, n>=1) of ``dtype``."""
    x = jnp.asarray(x, dtype)
    return x.reshape(x.shape[0], -1)


def _tyre_tables(tables, tyre_rate, load, corners, dtype):
    """(slope (nc, n), knots (nc, k, n), kinks (nc, k, n)) of the axles' tyre tables (None: the
    spring ``tyre_rate``, no kinks; padded with zero kinks to the longest table), or None."""
    if all(t is None for t in tables):
        return None
    k = max(t.deflection.shape[0] - 2 for t in tables if t is not None)
    slopes, knots, kinks = [], [], []
    for t, (lo, hi) in zip(tables, corners):
        w = load[lo:hi]  # (corners of the axle, n)
        if t is None:
            s = tyre_rate[lo:hi]
            x = kk = jnp.zeros((hi - lo, k, 1), dtype)
        else:
            s, x, kk = jax.vmap(lambda wc: tyre_table_hinges(_rows(t.deflection, dtype), _rows(t.force, dtype), wc))(w)
            pad = k - x.shape[1]
            x, kk = (jnp.pad(a, ((0, 0), (0, pad), (0, 0))) for a in (x, kk))
        slopes.append(s)
        knots.append(x)
        kinks.append(kk)
    width = max(a.shape[-1] for a in slopes + knots)
    wide = lambda parts: jnp.concatenate([jnp.broadcast_to(a, a.shape[:-1] + (width,)) for a in parts], axis=0)  # noqa: E731
    return wide(slopes), wide(knots), wide(kinks)


def _extras(vehicle, axles, corners, dtype, tyre_rate, load) -> dict:
    """The CornerModel's optional suspension fields from the axles' leaves (suffixes ``axles``)."""
    get = lambda name: [getattr(vehicle, name + a) for a in axles]  # noqa: E731
    opt = lambda vals, fill=0.0: _optional(vals, corners, dtype, fill)  # noqa: E731
    out = dict(tyre_damping=opt(get("tyre_damping")),
               tyre_table=_tyre_tables(get("tyre_table"), tyre_rate, load, corners, dtype))
    k2, k3 = opt(get("tyre_quadratic")), opt(get("tyre_cubic"))
    out["tyre_progression"] = None if k2 is None else (k2, k3)
    fr = get("friction")
    if any(f is not None for f in fr):
        out["friction"] = (opt([None if f is None else f.force for f in fr]),
                           opt([None if f is None else f.velocity for f in fr], FRICTION_VELOCITY))
    st = get("stops")
    if any(x is not None for x in st):
        out["stops"] = tuple(opt([None if x is None else getattr(x, k) for x in st])
                             for k in ("bump_rate", "bump_cubic", "rebound_rate", "rebound_cubic"))
    return out


def corner_model(vehicle: Vehicle, dtype=jnp.float32) -> CornerModel:
    """Build the CornerModel of a FullCar or QuarterCar (leaves () or batched (n,))."""
    c = lambda x: _col(x, dtype)  # noqa: E731
    g = GRAVITY
    if isinstance(vehicle, FullCar):
        v = vehicle
        lf, lr, ll, lrt = c(v.l_front), c(v.l_rear), c(v.l_left), c(v.l_right)
        one = jnp.ones_like(lf)
        gx = jnp.stack([-lf, -lf, lr, lr])
        gy = jnp.stack([ll, -lrt, ll, -lrt])
        kin = jnp.stack([jnp.broadcast_to(one, gx.shape), gx, gy], axis=1)  # (4, 3, n)
        inertia = jnp.stack(jnp.broadcast_arrays(c(v.body_mass), c(v.pitch_inertia), c(v.roll_inertia)))
        axle = lambda f, r: jnp.stack(jnp.broadcast_arrays(c(f), c(f), c(r), c(r)))  # noqa: E731
        m_u = axle(v.unsprung_mass_front, v.unsprung_mass_rear)
        mr = axle(v.motion_ratio_front, v.motion_ratio_rear)
        wb = lf + lr
        axle_share = jnp.stack([lr / wb, lr / wb, lf / wb, lf / wb])
        side = ll + lrt
        side_share = jnp.stack([lrt / side, ll / side, lrt / side, ll / side])
        load = c(v.body_mass) * g * axle_share * side_share + m_u * g
        kt = axle(v.tyre_rate_front, v.tyre_rate_rear)
        return CornerModel(
            body_inertia=inertia,
            kinematics=kin,
            unsprung_mass=m_u,
            wheel_rate=axle(v.spring_rate_front, v.spring_rate_rear) / mr**2,
            motion_ratio=mr,
            tyre_rate=kt,
            static_load=load,
            stroke_compression_limit=axle(v.stroke_compression_limit, v.stroke_compression_limit),
            stroke_extension_limit=axle(v.stroke_extension_limit, v.stroke_extension_limit),
            dampers=(v.damper_front.batch_last(dtype), v.damper_rear.batch_last(dtype)),
            inertance=_inertance((v.damper_front, v.damper_rear), ((0, 2), (2, 4)), dtype),
            damper_corners=((0, 2), (2, 4)),
            tracks=(0, 1, 0, 1),
            rear=(False, False, True, True),
            corners=FULL_CORNERS,
            **_extras(v, ("_front", "_rear"), ((0, 2), (2, 4)), dtype, kt, load),
        )
    if isinstance(vehicle, QuarterCar):
        v = vehicle
        one = lambda x: c(x)[None]  # noqa: E731
        m_u = one(v.unsprung_mass)
        return CornerModel(
            body_inertia=one(v.sprung_mass),
            kinematics=jnp.ones((1, 1, 1), dtype),
            unsprung_mass=m_u,
            wheel_rate=one(v.spring_rate) / one(v.motion_ratio) ** 2,
            motion_ratio=one(v.motion_ratio),
            tyre_rate=one(v.tyre_rate),
            static_load=(one(v.sprung_mass) + m_u) * g,
            stroke_compression_limit=one(v.stroke_compression_limit),
            stroke_extension_limit=one(v.stroke_extension_limit),
            dampers=(v.damper.batch_last(dtype),),
            inertance=_inertance((v.damper,), ((0, 1),), dtype),
            damper_corners=((0, 1),),
            tracks=(0,),
            rear=(False,),
            corners=("Q",),
            **_extras(v, ("",), ((0, 1),), dtype, one(v.tyre_rate), (one(v.sprung_mass) + m_u) * g),
        )
    raise InputError(f"vehicle must be a FullCar or QuarterCar; got {type(vehicle).__name__}")
