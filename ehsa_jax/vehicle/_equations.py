"""The equations of motion of the corner model: suspension and tyre forces, accelerations,
stored energy and the static equilibrium.

Coordinates are measured from static equilibrium (gravity is balanced by the static spring
and tyre deflections). Heave z_B up, pitch theta and roll phi as in the report's Appendix A:
the body above a corner moves by z_B + gx theta + gy phi with gx = -L_F (front), +L_B (rear),
gy = +L_L (left), -L_R (right). Corners are ordered FL, FR, RL, RR (a quarter car has one
corner, "Q"). Suspension deflection is positive in compression; the damper sees the wheel
deflection divided by the motion ratio MR and the wheel sees the spring rate K / MR^2.

Inerters (``AbstractDamper.inertance``, b in kg at the damper: a generator's rotor and screw,
J r^2) add a force that depends on the damper acceleration a_d = (a_u - a_c) / MR, so the mass
matrix couples body and wheels (``docs/harvester.md``). The damper forces are then solved for
first, per column: with f0 the spring forces and F_t the tyre forces, the damper
accelerations without damper forces are a_d0 = ((F_t - f0) / m_u - G I^-1 G^T f0) / MR and each
unit of damper force changes them by -W, W = MR^-1 (m_u^-1 + G I^-1 G^T) MR^-1 (nc x nc,
symmetric positive definite; G the corner kinematics, I the body inertias); the forces solve
a_d = a_d0 - W F(v_d, a_d) by Newton's method (``NEWTON_STEPS`` steps from a_d = 0, exact after
one for dampers linear in a_d) with an explicit nc x nc elimination. The body and wheel
accelerations then follow from the forces as without inerters.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array

from .._tyre import tyre_forces
from ._corner import CornerModel, corner_model
from ._linear import linear_matrices
from ._parameters import Vehicle
from ._state import RideState, body_wheel
from ._suspension import stop_energy


NEWTON_STEPS = 4
"""Newton steps of the damper-force solve with inerters whose force is nonlinear in the
acceleration (the direction-dependent efficiency); one step is exact for linear ones."""


def ride_forces(model: CornerModel, state: RideState, zg, contact_loss: bool = False, vg=None):
    """Suspension and tyre quantities of every corner (each (nc, n)) for road heights zg (m)
    and, with tyre damping (``CornerModel.tyre_damping``), road velocities ``vg`` (m/s).

    Returns a dict with ``stroke`` (m, at the damper, compression +), ``vd`` (damper
    velocity, m/s), ``fd`` (damper force, N), ``ft`` (tyre force on the wheel, N, dynamic
    part), ``fc`` (suspension force on the body at the corner, N), ``xi`` (eq. 20), and the
    damper power ``pd`` (W: fd vd, less the rate of change of the inerters' kinetic energy,
    1/2 b vd^2, with inerters). With inerters also ``ad`` (damper acceleration, m/s^2) and
    ``fv`` (the force laws alone at vd, N: what the electrical load sees). With an electrical
    state (``state.e``, a supercapacitor's voltage) the loads are evaluated at it
    (``CornerModel.with_electrical``) and the dict also has ``de`` (its rate, V/s) and ``pdraw``
    (the power the storage's own load draws, W), each (nc, n). A controlled load whose policy
    reads the wheel acceleration has its filtered a_f as that state: the policy reads a_f, and
    the wheel acceleration a_u of these forces (``ride_accelerations``) drives its rate
    (``CornerModel.with_wheel_acceleration``): no algebraic loop.

    The suspension's other elements (``docs/suspension.md``) add, where the model has them:
    ``ff`` (friction force at the damper, N) and ``pf`` (its power ff vd, W, a loss), ``fs`` (stop
    force at the damper, N), ``pt`` (the power dissipated in the tyre damper, c_t (v_g - v_u)^2
    while in contact, W); ``ft`` then includes the tyre damping force and ``fc`` the friction
    and stop forces.
    """
    if state.e is not None:  # the loads at their present electrical state
        model = model.with_electrical(state.e).with_signals(state)  # controlled loads: at the signals
        f = _mechanical_forces(model, state, zg, contact_loss, vg)
        if model.has_accelerometer:  # the wheel accelerometers read a_u of these forces: their filters' input
            model = model.with_wheel_acceleration(ride_accelerations(model, f)[1])
        return dict(f, de=model.electrical_rates(f["vd"]), pdraw=model.storage_drawn(f["vd"]))
    return _mechanical_forces(model.with_signals(state), state, zg, contact_loss, vg)


def _tyre(model: CornerModel, zg, zu, vu, vg, contact_loss: bool):
    """(ft, xi, extra outputs) of the tyres, tyre damping and progression included."""
    if model.tyre_damping is None and model.tyre_progression is None and model.tyre_table is None:
        ft, xi = tyre_forces(model.tyre_rate, model.static_load, zg, zu, contact_loss)
        return ft, xi, {}
    if model.tyre_damping is not None and vg is None:
        raise ValueError("ride_forces needs the road velocities vg with tyre damping")
    k2, k3 = (None, None) if model.tyre_progression is None else model.tyre_progression
    ft, xi = tyre_forces(model.tyre_rate, model.static_load, zg, zu, contact_loss, model.tyre_damping, vg, vu, k2, k3,
                         model.tyre_table)
    if model.tyre_damping is None:
        return ft, xi, {}
    rel = vg - vu
    pt = model.tyre_damping * rel * rel
    if contact_loss:  # no tyre force, no tyre loss, while the wheel is off the road
        pt = jnp.where(ft > -model.static_load, pt, 0.0)
    return ft, xi, {"pt": pt}


def _mechanical_forces(model: CornerModel, state: RideState, zg, contact_loss: bool, vg=None):
    """``ride_forces`` on a model whose loads are at their present state."""
    (qb, zu), (vb, vu) = body_wheel(state.q, model.n_body), body_wheel(state.v, model.n_body)
    zc = model.corner_motion(qb)
    vc = model.corner_motion(vb)
    mr = model.motion_ratio
    stroke = (zu - zc) / mr
    vd = (vu - vc) / mr
    ff, fs = model.suspension_extras(stroke, vd)
    extra = {} if ff is None else {"ff": ff, "pf": ff * vd}
    if fs is not None:
        extra["fs"] = fs
    other = ff if fs is None else (fs if ff is None else ff + fs)  # friction and stops at the damper
    ft, xi, tyre = _tyre(model, zg, zu, vu, vg, contact_loss)
    extra.update(tyre)
    if not model.has_inerter:
        fd = model.damper_forces(vd)
        fc = model.wheel_rate * (zu - zc) + (fd if other is None else fd + other) / mr
        return dict(stroke=stroke, vd=vd, fd=fd, fc=fc, ft=ft, xi=xi, pd=fd * vd, **extra)
    f0 = model.wheel_rate * (zu - zc)
    if other is not None:
        f0 = f0 + other / mr
    fd, ad = _inerter_forces(model, vd, f0, ft)
    fc = f0 + fd / mr
    pd = (fd - model.inertance * ad) * vd
    return dict(stroke=stroke, vd=vd, fd=fd, fc=fc, ft=ft, xi=xi, pd=pd, ad=ad, fv=model.damper_forces(vd), **extra)


def _solve_small(a, r):
    """x with a x = r for batch-last a (k, k, n) and r (k, n): Gaussian elimination written
    out (k <= 4 here), no pivoting (a = I + W K with W symmetric positive definite and K >= 0
    diagonal has the pivots of a scaled SPD matrix)."""
    k = a.shape[0]
    if k == 1:
        return r / a[0]
    a = [[a[i, j] for j in range(k)] for i in range(k)]
    r = [r[i] for i in range(k)]
    for p in range(k):
        for i in range(p + 1, k):
            m = a[i][p] / a[p][p]
            a[i] = [a[i][j] - m * a[p][j] if j > p else a[i][j] for j in range(k)]
            r[i] = r[i] - m * r[p]
    x = [None] * k
    for i in reversed(range(k)):
        acc = r[i]
        for j in range(i + 1, k):
            acc = acc - a[i][j] * x[j]
        x[i] = acc / a[i][i]
    return jnp.stack(x)


def _inerter_forces(model: CornerModel, vd, f0, ft):
    """(damper forces F, damper accelerations a_d), each (nc, n), with inerters: the solution
    of a_d = a_d0 - W F(vd, a_d) (the module docstring)."""
    mr, g, inv = model.motion_ratio, model.kinematics, 1.0 / model.body_inertia
    body0 = jnp.sum(g * f0[:, None], axis=0) * inv  # body accelerations from the springs alone
    ad0 = ((ft - f0) / model.unsprung_mass - model.corner_motion(body0)) / mr
    nc = model.n_corners
    w = jnp.sum(g[:, None] * (inv * g)[None], axis=2) + jnp.eye(nc, dtype=vd.dtype)[:, :, None] / model.unsprung_mass[None]
    w = w / (mr[:, None] * mr[None, :])
    eye = jnp.eye(nc, dtype=vd.dtype)[:, :, None]

    def newton(_, carry):
        ad, _ = carry
        f, slope = model.inertial_damper_forces(vd, ad)
        residual = ad - ad0 + jnp.sum(w * f[None], axis=1)
        step = _solve_small(eye + w * slope[None], residual)
        return ad - step, f - slope * step  # the forces at the new point, to first order

    carry = (jnp.zeros_like(vd), jnp.zeros_like(vd))
    if any(d.inertance() is not None and not d.is_linear for d in model.dampers):
        # a loop, not unrolled (compiles faster); the last step's first-order force update
        # is exact to the square of a converged Newton step
        ad, fd = jax.lax.fori_loop(0, NEWTON_STEPS, newton, carry)
    else:
        ad, fd = newton(0, carry)  # one step is exact for dampers linear in the acceleration
    return fd, ad


def ride_accelerations(model: CornerModel, f: dict):
    """(body DOF accelerations (nb, n), wheel accelerations (nc, n)) from ride_forces.

    Body: heave in m/s^2, pitch and roll in rad/s^2; wheels: vertical, m/s^2.
    """
    body = jnp.sum(model.kinematics * f["fc"][:, None], axis=0) / model.body_inertia
    wheel = (f["ft"] - f["fc"]) / model.unsprung_mass
    return body, wheel


def stored_energy(model: CornerModel, state: RideState):
    """Kinetic energy plus suspension-spring energy (J, per column); tyre springs excluded.
    The kinetic energy includes the inerters' 1/2 b vd^2 (a rotor's 1/2 J Omega^2), the spring
    energy the stops' (``vehicle._suspension.stop_energy``)."""
    nb = model.n_body
    zc = model.corner_motion(state.q[:nb])
    inertia = jnp.concatenate([model.body_inertia, model.unsprung_mass], axis=0)
    ke = 0.5 * jnp.sum(inertia * state.v**2, axis=0)
    pe = 0.5 * jnp.sum(model.wheel_rate * (state.q[nb:] - zc) ** 2, axis=0)
    if model.has_inerter:
        vd = (state.v[nb:] - model.corner_motion(state.v[:nb])) / model.motion_ratio
        ke = ke + 0.5 * jnp.sum(model.inertance * vd**2, axis=0)
    if model.stops is not None:
        stroke = (state.q[nb:] - zc) / model.motion_ratio
        pe = pe + jnp.sum(stop_energy(model.stops, model.stroke_compression_limit, model.stroke_extension_limit,
                                      stroke), axis=0)
    return ke + pe


def electrical_energy(model: CornerModel, state: RideState):
    """Energy 1/2 C V^2 (J, (nc, n)) held by each corner's stateful load at ``state.e`` (0 at a
    corner without one, and for an infinite capacitance, which holds a constant voltage); None
    when the state has no electrical part. Kept apart from ``stored_energy`` (a near-infinite
    C would swamp the mechanical energy in one sum)."""
    if state.e is None:
        return None
    c = model.storage_capacitance(state.e)
    finite = jnp.isfinite(c) & (c > 0)
    return jnp.where(finite, 0.5 * jnp.where(finite, c, 0.0) * state.e**2, 0.0)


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
