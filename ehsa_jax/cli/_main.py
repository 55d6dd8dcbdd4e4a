"""The ``ehsa-jax`` command line tool.

Subcommands::

    ehsa-jax simulate  Monte Carlo ride simulation: damper power, comfort, road holding
    ehsa-jax spectral  the same metrics, exact, for linear dampers (frequency domain)
    ehsa-jax road      ISO 8608 road profiles to CSV, with an optional profile/PSD figure
    ehsa-jax vehicle   print a preset's TOML, or check and summarise a vehicle TOML file
    ehsa-jax wk        table (and figure) of the ISO 2631-1 Wk weighting filters
    ehsa-jax analyse   logged data (section 8): damper velocity, power, a_wz, calibration
    ehsa-jax cutoff    cut-off roughness per speed and seed (Table 10), break probability
    ehsa-jax sweep     grid of speed x roughness x seeds (Figs. 20-22)
    ehsa-jax sensitivity  AD elasticities of every metric to every parameter (Figs. 23-27)
    ehsa-jax calibrate    the roughness at which a simulated metric equals a measured value
    ehsa-jax design    EHSA load resistance (and transmission) maximising harvested power
    ehsa-jax reproduce every figure and table of the report's simulation study, report.md

Speeds are in km/h on the command line (the Python API is SI, m/s); everything else is SI.
Bad input gives a one-line message on stderr naming the option, its value and the allowed
range, and exit status 2. JAX compilations are cached on disk (``~/.cache/ehsa-jax/jax``, or
``$EHSA_JAX_CACHE_DIR``; set that to ``off`` to disable) so that repeated runs start fast.

This module imports JAX and the simulator only when a subcommand runs, so building the
parser and ``--help`` cost nothing here (the package's ``__init__`` still imports JAX).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

PROG = "ehsa-jax"

from .._cache import enable_compilation_cache as _enable_compilation_cache  # noqa: E402
from .._format import format_pm  # noqa: E402
from .._cache import CACHE_ENV, CACHE_OFF as _CACHE_OFF  # noqa: E402

# Choices, kept here so that building the parser imports nothing heavy; tests check them
# against the library's (ehsa_jax.WK_KINDS, ehsa_jax.road.ISO_CLASSES, ...).
WK_CHOICES = ("iso2631", "eq17", "eq16")
DAMPER_CHOICES = ("table", "linear", "ehsa")
ISO_LETTERS = ("A", "B", "C", "D", "E", "F", "G", "H")
PRESET_VEHICLES = ("sunswift-vii",)
MODEL_CHOICES = ("full", "quarter")
CORNER_CHOICES = ("front", "rear")
PLOT_SUFFIXES = (".png", ".pdf", ".svg")

ONE_THIRD_OCTAVE_HZ = (
    0.1, 0.125, 0.16, 0.2, 0.25, 0.315, 0.4, 0.5, 0.63, 0.8,
    1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0,
    10.0, 12.5, 16.0, 20.0, 25.0, 31.5, 40.0, 50.0, 63.0, 80.0,
    100.0, 125.0, 160.0, 200.0, 250.0, 315.0, 400.0,
)
"""Nominal one-third-octave band centre frequencies (Hz) of ISO 2631-1, 0.1 to 400 Hz."""

MAX_SEED = 2**32


class CliError(Exception):
    """A bad command line: the message is printed on one line and the exit status is 2."""


# --------------------------------------------------------------------------------------
# argparse plumbing


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line (no usage dump) and do not exit."""

    def error(self, message):
        if message.endswith("expected one argument"):  # argparse takes "-1e-4" for an option
            message += " (write a value that starts with '-' as --option=VALUE)"
        raise _UsageError(f"{self.prog}: error: {message} (see '{self.prog} --help')")


class _UsageError(CliError):
    """An argparse error; the message carries its own "prog: error:" prefix."""


def _number(desc: str, *, lo=None, lo_open=False, hi=None, integer=False):
    """argparse ``type=`` for a finite number within [lo, hi] (open at lo if ``lo_open``).

    ``desc`` is the allowed range as printed in the error, e.g. "a number > 0 (s)".
    """

    def parse(text: str):
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {desc}; got {text!r}") from None
        ok = math.isfinite(value)
        if ok and lo is not None:
            ok = value > lo if lo_open else value >= lo
        if ok and hi is not None:
            ok = value <= hi
        if not ok:
            raise argparse.ArgumentTypeError(f"must be {desc}; got {text!r}")
        return value

    parse.__name__ = "integer" if integer else "number"
    return parse


_positive = lambda unit: _number(f"a number > 0 ({unit})", lo=0.0, lo_open=True)  # noqa: E731
_nonneg = lambda unit: _number(f"a number >= 0 ({unit})", lo=0.0)  # noqa: E731
_count = _number("an integer >= 1", lo=1, integer=True)
_seed = _number(f"an integer in [0, {MAX_SEED - 1}]", lo=0, hi=MAX_SEED - 1, integer=True)


def _iso_letter(text: str) -> str:
    letter = text.strip().upper()
    if letter not in ISO_LETTERS:
        raise argparse.ArgumentTypeError(f"must be an ISO 8608 class letter, one of {', '.join(ISO_LETTERS)}; got {text!r}")
    return letter


def _add_road_options(p: argparse.ArgumentParser, *, seeds_default: int, duration_default: float):
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument(
        "--roughness", metavar="GD", type=_positive("m^3"),
        help="ISO 8608 roughness Gd(n0) at n0 = 0.1 cycles/m, m^3 (e.g. 256e-6 = class C mean; "
        "give --roughness or --iso-class)",
    )
    g.add_argument(
        "--iso-class", metavar="A..H", type=_iso_letter,
        help="ISO 8608 class letter; uses the class's geometric-mean Gd(n0), m^3 (A = 16e-6, x4 per "
        "class; give --roughness or --iso-class)",
    )
    p.add_argument("--speed-kmh", metavar="U", type=_positive("km/h"), required=True, help="vehicle speed, km/h (required)")
    p.add_argument("--seeds", metavar="N", type=_count, default=seeds_default, help=f"number of road seeds (default {seeds_default})")
    p.add_argument("--seed", metavar="K", type=_seed, default=0, help="first road seed; seeds K .. K+N-1 are used (default 0)")
    p.add_argument("--duration", metavar="S", type=_positive("s"), default=duration_default, help=f"measured time per road seed, s (default {duration_default:g})")
    p.add_argument("--dt", metavar="S", type=_positive("s"), default=1e-3, help="time step of the road grid and the integrator, s (default 0.001)")
    p.add_argument(
        "--vehicle", metavar="NAME|FILE.toml", default="sunswift-vii",
        help=f"vehicle preset ({', '.join(PRESET_VEHICLES)}) or TOML file (default sunswift-vii)",
    )


def _add_simulate_options(
    p: argparse.ArgumentParser,
    damper_default: str = "table",
    float64_help: str = "integrate in double precision (default off: float32)",
):
    """The options of ``simulate`` (shared with ``spectral``)."""
    _add_road_options(p, seeds_default=16, duration_default=100.0)
    p.add_argument("--model", choices=MODEL_CHOICES, default="full", help="full car (7 DOF) or quarter car (default full)")
    p.add_argument("--damper", choices=DAMPER_CHOICES, default=damper_default, help=f"damper definition from the vehicle file (default {damper_default})")
    p.add_argument("--wk", choices=WK_CHOICES, default="iso2631", help="Wk weighting filter for a_wz (default iso2631)")
    p.add_argument("--corner", choices=CORNER_CHOICES, default="front", help="which corner the quarter car is cut from, with --model quarter (default front)")
    p.add_argument("--warmup", metavar="S", type=_nonneg("s"), default=2.0, help="simulated but unmeasured start of each run, s (default 2)")
    p.add_argument("--contact-loss", action="store_true",
                   help="the tyre cannot pull on the road, so the wheel can lift off (default off: a linear tyre)")
    p.add_argument("--envelope", action="store_true",
                   help="average the road over the tyre contact patch, the vehicle's contact_length in m (default off)")
    p.add_argument("--float64", action="store_true", help=float64_help)
    p.add_argument("--json", metavar="PATH", help="also write the inputs and metrics as JSON, written atomically (default: none)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="How much power could energy-harvesting shock absorbers (EHSA) recover from a car's\n"
        "ride, and within which limits? Simulates a full or quarter car over random ISO 8608 roads\n"
        "(Monte Carlo, JAX/diffrax) or exactly for linear dampers (frequency domain) and reports\n"
        "the mean damper power, stroke, road holding (xi, wheel lift-off at 1) and ISO 2631\n"
        "comfort (a_wz); analyses logged data; runs the report's cut-off and sweep studies.\n"
        "Units: speeds in km/h on the command line, everything else SI (roughness Gd(n0) in m^3,\n"
        "time in s, power in W). Run 'ehsa-jax COMMAND --help' for a command's options.",
        epilog="examples:\n"
        "  ehsa-jax simulate --iso-class A --speed-kmh 60 --seeds 64     # Monte Carlo, class A road\n"
        "  ehsa-jax spectral --roughness 64e-6 --speed-kmh 60            # exact, linear dampers\n"
        "  ehsa-jax road --iso-class B --speed-kmh 60 --csv road.csv --plot road.png\n"
        "  ehsa-jax cutoff --out out/cutoff                              # the report's Table 10\n"
        "  ehsa-jax vehicle sunswift-vii > my_car.toml                   # a template vehicle file",
    )
    parser.add_argument("--version", action="store_true", help="print the package version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    # simulate ---------------------------------------------------------------------
    p = sub.add_parser(
        "simulate", help="Monte Carlo ride simulation over random ISO 8608 roads",
        description="Simulate the vehicle over N random ISO 8608 roads and report per corner the mean "
        "and RMS damper power (W), damper velocity (m/s), stroke (m), road holding xi (-) and ISO 2631 "
        "comfort a_wz (m/s^2), mean +- standard error over seeds, and the first constraint broken. "
        "Example: ehsa-jax simulate --iso-class A --speed-kmh 60 --seeds 64",
    )
    _add_simulate_options(p)
    p.set_defaults(func=cmd_simulate)

    # spectral -----------------------------------------------------------------------
    p = sub.add_parser(
        "spectral", help="exact stationary statistics of the linear car (frequency domain)",
        description="Exact stationary per-corner damper power, stroke, road holding (xi) and ISO 2631 "
        "comfort (a_wz) of the car with linear dampers, from its frequency response (no road seeds). "
        "Takes the options of 'simulate' and writes the same JSON (sem = 0); --seeds, --seed, "
        "--duration, --dt and --warmup are accepted and have no effect. Nonlinear dampers and "
        "--contact-loss are rejected. Example: ehsa-jax spectral --roughness 64e-6 --speed-kmh 60",
    )
    _add_simulate_options(
        p, damper_default="linear",
        float64_help="accepted for compatibility, no effect: the spectral engine always computes in double precision",
    )
    p.set_defaults(func=cmd_spectral)

    # road ---------------------------------------------------------------------------
    p = sub.add_parser(
        "road", help="generate ISO 8608 road profiles (CSV, optional figure)",
        description="Generate the road seen by the wheels and write the first seed as CSV "
        "(t_s, x_m, left_m, right_m and, with a wheelbase > 0, rear_left_m, rear_right_m). "
        "(heights in m, time in s, distance in m). The figure shows the profile and the Welch PSD over "
        "all seeds against ISO 8608. Example: ehsa-jax road --iso-class B --speed-kmh 60 --csv road.csv --plot road.png",
    )
    _add_road_options(p, seeds_default=8, duration_default=20.0)
    p.add_argument("--wheelbase", metavar="M", type=_nonneg("m"), help="front-rear distance for the rear profile, m (default: the vehicle's l_front + l_rear; 0: no rear)")
    p.add_argument("--csv", metavar="PATH", required=True, help="CSV file to write (required)")
    p.add_argument("--plot", metavar="PATH.png", help="figure to write, profile and spatial PSD; .png, .pdf or .svg (default: none)")
    p.set_defaults(func=cmd_road)

    # vehicle ------------------------------------------------------------------------
    p = sub.add_parser(
        "vehicle", help="print a preset's TOML or summarise a vehicle TOML file",
        description="'ehsa-jax vehicle sunswift-vii' prints the preset TOML (a template for your own "
        "vehicle); 'ehsa-jax vehicle FILE.toml' validates the file and prints a summary.",
    )
    p.add_argument("vehicle", metavar="NAME|FILE.toml", help=f"preset ({', '.join(PRESET_VEHICLES)}) or TOML file")
    p.set_defaults(func=cmd_vehicle)

    # wk -----------------------------------------------------------------------------
    p = sub.add_parser(
        "wk", help="the ISO 2631-1 Wk weighting filters",
        description="Print |Wk| of the three weighting filters at the one-third-octave band "
        "frequencies 0.1-400 Hz (ISO 2631-1 table, the exact filter, the report's eq. (17) and eq. (16) fits); "
        "optionally plot them.",
    )
    p.add_argument("--plot", metavar="PATH.png", help="figure to write, |Wk| against frequency in Hz, log-log; .png, .pdf or .svg (default: none)")
    p.set_defaults(func=cmd_wk)

    # analyse ------------------------------------------------------------------------
    p = sub.add_parser(
        "analyse", help="analyse a logged CSV (stroke, accelerations, speed) as in the report's section 8",
        description="Damper velocity (Savitzky-Golay differentiator), force and power from the vehicle's "
        "damper maps, histograms, ISO 2631 a_wz of the chassis acceleration with every Wk filter and the "
        "average speed; with --calibrate, the roughness at which the simulator matches the measured RMS "
        "front damper velocity (section 8.3) and the simulated metrics there. Log format: see "
        "'python -c \"import ehsa_jax.measured as m; help(m)\"' or docs/logged_data.md.",
    )
    p.add_argument("log", metavar="LOG.csv", help="the logged data")
    p.add_argument("--columns", metavar="NAME=ROLE", nargs="+", default=[], help="map CSV column names to quantities, e.g. pot_left=stroke_FL (default: the names of docs/logged_data.md)")
    p.add_argument("--segment", metavar="T0:T1", help="time window to analyse, from T0 to T1 s (default: the whole log)")
    p.add_argument("--rate-hz", metavar="HZ", type=_number("Hz", lo=0, lo_open=True), help="resampling rate, Hz (default: 1 / the median sample interval)")
    p.add_argument("--stroke-at", choices=("damper", "wheel"), default="damper", help="where the stroke was measured: at the damper, or at the wheel (divided by the motion ratio) (default damper)")
    p.add_argument("--vehicle", default="sunswift-vii", metavar="NAME|FILE.toml", help="vehicle whose damper maps give the force (default sunswift-vii)")
    p.add_argument("--damper", choices=DAMPER_CHOICES, default=None, help="damper definition of the vehicle (default: the file's)")
    p.add_argument("--calibrate", action="store_true", help="also find the roughness Gd(n0), m^3, at which the simulator matches the measured RMS front damper "
                   "velocity, at the measured mean speed (default off)")
    p.add_argument("--seeds", metavar="N", type=_number("", lo=1, integer=True), default=16, help="road seeds per simulation of --calibrate (default 16)")
    p.add_argument("--json", metavar="PATH", help="write the results as JSON (default: none)")
    p.add_argument("--plot", metavar="PATH.png", help="figure to write, time histories, power and histograms; .png, .pdf or .svg (default: none)")
    p.set_defaults(func=cmd_analyse)

    from ._studies import add_parsers as _add_study_parsers  # cutoff, sweep

    _add_study_parsers(sub)
    from ._design import add_parsers as _add_design_parsers  # sensitivity, calibrate, design

    _add_design_parsers(sub)
    from ..report import add_parser as _add_reproduce_parser  # reproduce (the whole study)

    _add_reproduce_parser(sub)
    return parser


# --------------------------------------------------------------------------------------
# helpers


def _check_output(option: str, path: str | None, suffixes=None) -> Path | None:
    """Fail early (before any computation) when ``path`` cannot be written."""
    if path is None:
        return None
    p = Path(path).expanduser()
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise CliError(f"{option} {path!r}: the file name must end in {', '.join(suffixes)}")
    if p.is_dir():
        raise CliError(f"{option} {path!r}: is a directory, not a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise CliError(f"{option} {path!r}: directory {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise CliError(f"{option} {path!r}: {str(parent)!r} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CliError(f"{option} {path!r}: directory {str(parent)!r} is not writable")
    return p


def _atomic_write(path: Path, write) -> None:
    """Write via a temporary file in the same directory, then rename it over ``path``."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _roughness(args) -> tuple[float, str | None]:
    """(Gd(n0) in m^3, the --iso-class letter or None)."""
    if args.iso_class is not None:
        from ..road import iso_class_gd

        return float(iso_class_gd(args.iso_class)), args.iso_class
    return float(args.roughness), None


def _check_seeds(args) -> None:
    if args.seed + args.seeds > MAX_SEED:
        raise CliError(f"--seed {args.seed} with --seeds {args.seeds}: seed ids must stay below 2^32 (seed + seeds <= {MAX_SEED})")


def _check_steps(args) -> None:
    if args.dt > args.duration:
        raise CliError(f"--dt {args.dt:g}: must be <= --duration ({args.duration:g} s)")


def _load_vehicle(spec: str, damper: str | None = None, option: str | None = "--vehicle"):
    """load_vehicle; its errors (which name the file or value) are prefixed with ``option``."""
    from .. import load_vehicle

    try:
        return load_vehicle(spec, damper=damper)
    except ValueError as e:
        raise CliError(f"{option}: {e}" if option else str(e)) from None


# The library's messages start with the parameter's name; the options that set them:
_LIBRARY_NAMES = {
    "dt": "--dt", "duration": "--duration", "warmup": "--warmup", "seeds": "--seeds", "seed": "--seed",
    "speed": "--speed-kmh", "wk": "--wk", "roughness": "--roughness", "gd": "--roughness",
    "vehicle": "--vehicle", "corner": "--corner", "damper": "--damper", "dtype": "--float64",
}


def _model_vehicle(args):
    """The --vehicle / --damper car, or its --corner quarter car with --model quarter."""
    from ..vehicle import QuarterCar

    car = _load_vehicle(args.vehicle, damper=args.damper)
    return QuarterCar.from_full(car, args.corner) if args.model == "quarter" else car


def _record_inputs(doc: dict, args, gd: float, letter) -> None:
    """Add the command-line inputs (km/h, class letter, ...) to a result's JSON ``inputs``."""
    from ..road import classify

    doc["inputs"].update(
        vehicle=args.vehicle,
        model=args.model,
        damper=args.damper,
        speed_kmh=float(args.speed_kmh),
        roughness_m3=gd,
        iso_class=classify(gd),
        iso_class_option=letter,
        corner=args.corner if args.model == "quarter" else None,
    )


def _with_option(e: ValueError) -> CliError:
    """A library input error with the command-line option it concerns put in front."""
    msg = str(e)
    first = msg.replace("=", " ").split()[0] if msg.split() else ""
    option = _LIBRARY_NAMES.get(first)
    return CliError(f"{option}: {msg}" if option else msg)


def _json_safe(obj):
    """NaN and inf become null (strict JSON)."""
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def format_simulation(doc: dict) -> str:
    """The human-readable report of ``ehsa-jax simulate`` from its JSON document."""
    from ..comfort import comfort_rating

    inp, metrics = doc["inputs"], doc["metrics"]
    points = list(metrics["awz_m_s2"])
    corners = list(next(m for k, m in metrics.items() if k != "awz_m_s2"))
    cols = points if set(corners) <= set(points) else corners + [p for p in points if p not in corners]
    lines = []
    model = inp.get("model", "?")
    if model == "quarter":
        model = f"quarter car ({inp.get('corner')} corner)"
    else:
        model = "full car"
    lines.append(f"vehicle   {inp.get('vehicle')}, {model}, damper {inp.get('damper')}")
    lines.append(
        f"road      ISO 8608 Gd(n0) = {inp['gd_m3']:.4g} m^3 (class {inp.get('iso_class')}), "
        f"speed {inp.get('speed_kmh'):.4g} km/h = {inp['speed_m_s']:.4g} m/s"
    )
    lines.append(
        f"run       {doc['n_seeds']} seeds from {inp['seed']}, {inp['duration_s']:g} s measured after "
        f"{inp['warmup_s']:g} s warm-up, dt {inp['dt_s']:g} s, {inp['dtype']}, Wk {inp['wk']}"
        + (", contact loss" if inp.get("contact_loss") else "")
        + (", enveloping" if inp.get("envelope") else "")
    )
    lines.append("")
    header = ["metric (mean ± sem over seeds)"] + cols
    rows = []
    for name, per_point in metrics.items():
        rows.append([name] + [format_pm(per_point[c]["mean"], per_point[c]["sem"]) if c in per_point else "" for c in cols])
    widths = [max(len(r[i]) for r in rows + [header]) for i in range(len(header))]
    fmt_row = lambda r: "  ".join(  # noqa: E731
        (cell.ljust(w) if i == 0 else cell.rjust(w)) for i, (cell, w) in enumerate(zip(r, widths))
    )
    lines.append(fmt_row(header))
    lines.append("  ".join("-" * w for w in widths))
    lines.extend(fmt_row(r) for r in rows)
    lines.append("")
    lines.append(f"ISO 2631-1 comfort (a_wz, limit {inp.get('awz_limit_m_s2', 1.6):g} m/s^2):")
    for p in points:
        m = metrics["awz_m_s2"][p]["mean"]
        rating = comfort_rating(m) if m is not None and math.isfinite(m) else "n/a (every seed failed)"
        lines.append(f"  {p:<4} a_wz = {format_pm(m, metrics['awz_m_s2'][p]['sem'])} m/s^2: {rating}")
    lines.append("")
    lines.append(f"failed seeds (non-finite state): {doc['n_failed']} of {doc['n_seeds']}")
    counts = doc["first_violation_counts"]
    lines.append(
        "first constraint violated: "
        + ", ".join(f"{k} {v}" for k, v in counts.items())
        + "  (xi >= 1: wheel lift-off; stroke: beyond the limits; awz: a_wz(CoG) above the limit)"
    )
    return "\n".join(lines)


# --------------------------------------------------------------------------------------
# subcommands


def run_simulation(vehicle, args, gd: float):
    """``ehsa_jax.simulate`` with the options of ``ehsa-jax simulate`` (speed in m/s)."""
    from .._simulate import simulate

    return simulate(
        vehicle,
        speed=args.speed_kmh / 3.6,
        gd=gd,
        seeds=args.seeds,
        seed=args.seed,
        duration=args.duration,
        dt=args.dt,
        warmup=args.warmup,
        wk=args.wk,
        contact_loss=args.contact_loss,
        envelope=args.envelope,
        dtype="float64" if args.float64 else "float32",
    )


def cmd_simulate(args) -> int:
    json_path = _check_output("--json", args.json)
    gd, letter = _roughness(args)
    _check_seeds(args)
    _check_steps(args)
    _enable_compilation_cache()
    vehicle = _model_vehicle(args)
    t0 = time.perf_counter()
    try:
        result = run_simulation(vehicle, args, gd)
    except ValueError as e:
        raise _with_option(e) from None
    elapsed = time.perf_counter() - t0
    doc = result.to_json()
    _record_inputs(doc, args, gd, letter)
    if doc["n_failed"] >= doc["n_seeds"]:  # no seed left to average: no numbers at all
        for per_point in doc["metrics"].values():
            for v in per_point.values():
                v["mean"] = v["sem"] = None
    doc = _json_safe(doc)
    if json_path is not None:
        _atomic_write(json_path, lambda fh: (json.dump(doc, fh, indent=2, allow_nan=False), fh.write("\n")))
    print(format_simulation(doc))
    print(f"\n({elapsed:.1f} s{'; JSON written to ' + str(json_path) if json_path else ''})")
    return 0


def format_spectral(doc: dict) -> str:
    """The human-readable report of ``ehsa-jax spectral`` from its JSON document."""
    from ..comfort import comfort_rating

    inp, metrics = doc["inputs"], doc["metrics"]
    points = list(metrics["awz_m_s2"])
    corners = list(metrics["power_mean_W"])
    cols = points if set(corners) <= set(points) else corners + [p for p in points if p not in corners]
    model = f"quarter car ({inp.get('corner')} corner)" if inp.get("model") == "quarter" else "full car"
    lines = [
        f"vehicle   {inp.get('vehicle')}, {model}, damper {inp.get('damper')}",
        f"road      ISO 8608 Gd(n0) = {inp['gd_m3']:.4g} m^3 (class {inp.get('iso_class')}), "
        f"speed {inp.get('speed_kmh'):.4g} km/h = {inp['speed_m_s']:.4g} m/s",
        f"engine    spectral (exact stationary statistics, {inp['n_freq']} frequencies, {inp['dtype']}), "
        f"Wk {inp['wk']}" + (", enveloping" if inp.get("envelope") else ""),
        "",
    ]
    header = ["metric (exact)"] + cols
    rows = [[name] + [format_pm(per[c]["mean"], 0.0) if c in per else "" for c in cols] for name, per in metrics.items()]
    widths = [max(len(r[i]) for r in rows + [header]) for i in range(len(header))]
    fmt_row = lambda r: "  ".join(  # noqa: E731
        (cell.ljust(w) if i == 0 else cell.rjust(w)) for i, (cell, w) in enumerate(zip(r, widths))
    )
    lines += [fmt_row(header), "  ".join("-" * w for w in widths)] + [fmt_row(r) for r in rows]
    lines += ["", "ISO 2631-1 comfort (a_wz):"]
    for p in points:
        m = metrics["awz_m_s2"][p]["mean"]
        lines.append(f"  {p:<4} a_wz = {format_pm(m, 0.0)} m/s^2: {comfort_rating(m)}")
    return "\n".join(lines)


def cmd_spectral(args) -> int:
    json_path = _check_output("--json", args.json)
    gd, letter = _roughness(args)
    _check_seeds(args)
    _check_steps(args)
    if args.contact_loss:
        raise CliError("--contact-loss: the spectral engine is linear and cannot model a tyre that lifts off; use 'ehsa-jax simulate'")
    if args.damper != "linear":
        raise CliError(
            f"--damper {args.damper}: the {args.damper} damper is nonlinear; the spectral engine needs "
            "--damper linear (use 'ehsa-jax simulate' for nonlinear dampers)"
        )
    _enable_compilation_cache()
    from .._spectral import spectral

    vehicle = _model_vehicle(args)
    t0 = time.perf_counter()
    try:
        result = spectral(
            vehicle, speed=args.speed_kmh / 3.6, gd=gd, wk=args.wk, envelope=args.envelope,
            contact_loss=args.contact_loss, dtype="float64",
        )
    except ValueError as e:
        raise _with_option(e) from None
    elapsed = time.perf_counter() - t0
    doc = result.to_json()
    _record_inputs(doc, args, gd, letter)
    doc = _json_safe(doc)
    if json_path is not None:
        _atomic_write(json_path, lambda fh: (json.dump(doc, fh, indent=2, allow_nan=False), fh.write("\n")))
    print(format_spectral(doc))
    print(f"\n({elapsed:.2f} s{'; JSON written to ' + str(json_path) if json_path else ''})")
    return 0


def cmd_road(args) -> int:
    csv_path = _check_output("--csv", args.csv)
    plot_path = _check_output("--plot", args.plot, PLOT_SUFFIXES)
    gd, _ = _roughness(args)
    _check_seeds(args)
    _check_steps(args)
    _enable_compilation_cache()
    import jax
    import numpy as np

    from ..road import classify, profile

    wheelbase = args.wheelbase
    if wheelbase is None:
        wheelbase = float(_load_vehicle(args.vehicle).wheelbase)
    speed = args.speed_kmh / 3.6
    seeds = np.arange(args.seed, args.seed + args.seeds)
    try:
        with jax.enable_x64(True):  # profile() works in float64
            t, front, rear = profile(seeds, speed, gd, args.duration, args.dt, wheelbase)
    except ValueError as e:
        raise _with_option(e) from None
    t = np.asarray(t, dtype=float)
    x = speed * t
    cols = [t, x, front[0, :, 0], front[1, :, 0]]
    names = ["t_s", "x_m", "left_m", "right_m"]
    if wheelbase > 0:
        cols += [rear[0, :, 0], rear[1, :, 0]]
        names += ["rear_left_m", "rear_right_m"]
    table = np.column_stack(cols)

    def write(fh):
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, table, delimiter=",", fmt="%.10g")

    _atomic_write(csv_path, write)
    from ..plots import road_psd

    n, g = road_psd(front, speed, args.dt, axis=1)
    band = (n >= 0.05) & (n <= min(2.83, 0.25 / (speed * args.dt)))  # ISO band, clear of cut-off and aliasing
    fit = float(np.exp(np.mean(np.log(g[band] * (n[band] / 0.1) ** 2)))) if np.any(band) else math.nan
    print(f"road      Gd(n0) = {gd:.4g} m^3 (ISO 8608 class {classify(gd)}), speed {args.speed_kmh:g} km/h, "
          f"{args.duration:g} s at dt {args.dt:g} s ({args.duration * speed:.4g} m, spacing {speed * args.dt:.3g} m)")
    print(f"profiles  {args.seeds} seeds from {args.seed}; wheelbase {wheelbase:g} m"
          + (f" (rear delay {wheelbase / speed:.4g} s)" if wheelbase > 0 else " (no rear columns)"))
    print(f"rms       left {np.std(front[0]) * 1e3:.4g} mm, right {np.std(front[1]) * 1e3:.4g} mm (all seeds)")
    if math.isfinite(fit):
        print(f"PSD       Welch estimate of Gd(n0) over {n[band][0]:.3g}-{n[band][-1]:.3g} cycles/m: {fit:.4g} m^3 (target {gd:.4g})")
    print(f"wrote     {csv_path} ({table.shape[0]} rows: {','.join(names)}; first seed)")
    if plot_path is not None:
        from ..plots import plot_road

        plot_road(t, front, rear, speed, gd, plot_path, wheelbase=wheelbase if wheelbase > 0 else None)
        print(f"wrote     {plot_path}")
    return 0


def _describe_damper(d) -> str:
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


def cmd_vehicle(args) -> int:
    name = args.vehicle
    if name in PRESET_VEHICLES:
        from .. import preset_text

        text = preset_text(name)
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
        return 0
    import tomllib

    car = _load_vehicle(name, option=None)  # validates the file with its default damper
    data = tomllib.loads(Path(name).read_text())
    kinds = [k for k in data["front"]["damper"] if k in data["rear"].get("damper", {})]
    for k in kinds:  # every damper the file defines for both axles must load too
        _load_vehicle(name, damper=k if k in DAMPER_CHOICES else None, option=None)
    default = data.get("damper", next(iter(data["front"]["damper"])))
    f = lambda x: f"{float(x):g}"  # noqa: E731
    print(f"vehicle   {name}" + (f" (name = {data['name']!r})" if isinstance(data.get("name"), str) else "") + ": valid")
    print(f"geometry  l_front {f(car.l_front)} m, l_rear {f(car.l_rear)} m (wheelbase {f(car.wheelbase)} m), "
          f"l_left {f(car.l_left)} m, l_right {f(car.l_right)} m")
    print(f"body      mass {f(car.body_mass)} kg, pitch inertia {f(car.pitch_inertia)} kg m^2, roll inertia {f(car.roll_inertia)} kg m^2")
    for ax in ("front", "rear"):
        print(f"{ax:<9} unsprung {f(getattr(car, 'unsprung_mass_' + ax))} kg, spring {f(getattr(car, 'spring_rate_' + ax))} N/m, "
              f"motion ratio {f(getattr(car, 'motion_ratio_' + ax))}, tyre {f(getattr(car, 'tyre_rate_' + ax))} N/m; "
              f"damper: {_describe_damper(getattr(car, 'damper_' + ax))}")
    print(f"limits    stroke compression {f(car.stroke_compression_limit)} m, extension {f(car.stroke_extension_limit)} m; "
          f"contact length {f(car.contact_length)} m")
    print(f"dampers   {', '.join(k + (' (default)' if k == default else '') for k in kinds)}")
    return 0


def cmd_wk(args) -> int:
    plot_path = _check_output("--plot", args.plot, PLOT_SUFFIXES)
    import numpy as np

    from ..comfort import WK_KINDS, wk_response

    f = np.asarray(ONE_THIRD_OCTAVE_HZ)
    mags = {k: np.abs(np.asarray(wk_response(k, f))) for k in WK_KINDS}
    print("|Wk| at the ISO 2631-1 one-third-octave band frequencies (nominal)")
    print(f"{'f (Hz)':>8}" + "".join(f"{k:>10}" for k in WK_KINDS))
    for i, fi in enumerate(f):
        print(f"{fi:>8g}" + "".join(f"{mags[k][i]:>10.4g}" for k in WK_KINDS))
    if plot_path is not None:
        from ..plots import plot_wk

        plot_wk(plot_path)
        print(f"wrote {plot_path}")
    return 0


def cmd_analyse(args) -> int:
    json_path = _check_output("--json", args.json, (".json",))
    plot_path = _check_output("--plot", args.plot, PLOT_SUFFIXES)
    from ..analysis import _logged as measured

    columns = {}
    for item in args.columns:
        if "=" not in item:
            raise CliError(f"--columns: expected NAME=ROLE, got {item!r}")
        name, role = item.split("=", 1)
        columns[name] = role
    segment = None
    if args.segment:
        try:
            t0, t1 = (float(x) for x in args.segment.split(":"))
        except ValueError:
            raise CliError(f"--segment: expected T0:T1 in s, got {args.segment!r}") from None
        segment = (t0, t1)
    car = _load_vehicle(args.vehicle, args.damper)
    log = measured.read_log(args.log, columns)
    a = measured.analyse(log, car, segment=segment, rate_hz=args.rate_hz, stroke_at=args.stroke_at)
    s = a.summary
    print(f"{args.log}: {s['segment_s'][0]:g}-{s['segment_s'][1]:g} s at {s['rate_hz']:.4g} Hz"
          + (f", {len(s['gaps_s'])} gap(s) interpolated" if s["gaps_s"] else ""))
    if "speed_mean_kmh" in s:
        print(f"average speed {s['speed_mean_kmh']:.2f} km/h")
    for c, d in s["corners"].items():
        print(f"{c}: damper velocity RMS {d['damper_velocity_rms_m_s']:.4g} m/s, mean power {d['power_mean_W']:.4g} W, "
              f"RMS power {d['power_rms_W']:.4g} W, force RMS {d['force_rms_N']:.4g} N")
    if "awz_m_s2" in s:
        print("a_wz (chassis): " + ", ".join(f"{k} {v:.3g} m/s^2" for k, v in s["awz_m_s2"].items()))
    if args.calibrate:
        front = [c for c in ("FL", "FR") if c in s["corners"]]
        if not front or "speed_mean_m_s" not in s:
            raise CliError("--calibrate needs front stroke (stroke_FL/stroke_FR) and speed columns")
        target = sum(s["corners"][c]["damper_velocity_rms_m_s"] for c in front) / len(front)
        from ..analysis import calibrate

        cal = calibrate(car, s["speed_mean_m_s"], target, metric="damper_velocity_rms_m_s", point="front", seeds=args.seeds)
        s["calibration"] = cal.to_json()
        print(f"calibrated roughness Gd = {cal.gd_m3:.3g} +- {cal.gd_sem_m3:.2g} m^3 (ISO class {cal.iso_class}); "
              f"simulated front mean power there {cal.predicted['power_mean_W[front]']['mean']:.4g} W")
    if json_path is not None:
        _atomic_write(json_path, lambda fh: json.dump(_json_safe(s), fh, indent=2))
        print(f"wrote {json_path}")
    if plot_path is not None:
        from ..plots import plot_log

        plot_log(a, plot_path)
        print(f"wrote {plot_path}")
    return 0


# --------------------------------------------------------------------------------------


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"{PROG}: warning: {_one_line(message)}", file=sys.stderr)


def main(argv=None) -> int:
    """Run ``ehsa-jax`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except CliError as e:
        print(_one_line(e), file=sys.stderr)
        return 2
    except SystemExit as e:  # --help
        return e.code if isinstance(e.code, int) else 0
    if args.version:
        from importlib.metadata import PackageNotFoundError, version

        try:
            print(f"{PROG} {version('ehsa-jax')}")
        except PackageNotFoundError:
            print(f"{PROG} (version unknown)")
        return 0
    if args.command is None:
        names = ", ".join(parser._subparsers._group_actions[0].choices)
        print(f"{PROG}: error: a command is required: one of {names} (see '{PROG} --help')", file=sys.stderr)
        return 2
    prefix = f"{PROG} {args.command}: error:"
    debug = os.environ.get("EHSA_JAX_DEBUG", "") not in _CACHE_OFF
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            return int(args.func(args))
    except _UsageError as e:
        print(_one_line(e), file=sys.stderr)
        return 2
    except CliError as e:
        print(f"{prefix} {_one_line(e)}", file=sys.stderr)
        return 2
    except ValueError as e:  # ehsa_jax.InputError and the library's other input checks
        if debug:
            raise
        print(f"{prefix} {_one_line(e)}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. piped into head: not an error of ours
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0
    except OSError as e:
        if debug:
            raise
        where = f"{e.filename}: " if e.filename else ""
        print(f"{prefix} {where}{_one_line(e.strerror or e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
