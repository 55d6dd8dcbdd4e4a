"""Routes: a trip as a list of stationary road segments (issue 18), read from TOML.

A route file (``docs/trips.md``)::

    name = "my commute"
    note = "where the numbers come from"      # optional
    [[segment]]
    name = "motorway"                          # optional
    length_km = 12.5
    speed_kmh = 100
    iso_class = "A"                            # or gd_m3 = 16e-6 (exactly one of the two)

Inside, everything is SI (m, m/s, m^3); km and km/h only in the file and the printouts.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from importlib import resources
from pathlib import Path

from .._constants import ISO_CLASSES, SPEED_MAX_M_S
from .._validate import InputError
from ._iso8608 import iso_class_gd

ROUTES = ("darwin-adelaide",)
"""The routes shipped with the package (``ehsa_jax/data/routes/<name>.toml``)."""

_SEGMENT_KEYS = {"name", "length_km", "speed_kmh", "iso_class", "gd_m3"}
_ROUTE_KEYS = {"name", "note", "segment"}
_MAX_SEGMENTS = 1000


@dataclasses.dataclass(frozen=True)
class Segment:
    """One stretch of road driven at constant speed on a stationary ISO 8608 road: ``length``
    (m), ``speed`` (m/s), ``gd`` (Gd(n0), m^3), ``name``."""

    length: float
    speed: float
    gd: float
    name: str = ""

    def __post_init__(self):
        for field, value, unit, hi in (("length", self.length, "m", 1e8), ("speed", self.speed, "m/s", SPEED_MAX_M_S),
                                       ("gd", self.gd, "m^3", 2.0 * ISO_CLASSES["H"][1])):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value <= hi):
                raise InputError(f"segment {self.name or '(unnamed)'}: {field} must be a number in (0, {hi:g}] {unit}; "
                                 f"got {value!r}")

    @property
    def duration(self) -> float:
        """Time to drive the segment, s."""
        return self.length / self.speed


@dataclasses.dataclass(frozen=True)
class Route:
    """A trip: its ``segments`` in order, a ``name`` and a ``note`` (where the numbers come from)."""

    name: str
    segments: tuple[Segment, ...]
    note: str = ""

    def __post_init__(self):
        if not self.segments:
            raise InputError(f"route {self.name!r}: it has no segments; give at least one [[segment]]")
        if len(self.segments) > _MAX_SEGMENTS:
            raise InputError(f"route {self.name!r}: at most {_MAX_SEGMENTS} segments; got {len(self.segments)}")

    @property
    def length(self) -> float:
        """Total length, m."""
        return math.fsum(s.length for s in self.segments)

    @property
    def duration(self) -> float:
        """Total driving time, s."""
        return math.fsum(s.duration for s in self.segments)


def _number(source, where, key, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{source}: {where}: {key} must be a number; got {value!r}")
    return float(value)


def route_from_dict(data: dict, source: str = "route") -> Route:
    """A ``Route`` from a parsed route TOML (see the module); InputError naming the field for an
    unknown key, a missing or bad value, or an empty route."""
    if not isinstance(data, dict):
        raise InputError(f"{source}: a route is a TOML table; got {type(data).__name__}")
    unknown = sorted(set(data) - _ROUTE_KEYS)
    if unknown:
        raise InputError(f"{source}: unknown key {unknown[0]!r}; a route has {', '.join(sorted(_ROUTE_KEYS))}")
    name, note = data.get("name", Path(source).stem), data.get("note", "")
    if not isinstance(name, str) or not isinstance(note, str):
        raise InputError(f"{source}: name and note must be strings")
    rows = data.get("segment", [])
    if not isinstance(rows, list) or not rows:
        raise InputError(f"{source}: the route has no segments; give at least one [[segment]] table")
    segments = []
    for i, row in enumerate(rows, 1):
        where = f"segment {i}"
        if not isinstance(row, dict):
            raise InputError(f"{source}: {where} must be a table ([[segment]])")
        unknown = sorted(set(row) - _SEGMENT_KEYS)
        if unknown:
            raise InputError(f"{source}: {where}: unknown key {unknown[0]!r}; a segment has "
                             f"{', '.join(sorted(_SEGMENT_KEYS))}")
        for key in ("length_km", "speed_kmh"):
            if key not in row:
                raise InputError(f"{source}: {where}: {key} is missing")
        if ("iso_class" in row) == ("gd_m3" in row):
            raise InputError(f"{source}: {where}: give exactly one of iso_class (A-H) and gd_m3")
        seg_name = row.get("name", f"segment {i}")
        if not isinstance(seg_name, str):
            raise InputError(f"{source}: {where}: name must be a string; got {seg_name!r}")
        length, speed = _number(source, where, "length_km", row["length_km"]), _number(source, where, "speed_kmh",
                                                                                        row["speed_kmh"])
        if "iso_class" in row:
            try:
                gd = iso_class_gd(row["iso_class"])
            except ValueError:
                raise InputError(f"{source}: {where}: iso_class must be one of {', '.join(ISO_CLASSES)}; "
                                 f"got {row['iso_class']!r}") from None
        else:
            gd = _number(source, where, "gd_m3", row["gd_m3"])
        if not length > 0:
            raise InputError(f"{source}: {where}: length_km must be > 0 km; got {length:g}")
        if not speed > 0:
            raise InputError(f"{source}: {where}: speed_kmh must be > 0 km/h; got {speed:g}")
        try:
            segments.append(Segment(length * 1000.0, speed / 3.6, gd, seg_name))
        except InputError as e:
            raise InputError(f"{source}: {where}: {e}") from None
    return Route(name, tuple(segments), note)


def read_route(path_or_name: str | Path) -> Route:
    """A route from a TOML file, or a shipped one by name (``ROUTES``)."""
    name = str(path_or_name)
    if name in ROUTES:
        text = resources.files("ehsa_jax").joinpath("data", "routes", f"{name}.toml").read_text()
        source = name
    else:
        path = Path(path_or_name)
        if not path.is_file():
            raise InputError(f"route {name!r}: no such file, and not a shipped route ({', '.join(ROUTES)})")
        text, source = path.read_text(), str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{source}: not valid TOML: {e}") from None
    return route_from_dict(data, source)
