"""The generator damper's electrical load: what the current flows into (``docs/harvester.md``).

A load is seen by the generator through two things: the **back-voltage** u(E) it holds against
the back-EMF E (V; zero for a resistance, the battery and the diodes behind a bridge), and the
share of the power into the external resistance R_e (``GeneratorDamper.external_resistance``)
that reaches storage. The generator's current is driven by the EMF beyond the back-voltage,
E - u(E), through the circuit's resistance R = R_i + R_e with the winding's reactance as in the
report's eq. (1) (``GeneratorDamper.rotor_force``).

A load may have a state of its own (``AbstractLoad.is_stateful``: ``SupercapBridge``, a bridge
into a capacitor whose voltage evolves): the simulator carries it in ``vehicle.RideState.e``,
integrates its ``state_rate`` with the mechanics and binds it (``bind``) before it evaluates the
load.

Every concrete load is final; to add one, subclass :class:`AbstractLoad` and implement each
abstract method.
"""

from __future__ import annotations

import abc
import dataclasses
import typing
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._validate import InputError, check_fraction, check_nonnegative, check_positive, is_traced
from ._base import column

DEFAULT_VOLTAGE_SCALE = 0.1
"""Sharpness of the bridge's dead band, V (``BatteryBridge.voltage_scale``)."""


def huber_abs(x, scale: float):
    """|x| with its kink rounded over ``scale``: x^2 / (2 s) + s / 2 for |x| < s, |x| beyond
    (C1; exact where |x| >= s; ``scale`` 0: |x| itself)."""
    if scale == 0.0:
        return jnp.abs(x)
    return jnp.where(jnp.abs(x) < scale, x * x / (2.0 * scale) + 0.5 * scale, jnp.abs(x))


def smooth_ramp(x, scale: float):
    """max(x, 0) with its kink rounded over ``scale``: (x + |x|_s) / 2 with the Huber |.| of
    ``huber_abs`` (exactly 0 for x <= -s, exactly x for x >= s, (x + s)^2 / (4 s) between)."""
    return 0.5 * (x + huber_abs(x, scale))


def dead_band_excess(emf, threshold, scale: float):
    """The EMF beyond a diode bridge's dead band: E - clip(E, -V0, V0) = sign(E) max(|E| - V0, 0)
    with V0 = ``threshold`` (V), as ramp(E - V0) - ramp(-E - V0) with the ``smooth_ramp`` of
    sharpness ``scale`` (V): odd, nondecreasing (slope in [0, 1]), exactly 0 for |E| <= V0 - s
    (no current), exact for |E| >= V0 + s, within s / 4 of the exact law between; V0 = 0 gives
    E exactly."""
    excess = smooth_ramp(emf - threshold, scale) - smooth_ramp(-emf - threshold, scale)
    return jnp.where(threshold > 0, excess, emf)


class AbstractLoad(eqx.Module):
    """The electrical load of a generator damper (its parameters are leaves).

    A **stateful** load (``is_stateful``: a supercapacitor) has a state of its own, one number
    per corner (its voltage, V), integrated by the simulator with the mechanics: the simulator
    binds the present state (``bind``) before it asks for forces and flows, and integrates
    ``state_rate``. A stateless load ignores all of that (``initial_state`` None)."""

    is_stateful: eqx.AbstractClassVar[bool]
    """True when the load carries a state integrated with the ride state."""

    @abc.abstractmethod
    def driving_speed(self, omega: Float[Array, "..."], emf_constant: Float[Array, "*b"]) -> Float[Array, "..."]:
        """The rotor speed (rad/s) whose EMF drives the current: Omega itself for a load without
        back-voltage (the same array: eq. (1) bit for bit), (E - u(E)) / Ke behind a
        back-voltage u (V), E = Ke Omega."""

    @abc.abstractmethod
    def flows(self, external: Float[Array, "..."], back: Float[Array, "..."]) -> dict:
        """Where the power goes (W, elementwise): ``external`` is the power into the external
        resistance R_e, ``back`` the power against the back-voltage. Returns the powers
        delivered to storage (``power_electrical_W``) and lost in the wiring, the diodes and the
        converter (``loss_wiring_W``, ``loss_diode_W``, ``loss_converter_W``); they sum to
        external + back."""

    @abc.abstractmethod
    def shares(self) -> dict | None:
        """The constant shares of the power into R_e that ``flows`` gives (no back-voltage and
        a constant efficiency), or None when they depend on the operating point (then the
        simulator accumulates ``flows`` at every step)."""

    @abc.abstractmethod
    def low_speed_share(self) -> Float[Array, "*b"] | float:
        """The share of the power into R_e delivered to storage as the speed goes to 0 (the
        load fraction of a linear companion; 0 behind a dead band)."""

    @abc.abstractmethod
    def resistive_limit(self) -> "AbstractLoad":
        """The same kind of load (same pytree structure) at parameters where it is exactly the
        resistor R_e with constant shares: no back-voltage, efficiency 1 (the control
        variate's linear companion)."""

    @abc.abstractmethod
    def initial_state(self) -> Float[Array, "*b"] | None:
        """The state at the start of a run (a supercapacitor's voltage, V), None without one."""

    @abc.abstractmethod
    def bind(self, state: Float[Array, "..."]) -> "AbstractLoad":
        """The load at its present ``state`` (what ``driving_speed``, ``flows``, ``state_rate``
        and ``drawn`` then use); a stateless load is returned as is."""

    @abc.abstractmethod
    def state_rate(self, current: Float[Array, "..."], emf: Float[Array, "..."]) -> Float[Array, "..."] | None:
        """d state / dt at the generator's signed ``current`` (A, T / Ke) and back-EMF ``emf``
        (V), at the bound state; None without a state."""

    @abc.abstractmethod
    def drawn(self) -> Float[Array, "..."] | None:
        """The power (W) the storage's own load draws from it at the bound state; None without
        a state."""

    @abc.abstractmethod
    def storage_capacitance(self) -> Float[Array, "*b"] | None:
        """The capacitance (F) whose energy 1/2 C V^2 the state holds; None without a state."""

    @abc.abstractmethod
    def rate_bound(self, resistance: Float[Array, "*b"]) -> Float[Array, "*b"] | float:
        """A bound on |d state_rate / d state| (1/s) with the circuit resistance ``resistance``
        (ohm): the state's stiffest rate, for RK4's step (0 without a state)."""

    @abc.abstractmethod
    def batch_last(self, dtype) -> "AbstractLoad":
        """The load with every leaf as a batch-last column (curves (m,) -> (m, 1))."""

    @abc.abstractmethod
    def check(self, name: str) -> None:
        """Raise InputError naming ``name`` when a parameter is outside its range."""


def _zero(x):
    return jnp.zeros_like(x)


def bridge_flows(external, back, storage_voltage, diode_drop) -> dict:
    """Where a diode bridge's power goes (W): the power against its back-voltage V + 2 V_d
    (``back``) splits into the storage's share V / (V + 2 V_d) and the diodes'; ``external``
    (the power into R_e) is the wiring loss. A bridge without a back-voltage stores nothing."""
    v0 = storage_voltage + 2.0 * diode_drop
    safe = jnp.where(v0 > 0, v0, 1.0)
    stored = back * jnp.where(v0 > 0, storage_voltage / safe, 0.0)
    diodes = back * jnp.where(v0 > 0, 2.0 * diode_drop / safe, 0.0)
    return {"power_electrical_W": stored, "loss_wiring_W": external, "loss_diode_W": diodes,
            "loss_converter_W": _zero(external)}


class AbstractStatelessLoad(AbstractLoad):
    """A load without a state of its own (resistor, battery bridge, converter): the state
    methods of ``AbstractLoad`` say so once here."""

    def initial_state(self):
        return None

    def bind(self, state):
        return self

    def state_rate(self, current, emf):
        return None

    def drawn(self):
        return None

    def storage_capacitance(self):
        return None

    def rate_bound(self, resistance):
        return 0.0


@typing.final
class ResistorLoad(AbstractStatelessLoad):
    """A resistor: R_e (``GeneratorDamper.external_resistance``) is the load (the default;
    no leaves of its own)."""

    is_stateful: ClassVar[bool] = False

    def driving_speed(self, omega, emf_constant):
        return omega

    def flows(self, external, back):
        return {"power_electrical_W": external, "loss_wiring_W": _zero(external), "loss_diode_W": _zero(external),
                "loss_converter_W": _zero(external)}

    def shares(self):
        return {"power_electrical_W": 1.0, "loss_wiring_W": 0.0, "loss_diode_W": 0.0, "loss_converter_W": 0.0}

    def low_speed_share(self):
        return 1.0

    def resistive_limit(self) -> "ResistorLoad":
        return self

    def batch_last(self, dtype) -> "ResistorLoad":
        return self

    def check(self, name: str) -> None:
        pass


@typing.final
class BatteryBridge(AbstractStatelessLoad):
    """A full-wave diode bridge into a constant-voltage battery.

    Two diodes conduct at a time, each with forward drop V_d (``diode_drop``, V), into the
    battery of ``voltage`` V (V): current flows only while |E| > V0 = V + 2 V_d (the dead band),
    through the coil and the wiring resistance (R_e, ``GeneratorDamper.external_resistance``),
    driven by the EMF beyond the band, ``dead_band_excess`` with sharpness ``voltage_scale``
    (V, static; 0: the exact law); the back-voltage is E less that excess. The power against it splits in the ratio
    of the voltages: V / V0 into the battery, 2 V_d / V0 in the diodes; R_e's power is the
    wiring loss.
    """

    is_stateful: ClassVar[bool] = False
    voltage: Float[Array, "*b"]
    """Battery voltage V, V (>= 0)."""
    diode_drop: Float[Array, "*b"]
    """Forward drop V_d of one diode, V (>= 0)."""
    voltage_scale: float = eqx.field(static=True, default=DEFAULT_VOLTAGE_SCALE)
    """Sharpness of the dead band, V (0: the exact law)."""

    def __init__(self, voltage=12.0, diode_drop=0.7, voltage_scale=DEFAULT_VOLTAGE_SCALE):
        check_nonnegative("battery voltage", voltage, "V")
        self.voltage = jnp.asarray(voltage, dtype=float)
        self.diode_drop, self.voltage_scale = _bridge_leaves("battery", diode_drop, voltage_scale)

    @property
    def threshold(self):
        """The dead band V0 = V + 2 V_d, V."""
        return self.voltage + 2.0 * self.diode_drop

    def driving_speed(self, omega, emf_constant):
        return dead_band_excess(emf_constant * omega, self.threshold, self.voltage_scale) / emf_constant

    def flows(self, external, back):
        return bridge_flows(external, back, self.voltage, self.diode_drop)

    def shares(self):
        return None

    def low_speed_share(self):
        return jnp.zeros_like(self.voltage)

    def resistive_limit(self) -> "BatteryBridge":
        return eqx.tree_at(lambda b: (b.voltage, b.diode_drop), self,
                           (jnp.zeros_like(self.voltage), jnp.zeros_like(self.diode_drop)))

    def batch_last(self, dtype) -> "BatteryBridge":
        return eqx.tree_at(lambda b: (b.voltage, b.diode_drop), self,
                           (column(self.voltage, dtype), column(self.diode_drop, dtype)))

    def check(self, name: str) -> None:
        check_nonnegative(f"{name}.voltage", self.voltage, "V")
        check_nonnegative(f"{name}.diode_drop", self.diode_drop, "V")


def _curve_rows(x, dtype):
    """A curve leaf (m,) or batch-last (m, n) as (m, n >= 1) of ``dtype``."""
    x = jnp.asarray(x, dtype)
    return x.reshape(x.shape[0], -1)


@typing.final
class EmulatedResistance(AbstractStatelessLoad):
    """An ideal resistance-emulating DC-DC converter (a maximum-power-point front end): the
    generator sees the resistance R_e (``GeneratorDamper.external_resistance``) and the
    converter passes ``efficiency`` of its input power P_in = R_e's power to storage.

    ``efficiency``: a constant in (0, 1], or with ``power`` (W, strictly increasing, >= 0) a
    curve eta_c(P_in) of as many points, linear between them and constant beyond its ends.
    """

    is_stateful: ClassVar[bool] = False
    efficiency: Float[Array, "*b"]
    """eta_c in (0, 1]: a number, or a curve (m,) at the input powers ``power``."""
    power: Float[Array, "*b"] | None = None
    """Input powers of the efficiency curve, W (None: a constant efficiency)."""

    def __init__(self, efficiency=0.9, power=None):
        check_fraction("converter efficiency", efficiency)
        if power is None:
            if np.ndim(efficiency):
                raise InputError("converter efficiency must be one number without a power curve (power=...); "
                                 f"got shape {np.shape(efficiency)}")
        else:
            check_nonnegative("converter power", power, "W")
            p, e = np.asarray(power, float), np.asarray(efficiency, float)
            if p.ndim != 1 or e.shape != p.shape or p.size < 2 or np.any(np.diff(p) <= 0):
                raise InputError(f"converter power must be a strictly increasing list of >= 2 input powers (W) with "
                                 f"as many efficiencies; got power {p.tolist()} and efficiency {e.tolist()}")
            self.power = jnp.asarray(power, dtype=float)
        self.efficiency = jnp.asarray(efficiency, dtype=float)

    def converter_efficiency(self, p_in):
        """eta_c at input power ``p_in`` (W): the constant, or the curve (piecewise linear,
        clamped), elementwise over any batch (batch-last curves (m, n))."""
        if self.power is None:
            return self.efficiency
        e, p = self.efficiency, self.power
        out = e[0]
        for j in range(e.shape[0] - 1):
            out = out + (e[j + 1] - e[j]) * jnp.clip((p_in - p[j]) / (p[j + 1] - p[j]), 0.0, 1.0)
        return out

    def driving_speed(self, omega, emf_constant):
        return omega

    def flows(self, external, back):
        delivered = self.converter_efficiency(external) * external
        return {"power_electrical_W": delivered, "loss_wiring_W": _zero(external), "loss_diode_W": _zero(external),
                "loss_converter_W": external - delivered}

    def shares(self):
        if self.power is not None:
            return None
        return {"power_electrical_W": self.efficiency, "loss_wiring_W": 0.0, "loss_diode_W": 0.0,
                "loss_converter_W": 1.0 - self.efficiency}

    def low_speed_share(self):
        return self.efficiency if self.power is None else self.efficiency[0]

    def resistive_limit(self) -> "EmulatedResistance":
        return eqx.tree_at(lambda c: c.efficiency, self, jnp.ones_like(self.efficiency))

    def batch_last(self, dtype) -> "EmulatedResistance":
        if self.power is None:
            return eqx.tree_at(lambda c: c.efficiency, self, column(self.efficiency, dtype))
        return eqx.tree_at(lambda c: (c.efficiency, c.power), self,
                           (_curve_rows(self.efficiency, dtype), _curve_rows(self.power, dtype)))

    def check(self, name: str) -> None:
        check_fraction(f"{name}.efficiency", self.efficiency)
        if self.power is not None:
            check_nonnegative(f"{name}.power", self.power, "W")



BRIDGE_FLOOR = 1e-9
"""Smallest dead band 2 V0 (V) in ``bridge_share``'s divisions (a cap at 0 V behind ideal
diodes: the limit V0 -> 0 of the law, without 0 / 0)."""


def bridge_share(emf, threshold, scale: float):
    """D = u / V0: the back-voltage u = E - ``dead_band_excess``(E) per volt of the dead band
    V0 = ``threshold`` (V), so that the rectified current into the storage is D I for a coil
    current I and the power against u is V0 D I exactly (``SupercapBridge``).

    Exact law (``scale`` 0): u = clip(E, -V0, V0), D = clip(E / V0, -1, 1) (sign(E) while the
    bridge conducts); smooth law: u = (h(E + V0) - h(E - V0)) / 2 with h the Huber |.| of
    ``huber_abs``, so D is the mean of h' = clip(x / s, -1, 1) over [E - V0, E + V0], evaluated
    piece by piece without dividing small differences: stable as V0 -> 0, where D -> h'(E)
    (sign(E) for s = 0). |D| <= 1 and D has the sign of E."""
    w = jnp.maximum(2.0 * threshold, BRIDGE_FLOOR)
    lo = jnp.clip((-scale - emf) / w + 0.5, 0.0, 1.0)  # share of [E - V0, E + V0] below -s
    hi = jnp.clip((emf - scale) / w + 0.5, 0.0, 1.0)  # share above s
    if scale == 0.0:
        return hi - lo
    inner = jnp.maximum(emf - threshold, -scale) + jnp.minimum(emf + threshold, scale)
    return hi - lo + (1.0 - lo - hi) * inner / (2.0 * scale)


def _bridge_leaves(kind: str, diode_drop, voltage_scale):
    """A diode bridge's checked diode drop V_d (V, >= 0, as an array leaf) and dead-band
    sharpness s (V, >= 0, one number: a static field)."""
    check_nonnegative(f"{kind} diode_drop", diode_drop, "V")
    check_nonnegative(f"{kind} voltage_scale", voltage_scale, "V")
    if np.ndim(voltage_scale):
        raise InputError(f"{kind} voltage_scale must be a single number (V); got shape {np.shape(voltage_scale)}")
    return jnp.asarray(diode_drop, dtype=float), float(voltage_scale)


def _infinite_when_none(x):
    return jnp.inf if x is None else x


def _check_capacitance(name: str, value) -> None:
    """C > 0 F, inf allowed (a constant-voltage store)."""
    if is_traced(value):
        return
    c = np.asarray(value, dtype=float)
    if c.size == 0 or np.any(np.isnan(c)) or np.any(c <= 0.0):
        raise InputError(f"{name} must be > 0 (F; inf: a battery at the initial voltage); got "
                         f"{np.array2string(c, max_line_width=10**6)}")


@typing.final
class SupercapBridge(AbstractLoad):
    """A full-wave diode bridge into a supercapacitor whose voltage V_c evolves over the run.

    The bridge is ``BatteryBridge``'s (diode drop V_d, the wiring R_e =
    ``GeneratorDamper.external_resistance``, dead band V0 = V_c + 2 V_d of sharpness
    ``voltage_scale``) with the battery's constant V replaced by the capacitor's present voltage
    V_c, a state of the run (one per corner, integrated by the same RK4 as the mechanics):

        C dV_c/dt = D I - i_load(V_c),   i_load(V) = V / R_load + I_load tanh(V / s)

    with I = T / Ke the generator's current, D = ``bridge_share`` (the rectified share: |I|
    while the bridge conducts, exactly; 0 inside the dead band), R_load ``load_resistance`` (a
    resistive load or leak; None: none) and I_load ``load_current`` (a constant-current draw,
    smoothly cut off at 0 V over s = ``voltage_scale``, so V_c never goes negative; s = 0: the
    exact step). The power against the back-voltage, V0 D I, splits into V_c D I into the
    capacitor (``power_electrical_W``: what reaches storage) and 2 V_d D I in the diodes; the
    capacitor's load draws V_c i_load (``drawn``), the rest raises its energy 1/2 C V_c^2.

    ``capacitance`` inf: the capacitor never charges, a battery at ``initial_voltage`` (the
    state stays there). Outside a run (``voltage`` None, as built) the load is at
    ``initial_voltage``.
    """

    is_stateful: ClassVar[bool] = True
    capacitance: Float[Array, "*b"]
    """C, F (> 0; inf: a constant voltage)."""
    initial_voltage: Float[Array, "*b"]
    """V_c at the start of the run, V (>= 0)."""
    diode_drop: Float[Array, "*b"]
    """Forward drop V_d of one diode, V (>= 0)."""
    load_resistance: Float[Array, "*b"]
    """R_load across the capacitor, ohm (> 0; inf: none)."""
    load_current: Float[Array, "*b"]
    """Constant current I_load drawn from the capacitor, A (>= 0)."""
    voltage_scale: float = eqx.field(static=True, default=DEFAULT_VOLTAGE_SCALE)
    """Sharpness s of the dead band and of the draw's cut-off, V (0: the exact laws)."""
    voltage: Float[Array, "..."] | None = None
    """The present V_c, V, bound by the simulator from its state (None: ``initial_voltage``)."""

    def __init__(self, capacitance=10.0, initial_voltage=12.0, diode_drop=0.7, load_resistance=None,
                 load_current=0.0, voltage_scale=DEFAULT_VOLTAGE_SCALE):
        _check_capacitance("supercap capacitance", capacitance)
        check_nonnegative("supercap initial_voltage", initial_voltage, "V")
        if load_resistance is not None:
            check_positive("supercap load_resistance", load_resistance, "ohm")
        check_nonnegative("supercap load_current", load_current, "A")
        self.capacitance = jnp.asarray(capacitance, dtype=float)
        self.initial_voltage = jnp.asarray(initial_voltage, dtype=float)
        self.diode_drop, self.voltage_scale = _bridge_leaves("supercap", diode_drop, voltage_scale)
        self.load_resistance = jnp.asarray(_infinite_when_none(load_resistance), dtype=float)
        self.load_current = jnp.asarray(load_current, dtype=float)

    @property
    def present_voltage(self):
        """V_c, V: the bound state, else the initial voltage."""
        return self.initial_voltage if self.voltage is None else self.voltage

    @property
    def threshold(self):
        """The dead band V0 = V_c + 2 V_d, V (V_c taken >= 0)."""
        return jnp.maximum(self.present_voltage, 0.0) + 2.0 * self.diode_drop

    def load_current_at(self, v):
        """i_load(V) = V / R_load + I_load tanh(V / s), A, at capacitor voltage ``v`` (V)."""
        s = self.voltage_scale
        draw = jnp.tanh(v / s) if s > 0 else (v > 0).astype(jnp.result_type(v))
        return v / self.load_resistance + self.load_current * draw

    def driving_speed(self, omega, emf_constant):
        return dead_band_excess(emf_constant * omega, self.threshold, self.voltage_scale) / emf_constant

    def flows(self, external, back):
        return bridge_flows(external, back, jnp.maximum(self.present_voltage, 0.0), self.diode_drop)

    def shares(self):
        return None

    def low_speed_share(self):
        return jnp.zeros_like(self.initial_voltage)

    def initial_state(self):
        return self.initial_voltage

    def bind(self, state) -> "SupercapBridge":
        # (eqx.tree_at cannot replace a None field: the copy is made field by field, as tree_at
        # itself rebuilds a module, without __init__)
        bound = object.__new__(SupercapBridge)
        for f in dataclasses.fields(self):
            object.__setattr__(bound, f.name, state if f.name == "voltage" else getattr(self, f.name))
        return bound

    def state_rate(self, current, emf):
        charge = current * bridge_share(emf, self.threshold, self.voltage_scale)
        return (charge - self.load_current_at(self.present_voltage)) / self.capacitance

    def drawn(self):
        v = self.present_voltage
        return v * self.load_current_at(v)

    def storage_capacitance(self):
        return self.capacitance

    def rate_bound(self, resistance):
        s = self.voltage_scale
        draw = self.load_current / s if s > 0 else 0.0
        return (2.0 / resistance + 1.0 / self.load_resistance + draw) / self.capacitance

    def resistive_limit(self) -> "SupercapBridge":
        z = jnp.zeros_like
        return eqx.tree_at(lambda b: (b.capacitance, b.initial_voltage, b.diode_drop, b.load_resistance, b.load_current),
                           self, (jnp.full_like(self.capacitance, jnp.inf), z(self.initial_voltage), z(self.diode_drop),
                                  jnp.full_like(self.load_resistance, jnp.inf), z(self.load_current)))

    def batch_last(self, dtype) -> "SupercapBridge":
        return eqx.tree_at(lambda b: (b.capacitance, b.initial_voltage, b.diode_drop, b.load_resistance, b.load_current),
                           self, tuple(column(x, dtype) for x in (self.capacitance, self.initial_voltage,
                                                                   self.diode_drop, self.load_resistance,
                                                                   self.load_current)))

    def check(self, name: str) -> None:
        _check_capacitance(f"{name}.capacitance", self.capacitance)
        check_nonnegative(f"{name}.initial_voltage", self.initial_voltage, "V")
        check_nonnegative(f"{name}.diode_drop", self.diode_drop, "V")
        if not is_traced(self.load_resistance) and np.any(~(np.asarray(self.load_resistance, float) > 0)):
            raise InputError(f"{name}.load_resistance must be > 0 (ohm; absent: none); got "
                             f"{np.array2string(np.asarray(self.load_resistance), max_line_width=10**6)}")
        check_nonnegative(f"{name}.load_current", self.load_current, "A")
