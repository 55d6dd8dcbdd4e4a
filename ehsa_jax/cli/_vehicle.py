"""``ehsa-jax vehicle``: print a preset's TOML, or check and summarise a vehicle TOML file."""

from __future__ import annotations

import sys
from pathlib import Path

from .._constants import DAMPER_KINDS, PRESETS
from ._options import load_vehicle

COMPILES = False
"""Printing a preset or summarising a file compiles nothing (no compilation cache, no jax for a preset)."""


def add_parser(sub) -> None:
    p = sub.add_parser(
        "vehicle", help="print a preset's TOML or summarise a vehicle TOML file",
        description="'ehsa-jax vehicle sunswift-vii' prints the preset TOML (a template for your own "
        "vehicle); 'ehsa-jax vehicle FILE.toml' validates the file and prints a summary.",
    )
    p.add_argument("vehicle", metavar="NAME|FILE.toml", help=f"preset ({', '.join(PRESETS)}) or TOML file")
    p.set_defaults(func=run)


def describe_damper(d) -> str:
    """One line on a damper: its kind and its main numbers."""
    import numpy as np

    from ..dampers import GeneratorDamper, LinearDamper, TableDamper

    if isinstance(d, TableDamper):
        v = np.asarray(d.velocity)
        return f"table, {v.size} points, {v.min():g} to {v.max():g} m/s"
    if isinstance(d, LinearDamper):
        return f"linear, {float(d.coefficient):g} N s/m"
    if isinstance(d, GeneratorDamper):
        return (f"EHSA generator, low-speed {float(d.low_speed_coefficient):.4g} N s/m, "
                f"load fraction {float(d.load_fraction()):.3g}")
    return type(d).__name__


def prepare(args) -> dict:
    """Check the vehicle (a preset, or a file with every damper it defines for both axles):
    ``car``, ``data`` (the file's TOML), ``kinds``, ``default``, ``summary``; a preset: ``summary`` only."""
    name = args.vehicle
    if name in PRESETS:
        return {"summary": [f"print the TOML of the preset {name}"]}
    import tomllib

    car = load_vehicle(name, option=None)  # validates the file with its default damper
    data = tomllib.loads(Path(name).read_text())
    kinds = [k for k in data["front"]["damper"] if k in data["rear"].get("damper", {})]
    for k in kinds:  # every damper the file defines for both axles must load too
        load_vehicle(name, damper=k if k in DAMPER_KINDS else None, option=None)
    default = data.get("damper", next(iter(data["front"]["damper"])))
    return {"car": car, "data": data, "kinds": kinds, "default": default, "summary": [f"summarise the vehicle file {name}"]}


def run(args, plan: dict) -> int:
    name = args.vehicle
    if name in PRESETS:
        from ..vehicle import preset_text

        text = preset_text(name)
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
        return 0
    car, data, kinds, default = plan["car"], plan["data"], plan["kinds"], plan["default"]

    def f(x):
        return f"{float(x):g}"

    print(f"vehicle   {name}" + (f" (name = {data['name']!r})" if isinstance(data.get("name"), str) else "") + ": valid")
    print(f"geometry  l_front {f(car.l_front)} m, l_rear {f(car.l_rear)} m (wheelbase {f(car.wheelbase)} m), "
          f"l_left {f(car.l_left)} m, l_right {f(car.l_right)} m")
    print(f"body      mass {f(car.body_mass)} kg, pitch inertia {f(car.pitch_inertia)} kg m^2, roll inertia {f(car.roll_inertia)} kg m^2")
    for ax in ("front", "rear"):
        print(f"{ax:<9} unsprung {f(getattr(car, 'unsprung_mass_' + ax))} kg, spring {f(getattr(car, 'spring_rate_' + ax))} N/m, "
              f"motion ratio {f(getattr(car, 'motion_ratio_' + ax))}, tyre {f(getattr(car, 'tyre_rate_' + ax))} N/m; "
              f"damper: {describe_damper(getattr(car, 'damper_' + ax))}")
    print(f"limits    stroke compression {f(car.stroke_compression_limit)} m, extension {f(car.stroke_extension_limit)} m; "
          f"contact length {f(car.contact_length)} m")
    print(f"dampers   {', '.join(k + (' (default)' if k == default else '') for k in kinds)}")
    return 0
