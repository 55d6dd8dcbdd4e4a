"""The electromagnetic energy-harvesting (EHSA) damper: a rotary PM generator behind a
transmission (the report's eq. (1))."""

from __future__ import annotations

import typing
from typing import ClassVar

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._validate import check_nonnegative, check_positive, check_range
from ._base import AbstractDamper, columns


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
    """Mechanical efficiency eta of the transmission, (0, 1]."""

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
    ):
        check_positive("generator torque_constant", torque_constant, "N m/A")
        check_positive("generator emf_constant", emf_constant, "V s/rad")
        check_nonnegative("generator internal_resistance", internal_resistance, "ohm")
        check_positive("generator external_resistance", external_resistance, "ohm")
        check_nonnegative("generator inductance", inductance, "H")
        check_nonnegative("generator pole_pairs", pole_pairs)
        check_positive("generator transmission_ratio", transmission_ratio, "rad/m")
        check_range("generator efficiency", efficiency, 1e-6, 1.0)
        self.torque_constant = jnp.asarray(torque_constant, dtype=float)
        self.emf_constant = jnp.asarray(emf_constant, dtype=float)
        self.internal_resistance = jnp.asarray(internal_resistance, dtype=float)
        self.external_resistance = jnp.asarray(external_resistance, dtype=float)
        self.inductance = jnp.asarray(inductance, dtype=float)
        self.pole_pairs = jnp.asarray(pole_pairs, dtype=float)
        self.transmission_ratio = jnp.asarray(transmission_ratio, dtype=float)
        self.efficiency = jnp.asarray(efficiency, dtype=float)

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

    def force(self, v):
        omega = self.transmission_ratio * v
        x = self.pole_pairs * omega * self.inductance / self.resistance  # p Omega / wp
        torque = self.torque_constant * self.emf_constant * omega / (self.resistance * (1.0 + x**2))
        return self.transmission_ratio * torque / self.efficiency

    def load_fraction(self):
        return self.efficiency * self.external_resistance / self.resistance


    def max_slope(self):
        return self.low_speed_coefficient  # F = c v / (1 + x^2) is steepest at v = 0

    def for_integration(self) -> "GeneratorDamper":
        return self

    def batch_last(self, dtype) -> "GeneratorDamper":
        return columns(self, dtype)

    def check(self, name: str) -> None:
        """Checked when built (``__init__``)."""
