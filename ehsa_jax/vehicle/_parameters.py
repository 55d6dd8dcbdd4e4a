"""Vehicle parameters (equinox Modules): the 7-DOF full car and the 2-DOF quarter car.

Coordinates are measured from static equilibrium (gravity is balanced by the static spring
and tyre deflections). Heave z_B up, pitch theta and roll phi as in the report's Appendix A:
the body above a corner moves by z_B + gx theta + gy phi with gx = -L_F (front), +L_B (rear),
gy = +L_L (left), -L_R (right). Corners are ordered FL, FR, RL, RR (a quarter car has one
corner, "Q"). Suspension deflection is positive in compression; the damper sees the wheel
deflection divided by the motion ratio MR and the wheel sees the spring rate K / MR^2.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ..dampers import AbstractDamper
from .._validate import InputError, check_choice, check_nonnegative, check_positive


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
        if isinstance(d, AbstractDamper):
            d.check(f"vehicle.{name}")
        elif d is not None:
            raise InputError(f"vehicle.{name} must be a damper; got {type(d).__name__}")
    return vehicle
