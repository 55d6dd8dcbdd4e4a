"""The electromagnetic energy-harvesting (EHSA) damper: a rotary PM generator behind a
transmission (the report's eq. (1)), with the rotor's inertia and a transmission efficiency
that depends on the direction of power flow (``docs/harvester.md``)."""

from __future__ import annotations

import typing
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._validate import InputError, check_nonnegative, check_positive, check_range
from ._base import AbstractDamper, column
from ._loads import AbstractLoad, ResistorLoad

DEFAULT_POWER_SCALE = 1.0
"""Sharpness of the direction-dependent efficiency, W (``GeneratorDamper.power_scale``)."""


def backdrive_share(x, exact: bool):
    """(s, ds') of the direction law at x = -P / P_s (P the power the rotor side draws):
    s = psi(x) / x with psi the Huber ramp (0 for x <= 0, x^2/2 for x < 1, x - 1/2 beyond),
    i.e. 0, x/2, 1 - 1/(2x); ds' = d(x s)/dx = psi'(x) = clip(x, 0, 1). ``exact``: the step
    [x > 0] and its own d(x s)/dx (P_s = 0)."""
    if exact:
        s = (x > 0).astype(x.dtype)
        return s, s
    s = jnp.where(x <= 0, 0.0, jnp.where(x < 1, 0.5 * x, 1.0 - 0.5 / jnp.maximum(x, 1.0)))
    return s.astype(x.dtype), jnp.clip(x, 0.0, 1.0)


@typing.final
class GeneratorDamper(AbstractDamper):
    """Electromagnetic energy-harvesting damper: a rotary PM generator behind a transmission.

    The damper velocity v (m/s) turns the rotor at Omega = ``transmission_ratio`` v (rad/s per
    m/s, e.g. 2 pi / lead of a ball screw). The generator torque follows the report's eq. (1),
    T = Kt Ke Omega / (R (1 + (p Omega / wp)^2)), R = Ri + Re, with pole frequency
    wp = R / L (eq. above (1)); at low speed it is the viscous law of eqs. (2)-(3). The
    transmission has mechanical efficiency eta, so the force at the damper is
    F = ratio T / eta and the electrical power delivered to the external load is
    eta Re / (Ri + Re) F v.

    With ``rotor_inertia`` J (kg m^2, rotor and screw/gear together, at the rotor) the rotor
    side demands the force R = r T + b a at the damper, b = J r^2 the inertance (kg) and a the
    damper acceleration. The transmission carries R: when the rotor side draws power
    (P = R v >= 0) the damper force is F = R / eta, when it returns power (P < 0: the rotor's
    kinetic energy driving the suspension) F = eta R. The switch is smooth over the power
    scale P_s = ``power_scale`` (W): F = R / eta - (1/eta - eta) R s(-P / P_s) with s the
    Huber-ramp share of ``backdrive_share`` (exactly 0 for P >= 0, so the electrical torque
    alone, whose power is never negative, is divided by eta exactly as without inertia);
    P_s = 0 is the exact (non-smooth) law. The smooth law differs from the exact one only for
    P < 0, by at most (1/eta - eta) P_s / 2 in power; F is monotone in R with slope in
    [eta, 1/eta]. Without ``rotor_inertia`` (None, the default: no leaf) the damper is the
    force law alone, bit for bit as before.

    ``load`` (``dampers.AbstractLoad``): what the current flows into, behind R_e: the resistor
    R_e itself (``ResistorLoad``, the default, bit for bit the law above), a diode bridge into a
    battery (``BatteryBridge``: R_e the wiring), into a supercapacitor whose voltage is a state
    of the run (``SupercapBridge``: ``has_state``, ``with_state``, ``state_rate``) or a
    resistance-emulating converter (``EmulatedResistance``: R_e the emulated resistance). A load with a back-voltage u(E)
    drives the current with the EMF beyond it: Omega in T's numerator becomes
    (E - u(E)) / Ke, E = Ke Omega (``AbstractLoad.driving_speed``), the winding's reactance
    reducing it as in eq. (1) (``docs/harvester.md``).
    """

    is_linear: ClassVar[bool] = False
    torque_constant: Float[Array, "*b"]
    """Kt, N m/A."""
    emf_constant: Float[Array, "*b"]
    """Ke, V s/rad."""
    internal_resistance: Float[Array, "*b"]
    """Ri, ohm."""
    external_resistance: Float[Array, "*b"]
    """Re (the load), ohm."""
    inductance: Float[Array, "*b"]
    """L, H."""
    pole_pairs: Float[Array, "*b"]
    """p, dimensionless."""
    transmission_ratio: Float[Array, "*b"]
    """Rotor speed per damper velocity, rad/m."""
    efficiency: Float[Array, "*b"]
    """Mechanical efficiency eta of the transmission, (0, 1], both directions of power flow."""
    load: AbstractLoad
    """The electrical load behind R_e (``ResistorLoad``: R_e is the load)."""
    rotor_inertia: Float[Array, "*b"] | None = None
    """J of the rotor and screw/gear about the rotor axis, kg m^2 (None: no inertia)."""
    power_scale: float = eqx.field(static=True, default=DEFAULT_POWER_SCALE)
    """Sharpness P_s (W) of the direction-dependent efficiency (0: the exact law)."""

    def __init__(
        self,
        torque_constant=0.1,
        emf_constant=0.1,
        internal_resistance=0.5,
        external_resistance=0.5,
        inductance=1e-3,
        pole_pairs=4.0,
        transmission_ratio=2 * np.pi / 0.01,
        efficiency=0.9,
        rotor_inertia=None,
        power_scale=DEFAULT_POWER_SCALE,
        load=None,
    ):
        _check_leaves("generator ", torque_constant, emf_constant, internal_resistance, external_resistance, inductance,
                      pole_pairs, transmission_ratio, efficiency, rotor_inertia)
        check_nonnegative("generator power_scale", power_scale, "W")
        if np.ndim(power_scale):
            raise InputError(f"generator power_scale must be a single number (W); got shape {np.shape(power_scale)}")
        self.torque_constant = jnp.asarray(torque_constant, dtype=float)
        self.emf_constant = jnp.asarray(emf_constant, dtype=float)
        self.internal_resistance = jnp.asarray(internal_resistance, dtype=float)
        self.external_resistance = jnp.asarray(external_resistance, dtype=float)
        self.inductance = jnp.asarray(inductance, dtype=float)
        self.pole_pairs = jnp.asarray(pole_pairs, dtype=float)
        self.transmission_ratio = jnp.asarray(transmission_ratio, dtype=float)
        self.efficiency = jnp.asarray(efficiency, dtype=float)
        if rotor_inertia is not None:
            self.rotor_inertia = jnp.asarray(rotor_inertia, dtype=float)
        self.power_scale = float(power_scale)
        if load is None:
            load = ResistorLoad()
        if not isinstance(load, AbstractLoad):
            raise InputError(f"generator load must be a load (ResistorLoad, BatteryBridge, SupercapBridge, "
                             f"EmulatedResistance); "
                             f"got {type(load).__name__}")
        self.load = load

    @property
    def resistance(self):
        """Total circuit resistance Ri + Re, ohm."""
        return self.internal_resistance + self.external_resistance

    @property
    def low_speed_coefficient(self):
        """Viscous coefficient at low speed, N s/m at the damper: ratio^2 Kt Ke / (R eta)."""
        return self.transmission_ratio**2 * self.torque_constant * self.emf_constant / (
            self.resistance * self.efficiency
        )

    def _torque(self, v):
        """(Omega, driving speed, T): rotor speed (rad/s), the speed whose EMF drives the
        current (``AbstractLoad.driving_speed``) and the electrical torque (N m)."""
        omega = self.transmission_ratio * v
        x = self.pole_pairs * omega * self.inductance / self.resistance  # p Omega / wp
        drive = self.load.driving_speed(omega, self.emf_constant)
        torque = self.torque_constant * self.emf_constant * drive / (self.resistance * (1.0 + x**2))
        return omega, drive, torque

    def rotor_force(self, v):
        """The electrical torque referred to the damper, r T (N): the force the generator
        demands before the transmission's loss (its power r T v is never negative)."""
        return self.transmission_ratio * self._torque(v)[2]

    def power_flows(self, v, a=None):
        """Where the damper's power goes (W, elementwise at damper velocity ``v`` m/s and, with
        a rotor inertia, acceleration ``a`` m/s^2): the electrical power T Omega splits into the
        coil's I^2 R_i (``loss_coil_W``) and what the load does with the rest
        (``AbstractLoad.flows``: ``power_electrical_W`` into storage, ``loss_wiring_W``,
        ``loss_diode_W``, ``loss_converter_W``); ``loss_transmission_W`` is F v less what the
        rotor side takes (``transmission_loss``). Their sum is F v less the rotor's
        kinetic-energy rate b a v."""
        omega, drive, torque = self._torque(v)
        resistive = torque * drive  # into R_i + R_e: R (1 + x^2) I^2
        back = torque * (omega - drive)  # against the load's back-voltage
        out = dict(self.load.flows(resistive * (self.external_resistance / self.resistance), back))
        out["loss_coil_W"] = resistive * (self.internal_resistance / self.resistance)
        if self.rotor_inertia is None or a is None:
            out["loss_transmission_W"] = torque * omega * (1.0 / self.efficiency - 1.0)
        else:
            out["loss_transmission_W"] = self.transmission_loss(v, a)
        return out

    @property
    def has_state(self) -> bool:
        """True when the load has a state of its own (``AbstractLoad.is_stateful``)."""
        return self.load.is_stateful

    def with_state(self, state) -> "GeneratorDamper":
        """The damper with its load at the present ``state`` (``AbstractLoad.bind``; V for a
        supercapacitor, shaped like the damper velocities it is evaluated at)."""
        return eqx.tree_at(lambda g: g.load, self, self.load.bind(state))

    def state_rate(self, v):
        """d state / dt of the load (V/s for a supercapacitor) at damper velocity ``v`` (m/s):
        ``AbstractLoad.state_rate`` at the current T / Ke (the current whose product with the
        back-voltage is the power ``power_flows`` puts against it) and the back-EMF Ke Omega."""
        omega, _, torque = self._torque(v)
        return self.load.state_rate(torque / self.emf_constant, self.emf_constant * omega)

    def state_rate_bound(self):
        """A bound on the load state's stiffest rate, 1/s (``AbstractLoad.rate_bound``)."""
        return self.load.rate_bound(self.resistance)

    def power_shares(self):
        """Constant shares of the force law's power F(v) v in each sink of ``power_flows`` (the
        transmission's: without rotor inertia), or None when the load's shares vary."""
        shares = self.load.shares()
        if shares is None:
            return None
        eta = self.efficiency
        ext = eta * self.external_resistance / self.resistance
        out = {k: (self.load_fraction() if k == "power_electrical_W" else ext * s) for k, s in shares.items()}
        out["loss_coil_W"] = eta * self.internal_resistance / self.resistance
        out["loss_transmission_W"] = 1.0 - eta
        return out

    def force(self, v):
        return self.rotor_force(v) / self.efficiency

    def inertance(self):
        if self.rotor_inertia is None:
            return None
        return self.rotor_inertia * self.transmission_ratio**2

    def inertial_force(self, v, a):
        b = self.inertance()
        if b is None:
            return self.force(v), jnp.zeros_like(self.force(v) * a)
        demand = self.rotor_force(v) + b * a  # R = r (T + J Omega'), N
        eta = self.efficiency
        gap = 1.0 / eta - eta
        exact = self.power_scale == 0.0
        x = -(demand * v) / (1.0 if exact else self.power_scale)
        s, ds = backdrive_share(x, exact)
        return demand / eta - gap * demand * s, b * (1.0 / eta - gap * ds)

    def transmission_loss(self, v, a):
        """Power lost in the transmission (W): F v - R v, the damper's mechanical power less
        what reaches the rotor side (electrical torque and rotor inertia)."""
        f, _ = self.inertial_force(v, a)
        b = self.inertance()
        demand = self.rotor_force(v) + (0.0 if b is None else b * a)
        return (f - demand) * v

    def load_fraction(self):
        """Share of F(v) v delivered to storage: eta R_e / R times the load's share (exact at
        every speed for constant shares, ``power_shares``; the low-speed share otherwise)."""
        share = self.load.low_speed_share()
        fraction = self.efficiency * self.external_resistance / self.resistance
        return fraction if isinstance(share, float) and share == 1.0 else fraction * share

    def max_slope(self):
        return self.low_speed_coefficient  # F = c v / (1 + x^2) is steepest at v = 0

    def for_integration(self) -> "GeneratorDamper":
        return self

    def batch_last(self, dtype) -> "GeneratorDamper":
        is_load = lambda x: isinstance(x, AbstractLoad)  # noqa: E731
        return jax.tree.map(lambda x: x.batch_last(dtype) if is_load(x) else column(x, dtype), self, is_leaf=is_load)

    def check(self, name: str) -> None:
        """Checked when built (``__init__``); every leaf and the load again (they may be replaced,
        e.g. by ``eqx.tree_at`` or ``dataclasses.replace``)."""
        _check_leaves(f"{name}.", self.torque_constant, self.emf_constant, self.internal_resistance,
                      self.external_resistance, self.inductance, self.pole_pairs, self.transmission_ratio,
                      self.efficiency, self.rotor_inertia)
        self.load.check(f"{name}.load")


def _check_leaves(prefix: str, kt, ke, ri, re, inductance, pole_pairs, ratio, efficiency, inertia) -> None:
    """A generator's numbers in their ranges (names ``prefix + field``): Kt, Ke, R_e and the
    transmission ratio > 0; R_i, L, p and J >= 0; the efficiency in [1e-6, 1]."""
    check_positive(f"{prefix}torque_constant", kt, "N m/A")
    check_positive(f"{prefix}emf_constant", ke, "V s/rad")
    check_nonnegative(f"{prefix}internal_resistance", ri, "ohm")
    check_positive(f"{prefix}external_resistance", re, "ohm")
    check_nonnegative(f"{prefix}inductance", inductance, "H")
    check_nonnegative(f"{prefix}pole_pairs", pole_pairs)
    check_positive(f"{prefix}transmission_ratio", ratio, "rad/m")
    check_range(f"{prefix}efficiency", efficiency, 1e-6, 1.0)
    if inertia is not None:
        check_nonnegative(f"{prefix}rotor_inertia", inertia, "kg m^2")
