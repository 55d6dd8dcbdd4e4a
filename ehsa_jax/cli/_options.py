"""What the ``ehsa-jax`` commands share: option types (numbers with ranges, ISO letters, seeds,
lists), the option groups, the --json / --plot / --out checks and the library-error -> option
mapping. Light on purpose: argparse and the jax-free ``_constants`` only, so building the
parser (and ``--help``) imports no jax, numpy or matplotlib.
"""

from __future__ import annotations

import argparse
import errno
import math
import os
import stat
import time
from pathlib import Path

from .._constants import AXLES, DAMPER_KINDS, ISO_CLASSES, ISO_LETTERS, MAX_BATCH_SIZE, MAX_ITERATIONS, MAX_PROCESSES
from .._constants import MAX_SCAN_POINTS, MAX_SEED, MAX_SEEDS, MODELS, PRESETS, WK_KINDS

PROG = "ehsa-jax"
PLOT_SUFFIXES = (".png", ".pdf", ".svg")


class CliError(Exception):
    """A bad command line: the message is printed on one line and the exit status is 2."""


class UsageError(CliError):
    """An argparse error; the message carries its own "prog: error:" prefix."""


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line (no usage dump) and do not exit."""

    def error(self, message):
        if message.endswith("expected one argument"):  # argparse takes "-1e-4" for an option
            message += " (write a value that starts with '-' as --option=VALUE)"
        raise UsageError(f"{self.prog}: error: {message} (see '{self.prog} --help')")


# --------------------------------------------------------------------------------------
# option types


def number(desc: str, *, lo=None, lo_open=False, hi=None, integer=False):
    """argparse ``type=`` for a finite number within [lo, hi] (open at lo if ``lo_open``).

    ``desc`` is what is allowed, as printed in the error: the range and the unit, e.g.
    "a number > 0 (s)"; every message reads "must be <desc>; got '<text>'".
    """
    if not desc or not desc.strip() or desc.strip().startswith("("):
        raise ValueError(f"option type without a description of what is allowed: {desc!r}")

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


def _unit(unit: str) -> str:
    if not unit or not unit.strip():
        raise ValueError("a number option needs its unit (or 'dimensionless')")
    return unit


def positive(unit: str):
    """A finite number > 0 in ``unit``."""
    return number(f"a number > 0 ({_unit(unit)})", lo=0.0, lo_open=True)


def nonneg(unit: str):
    """A finite number >= 0 in ``unit``."""
    return number(f"a number >= 0 ({_unit(unit)})", lo=0.0)


def integer(lo: int, hi: int, what: str):
    """An integer count in [lo, hi] of ``what`` (e.g. "road seeds"); every count has an upper bound."""
    return number(f"an integer >= {lo} and <= {hi} ({_unit(what)})", lo=lo, hi=hi, integer=True)


seeds_count = integer(1, MAX_SEEDS, "road seeds")
seeds_count2 = integer(2, MAX_SEEDS, "common road seeds")
chunk_count = integer(1, MAX_SEEDS, "seeds per chunk file")
scan_count = integer(2, MAX_SCAN_POINTS, "points of the scan")
batch_count = integer(1, MAX_BATCH_SIZE, "columns per batch")
process_count = integer(1, MAX_PROCESSES, "processes")
process_index = integer(0, MAX_PROCESSES - 1, "index of this process")
seed = number(f"an integer in [0, {MAX_SEED - 1}] (the first road seed id)", lo=0, hi=MAX_SEED - 1, integer=True)


def iterations(lo: int):
    """An iteration count in [lo, MAX_ITERATIONS]."""
    return integer(lo, MAX_ITERATIONS, "iterations")


def iso_letter(text: str) -> str:
    """An ISO 8608 class letter, any case."""
    letter = text.strip().upper()
    if letter not in ISO_LETTERS:
        raise argparse.ArgumentTypeError(f"must be an ISO 8608 class letter, one of {', '.join(ISO_LETTERS)}; got {text!r}")
    return letter


def number_list(desc: str, *, lo=0.0, lo_open=True):
    """argparse ``type=`` for a comma-separated list of at most MAX_SCAN_POINTS distinct finite numbers > lo."""
    one = number(desc, lo=lo, lo_open=lo_open)

    def parse(text: str):
        msg = f"must be a comma-separated list of {desc}; got {text!r}"
        items = [t.strip() for t in str(text).split(",")]
        if len(items) > MAX_SCAN_POINTS:
            raise argparse.ArgumentTypeError(f"must list at most {MAX_SCAN_POINTS} values; got {len(items)}")
        if any(not t for t in items):
            raise argparse.ArgumentTypeError(msg)
        try:
            values = [one(t) for t in items]
        except argparse.ArgumentTypeError:
            raise argparse.ArgumentTypeError(msg) from None
        if len(set(values)) != len(values):
            raise argparse.ArgumentTypeError(f"must list distinct values; got {text!r}")
        return values

    parse.__name__ = "list"
    return parse


def letters(text: str) -> list[str]:
    """A comma-separated list of distinct ISO 8608 class letters."""
    out = [iso_letter(t) for t in str(text).split(",") if t.strip()] if str(text).strip() else []
    if not out or len(set(out)) != len(out):
        raise argparse.ArgumentTypeError(f"must be a comma-separated list of distinct ISO 8608 class letters "
                                         f"({', '.join(ISO_LETTERS)}); got {text!r}")
    return out


def gd_range(text: str) -> list[float]:
    """LO:HI:N -> N geometrically spaced values from LO to HI (m^3)."""
    parts = str(text).split(":")
    msg = (f"must be LO:HI:N (m^3, 0 < LO < HI, N an integer >= 2 and <= {MAX_SCAN_POINTS} geometrically spaced values); "
           f"got {text!r}")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(msg)
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise argparse.ArgumentTypeError(msg) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi and 2 <= n <= MAX_SCAN_POINTS):
        raise argparse.ArgumentTypeError(msg)
    return [lo * (hi / lo) ** (k / (n - 1)) for k in range(n)]


def lo_hi(desc: str):
    """argparse ``type=`` for LO:HI with 0 < LO < HI (finite), in ``desc`` units."""

    def parse(text: str):
        msg = f"must be LO:HI with 0 < LO < HI ({desc}); got {text!r}"
        parts = str(text).split(":")
        if len(parts) != 2:
            raise argparse.ArgumentTypeError(msg)
        try:
            lo, hi = float(parts[0]), float(parts[1])
        except ValueError:
            raise argparse.ArgumentTypeError(msg) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise argparse.ArgumentTypeError(msg)
        return (lo, hi)

    parse.__name__ = "range"
    return parse


# --------------------------------------------------------------------------------------
# option groups


def add_roughness(p, *, gd_alias: bool = False, required: bool = True) -> None:
    """--roughness (also --gd with ``gd_alias``) or --iso-class, one of them required (unless
    not ``required``: the command checks it)."""
    g = p.add_mutually_exclusive_group(required=required)
    if gd_alias:
        g.add_argument("--gd", "--roughness", dest="roughness", metavar="GD", type=positive("m^3"),
                       help="ISO 8608 roughness Gd(n0) at n0 = 0.1 cycles/m, m^3 (give --gd or --iso-class)")
        g.add_argument("--iso-class", metavar="A..H", type=iso_letter,
                       help="ISO 8608 class letter; its geometric-mean Gd(n0), m^3 (A = 16e-6, x4 per class; give --gd or --iso-class)")
        return
    g.add_argument("--roughness", metavar="GD", type=positive("m^3"),
                   help="ISO 8608 roughness Gd(n0) at n0 = 0.1 cycles/m, m^3 (e.g. 256e-6 = class C mean; "
                   "give --roughness or --iso-class)")
    g.add_argument("--iso-class", metavar="A..H", type=iso_letter,
                   help="ISO 8608 class letter; uses the class's geometric-mean Gd(n0), m^3 (A = 16e-6, x4 per "
                   "class; give --roughness or --iso-class)")


def add_waviness(p) -> None:
    """--waviness W: ISO 8608's exponent of the road PSD (2: the shape filter)."""
    p.add_argument("--waviness", metavar="W", type=number("a number in [1, 3.5] (dimensionless)", lo=1.0, hi=3.5), default=2.0,
                   help="ISO 8608 waviness w of Gd(n) = Gd(n0) (n/n0)^-w, 1 to 3.5 (default 2; otherwise its rational "
                   "approximation over 0.05-10 cycles/m, docs/roads.md)")


def add_seeds(p, *, default: int, kind=seeds_count, what: str = "number of road seeds") -> None:
    p.add_argument("--seeds", metavar="N", type=kind, default=default, help=f"{what} (default {default})")
    p.add_argument("--seed", metavar="K", type=seed, default=0, help="first road seed; seeds K .. K+N-1 are used (default 0)")


def add_time(p, *, duration: float, what: str = "measured time per road seed", warmup: bool = True) -> None:
    p.add_argument("--duration", metavar="S", type=positive("s"), default=duration, help=f"{what}, s (default {duration:g})")
    p.add_argument("--dt", metavar="S", type=positive("s"), default=1e-3,
                   help="time step of the road grid and the integrator, s (default 0.001)")
    if warmup:
        p.add_argument("--warmup", metavar="S", type=nonneg("s"), default=2.0,
                       help="simulated but unmeasured start of each run, s (default 2)")


def add_vehicle(p, *, damper: str | None = "table", damper_help: str = "damper definition of the vehicle") -> None:
    p.add_argument("--vehicle", metavar="NAME|FILE.toml", default="sunswift-vii",
                   help=f"vehicle preset ({', '.join(PRESETS)}) or TOML file (default sunswift-vii)")
    if damper:
        p.add_argument("--damper", choices=DAMPER_KINDS, default=damper, help=f"{damper_help} (default {damper})")


def add_wk(p) -> None:
    p.add_argument("--wk", choices=WK_KINDS, default="iso2631", help="Wk weighting filter for a_wz (default iso2631)")


def add_tyre(p) -> None:
    """--contact-loss and --envelope."""
    p.add_argument("--contact-loss", action="store_true",
                   help="the tyre cannot pull on the road, so the wheel can lift off (default off: a linear tyre)")
    p.add_argument("--envelope", action="store_true",
                   help="average the road over the tyre contact patch, the vehicle's contact_length in m (default off)")


def add_speed(p, required: bool = True) -> None:
    p.add_argument("--speed-kmh", metavar="U", type=positive("km/h"), required=required,
                   help="vehicle speed, km/h (required)" if required else "vehicle speed, km/h (give --speed-kmh with "
                   "--gd or --iso-class, or --route)")


def add_simulate_options(p, *, damper: str = "table", float64_help: str = "integrate in double precision (default off: float32)") -> None:
    """The options of ``simulate`` (shared with ``spectral``)."""
    add_roughness(p)
    add_speed(p)
    add_seeds(p, default=16)
    add_time(p, duration=100.0, warmup=False)
    add_vehicle(p, damper=None)
    p.add_argument("--model", choices=MODELS, default="full", help="full car (7 DOF) or quarter car (default full)")
    p.add_argument("--damper", choices=DAMPER_KINDS, default=damper, help=f"damper definition from the vehicle file (default {damper})")
    add_wk(p)
    p.add_argument("--corner", choices=AXLES, default=None,
                   help="which corner the quarter car is cut from, with --model quarter (default front)")
    p.add_argument("--warmup", metavar="S", type=nonneg("s"), default=2.0, help="simulated but unmeasured start of each run, s (default 2)")
    add_tyre(p)
    add_waviness(p)
    p.add_argument("--float64", action="store_true", help=float64_help)
    p.add_argument("--json", metavar="PATH", help="also write the inputs and metrics as JSON, written atomically (default: none)")


# --------------------------------------------------------------------------------------
# checks before any computation


def check_output(option: str, path: str | None, suffixes=None) -> Path | None:
    """Fail early (before any computation) when ``path`` cannot be written.

    A symbolic link is judged by its target (the writer writes through it); an existing device
    or FIFO (``/dev/null``) must be writable itself (it is written in place, never replaced).
    """
    if path is None:
        return None
    if not str(path).strip():
        raise CliError(f"{option} {path!r}: an empty file name")
    p = Path(path).expanduser()
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise CliError(f"{option} {path!r}: the file name must end in {', '.join(suffixes)}")
    try:
        target = Path(os.path.realpath(p))
        mode = os.stat(target).st_mode if target.exists() else None
    except OSError as e:  # a loop of links, a name too long, ...
        raise CliError(f"{option} {path!r}: {e.strerror or e}") from None
    if mode is not None and stat.S_ISDIR(mode):
        raise CliError(f"{option} {path!r}: is a directory, not a file name")
    if mode is not None and not stat.S_ISREG(mode):  # a device or FIFO: written in place
        if not os.access(target, os.W_OK):
            raise CliError(f"{option} {path!r}: is not writable")
        return p
    parent = target.parent
    shown = str(p.parent) if str(p.parent) else "."
    if not parent.exists():
        raise CliError(f"{option} {path!r}: directory {shown!r} does not exist")
    if not parent.is_dir():
        raise CliError(f"{option} {path!r}: {shown!r} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CliError(f"{option} {path!r}: directory {shown!r} is not writable")
    return p


def write_error(option: str, path, e: OSError) -> CliError:
    """A failed write of ``option``'s file as one line (disk full, no permission, ...)."""
    reason = e.strerror or str(e) or type(e).__name__
    if e.errno == errno.ENOSPC:
        reason += " (disk full)"
    return CliError(f"{option} {str(path)!r}: cannot write it: {reason}")


def write_output(option: str, path, write):
    """``write(path)`` (an ``ehsa_jax._io`` writer: atomic, through links, devices in place) with a
    failed write turned into one line naming the option; returns what ``write`` returns."""
    try:
        return write(path)
    except OSError as e:
        raise write_error(option, path, e) from None


def save_plot(option: str, path, draw) -> Path:
    """Draw a figure with ``draw(file)`` into a scratch file, then write it to ``path`` through
    ``ehsa_jax._io`` (atomic, through links, devices in place, failures as one line)."""
    import tempfile

    from .._io import atomic_write_bytes

    path = Path(path)
    with tempfile.TemporaryDirectory(prefix="ehsa-plot-") as tmp:
        scratch = Path(tmp) / ("figure" + path.suffix.lower())
        draw(scratch)
        data = scratch.read_bytes()
    return write_output(option, path, lambda q: atomic_write_bytes(q, data))


def check_out(path: str) -> Path:
    """The --out folder: a folder (or a name in an existing folder) that can be written."""
    p = Path(path).expanduser()
    if p.exists() and not p.is_dir():
        raise CliError(f"--out {path!r}: exists and is not a folder")
    parent = p.parent if str(p.parent) else Path(".")
    if not p.exists() and not parent.is_dir():
        raise CliError(f"--out {path!r}: folder {str(parent)!r} does not exist")
    target = p if p.exists() else parent
    if not os.access(target, os.W_OK | os.X_OK):
        raise CliError(f"--out {path!r}: folder {str(target)!r} is not writable")
    return p


def check_run(args) -> None:
    """Seed ids below 2^32 (--seeds and --sweep-seeds) and --dt <= --duration."""
    if args.seed + args.seeds > MAX_SEED:
        raise CliError(f"--seed {args.seed} with --seeds {args.seeds}: seed ids must stay below 2^32 (seed + seeds <= {MAX_SEED})")
    if getattr(args, "sweep_seeds", None) and args.seed + args.sweep_seeds > MAX_SEED:
        raise CliError(f"--seed {args.seed} with --sweep-seeds {args.sweep_seeds}: seed ids must stay below 2^32")
    if args.dt > args.duration:
        raise CliError(f"--dt {args.dt:g}: must be <= --duration ({args.duration:g} s)")


def run_spec(args, **fields):
    """The library's ``RunSpec`` of the command's --duration, --dt, --warmup (and ``fields``),
    built now so that its checks (e.g. a whole number of steps) fail before any work."""
    from ..solve import RunSpec

    kw = {"duration": args.duration, "dt": args.dt}
    if getattr(args, "warmup", None) is not None:
        kw["warmup"] = args.warmup
    try:
        return RunSpec(**kw, **fields)
    except ValueError as e:
        raise with_option(e) from None


def memory_estimate(what: str, spec, vehicle, speed: float, n_seeds: int) -> str:
    """The memory guard of a Monte-Carlo run (``ehsa_jax._limits.check_run``, as the library runs
    it) applied now; returns its estimate as a line for ``--check``."""
    import numpy as np

    from .._limits import check_run as check_request
    from .._limits import format_bytes, memory_limit
    from ..vehicle import FullCar

    full = isinstance(vehicle, FullCar)
    wheelbase = float(np.max(np.asarray(vehicle.l_front, float) + np.asarray(vehicle.l_rear, float))) if full else 0.0
    env = float(np.max(np.asarray(vehicle.contact_length, float))) / speed / spec.dt + 1 if spec.envelope else 0
    try:
        need = check_request(what, spec, n_seeds=n_seeds, n_sets=1, n_points=4 if full else 1,
                             delay_max_s=wheelbase / speed, envelope_steps=env, speed_min=speed)
    except ValueError as e:
        raise with_option(e) from None
    return f"estimated memory {format_bytes(need)} (limit {format_bytes(memory_limit())})"


def check_corner(args) -> str | None:
    """--corner only with --model quarter (the full car has every corner); None for the full car."""
    if args.model != "quarter":
        if args.corner is not None:
            raise CliError(f"--corner {args.corner}: only with --model quarter (the full car is simulated at every corner)")
        return None
    return args.corner or "front"


def roughness(args) -> tuple[float, str | None]:
    """(Gd(n0) in m^3, the --iso-class letter or None)."""
    if args.iso_class is not None:
        return float(ISO_CLASSES[args.iso_class][1]), args.iso_class
    return float(args.roughness), None


def dtype(args) -> str:
    """float64 with --float64, float32 by default (design: the reverse, with --float32)."""
    if hasattr(args, "float32"):
        return "float32" if args.float32 else "float64"
    return "float64" if args.float64 else "float32"


def load_vehicle(spec: str, damper: str | None = None, option: str | None = "--vehicle"):
    """``ehsa_jax.load_vehicle``; its errors (which name the file or value) get ``option`` in front."""
    from ..vehicle import load_vehicle as load

    try:
        return load(spec, damper=damper)
    except ValueError as e:
        raise CliError(f"{option}: {e}" if option else str(e)) from None


OPTION_NAMES = {
    "dt": "--dt", "duration": "--duration", "warmup": "--warmup", "seeds": "--seeds", "seed": "--seed",
    "speed": "--speed-kmh", "wk": "--wk", "roughness": "--roughness", "gd": "--roughness",
    "vehicle": "--vehicle", "corner": "--corner", "damper": "--damper", "dtype": "--float64",
    "batch_size": "--batch-size", "awz_limit": "--awz-limit", "contact_loss": "--contact-loss", "envelope": "--envelope",
    "wheelbase": "--wheelbase", "rate_hz": "--rate-hz", "segment": "--segment", "stroke_at": "--stroke-at",
    "waviness": "--waviness",
}
"""The library's messages start with the parameter's name; the options that set it."""

GRADIENT_OPTION_NAMES = dict(
    OPTION_NAMES, parameter="--parameters", metric="--target", point="--corner", mode="--mode",
    variables="--variables", awz_points="--awz-points", target="--value", gd0="--gd0",
    resistance_range="--resistance-range", ratio_range="--ratio-range", xi_rms_max="--xi-rms-max",
    awz_limit="--awz-limit", max_iter="--max-iter", n_scan="--n-scan", gd="--gd",
)
"""The same for ``sensitivity``, ``calibrate`` and ``design``."""


def with_option(e: ValueError, names: dict = OPTION_NAMES) -> CliError:
    """A library input error with the command-line option it concerns put in front."""
    msg = str(e)
    first = msg.replace("=", " ").split()[0] if msg.split() else ""
    option = names.get(first)
    return CliError(f"{option}: {msg}" if option else msg)


def timed(call, names: dict = OPTION_NAMES):
    """``call()`` (a command's library work) and its wall time in s; the library's input errors
    come back as the command-line option they concern (``with_option``)."""
    t0 = time.perf_counter()
    try:
        result = call()
    except ValueError as e:
        raise with_option(e, names) from None
    return result, time.perf_counter() - t0


# --------------------------------------------------------------------------------------
# the study commands (cutoff, sweep) and the gradient commands (sensitivity, calibrate, design)


def add_study_options(p, *, seeds_default: int) -> None:
    """The options ``cutoff`` and ``sweep`` share."""
    p.add_argument("--out", metavar="DIR", required=True,
                   help="output folder, required (created; holds the chunk files, so a re-run resumes)")
    add_seeds(p, default=seeds_default)
    add_time(p, duration=100.0, what="measured time per run")
    add_vehicle(p, damper_help="damper definition (the report's Table 6 with table)")
    add_wk(p)
    p.add_argument("--awz-limit", metavar="A", type=positive("m/s^2"), default=1.6, help="comfort limit on a_wz(CoG), m/s^2 (default 1.6)")
    add_tyre(p)
    add_float64(p)
    p.add_argument("--chunk-seeds", metavar="N", type=chunk_count, default=32, help="seeds per chunk file; the unit of resume (default 32)")
    p.add_argument("--batch-size", metavar="N", type=batch_count, default=128, help="columns per compiled batch, rounded up to a multiple of 8 (default 128; per-seed results are bitwise identical for every value)")
    p.add_argument("--process-index", metavar="I", type=process_index, default=0,
                   help="this process's index, 0 .. --process-count - 1, when several hosts share --out (default 0)")
    p.add_argument("--process-count", metavar="N", type=process_count, default=1,
                   help="number of processes sharing the study; each runs every N-th chunk (default 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr (default: shown)")
    p.add_argument("--no-figures", action="store_true", help="write CSV and JSON only, no PNG figures (default: figures too)")


def check_study(args) -> None:
    check_run(args)
    if args.process_index >= args.process_count:
        raise CliError(f"--process-index {args.process_index}: must be < --process-count ({args.process_count})")


def study_spec(args):
    """The run specification of a study's options (checked now, before any chunk runs)."""
    return run_spec(args, wk=args.wk, awz_limit=args.awz_limit, contact_loss=args.contact_loss, envelope=args.envelope,
                    dtype=dtype(args), batch_size=args.batch_size)


def study_kwargs(args) -> dict:
    """The keywords of ``studies.cutoff_study`` / ``sweep_study`` that the shared options set."""
    return dict(
        seeds=args.seeds, seed=args.seed, duration=args.duration, dt=args.dt, warmup=args.warmup, wk=args.wk,
        awz_limit=args.awz_limit, contact_loss=args.contact_loss, envelope=args.envelope,
        dtype=dtype(args), chunk_seeds=args.chunk_seeds, batch_size=args.batch_size,
        progress=not args.no_progress, process_index=args.process_index, process_count=args.process_count,
        label=f"{args.vehicle} ({args.damper} dampers)",
    )


def run_study(study, args, out, *positional, **keywords):
    """``study(*positional, out=out, **keywords, **study_kwargs(args))`` with its errors as option
    errors; returns (result, seconds), or (None, seconds) after saying which chunks other
    processes still owe."""
    import time

    from ..studies import StudyError

    t0 = time.perf_counter()
    try:
        res = study(*positional, out=out, **keywords, **study_kwargs(args))
    except StudyError as e:
        raise CliError(f"--out: {e}") from None
    except ValueError as e:
        raise with_option(e) from None
    elapsed = time.perf_counter() - t0
    if res.complete:
        return res, elapsed
    print(f"this process finished its chunks; {len(res.missing_chunks)} chunk(s) of other processes are not in "
          f"{str(out)!r} yet: re-run with --process-index 0 --process-count 1 (or any index) once they are, to merge")
    return None, elapsed


def add_run_options(p, *, seeds_default: int, duration_default: float, damper: bool = True,
                    speed_required: bool = True) -> None:
    """Speed, common seeds (>= 2), time, Wk and vehicle of the gradient commands."""
    add_speed(p, required=speed_required)
    add_seeds(p, default=seeds_default, kind=seeds_count2, what="number of common road seeds, >= 2")
    add_time(p, duration=duration_default)
    add_wk(p)
    add_vehicle(p, damper="table" if damper else None, damper_help="damper definition of the vehicle (the report's Table 6 with table)")


def run_keywords(args) -> dict:
    """dt, warmup, wk and dtype of a gradient command."""
    return dict(dt=args.dt, warmup=args.warmup, wk=args.wk, dtype=dtype(args))


def cli_inputs(args, gd: float, letter) -> dict:
    """The command-line inputs recorded beside a gradient command's JSON."""
    from ..road import classify

    return dict(vehicle=args.vehicle, damper=getattr(args, "damper", "ehsa"), speed_kmh=float(args.speed_kmh),
                gd_m3=float(gd), iso_class=classify(gd), iso_class_option=letter)


def check_distinct(option: str, values, what: str = "value") -> None:
    if values is not None and len(set(values)) != len(values):
        raise CliError(f"{option}: list each {what} once; got {' '.join(values)}")


def add_float64(p) -> None:
    """``--float64``: integrate in double precision (the default of these commands: float32)."""
    p.add_argument("--float64", action="store_true", help="integrate in double precision (default off: float32)")


def add_control_variate(p, what: str, *, default: bool | None = False) -> None:
    """``--control-variate`` / ``--no-control-variate``: ``what`` the estimate does with the exact
    linear car as control variate (``docs/control_variate.md``), then the default (None: the
    library's, on where it applies)."""
    said = {True: "on", False: "off", None: "on where it applies: basic comfort, the default road, >= 8 seeds"}[default]
    p.add_argument("--control-variate", action=argparse.BooleanOptionalAction, default=default,
                   help=f"{what} (default {said})")


CONVERTER_OPTION_NAMES = {"resistance_range": "--resistance-range", "resistance_min": "--resistance-range",
                          "resistance_max": "--resistance-range", "lag": "--lag", "efficiency": "--efficiency",
                          "held_out_seeds": "--held-out-seeds", "awz_limit": "--awz-limit", "xi_rms_max": "--xi-rms-max"}
"""The library's parameter names of ``add_converter_options``' options, for ``with_option``."""


def add_converter_options(p, *, seeds_default: int, held_out_default: int) -> None:
    """The options of a controlled converter's run (``control``, ``control-front``): the road, the
    run (training seeds, duration, vehicle), the held-out seeds, the converter's resistance range,
    lag and efficiency, the road-holding limit, the precision and the output folder."""
    from .._constants import XI_RMS_MAX

    add_roughness(p, gd_alias=True, required=False)
    add_run_options(p, seeds_default=seeds_default, duration_default=10.0, damper=False)
    p.add_argument("--held-out-seeds", metavar="N", type=integer(2, 4096, "held-out road seeds"), default=held_out_default,
                   help=f"seeds for the evaluation, after the training seeds, >= 2 (default {held_out_default})")
    p.add_argument("--resistance-range", metavar="LO:HI", type=lo_hi("ohm"), default=(0.05, 20.0),
                   help="the resistances the converter can emulate, ohm (default 0.05:20)")
    p.add_argument("--lag", metavar="S", type=nonneg("s"), default=0.0,
                   help="first-order actuator lag of the converter, s (default 0: none)")
    p.add_argument("--efficiency", metavar="E", type=number("a number in (0, 1] (dimensionless)", lo=0.0, lo_open=True,
                                                            hi=1.0), default=1.0,
                   help="converter efficiency, (0, 1] (default 1)")
    p.add_argument("--xi-rms-max", metavar="X", type=positive("dimensionless"), default=XI_RMS_MAX,
                   help=f"limit on RMS xi at each axle (default {XI_RMS_MAX:.3g})")
    p.add_argument("--float32", action="store_true", help="integrate in single precision (default off: float64)")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder, required (created if missing)")


def converter_request(args, head: str) -> dict:
    """Check a controlled converter's run (``add_converter_options``) before any work: ``out``,
    ``gd``, ``letter``, ``car`` (the vehicle's generator dampers), ``spec`` and the ``summary``
    lines, the first starting with ``head``."""
    out = check_out(args.out)
    check_run(args)
    if args.speed_kmh is None or (args.roughness is None and args.iso_class is None):
        raise CliError("--speed-kmh and one of --gd / --iso-class are required")
    gd, letter = roughness(args)
    lo, hi = args.resistance_range
    spec = run_spec(args, wk=args.wk, dtype=dtype(args))
    car = load_vehicle(args.vehicle, damper="ehsa")
    summary = [f"{head}: {args.seeds} training + {args.held_out_seeds} held-out seeds from {args.seed}, "
               f"{spec.n_steps} + {spec.warm_steps} steps of dt {spec.dt:g} s, {spec.dtype}; R in {lo:g}-{hi:g} ohm, "
               f"lag {args.lag:g} s",
               f"vehicle {args.vehicle} (generator dampers) at {args.speed_kmh:g} km/h, Gd(n0) {gd:.4g} m^3; folder {out}"]
    return {"out": out, "gd": gd, "letter": letter, "car": car, "spec": spec, "summary": summary}
