"""Vehicle TOML files and the built-in presets (``ehsa_jax/data/<name>.toml``)."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

import jax.numpy as jnp

from .._constants import DAMPER_KINDS, PRESETS
from ..dampers import AbstractDamper, GeneratorDamper, LinearDamper, TableDamper
from .._validate import InputError, check_choice
from ._parameters import FullCar, check_vehicle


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
