"""The ``ehsa-jax`` command line tool: the parser and ``main``.

Subcommands (one module each in this package)::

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
    ehsa-jax trip      energy harvested over a route of road segments, net of the added mass
    ehsa-jax iri       IRI (ASTM E1926) and ISO 8608 class of a measured profile (CSV, OpenCRG)
    ehsa-jax drive     the vehicle over a measured profile (CSV, OpenCRG) or a rig drive file
    ehsa-jax reproduce every figure and table of the report's simulation study, report.md

Speeds are in km/h on the command line (the Python API is SI, m/s); everything else is SI.
Bad input gives a one-line message on stderr naming the option, its value and the allowed
range, and exit status 2. JAX compilations are cached on disk (``~/.cache/ehsa-jax/jax``, or
``$EHSA_JAX_CACHE_DIR``; set that to ``off`` to disable) so that repeated runs start fast.

Building the parser imports no jax, numpy or matplotlib (each command imports the library
when it runs), so ``--help`` answers at once. The console command (``console``) ends the
process with ``os._exit`` once its output is flushed: the interpreter's teardown of jax's
backends and caches (nothing a finished command needs) took 0.1-0.5 s of a 2-s command.
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
import warnings

from .._cache import CACHE_ENV as CACHE_ENV
from .._cache import CACHE_OFF, enable_compilation_cache
from . import _analyse, _calibrate, _control, _control_front, _cutoff, _design, _drive, _iri, _reproduce, _road
from . import _sensitivity, _simulate, _spectral, _sweep, _trip, _vehicle, _wk
from ._options import PROG, CliError, Parser, UsageError

COMMANDS = (_simulate, _spectral, _road, _vehicle, _wk, _analyse, _cutoff, _sweep, _sensitivity, _calibrate,
            _design, _control, _control_front, _trip, _iri, _drive, _reproduce)
"""The command modules, in the order of ``ehsa-jax --help``; each has ``add_parser(subparsers)``."""


def command_name(module) -> str:
    """The subcommand of a command module: its name without the underscore, "_" as "-"
    (``_control_front``: ``control-front``)."""
    return module.__name__.rsplit("._", 1)[-1].replace("_", "-")


def build_parser() -> argparse.ArgumentParser:
    """The ``ehsa-jax`` parser with every command (imports nothing heavy)."""
    parser = Parser(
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
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for command in COMMANDS:
        command.add_parser(sub)
        name = command_name(command)
        sub.choices[name].add_argument(
            "--check", action="store_true",
            help="check the options (and the vehicle file, log or output paths they name) and print what would run, "
            "without running it; exit 0 if it would start, 2 with the message if not (default off)")
        sub.choices[name].set_defaults(prepare=command.prepare, compiles=getattr(command, "COMPILES", True))
    return parser


def _one_line(text) -> str:
    return " ".join(str(text).split())


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"{PROG}: warning: {_one_line(message)}", file=sys.stderr)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"{PROG} {version('ehsa-jax')}"
    except PackageNotFoundError:
        return f"{PROG} (version unknown)"


def check_report(command: str, plan: dict) -> str:
    """What ``--check`` prints: the options are valid, and what would run."""
    lines = [f"{PROG} {command}: the options are valid; nothing was run (--check)"]
    return "\n".join(lines + [f"  {line}" for line in plan.get("summary", [])])


def console() -> None:
    """The ``ehsa-jax`` console command: ``main`` on ``sys.argv``, then exit at once with its
    status (outputs flushed; every file a command writes is closed, and atomic, when it returns)."""
    code = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed pipe: the exit status still stands
        pass
    os._exit(code)


def main(argv=None, *, execute: bool = True) -> int:
    """Run ``ehsa-jax`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status.

    Each command first checks its request (its module's ``prepare(args)``: options, their
    combinations, the files they name, the library's run specification; it returns the plan),
    then, with JAX's compilation cache on (unless the module sets ``COMPILES = False``), runs it
    (``run(args, plan)``). With ``execute=False`` (as with ``--check``) only the check runs:
    nothing is computed or written.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except CliError as e:
        print(_one_line(e), file=sys.stderr)
        return 2
    except SystemExit as e:  # --help
        return e.code if isinstance(e.code, int) else 0
    if args.version:
        print(_version())
        return 0
    if args.command is None:
        names = ", ".join(command_name(c) for c in COMMANDS)
        print(f"{PROG}: error: a command is required: one of {names} (see '{PROG} --help')", file=sys.stderr)
        return 2
    prefix = f"{PROG} {args.command}: error:"
    debug = os.environ.get("EHSA_JAX_DEBUG", "") not in CACHE_OFF
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            plan = args.prepare(args)
            if not execute or args.check:
                print(check_report(args.command, plan))
                return 0
            if args.compiles:  # before the command imports the library: every program it compiles is kept
                enable_compilation_cache()
            return int(args.func(args, plan))
    except UsageError as e:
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
        full = " (disk full)" if e.errno == errno.ENOSPC else ""
        print(f"{prefix} {where}{_one_line(e.strerror or e)}{full}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
