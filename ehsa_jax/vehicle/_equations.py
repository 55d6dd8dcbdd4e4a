"""The equations of motion of the corner model: suspension and tyre forces, accelerations,
stored energy and the static equilibrium.

Coordinates are measured from static equilibrium (gravity is balanced by the static spring
and tyre deflections). Heave z_B up, pitch theta and roll phi as in the report's Appendix A:
the body above a corner moves by z_B + gx theta + gy phi with gx = -L_F (front), +L_B (rear),
gy = +L_L (left), -L_R (right). Corners are ordered FL, FR, RL, RR (a quarter car has one
corner, "Q"). Suspension deflection is positive in compression; the damper sees the wheel
deflection divided by the motion ratio MR and the wheel sees the spring rate K / MR^2.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array

from .._tyre import tyre_forces
from ._corner import CornerModel, corner_model
from ._linear import linear_matrices
from ._parameters import Vehicle
from ._state import RideState, body_wheel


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
    ft, xi = tyre_forces(model.tyre_rate, model.static_load, zg, zu, contact_loss)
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


def equilibrium(model: CornerModel, zg):
    """Static position (nq, n) of a CornerModel on road heights zg (nc,) or (nc, n), m."""
    _, _, k, b = linear_matrices(model, bound=True)
    zg = jnp.asarray(zg, k.dtype)
    zg = zg.reshape(zg.shape[0], -1)
    n = max(zg.shape[1], k.shape[-1])
    rhs = jnp.einsum("icn,cn->in", jnp.broadcast_to(b, b.shape[:2] + (n,)), jnp.broadcast_to(zg, (zg.shape[0], n)))
    k = jnp.broadcast_to(k, k.shape[:2] + (n,))
    return jnp.linalg.solve(jnp.moveaxis(k, -1, 0), jnp.moveaxis(rhs, -1, 0)[..., None])[..., 0].T
