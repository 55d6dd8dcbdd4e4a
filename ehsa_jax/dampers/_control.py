"""Controlled (semi-active) regenerative loads: the generator's emulated resistance set at every
step by a feedback law on signals a car can measure (``docs/control.md``).

A resistance-emulating converter (``EmulatedResistance``) can present any resistance R in
[R_min, R_max] to the generator, changed in real time by its controller. ``ControlledResistance``
is that converter with R(t) = clip_s(policy(signals)) (a smooth clip, exact inside
[R_min + s, R_max - s], s = ``sharpness`` (R_max - R_min)) or, with an actuator lag tau > 0,
the first-order response tau dR/dt = clip_s(policy) - R (R then a state of the run,
``vehicle.RideState.e``, as a supercapacitor's voltage is).

**Semi-activity by construction.** The converter is a resistance R >= R_min > 0 behind the coil:
the current is I = E / (R_i + R) (with the winding's reactance as in eq. (1)), in phase with the
EMF E, so the power into the converter R I^2 >= 0 and the power into storage eta_c R I^2 >= 0 at
every step, whatever the policy asks; the damper can only take power from the suspension,
never inject it (the desired force of a skyhook law that would need energy is replaced by the
least damping, R_max).

Signals (``Signals``, each (corners, n), referred to the damper through the motion ratio MR, m/s
and m, compression positive): the damper's relative velocity v_d (what the generator's EMF
measures), the body velocity above the corner v_b = v_c / MR (an IMU estimate), the wheel
velocity v_w = v_u / MR (v_d = v_w - v_b exactly) and the stroke; and, for a policy that reads
it (``AbstractPolicy.reads_acceleration``: ``Linear`` with an ``acceleration`` weight, ``MLP``
with an ``acceleration_scale``), the **filtered wheel acceleration** a_f (m/s^2, up positive: the
direction that compresses the damper). The true wheel acceleration a_w = a_u / MR cannot be a
signal: at the step it would be read it depends on the force being chosen (an algebraic loop).
A car reads it as a real one does, through an accelerometer on the wheel and a first-order
anti-alias filter tau_a da_f/dt = a_w - a_f (``accel_filter`` tau_a, default 2 ms, an 80 Hz
corner): a_f is a state of the run (``vehicle.RideState.e``, the controlled load's state as the
lag's R is), the policy reads it from the state, and a_w, computed from the forces of the present
state, only drives its rate. A load whose policy does not read it has no such state (bit for bit
as before). One state per corner: the actuator lag and an acceleration-reading policy are not
combined.

Force-feedback policies (skyhook, groundhook, hybrid, linear, MLP) give a desired damper force
F* (N, at the damper, resisting compression when > 0); the semi-active damper realises the
nearest force its damping can give, c = F* v_d / (v_d^2 + eps^2) (``velocity_scale`` eps: the
continuous skyhook's division, regularised), c floored smoothly at c(R_max) / 2, and the
converter emulates R = K^2 / c - R_i with K^2 = r^2 K_t K_e / eta (the generator's low-speed law
c = K^2 / (R_i + R), eqs. (2)-(3); the winding's reactance ignored in the map, kept in the
force).
"""

from __future__ import annotations

import abc
import dataclasses
import typing

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._constants import ACCEL_FILTER_S
from .._validate import InputError, check_nonnegative, check_positive, check_range, is_traced
from ._base import column
from ._generator import GeneratorDamper
from ._loads import AbstractLoad

DEFAULT_SHARPNESS = 0.02
"""Width of the smooth clip's rounding, as a share of R_max - R_min."""
DEFAULT_VELOCITY_SCALE = 0.01
"""eps of the force-to-damping map c = F* v_d / (v_d^2 + eps^2), m/s."""
DEFAULT_ACCEL_FILTER = ACCEL_FILTER_S
"""Time constant tau_a (s) of the wheel accelerometer's first-order anti-alias filter: corner
1 / (2 pi tau_a) = 80 Hz, about 3x the Sunswift VII's wheel hops (18 and 29 Hz: gain >= 0.94 and
lag <= 20 deg there) and well below the 500 Hz Nyquist frequency of a 1 kHz control loop (the
run's dt = 1 ms); 1/tau_a = 500/s, inside RK4's stable 2785/s at dt = 1 ms (``docs/control.md``)."""
DEFAULT_ACCELERATION_SCALE = 30.0
"""Feature scale a_s (m/s^2) of the filtered wheel acceleration in ``make_policy``'s MLP (its RMS
at the Sunswift VII's dampers on a class B road at 60 km/h, tau_a 2 ms: 22-40 m/s^2)."""
POLICIES = ("passive", "skyhook", "groundhook", "hybrid", "linear", "mlp")
"""The policy names of ``make_policy`` (and ``ehsa-jax control --policy``)."""


class Signals(eqx.Module):
    """The measured signals at each corner, each (corners, n), referred to the damper: damper
    velocity ``relative`` v_d (m/s), body velocity above the corner ``body`` v_c / MR (m/s),
    wheel velocity ``wheel`` v_u / MR (m/s; relative = wheel - body), ``stroke`` (m, compression +)
    and the filtered wheel acceleration ``wheel_acceleration`` a_f (m/s^2: a_u / MR through the
    accelerometer's filter, up (compressing) positive; None unless the policy reads it)."""

    relative: Float[Array, "k n"]
    body: Float[Array, "k n"]
    wheel: Float[Array, "k n"]
    stroke: Float[Array, "k n"]
    wheel_acceleration: Float[Array, "k n"] | None = None

    def rows(self, lo: int, hi: int) -> "Signals":
        """The signals of corners lo..hi-1."""
        return jax.tree.map(lambda x: x[lo:hi], self)

    def features(self) -> Float[Array, "4 k n"]:
        """(v_d, v_b, v_w, stroke) stacked."""
        return jnp.stack([self.relative, self.body, self.wheel, self.stroke])


class Plant(eqx.Module):
    """What a policy needs of the generator: K^2 = r^2 K_t K_e / eta (N s ohm / m: c = K^2 /
    (R_i + R)), R_i (ohm) and the converter's bounds R_min, R_max (ohm)."""

    gain: Float[Array, "*b"]
    internal: Float[Array, "*b"]
    r_min: Float[Array, "*b"]
    r_max: Float[Array, "*b"]


def _ramp(x, s):
    """max(x, 0) rounded over s > 0: 0 for x <= -s, x for x >= s, (x + s)^2 / (4 s) between."""
    return jnp.where(x >= s, x, jnp.where(x <= -s, 0.0, (x + s) ** 2 / (4.0 * s)))


def smooth_clip(x, lo, hi, sharpness: float):
    """clip(x, lo, hi) rounded over s = ``sharpness`` (hi - lo) (<= 1/4): x itself (bit for bit)
    on [lo + s, hi - s], lo below lo - s and hi above hi + s, within [lo, hi] everywhere, C1."""
    s = sharpness * (hi - lo)
    if sharpness == 0.0:
        return jnp.clip(x, lo, hi)
    inner = jnp.where(x > hi - s, hi - _ramp(hi - x, s), x)  # x itself between lo + s and hi - s
    return jnp.where(x < lo + s, lo + _ramp(x - lo, s), inner)


def damping_to_resistance(c, plant: Plant):
    """The emulated resistance (ohm) giving the low-speed damping ``c`` (N s/m), before the clip:
    K^2 / c - R_i with c floored smoothly at c(R_max) / 2 (so R <= 2 R_max + R_i)."""
    floor = plant.gain / (plant.internal + 2.0 * plant.r_max)
    return plant.gain / (floor + _ramp(c - floor, 0.5 * floor)) - plant.internal


def force_to_damping(force, relative, eps: float):
    """The semi-active damping (N s/m) nearest a desired force ``force`` (N) at damper velocity
    ``relative`` (m/s): F* v_d / (v_d^2 + eps^2) (negative where F* would need power: floored
    by ``damping_to_resistance``)."""
    return force * relative / (relative * relative + eps * eps)


class AbstractPolicy(eqx.Module):
    """A control law: the resistance command (ohm, before the converter's clip) from the
    signals. Parameters are leaves (differentiated by ``analysis.optimise_control``)."""

    @abc.abstractmethod
    def resistance(self, signals: Signals, plant: Plant) -> Float[Array, "k n"]:
        """The resistance command, ohm, at each corner ((k, n))."""

    @property
    def reads_acceleration(self) -> bool:
        """True when the law reads the filtered wheel acceleration (``Signals.wheel_acceleration``):
        its load then carries the accelerometer filter's state."""
        return False


class AbstractForcePolicy(AbstractPolicy):
    """A policy through a desired damper force F* (``desired_force``, N), realised as damping
    by ``force_to_damping`` with the subclass's static ``velocity_scale`` (m/s)."""

    @abc.abstractmethod
    def desired_force(self, signals: Signals) -> Float[Array, "k n"]:
        """F*, N at the damper (resisting compression when > 0)."""

    def resistance(self, signals, plant):
        c = force_to_damping(self.desired_force(signals), signals.relative, self.velocity_scale)
        return damping_to_resistance(c, plant)


@typing.final
class Passive(AbstractPolicy):
    """A constant resistance ``value`` (ohm): the passive generator damper (exactly, for
    R_min + s <= value <= R_max - s)."""

    value: Float[Array, ""]

    def __init__(self, value=1.0):
        check_positive("passive resistance", value, "ohm")
        self.value = jnp.asarray(value, dtype=float)

    def resistance(self, signals, plant):
        return jnp.broadcast_to(self.value, jnp.broadcast_shapes(jnp.shape(self.value), signals.relative.shape))


@typing.final
class Skyhook(AbstractForcePolicy):
    """Continuous skyhook: F* = -c_sky v_b (``sky``, N s/m at the damper)."""

    sky: Float[Array, ""]
    velocity_scale: float = eqx.field(static=True, default=DEFAULT_VELOCITY_SCALE)

    def desired_force(self, signals):
        return -self.sky * signals.body


@typing.final
class Groundhook(AbstractForcePolicy):
    """Continuous groundhook: F* = c_ground v_w (``ground``, N s/m at the damper)."""

    ground: Float[Array, ""]
    velocity_scale: float = eqx.field(static=True, default=DEFAULT_VELOCITY_SCALE)

    def desired_force(self, signals):
        return self.ground * signals.wheel


@typing.final
class Hybrid(AbstractForcePolicy):
    """Hybrid skyhook-groundhook: F* = -c_sky v_b + c_ground v_w (N s/m at the damper; equal
    coefficients c give the passive law F* = c v_d)."""

    sky: Float[Array, ""]
    ground: Float[Array, ""]
    velocity_scale: float = eqx.field(static=True, default=DEFAULT_VELOCITY_SCALE)

    def desired_force(self, signals):
        return -self.sky * signals.body + self.ground * signals.wheel


@typing.final
class Linear(AbstractForcePolicy):
    """F* = w . (v_d, v_b, v_w, stroke): ``weights`` (4,) in N s/m, N s/m, N s/m, N/m (a linear
    state feedback; skyhook is (0, -c, 0, 0), groundhook (0, 0, c, 0), passive (c, 0, 0, 0));
    with ``acceleration`` w_a (N s^2/m = kg; None: not read) F* + w_a a_f, a_f the filtered
    wheel acceleration (m/s^2, ``Signals.wheel_acceleration``; w_a = 0 is the 4-weight law).
    w_a is its own leaf: ``analysis.optimise_control`` scales it apart from the velocity weights."""

    weights: Float[Array, "4 ..."]
    velocity_scale: float = eqx.field(static=True, default=DEFAULT_VELOCITY_SCALE)
    acceleration: Float[Array, "..."] | None = None

    def __init__(self, weights, velocity_scale=DEFAULT_VELOCITY_SCALE, acceleration=None):
        self.weights = weights
        self.velocity_scale = velocity_scale
        self.acceleration = None if acceleration is None else jnp.asarray(acceleration, dtype=float)

    def __check_init__(self):
        shape = np.shape(self.weights)
        if len(shape) < 1 or shape[0] != 4:
            raise InputError(f"linear weights must be 4 numbers (v_d, v_b, v_w, stroke; the wheel acceleration's "
                             f"weight is acceleration=, kg); got shape {shape}")

    @property
    def reads_acceleration(self) -> bool:
        """True with an ``acceleration`` weight (on the filtered wheel acceleration)."""
        return self.acceleration is not None

    def desired_force(self, signals):
        w = self.weights
        force = w[0] * signals.relative + w[1] * signals.body + w[2] * signals.wheel + w[3] * signals.stroke
        if self.reads_acceleration:
            force = force + self.acceleration * signals.wheel_acceleration
        return force


@typing.final
class MLP(AbstractForcePolicy):
    """F* = c v_d + F_s mlp(v_d / v_s, v_b / v_s, v_w / v_s, stroke / x_s): a passive part
    (``relative``, N s/m) and a small ``equinox.nn.MLP`` (tanh; its last layer starts at 0, so
    the policy starts at the passive law), force scale ``force_scale`` F_s (N), feature scales
    ``speed_scale`` v_s (m/s) and ``stroke_scale`` x_s (m); with ``acceleration_scale`` a_s
    (m/s^2; None: not read) a 5th input a_f / a_s, the filtered wheel acceleration
    (``Signals.wheel_acceleration``)."""

    relative: Float[Array, ""]
    params: eqx.nn.MLP
    """The MLP's arrays (its weights and biases; the rest is ``structure``)."""
    structure: eqx.nn.MLP = eqx.field(static=True)
    force_scale: float = eqx.field(static=True, default=500.0)
    speed_scale: float = eqx.field(static=True, default=0.1)
    stroke_scale: float = eqx.field(static=True, default=0.01)
    velocity_scale: float = eqx.field(static=True, default=DEFAULT_VELOCITY_SCALE)
    acceleration_scale: float | None = eqx.field(static=True, default=None)

    def __init__(self, relative=1000.0, width: int = 8, depth: int = 1, seed: int = 0, force_scale=500.0,
                 speed_scale=0.1, stroke_scale=0.01, velocity_scale=DEFAULT_VELOCITY_SCALE, acceleration_scale=None):
        check_nonnegative("mlp relative", relative, "N s/m")
        if not (isinstance(width, int) and 1 <= width <= 64 and isinstance(depth, int) and 1 <= depth <= 4):
            raise InputError(f"mlp width must be 1..64 and depth 1..4; got {width!r}, {depth!r}")
        if acceleration_scale is not None:
            check_positive("mlp acceleration_scale", acceleration_scale, "m/s^2")
            if np.ndim(acceleration_scale) or is_traced(acceleration_scale):
                raise InputError(f"mlp acceleration_scale must be a single number (m/s^2); got {acceleration_scale!r}")
            self.acceleration_scale = float(acceleration_scale)
        n_in = 4 if acceleration_scale is None else 5
        net = eqx.nn.MLP(n_in, "scalar", width, depth, activation=jnp.tanh, key=jax.random.PRNGKey(seed))
        last = net.layers[-1]
        net = eqx.tree_at(lambda m: (m.layers[-1].weight, m.layers[-1].bias), net,
                          (jnp.zeros_like(last.weight), jnp.zeros_like(last.bias)))
        self.relative = jnp.asarray(relative, dtype=float)
        self.params, self.structure = eqx.partition(net, eqx.is_array)
        self.force_scale = float(force_scale)
        self.speed_scale = float(speed_scale)
        self.stroke_scale = float(stroke_scale)
        self.velocity_scale = float(velocity_scale)

    @property
    def reads_acceleration(self) -> bool:
        """True with an ``acceleration_scale`` (a 5th input, the filtered wheel acceleration)."""
        return self.acceleration_scale is not None

    def desired_force(self, signals):
        x = signals.features()
        scales = [self.speed_scale] * 3 + [self.stroke_scale]
        if self.reads_acceleration:
            x = jnp.concatenate([x, signals.wheel_acceleration[None]])
            scales.append(self.acceleration_scale)
        m = len(scales)
        scale = jnp.asarray(scales, x.dtype)
        flat = (x / scale.reshape(m, 1, 1)).reshape(m, -1).T  # (k n, 4 or 5)
        out = jax.vmap(eqx.combine(self.params, self.structure))(flat).reshape(x.shape[1:])
        return self.relative * signals.relative + self.force_scale * out


def make_policy(name: str, generator: GeneratorDamper | None = None, value: float | None = None, *,
                wheel_acceleration: bool = False) -> AbstractPolicy:
    """A policy by name (``POLICIES``) at a neutral start: the passive law of the generator's
    own resistance (``value`` ohm, default its external resistance) or damping coefficient
    c = K^2 / (R_i + R) (the force policies; skyhook and groundhook at that c).
    ``wheel_acceleration`` (linear and mlp only): the law also reads the filtered wheel
    acceleration (the linear law's ``acceleration`` weight, starting at 0 kg; an MLP input of
    scale ``DEFAULT_ACCELERATION_SCALE``)."""
    if name not in POLICIES:
        raise InputError(f"policy must be one of {', '.join(POLICIES)}; got {name!r}")
    if wheel_acceleration not in (False, True):
        raise InputError(f"wheel_acceleration must be True or False; got {wheel_acceleration!r}")
    if wheel_acceleration and name not in ("linear", "mlp"):
        raise InputError(f"wheel_acceleration applies to the linear and mlp policies only; got policy {name!r}")
    r = float(np.asarray(generator.external_resistance if value is None else value).ravel()[0]) if (
        generator is not None or value is not None) else 1.0
    if name == "passive":
        return Passive(r)
    c = 1000.0 if generator is None else float(np.asarray(plant_of(generator, r, r).gain).ravel()[0]) / (
        float(np.asarray(generator.internal_resistance).ravel()[0]) + r)
    if name == "skyhook":
        return Skyhook(sky=jnp.asarray(c))
    if name == "groundhook":
        return Groundhook(ground=jnp.asarray(c))
    if name == "hybrid":
        return Hybrid(sky=jnp.asarray(c), ground=jnp.asarray(c))
    if name == "linear":
        return Linear(weights=jnp.asarray([c, 0.0, 0.0, 0.0]), acceleration=0.0 if wheel_acceleration else None)
    return MLP(relative=c, acceleration_scale=DEFAULT_ACCELERATION_SCALE if wheel_acceleration else None)


def plant_of(generator: GeneratorDamper, r_min, r_max) -> Plant:
    """The ``Plant`` of a generator damper with converter bounds r_min, r_max (ohm)."""
    g = generator
    gain = g.transmission_ratio**2 * g.torque_constant * g.emf_constant / g.efficiency
    return Plant(gain=gain, internal=g.internal_resistance, r_min=jnp.asarray(r_min), r_max=jnp.asarray(r_max))


@typing.final
class ControlledResistance(AbstractLoad):
    """A resistance-emulating converter whose resistance R(t) a ``policy`` sets at every step,
    within [``resistance_min``, ``resistance_max``] (ohm, 0 < min < max), passing
    ``efficiency`` eta_c of its input power to storage, with an optional first-order actuator
    ``lag`` tau (s, static; 0: none; > 0: R is a state of the run, starting at R_max, what the
    simulator's storage metrics then report as ``storage_voltage_V``, in ohm). Built by
    ``controlled_generator``; in a run the generator's external resistance is R(t)
    (``controlled_at``), outside one it is R_min (the stiffest damping, for the step check).

    A policy that reads the wheel acceleration (``AbstractPolicy.reads_acceleration``) reads it
    through the wheel accelerometer's first-order filter of time constant ``accel_filter``
    tau_a (s, > 0, a leaf: parameter sets may differ; default ``DEFAULT_ACCEL_FILTER``; None, no
    leaf, when the policy does not read it): tau_a da_f/dt = a_w - a_f, a_f the
    load's state (m/s^2 at the damper, starting at 0, the car at rest; what ``storage_voltage_V``
    then reports), a_w = a_u / MR the wheel's acceleration at the present state (``measure``).
    The lag and such a policy are not combined (one state per corner)."""

    policy: AbstractPolicy
    resistance_min: Float[Array, "*b"]
    resistance_max: Float[Array, "*b"]
    efficiency: Float[Array, "*b"]
    lag: float = eqx.field(static=True, default=0.0)
    sharpness: float = eqx.field(static=True, default=DEFAULT_SHARPNESS)
    accel_filter: Float[Array, "*b"] | None = None
    """tau_a (s) of the wheel accelerometer's filter (None: the policy does not read it)."""
    present: Float[Array, "..."] | None = None
    """The lagged R (ohm), bound from the run's state (None outside a run)."""
    command: Float[Array, "..."] | None = None
    """The clipped command (ohm) at the present signals, bound by ``controlled_at``."""
    filtered: Float[Array, "..."] | None = None
    """The filtered wheel acceleration a_f (m/s^2), bound from the run's state (None: 0)."""
    measured: Float[Array, "..."] | None = None
    """The wheel acceleration a_w (m/s^2, at the damper) at the present state, bound by ``measure``."""

    def __init__(self, policy, resistance_min=0.05, resistance_max=20.0, efficiency=1.0, lag=0.0,
                 sharpness=DEFAULT_SHARPNESS, accel_filter=None):
        if not isinstance(policy, AbstractPolicy):
            raise InputError(f"policy must be a dampers.AbstractPolicy (Passive, Skyhook, Groundhook, Hybrid, Linear, "
                             f"MLP); got {type(policy).__name__}")
        _check_bounds("control", resistance_min, resistance_max)
        check_range("control efficiency", efficiency, 1e-6, 1.0)
        check_nonnegative("control lag", lag, "s")
        if np.ndim(lag) or is_traced(lag):
            raise InputError(f"control lag must be a single number (s); got {lag!r}")
        check_range("control sharpness", sharpness, 0.0, 0.25)
        accel_filter = _check_accel_filter("control accel_filter", accel_filter)
        # without an acceleration-reading policy no leaf: the program of such a car is unchanged
        self.accel_filter = jnp.asarray(accel_filter, dtype=float) if policy.reads_acceleration else None
        # every field set (equinox tells a module's wrapper fields apart by the number of its
        # attributes: leaving some unset could make a copy's tree structure differ from its own)
        self.present = self.command = self.filtered = self.measured = None
        if float(lag) > 0.0 and policy.reads_acceleration:
            raise InputError(f"control lag must be 0 with a policy that reads the wheel acceleration (the corner's one "
                             f"state is the accelerometer filter's); got lag {lag!r} s")
        self.policy = policy
        self.resistance_min = jnp.asarray(resistance_min, dtype=float)
        self.resistance_max = jnp.asarray(resistance_max, dtype=float)
        self.efficiency = jnp.asarray(efficiency, dtype=float)
        self.lag = float(lag)
        self.sharpness = float(sharpness)

    @property
    def reads_acceleration(self) -> bool:
        """True when the policy reads the filtered wheel acceleration (a_f is then the state)."""
        return self.policy.reads_acceleration

    @property
    def time_constant(self):
        """tau_a (s) of the wheel accelerometer's filter (``DEFAULT_ACCEL_FILTER`` without a leaf)."""
        return DEFAULT_ACCEL_FILTER if self.accel_filter is None else self.accel_filter

    @property
    def is_stateful(self) -> bool:
        """True with an actuator lag (R is then a state of the run) or an accelerometer filter
        (a_f is)."""
        return self.lag > 0.0 or self.reads_acceleration

    def driving_speed(self, omega, emf_constant):
        return omega

    def flows(self, external, back):
        delivered = self.efficiency * external
        zero = jnp.zeros_like(external)
        return {"power_electrical_W": delivered, "loss_wiring_W": zero, "loss_diode_W": zero,
                "loss_converter_W": external - delivered}

    def shares(self):
        return None  # R varies from step to step: the load fraction too

    def low_speed_share(self):
        return self.efficiency

    def resistive_limit(self) -> "ControlledResistance":
        return eqx.tree_at(lambda c: c.efficiency, self, jnp.ones_like(self.efficiency))

    def initial_state(self):
        if self.lag > 0.0:
            return self.resistance_max
        return jnp.zeros_like(self.resistance_max) if self.reads_acceleration else None

    def bind(self, state) -> "ControlledResistance":
        if self.lag > 0.0:
            return _replace(self, present=state)
        return _replace(self, filtered=state) if self.reads_acceleration else self

    def measure(self, acceleration) -> "ControlledResistance":
        """The load with its accelerometer reading the wheel acceleration ``acceleration``
        (m/s^2 at the damper, a_u / MR, up positive) at the present state: the filter's input,
        for ``state_rate``; a load that does not read it as is."""
        return _replace(self, measured=acceleration) if self.reads_acceleration else self

    def state_rate(self, current, emf):
        if self.lag > 0.0:
            return (self.command - self.present) / self.lag
        if self.reads_acceleration:
            return (self.measured - self.filtered) / self.time_constant
        return None

    def drawn(self):
        if not self.is_stateful:
            return None
        return jnp.zeros_like(self.present if self.lag > 0.0 else self.filtered)

    def storage_capacitance(self):
        return None if not self.is_stateful else jnp.zeros_like(self.resistance_max)

    def rate_bound(self, resistance):
        if self.lag > 0.0:
            return 1.0 / self.lag
        return 1.0 / self.time_constant if self.reads_acceleration else 0.0

    def batch_last(self, dtype) -> "ControlledResistance":
        policy = jax.tree.map(lambda x: jnp.asarray(x, dtype), self.policy)  # same shapes, the run's dtype
        out = eqx.tree_at(lambda c: (c.policy, c.resistance_min, c.resistance_max, c.efficiency), self,
                          (policy,) + tuple(column(x, dtype) for x in (self.resistance_min, self.resistance_max,
                                                                       self.efficiency)))
        if self.accel_filter is None:
            return out
        return eqx.tree_at(lambda c: c.accel_filter, out, column(self.accel_filter, dtype))

    def check(self, name: str) -> None:
        _check_bounds(name, self.resistance_min, self.resistance_max)
        check_range(f"{name}.efficiency", self.efficiency, 1e-6, 1.0)
        if self.accel_filter is not None:
            check_positive(f"{name}.accel_filter", self.accel_filter, "s")


def _replace(load: ControlledResistance, **fields) -> ControlledResistance:
    # a field may be None (eqx.tree_at cannot replace those): a field-by-field copy, as
    # SupercapBridge.bind does
    out = object.__new__(ControlledResistance)
    for f in dataclasses.fields(load):
        if isinstance(getattr(ControlledResistance, f.name, None), property):
            continue  # is_stateful
        object.__setattr__(out, f.name, fields.get(f.name, getattr(load, f.name)))
    return out


def _check_accel_filter(name: str, value):
    """The filter's time constant tau_a (None: ``DEFAULT_ACCEL_FILTER``) if every element is a
    finite number > 0 (s), else InputError naming ``name`` and the range."""
    if value is None:
        return DEFAULT_ACCEL_FILTER
    try:
        check_positive(name, value, "s")
    except InputError as err:
        raise InputError(f"{name} must be a finite number > 0 (s: the wheel accelerometer filter's time constant "
                         f"tau_a, default {DEFAULT_ACCEL_FILTER:g}); {str(err).split('; ', 1)[-1]}") from None
    return value


def _check_bounds(name: str, lo, hi) -> None:
    check_positive(f"{name} resistance_min", lo, "ohm")
    check_positive(f"{name} resistance_max", hi, "ohm")
    if not (is_traced(lo) or is_traced(hi)) and np.any(np.asarray(lo, float) >= np.asarray(hi, float)):
        raise InputError(f"{name} resistance_min must be < resistance_max (ohm); got {np.asarray(lo).tolist()} >= "
                         f"{np.asarray(hi).tolist()}")


def is_controlled(damper) -> bool:
    """True for a generator damper behind a ``ControlledResistance``."""
    return isinstance(damper, GeneratorDamper) and isinstance(damper.load, ControlledResistance)


def controlled_generator(generator: GeneratorDamper, policy: AbstractPolicy, resistance_range=(0.05, 20.0),
                         efficiency=1.0, lag=0.0, sharpness=DEFAULT_SHARPNESS, accel_filter=None) -> GeneratorDamper:
    """``generator`` behind a ``ControlledResistance`` of ``policy`` within ``resistance_range``
    (R_min, R_max) ohm, converter ``efficiency``, actuator ``lag`` (s) and wheel-accelerometer
    filter ``accel_filter`` tau_a (s, > 0; None: ``DEFAULT_ACCEL_FILTER``; used when the policy
    reads the wheel acceleration); its external resistance (outside a run) R_min."""
    if not isinstance(generator, GeneratorDamper):
        raise InputError(f"generator must be a dampers.GeneratorDamper; got {type(generator).__name__}")
    if np.shape(resistance_range) != (2,):
        raise InputError(f"resistance_range must be (R_min, R_max) ohm; got {resistance_range!r}")
    load = ControlledResistance(policy, resistance_range[0], resistance_range[1], efficiency, lag, sharpness, accel_filter)
    return eqx.tree_at(lambda g: (g.external_resistance, g.load), generator,
                       (jnp.asarray(resistance_range[0], dtype=float), load))


def controlled_at(damper: GeneratorDamper, signals: Signals) -> GeneratorDamper:
    """The damper at the present ``signals``: its external resistance the converter's R(t)
    (the clipped command, or the lagged state clipped into the bounds) and the command bound
    for the lag's rate. A policy that reads the wheel acceleration gets the load's filtered
    a_f (its bound state; 0 unbound) as ``Signals.wheel_acceleration``. Any other damper is
    returned as is."""
    if not is_controlled(damper):
        return damper
    load: ControlledResistance = damper.load
    lo, hi = load.resistance_min, load.resistance_max
    plant = plant_of(damper, lo, hi)
    if load.reads_acceleration:  # the accelerometer's filtered output: a state, no algebraic loop
        af = (jnp.zeros_like(signals.relative) if load.filtered is None
              else jnp.broadcast_to(load.filtered, jnp.shape(signals.relative)))
        signals = Signals(signals.relative, signals.body, signals.wheel, signals.stroke, af)
    command = smooth_clip(load.policy.resistance(signals, plant), lo, hi, load.sharpness)
    r = jnp.clip(load.present, lo, hi) if load.lag > 0.0 else command
    return eqx.tree_at(lambda g: (g.external_resistance, g.load), damper, (r, _replace(load, command=command)))
