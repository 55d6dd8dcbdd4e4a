"""Damper force laws, evaluated at the damper (not at the wheel).

Sign convention: the damper velocity ``v`` (m/s) is positive in compression (jounce: the wheel
moves up relative to the body), and the force ``F(v)`` (N) is positive when it resists
compression. The wheel sees ``F / MR`` and the damper velocity is ``v_wheel / MR`` (MR = wheel
travel / damper travel), so the mechanical power ``F v`` is the same seen from either side.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._validate import InputError, is_traced, check_finite, check_nonnegative, check_positive, check_range

# The report's Table 6 (Bilstein dynamometer, multilinear fit), velocity cm/s -> force N.
SUNSWIFT_FRONT_TABLE = (
    (-54.6, -32.0, -16.2, -6.3, 0.0, 5.0, 16.1, 55.2),
    (-3902.0, -3100.0, -1019.0, -110.0, 0.0, 271.0, 902.0, 1408.0),
)
SUNSWIFT_REAR_TABLE = (
    (-54.8, -16.2, 0.0, 7.7, 16.1, 54.7),
    (-3253.0, -1195.0, 0.0, 814.0, 1078.0, 1885.0),
)
# The report's linear approximations about the origin (section 7.2), N s/m at the damper.
SUNSWIFT_FRONT_LINEAR = 4550.0
SUNSWIFT_REAR_LINEAR = 6960.0


class AbstractDamper(eqx.Module):
    """A damper: ``force(v)`` in N for damper velocity v in m/s (compression positive)."""

    def force(self, v: Float[Array, "..."]) -> Float[Array, "..."]:
        """Damper force F (N, at the damper, resisting compression when > 0) at damper
        velocity ``v`` (m/s, compression positive), elementwise over any batch."""
        raise NotImplementedError

    def load_fraction(self) -> Float[Array, "*b"]:
        """Fraction of the mechanical power F v that reaches an electrical load (0: passive)."""
        return jnp.zeros(())

    @property
    def is_linear(self) -> bool:
        """True for a viscous damper F = c v (the spectral engine needs one)."""
        return False

    def linear_rate(self, bound: bool = False):
        """Damping coefficient (N s/m) of a linear damper; with ``bound`` the largest slope of
        a nonlinear one (used to bound the stiffest mode). Nonlinear without bound: error."""
        raise InputError(
            f"{type(self).__name__} is nonlinear: the spectral (linear) engine needs damper 'linear'"
        )

    def for_integration(self) -> "AbstractDamper":
        """The same force law in the form the simulator evaluates at every RK4 stage (constants
        computed once per run, so reverse-mode gradients accumulate on them, not on the raw
        parameters, at every stage)."""
        return self


class LinearDamper(AbstractDamper):
    """Viscous damper F = c v; ``coefficient`` c in N s/m at the damper."""

    coefficient: Float[Array, "*b"]

    def __init__(self, coefficient: ArrayLike):
        check_nonnegative("damping coefficient", coefficient, "N s/m")
        self.coefficient = jnp.asarray(coefficient, dtype=float)

    def force(self, v):
        return self.coefficient * v

    def linear_rate(self, bound: bool = False):
        return self.coefficient

    @property
    def is_linear(self) -> bool:
        return True


class TableDamper(AbstractDamper):
    """Piecewise-linear force-velocity map (dynamometer lookup table).

    ``velocity`` (m/s, strictly increasing, at least 2 points) and ``force`` (N). Beyond the
    tested range the end segments are extended linearly (the report, section 4.4). Written as
    a sum of hinges, F(v) = F0 + s0 (v - v0) + sum_k (s_k - s_{k-1}) max(v - v_k, 0), which
    vectorises over any batch and is differentiable in the table values.
    """

    velocity: Float[Array, " m"]
    force_values: Float[Array, " m"]

    def __init__(self, velocity: ArrayLike, force: ArrayLike):
        if is_traced((velocity, force)):  # inside jit/grad: checked by the caller's entry point
            self.velocity, self.force_values = jnp.asarray(velocity), jnp.asarray(force)
            return
        v = np.asarray(velocity, dtype=float)
        f = np.asarray(force, dtype=float)
        check_finite("damper table velocity", v)
        check_finite("damper table force", f)
        if v.ndim != 1 or v.shape != f.shape:
            raise InputError(
                f"damper table velocity and force must be 1-D of equal length; got shapes {v.shape} and {f.shape}"
            )
        if v.size < 2:
            raise InputError(f"damper table needs at least 2 points; got {v.size}")
        if np.any(np.diff(v) <= 0):
            raise InputError(f"damper table velocity must be strictly increasing; got {v.tolist()}")
        self.velocity = jnp.asarray(v)
        self.force_values = jnp.asarray(f)

    @classmethod
    def from_cm_s(cls, velocity_cm_s, force_n) -> "TableDamper":
        """Build from a table in cm/s and N (the report's Table 6 units)."""
        return cls(np.asarray(velocity_cm_s, dtype=float) / 100.0, force_n)

    def linear_rate(self, bound: bool = False):
        if not bound:
            return super().linear_rate(bound)
        slopes = (self.force_values[1:] - self.force_values[:-1]) / (self.velocity[1:] - self.velocity[:-1])
        return jnp.max(jnp.abs(slopes), axis=0)

    def force(self, v):
        return self.for_integration().force(v)

    def for_integration(self) -> "HingeDamper":
        """The table as a sum of hinges (offset, slope and kinks computed once)."""
        vk, fk = self.velocity, self.force_values  # (m,) or batch-last (m, n)
        slopes = (fk[1:] - fk[:-1]) / (vk[1:] - vk[:-1])
        return HingeDamper(knots=vk[1:-1], offset=fk[0] - slopes[0] * vk[0], slope=slopes[0], kinks=slopes[1:] - slopes[:-1])


class HingeDamper(AbstractDamper):
    """F(v) = offset + slope v + sum_k kinks_k max(v - knots_k, 0) (N, v in m/s): a
    piecewise-linear damper as the simulator evaluates it (``TableDamper.for_integration``).

    ``knots`` (m/s) and ``kinks`` (N s/m, slope changes) of shape (k,) or batch-last (k, n).
    """

    knots: Float[Array, "k *b"]
    offset: Float[Array, "*b"]
    slope: Float[Array, "*b"]
    kinks: Float[Array, "k *b"]

    def force(self, v):
        v = jnp.asarray(v)
        out = self.offset + self.slope * v
        if self.knots.shape[0]:
            expand = lambda x: x.reshape(x.shape[:1] + (1,) * (jnp.ndim(v) - (x.ndim - 1)) + x.shape[1:])  # noqa: E731
            out = out + jnp.sum(expand(self.kinks) * jnp.maximum(v[None] - expand(self.knots), 0.0), axis=0)
        return out


class GeneratorDamper(AbstractDamper):
    """Electromagnetic energy-harvesting damper: a rotary PM generator behind a transmission.

    The damper velocity v (m/s) turns the rotor at Omega = ``transmission_ratio`` v (rad/s per
    m/s, e.g. 2 pi / lead of a ball screw). The generator torque follows the report's eq. (1),
    T = Kt Ke Omega / (R (1 + (p Omega / wp)^2)), R = Ri + Re, with pole frequency
    wp = R / L (eq. above (1)); at low speed it is the viscous law of eqs. (2)-(3). The
    transmission has mechanical efficiency eta, so the force at the damper is
    F = ratio T / eta and the electrical power delivered to the external load is
    eta Re / (Ri + Re) F v.

    Fields: ``torque_constant`` Kt (N m/A), ``emf_constant`` Ke (V s/rad),
    ``internal_resistance`` Ri (ohm), ``external_resistance`` Re (ohm), ``inductance`` L (H),
    ``pole_pairs`` p (-), ``transmission_ratio`` (rad/m), ``efficiency`` eta (0-1].
    """

    torque_constant: Float[Array, "*b"]
    emf_constant: Float[Array, "*b"]
    internal_resistance: Float[Array, "*b"]
    external_resistance: Float[Array, "*b"]
    inductance: Float[Array, "*b"]
    pole_pairs: Float[Array, "*b"]
    transmission_ratio: Float[Array, "*b"]
    efficiency: Float[Array, "*b"]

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

    def linear_rate(self, bound: bool = False):
        if not bound:
            return super().linear_rate(bound)
        return self.low_speed_coefficient  # F = c v / (1 + x^2) is steepest at v = 0

    def load_fraction(self):
        return self.efficiency * self.external_resistance / self.resistance


def sunswift_table(axle: str) -> TableDamper:
    """The report's Table 6 damper of the Sunswift VII, ``axle`` 'front' or 'rear'."""
    table = {"front": SUNSWIFT_FRONT_TABLE, "rear": SUNSWIFT_REAR_TABLE}[axle]
    return TableDamper.from_cm_s(*table)


def sunswift_linear(axle: str) -> LinearDamper:
    """The report's linear approximation (4550 / 6960 N s/m) of the Sunswift VII damper."""
    return LinearDamper({"front": SUNSWIFT_FRONT_LINEAR, "rear": SUNSWIFT_REAR_LINEAR}[axle])


def sunswift_generator(axle: str) -> GeneratorDamper:
    """A generator damper whose low-speed coefficient matches the linear Sunswift damper.

    Kt = Ke = 0.1 N m/A, Ri = 0.3 ohm, a 10 mm-lead ball screw and eta = 0.9; the external
    resistance is set so that ratio^2 Kt Ke / (R eta) equals 4550 (front) or 6960 (rear) N s/m.
    """
    c = {"front": SUNSWIFT_FRONT_LINEAR, "rear": SUNSWIFT_REAR_LINEAR}[axle]
    ratio, kt, eta, ri = 2 * np.pi / 0.01, 0.1, 0.9, 0.3
    r_total = ratio**2 * kt * kt / (c * eta)
    return GeneratorDamper(
        torque_constant=kt,
        emf_constant=kt,
        internal_resistance=ri,
        external_resistance=r_total - ri,
        transmission_ratio=ratio,
        efficiency=eta,
    )


DAMPER_KINDS = ("table", "linear", "ehsa")


def sunswift_damper(kind: str, axle: str) -> AbstractDamper:
    """Sunswift VII damper of a kind in DAMPER_KINDS for 'front' or 'rear' (force in N at the
    damper against damper velocity in m/s): ``table`` (Table 6), ``linear`` (4550 / 6960 N s/m)
    or ``ehsa`` (``sunswift_generator``)."""
    if kind not in DAMPER_KINDS:
        raise InputError(f"damper must be one of {', '.join(DAMPER_KINDS)}; got {kind!r}")
    return {"table": sunswift_table, "linear": sunswift_linear, "ehsa": sunswift_generator}[kind](axle)
