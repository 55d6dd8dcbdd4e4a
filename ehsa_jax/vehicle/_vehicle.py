"""Vehicle parameters (equinox Modules), presets, TOML files and the ride vector field.

Coordinates are measured from static equilibrium (gravity is balanced by the static spring
and tyre deflections). Heave z_B up, pitch theta and roll phi as in the report's Appendix A:
the body above a corner moves by z_B + gx theta + gy phi with gx = -L_F (front), +L_B (rear),
gy = +L_L (left), -L_R (right). Corners are ordered FL, FR, RL, RR (a quarter car has one
corner, "Q"). Suspension deflection is positive in compression; the damper sees the wheel
deflection divided by the motion ratio MR and the wheel sees the spring rate K / MR^2.
"""

from __future__ import annotations

import dataclasses
import tomllib
from importlib import resources
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..dampers import DAMPER_KINDS, AbstractDamper, GeneratorDamper, HingeDamper, LinearDamper, TableDamper
from ._state import RideState, body_wheel
from .._validate import InputError, is_traced, check_choice, check_nonnegative, check_positive

GRAVITY = 9.81
"""Gravitational acceleration, m/s^2."""

FULL_CORNERS = ("FL", "FR", "RL", "RR")


class FullCar(eqx.Module):
    """7-DOF full car (report Fig. 10a, Appendix A, Table 1). SI units.

    Axle quantities are per wheel. ``spring_rate`` is the rate of the spring itself (the
    wheel sees K / MR^2), dampers act at the damper (the wheel sees F / MR). Stroke limits
    (m, at the damper, from static ride height) bound compression and extension.
    ``contact_length`` (m) is the tyre contact-patch length used by the enveloping filter.

    Fields and units: ``l_front``, ``l_rear`` (CoG to the front / rear axle, L_F and L_B),
    ``l_left``, ``l_right`` (CoG to the left / right wheels) in m; ``body_mass`` (sprung
    mass) in kg; ``pitch_inertia``, ``roll_inertia`` in kg m^2; ``unsprung_mass_front``,
    ``unsprung_mass_rear`` in kg; ``spring_rate_front``, ``spring_rate_rear`` in N/m (at the
    spring); ``motion_ratio_front``, ``motion_ratio_rear`` (wheel travel / damper travel,
    dimensionless); ``tyre_rate_front``, ``tyre_rate_rear`` in N/m;
    ``stroke_compression_limit``, ``stroke_extension_limit`` and ``contact_length`` in m;
    ``damper_front``, ``damper_rear``: dampers (force in N against damper velocity in m/s).
    """

    l_front: Float[Array, "*b"]
    l_rear: Float[Array, "*b"]
    l_left: Float[Array, "*b"]
    l_right: Float[Array, "*b"]
    body_mass: Float[Array, "*b"]
    pitch_inertia: Float[Array, "*b"]
    roll_inertia: Float[Array, "*b"]
    unsprung_mass_front: Float[Array, "*b"]
    unsprung_mass_rear: Float[Array, "*b"]
    spring_rate_front: Float[Array, "*b"]
    spring_rate_rear: Float[Array, "*b"]
    motion_ratio_front: Float[Array, "*b"]
    motion_ratio_rear: Float[Array, "*b"]
    tyre_rate_front: Float[Array, "*b"]
    tyre_rate_rear: Float[Array, "*b"]
    stroke_compression_limit: Float[Array, "*b"]
    stroke_extension_limit: Float[Array, "*b"]
    contact_length: Float[Array, "*b"]
    damper_front: AbstractDamper
    damper_rear: AbstractDamper

    @property
    def wheelbase(self):
        """L_F + L_B, m."""
        return self.l_front + self.l_rear


class QuarterCar(eqx.Module):
    """2-DOF quarter car (report Fig. 10b, eqs. 5-8). SI units, same conventions as FullCar.

    Fields and units: ``sprung_mass``, ``unsprung_mass`` in kg; ``spring_rate`` in N/m (at the
    spring); ``motion_ratio`` (wheel travel / damper travel, dimensionless); ``tyre_rate`` in
    N/m; ``stroke_compression_limit``, ``stroke_extension_limit``, ``contact_length`` in m;
    ``damper``: force in N against damper velocity in m/s.
    """

    sprung_mass: Float[Array, "*b"]
    unsprung_mass: Float[Array, "*b"]
    spring_rate: Float[Array, "*b"]
    motion_ratio: Float[Array, "*b"]
    tyre_rate: Float[Array, "*b"]
    stroke_compression_limit: Float[Array, "*b"]
    stroke_extension_limit: Float[Array, "*b"]
    contact_length: Float[Array, "*b"]
    damper: AbstractDamper

    @property
    def wheelbase(self):
        """0 m: a quarter car has one corner, so the road has no front-rear delay."""
        return jnp.zeros_like(self.sprung_mass)

    @classmethod
    def from_full(cls, car: FullCar, corner: str = "front") -> "QuarterCar":
        """Quarter car of one front or rear corner: sprung mass = that corner's share of the body."""
        check_choice("corner", corner, ("front", "rear"))
        front = corner == "front"
        share = (car.l_rear if front else car.l_front) / car.wheelbase / 2.0
        pick = lambda f, r: f if front else r  # noqa: E731
        return cls(
            sprung_mass=car.body_mass * share,
            unsprung_mass=pick(car.unsprung_mass_front, car.unsprung_mass_rear),
            spring_rate=pick(car.spring_rate_front, car.spring_rate_rear),
            motion_ratio=pick(car.motion_ratio_front, car.motion_ratio_rear),
            tyre_rate=pick(car.tyre_rate_front, car.tyre_rate_rear),
            stroke_compression_limit=car.stroke_compression_limit,
            stroke_extension_limit=car.stroke_extension_limit,
            contact_length=car.contact_length,
            damper=pick(car.damper_front, car.damper_rear),
        )


Vehicle = FullCar | QuarterCar


# --------------------------------------------------------------------------------------
# Validation


_POSITIVE = {
    FullCar: (
        "l_front", "l_rear", "l_left", "l_right", "body_mass", "pitch_inertia", "roll_inertia",
        "unsprung_mass_front", "unsprung_mass_rear", "spring_rate_front", "spring_rate_rear",
        "motion_ratio_front", "motion_ratio_rear", "tyre_rate_front", "tyre_rate_rear",
        "stroke_compression_limit", "stroke_extension_limit",
    ),
    QuarterCar: (
        "sprung_mass", "unsprung_mass", "spring_rate", "motion_ratio", "tyre_rate",
        "stroke_compression_limit", "stroke_extension_limit",
    ),
}


def check_vehicle(vehicle: Vehicle) -> Vehicle:
    """Raise InputError naming the first parameter outside its allowed range."""
    if not isinstance(vehicle, (FullCar, QuarterCar)):
        raise InputError(f"vehicle must be a FullCar or QuarterCar; got {type(vehicle).__name__}")
    for name in _POSITIVE[type(vehicle)]:
        check_positive(f"vehicle.{name}", getattr(vehicle, name))
    check_nonnegative("vehicle.contact_length", vehicle.contact_length, "m")
    for name in ("damper_front", "damper_rear", "damper"):
        d = getattr(vehicle, name, None)
        if isinstance(d, LinearDamper):
            check_nonnegative(f"vehicle.{name}.coefficient", d.coefficient, "N s/m")
        elif isinstance(d, TableDamper) and not is_traced(d.velocity):
            v = np.asarray(d.velocity)
            if np.any(np.diff(v, axis=-1) <= 0):
                raise InputError(f"vehicle.{name} table velocity must be strictly increasing")
        elif d is not None and not isinstance(d, AbstractDamper):
            raise InputError(f"vehicle.{name} must be a damper; got {type(d).__name__}")
    return vehicle


# --------------------------------------------------------------------------------------
# The generic corner model used by the simulator and the spectral engine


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
    damper_corners: tuple[tuple[int, int], ...] = eqx.field(static=True)
    tracks: tuple[int, ...] = eqx.field(static=True)
    rear: tuple[bool, ...] = eqx.field(static=True)
    corners: tuple[str, ...] = eqx.field(static=True)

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

    def is_linear(self) -> bool:
        """True when every damper is linear (the spectral engine applies)."""
        return all(d.is_linear for d in self.dampers)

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


def _col(x, dtype):
    """Leaf -> batch-last column array: () -> (1,), (n,) stays (n,)."""
    return jnp.reshape(jnp.asarray(x, dtype), (-1,))


def _batch_last_damper(damper: AbstractDamper, dtype) -> AbstractDamper:
    """Give every leaf of a damper a trailing batch axis (tables: (m,) -> (m, 1))."""
    if isinstance(damper, TableDamper):
        conv = lambda x: jnp.asarray(x, dtype).reshape(x.shape[0] if x.ndim == 1 else x.shape[-2], -1)  # noqa: E731
        return eqx.tree_at(lambda d: (d.velocity, d.force_values), damper, (conv(damper.velocity), conv(damper.force_values)))
    return jax.tree.map(lambda x: _col(x, dtype), damper)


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
        return CornerModel(
            body_inertia=inertia,
            kinematics=kin,
            unsprung_mass=m_u,
            wheel_rate=axle(v.spring_rate_front, v.spring_rate_rear) / mr**2,
            motion_ratio=mr,
            tyre_rate=axle(v.tyre_rate_front, v.tyre_rate_rear),
            static_load=load,
            stroke_compression_limit=axle(v.stroke_compression_limit, v.stroke_compression_limit),
            stroke_extension_limit=axle(v.stroke_extension_limit, v.stroke_extension_limit),
            dampers=(_batch_last_damper(v.damper_front, dtype), _batch_last_damper(v.damper_rear, dtype)),
            damper_corners=((0, 2), (2, 4)),
            tracks=(0, 1, 0, 1),
            rear=(False, False, True, True),
            corners=FULL_CORNERS,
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
            dampers=(_batch_last_damper(v.damper, dtype),),
            damper_corners=((0, 1),),
            tracks=(0,),
            rear=(False,),
            corners=("Q",),
        )
    raise InputError(f"vehicle must be a FullCar or QuarterCar; got {type(vehicle).__name__}")


class PointMetrics:
    """Mixin of the result classes: metric points and the JSON summary.

    Needs ``metrics``, ``corners``, ``mean(name)`` and ``sem(name)``. Per-corner metrics have
    one point per corner; ``awz_m_s2`` has the CoG first (full car) then the corners.
    """

    @property
    def awz_points(self) -> tuple[str, ...]:
        """Points where a_wz (m/s^2) is given: the CoG then each corner (quarter car: "Q")."""
        return ("CoG",) + self.corners if len(self.corners) > 1 else self.corners

    def points(self, name: str) -> tuple[str, ...]:
        """The point labels of metric ``name`` (``awz_points`` for a_wz, else the corners)."""
        return self.awz_points if name == "awz_m_s2" else self.corners

    def summary(self) -> dict:
        """``{metric: {point: {"mean": m, "sem": s}}}``, JSON-ready."""
        out = {}
        for name in self.metrics:
            mu, se = self.mean(name), self.sem(name)
            out[name] = {p: {"mean": float(mu[i]), "sem": float(se[i])} for i, p in enumerate(self.points(name))}
        return out


def ride_forces(model: CornerModel, state: RideState, zg, contact_loss: bool = False):
    """Suspension and tyre quantities of every corner (each (nc, n)) for road heights zg (m).

    Returns a dict with ``stroke`` (m, at the damper, compression +), ``vd`` (damper
    velocity, m/s), ``fd`` (damper force, N), ``ft`` (tyre force on the wheel, N, dynamic
    part), ``fc`` (suspension force on the body at the corner, N), ``xi`` (eq. 20).
    """
    (qb, zu), (vb, vu) = body_wheel(state.q, model.n_body), body_wheel(state.v, model.n_body)
    zc = model.corner_motion(qb)
    vc = model.corner_motion(vb)
    mr = model.motion_ratio
    stroke = (zu - zc) / mr
    vd = (vu - vc) / mr
    fd = model.damper_forces(vd)
    fc = model.wheel_rate * (zu - zc) + fd / mr
    ft_lin = model.tyre_rate * (zg - zu)
    ft = jnp.maximum(ft_lin, -model.static_load) if contact_loss else ft_lin
    xi = -ft_lin / model.static_load
    return dict(stroke=stroke, vd=vd, fd=fd, fc=fc, ft=ft, xi=xi)


def ride_accelerations(model: CornerModel, f: dict):
    """(body DOF accelerations (nb, n), wheel accelerations (nc, n)) from ride_forces.

    Body: heave in m/s^2, pitch and roll in rad/s^2; wheels: vertical, m/s^2.
    """
    body = jnp.sum(model.kinematics * f["fc"][:, None], axis=0) / model.body_inertia
    wheel = (f["ft"] - f["fc"]) / model.unsprung_mass
    return body, wheel


def stored_energy(model: CornerModel, state: RideState):
    """Kinetic energy plus suspension-spring energy (J, per column); tyre springs excluded."""
    nb = model.n_body
    zc = model.corner_motion(state.q[:nb])
    inertia = jnp.concatenate([model.body_inertia, model.unsprung_mass], axis=0)
    ke = 0.5 * jnp.sum(inertia * state.v**2, axis=0)
    pe = 0.5 * jnp.sum(model.wheel_rate * (state.q[nb:] - zc) ** 2, axis=0)
    return ke + pe


def static_equilibrium(vehicle: Vehicle, zg) -> Array:
    """Static position (body DOFs then wheels, m / rad) on road heights zg (nc,) or (nc, n), m.

    Solves the linear stiffness equations K q = K_road zg; used for the report's Fig. 12
    check and for starting a run at rest on the initial road.
    """
    return equilibrium(corner_model(vehicle, jnp.result_type(float)), zg)


def _corner_matrices(model: CornerModel, wheel, ground):
    """(nq, nq, n) matrix of corner elements of wheel-side rate ``wheel`` (body-wheel) and
    ``ground`` (wheel-road), and the (nq, nc, n) road-input matrix of the ground elements."""
    nb, nc = model.n_body, model.n_corners
    G = model.kinematics
    n = max(x.shape[-1] for x in (wheel, ground, G))
    wheel, ground, G = (jnp.broadcast_to(x, x.shape[:-1] + (n,)) for x in (wheel, ground, G))
    diag = jax.vmap(jnp.diag, in_axes=1, out_axes=2)
    kbb = jnp.einsum("cin,cn,cjn->ijn", G, wheel, G)
    kbu = -jnp.einsum("cin,cn->icn", G, wheel)
    top = jnp.concatenate([kbb, kbu], axis=1)
    bottom = jnp.concatenate([jnp.swapaxes(kbu, 0, 1), diag(wheel + ground)], axis=1)
    road = jnp.concatenate([jnp.zeros((nb, nc, n), ground.dtype), diag(ground)], axis=0)
    return jnp.concatenate([top, bottom], axis=0), road


def linear_matrices(model: CornerModel, bound: bool = False):
    """Mass (nq, n), damping C and stiffness K (nq, nq, n) and road-input B (nq, nc, n).

    M q'' + C q' + K q = B z_g for linear dampers (damping at the wheel c / MR^2, no tyre
    damping), q the body DOFs (m, rad) then the wheel heights (m), z_g the road heights (m).
    Units: M in kg (heave, wheels) and kg m^2 (pitch, roll); C in N s/m; K and B in N/m
    (N m/rad, N/rad for the rotational rows and columns). With ``bound=True`` a nonlinear damper enters with its largest slope (used to
    bound the stiffest mode); otherwise a nonlinear damper raises InputError.
    """
    mass = jnp.concatenate([model.body_inertia, model.unsprung_mass], axis=0)
    k, b = _corner_matrices(model, model.wheel_rate, model.tyre_rate)
    c_damper = model.per_corner(lambda d: d.linear_rate(bound))
    c, _ = _corner_matrices(model, c_damper / model.motion_ratio**2, jnp.zeros_like(model.tyre_rate))
    return mass, c, k, b


def equilibrium(model: CornerModel, zg):
    """Static position (nq, n) of a CornerModel on road heights zg (nc,) or (nc, n), m."""
    _, _, k, b = linear_matrices(model, bound=True)
    zg = jnp.asarray(zg, k.dtype)
    zg = zg.reshape(zg.shape[0], -1)
    n = max(zg.shape[1], k.shape[-1])
    rhs = jnp.einsum("icn,cn->in", jnp.broadcast_to(b, b.shape[:2] + (n,)), jnp.broadcast_to(zg, (zg.shape[0], n)))
    k = jnp.broadcast_to(k, k.shape[:2] + (n,))
    return jnp.linalg.solve(jnp.moveaxis(k, -1, 0), jnp.moveaxis(rhs, -1, 0)[..., None])[..., 0].T


# --------------------------------------------------------------------------------------
# Presets and TOML


def _damper_from_toml(spec: dict, where: str) -> AbstractDamper:
    kind = spec.get("kind")
    try:
        if kind == "table":
            return TableDamper(spec["velocity_m_s"], spec["force_n"])
        if kind == "linear":
            return LinearDamper(spec["coefficient"])
        if kind == "ehsa":
            keys = (
                "torque_constant", "emf_constant", "internal_resistance", "external_resistance",
                "inductance", "pole_pairs", "transmission_ratio", "efficiency",
            )
            unknown = set(spec) - set(keys) - {"kind"}
            if unknown:
                raise InputError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}; allowed {', '.join(keys)}")
            return GeneratorDamper(**{k: spec[k] for k in keys if k in spec})
    except KeyError as e:
        raise InputError(f"{where}: missing key {e.args[0]!r}") from None
    raise InputError(f"{where}.kind must be one of {', '.join(DAMPER_KINDS)}; got {kind!r}")


_AXLE_KEYS = ("unsprung_mass", "spring_rate", "motion_ratio", "tyre_rate")
_AXLE_OPTIONAL = {"stroke_compression_limit": 0.05, "stroke_extension_limit": 0.05, "contact_length": 0.1}


def vehicle_from_dict(data: dict, damper: str | None = None, source: str = "vehicle") -> FullCar:
    """Build a FullCar from a parsed vehicle TOML (SI units: m, kg, kg m^2, N/m, N s/m).

    The layout is that of the preset, ``ehsa-jax vehicle sunswift-vii`` (tables [geometry],
    [body], [limits], [tyre], [front], [rear] and [front.damper.<kind>], [rear.damper.<kind>]);
    ``damper`` picks the kind (default: the file's ``damper`` key, else the first defined).
    """

    def need(section, key):
        if section not in data or not isinstance(data[section], dict):
            raise InputError(f"{source}: missing table [{section}]")
        if key not in data[section]:
            raise InputError(f"{source}: missing key {section}.{key}")
        value = data[section][key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{source}: {section}.{key} must be a number; got {value!r}")
        return float(value)

    geometry = {k: need("geometry", k) for k in ("l_front", "l_rear", "l_left", "l_right")}
    body = {k: need("body", k) for k in ("mass", "pitch_inertia", "roll_inertia")}
    axles = {}
    for ax in ("front", "rear"):
        axles[ax] = {k: need(ax, k) for k in _AXLE_KEYS}
        dampers = data[ax].get("damper")
        if not isinstance(dampers, dict) or not dampers:
            raise InputError(f"{source}: missing table [{ax}.damper.<kind>] (kinds {', '.join(DAMPER_KINDS)})")
        default = data.get("damper", next(iter(dampers)))
        kind = damper or default
        if kind not in dampers:
            raise InputError(f"{source}: damper {kind!r} not defined for the {ax} axle; defined: {', '.join(dampers)}")
        spec = dict(dampers[kind])
        spec.setdefault("kind", kind)
        axles[ax]["damper"] = _damper_from_toml(spec, f"{source}: {ax}.damper.{kind}")
    opt = {k: float(data.get("limits", {}).get(k, data.get("tyre", {}).get(k, d))) for k, d in _AXLE_OPTIONAL.items()}
    car = FullCar(
        l_front=jnp.asarray(geometry["l_front"]),
        l_rear=jnp.asarray(geometry["l_rear"]),
        l_left=jnp.asarray(geometry["l_left"]),
        l_right=jnp.asarray(geometry["l_right"]),
        body_mass=jnp.asarray(body["mass"]),
        pitch_inertia=jnp.asarray(body["pitch_inertia"]),
        roll_inertia=jnp.asarray(body["roll_inertia"]),
        unsprung_mass_front=jnp.asarray(axles["front"]["unsprung_mass"]),
        unsprung_mass_rear=jnp.asarray(axles["rear"]["unsprung_mass"]),
        spring_rate_front=jnp.asarray(axles["front"]["spring_rate"]),
        spring_rate_rear=jnp.asarray(axles["rear"]["spring_rate"]),
        motion_ratio_front=jnp.asarray(axles["front"]["motion_ratio"]),
        motion_ratio_rear=jnp.asarray(axles["rear"]["motion_ratio"]),
        tyre_rate_front=jnp.asarray(axles["front"]["tyre_rate"]),
        tyre_rate_rear=jnp.asarray(axles["rear"]["tyre_rate"]),
        stroke_compression_limit=jnp.asarray(opt["stroke_compression_limit"]),
        stroke_extension_limit=jnp.asarray(opt["stroke_extension_limit"]),
        contact_length=jnp.asarray(opt["contact_length"]),
        damper_front=axles["front"]["damper"],
        damper_rear=axles["rear"]["damper"],
    )
    return check_vehicle(car)


PRESETS = ("sunswift-vii",)


def preset_text(name: str) -> str:
    """The TOML text of a built-in vehicle preset."""
    check_choice("vehicle", name, PRESETS)
    return resources.files("ehsa_jax").joinpath(f"data/{name}.toml").read_text()


def load_vehicle(name_or_path: str | Path = "sunswift-vii", damper: str | None = None) -> FullCar:
    """A built-in preset by name (``PRESETS``) or a vehicle TOML file (SI units, see
    ``vehicle_from_dict``); ``damper`` picks which damper definition of the file to use
    (``table``, ``linear`` or ``ehsa``)."""
    if damper is not None:
        check_choice("damper", damper, DAMPER_KINDS)
    name = str(name_or_path)
    if name in PRESETS:
        text, source = preset_text(name), name
    else:
        path = Path(name)
        if not path.is_file():
            raise InputError(f"vehicle must be one of {', '.join(PRESETS)} or an existing TOML file; got {name!r}")
        text, source = path.read_text(), str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{source}: malformed TOML: {e}") from None
    return vehicle_from_dict(data, damper=damper, source=source)


def sunswift_vii(damper: str = "table") -> FullCar:
    """The Sunswift VII of the report's Table 1, four 70 kg passengers, with a damper kind:
    ``table`` (the report's Table 6 map), ``linear`` (4550 / 6960 N s/m) or ``ehsa`` (a
    generator damper with the same low-speed coefficient). SI units (``FullCar``)."""
    return load_vehicle("sunswift-vii", damper=damper)
