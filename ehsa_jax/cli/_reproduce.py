"""``ehsa-jax reproduce --out DIR``: the report's simulation study in one command (``ehsa_jax.report``).

Each stage writes its figures and tables into ``DIR/<stage>/``; ``DIR/report.md`` and
``DIR/report.json`` put the report's values beside ours. A re-run with the same arguments
reuses the finished stages.
"""

from __future__ import annotations

from .._constants import PRESETS, REPRODUCE_STAGES, ROAD_MAX_SEEDS
from ._options import check_out, load_vehicle, seeds_count


def add_parser(sub) -> None:
    """Add the ``reproduce`` command to the ``ehsa-jax`` subparsers."""
    stages = "; ".join(f"{name} = {title}" for name, title in REPRODUCE_STAGES.items())
    p = sub.add_parser(
        "reproduce", help="reproduce the report's simulation study: figures, tables and report.md in one folder",
        description="Run the report's simulation study stage by stage (" + stages + "). Each stage writes "
        "PNG figures and CSV + JSON tables into DIR/<stage>/; DIR/report.md puts the report's values beside ours "
        "with the reason for each difference (DIR/report.json: the same, machine readable). A re-run with the "
        "same arguments reuses the finished stages. The full study takes about 9 minutes on 2 CPU cores "
        "(537 s measured: cut-off 224 s, sensitivity 174 s, design 80 s, calibration 45 s); --quick 1-3 minutes "
        "(less with the compilation cache).",
    )
    p.add_argument("--out", metavar="DIR", required=True, help="output folder (created; finished stages in it are reused)")
    p.add_argument("--quick", action="store_true",
                   help="few seeds and 5-10-s runs: checks the pipeline in 1-3 minutes (the numbers are rough)")
    p.add_argument("--vehicle", metavar="NAME|FILE.toml", default="sunswift-vii",
                   help=f"vehicle preset ({', '.join(PRESETS)}) or TOML file, with its default dampers "
                   "(default sunswift-vii: Table 1, Table 6 dampers)")
    p.add_argument("--seeds", metavar="N", type=seeds_count, default=None,
                   help="road seeds of every Monte Carlo stage (default: cut-off 256, sweeps 64, calibration 64, "
                   "road profiles 16, sensitivity 64 (its Figs. 23-27 sweeps 16), design 16; --quick: 4, 4, 8, 4, 4 (4), 4; "
                   f"road profiles at most {ROAD_MAX_SEEDS}; at least 2 for calibration, sensitivity and design)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars inside the long stages")
    p.set_defaults(func=run)


def command_line(args) -> str:
    """The command as report.md quotes it (the options that differ from the defaults)."""
    return ("ehsa-jax reproduce --out " + str(args.out) + (" --quick" if args.quick else "")
            + (f" --vehicle {args.vehicle}" if args.vehicle != "sunswift-vii" else "")
            + (f" --seeds {args.seeds}" if args.seeds is not None else ""))


def prepare(args) -> dict:
    """Check the request before any work: ``out``, ``car``, ``summary``."""
    out = check_out(args.out)
    car = load_vehicle(args.vehicle)
    summary = [f"reproduce {'(quick) ' if args.quick else ''}the stages {', '.join(REPRODUCE_STAGES)} into {out}, vehicle "
               f"{args.vehicle}" + (f", {args.seeds} seeds" if args.seeds is not None else "")]
    return {"out": out, "car": car, "summary": summary}


def run(args, plan: dict) -> int:
    from ..report import Context, reproduce

    out, car = plan["out"], plan["car"]
    ctx = Context(out=out, quick=args.quick, vehicle_spec=args.vehicle, vehicle=car, seeds=args.seeds,
                  progress=not args.no_progress)
    md, _ = reproduce(ctx, command_line(args))
    print(md)
    return 0
