"""``ehsa-jax control``: a feedback law for the generators' emulated resistance (controlled,
semi-active regenerative suspension), optimised by gradient on training seeds and evaluated on
held-out seeds (``docs/control.md``)."""

from __future__ import annotations

from .._constants import ACCEL_FILTER_S, COMFORT_LIMIT_M_S2
from ._options import CONVERTER_OPTION_NAMES, CliError, add_converter_options, cli_inputs, converter_request, iterations
from ._options import positive, run_keywords, save_plot, timed, write_output

POLICIES = ("passive", "skyhook", "groundhook", "hybrid", "linear", "mlp")
"""``dampers.POLICIES``, here without importing JAX."""
OPTION_NAMES = {**CONVERTER_OPTION_NAMES, "stroke_rms_max": "--stroke-rms-max", "starting policy": "--start-ohm",
                "control accel_filter": "--accel-filter", "accel_filter": "--accel-filter"}


def add_parser(sub) -> None:
    p = sub.add_parser(
        "control", help="optimise a semi-active control law of the generator dampers' load (held-out error bars)",
        description="Optimise a feedback law for the emulated resistance of every generator damper (the vehicle's "
        "'ehsa' dampers behind a resistance-emulating converter within --resistance-range, semi-active: it only "
        "takes power) to maximise the electrical power into storage subject to a_wz(CoG) <= --awz-limit and RMS xi "
        "<= --xi-rms-max at each axle, by gradient (log-barrier BFGS, AD through the simulation) on --seeds "
        "training seeds, then evaluate the start and the optimum on --held-out-seeds other seeds. The policy starts "
        "at the passive law of --start-ohm. Writes control.json and control.png into --out. "
        "Example: ehsa-jax control --policy skyhook --speed-kmh 60 --iso-class B --seeds 8 --held-out-seeds 8 "
        "--out out/control",
    )
    p.add_argument("--policy", metavar="NAME", choices=POLICIES, required=True,
                   help=f"the control law: {', '.join(POLICIES)} (required)")
    p.add_argument("--start-ohm", metavar="R", type=positive("ohm"), default=None,
                   help="the passive resistance the policy starts at (default the vehicle's external resistance)")
    p.add_argument("--awz-limit", metavar="A", type=positive("m/s^2"), default=COMFORT_LIMIT_M_S2,
                   help=f"comfort limit on a_wz at the CoG, m/s^2 (default {COMFORT_LIMIT_M_S2:g})")
    p.add_argument("--max-steps", metavar="N", type=iterations(1), default=30, help="BFGS steps per barrier weight (default 30)")
    p.add_argument("--wheel-acceleration", action="store_true",
                   help="the law also reads the wheel acceleration, through a first-order accelerometer filter "
                   "(--policy linear or mlp only; docs/control.md) (default off)")
    p.add_argument("--accel-filter", metavar="S", type=positive("s"), default=None,
                   help="time constant tau_a of the wheel accelerometer's filter, s, with --wheel-acceleration "
                   f"(default {ACCEL_FILTER_S:g})")
    add_converter_options(p, seeds_default=8, held_out_default=8)
    p.set_defaults(func=run)


def prepare(args) -> dict:
    """Check the request before any work: ``out``, ``gd``, ``letter``, ``car``, ``spec``, ``summary``."""
    plan = converter_request(args, f"control {args.policy}")
    if not 1 <= args.max_steps <= 1000:
        raise CliError(f"--max-steps: must be 1 to 1000; got {args.max_steps}")
    lo, hi = args.resistance_range
    if args.start_ohm is not None and not lo < args.start_ohm < hi:
        raise CliError(f"--start-ohm: must be inside --resistance-range {lo:g}:{hi:g} ohm; got {args.start_ohm:g}")
    if args.wheel_acceleration and args.policy not in ("linear", "mlp"):
        raise CliError(f"--wheel-acceleration: only the linear and mlp policies read it; got --policy {args.policy}")
    if args.accel_filter is not None and not args.wheel_acceleration:
        raise CliError("--accel-filter needs --wheel-acceleration (the filter of the signal the law reads)")
    if args.wheel_acceleration and args.lag > 0:
        raise CliError("--wheel-acceleration with --lag: a corner holds one state (the lagged resistance or the "
                       "accelerometer's filter); use one of them")
    if args.wheel_acceleration:
        plan["summary"].append(f"the law reads the wheel acceleration through a first-order filter of "
                               f"{ACCEL_FILTER_S if args.accel_filter is None else args.accel_filter:g} s")
    return plan


def run(args, plan: dict) -> int:
    out, gd, letter, car = (plan[k] for k in ("out", "gd", "letter", "car"))
    from .._format import format_pm
    from .._io import write_json
    from ..analysis import optimise_control
    from ..dampers import make_policy
    from ..plots import plot_control

    gen = car.damper_front if hasattr(car, "damper_front") else car.damper
    res, elapsed = timed(lambda: optimise_control(
        car, make_policy(args.policy, gen, args.start_ohm, wheel_acceleration=args.wheel_acceleration),
        args.speed_kmh / 3.6, gd, resistance_range=tuple(args.resistance_range), efficiency=args.efficiency, lag=args.lag,
        accel_filter=args.accel_filter,
        awz_limit=args.awz_limit, xi_rms_max=args.xi_rms_max, seeds=args.seeds, held_out_seeds=args.held_out_seeds,
        seed=args.seed, duration=args.duration, max_steps=args.max_steps, **run_keywords(args)), OPTION_NAMES)
    out.mkdir(exist_ok=True)
    doc = dict(res.to_json(), cli=dict(cli_inputs(args, gd, letter), policy=args.policy), seconds=elapsed)
    written = [write_output("--out", out / "control.json", lambda q: write_json(q, doc)),
               save_plot("--out", out / "control.png", lambda f: plot_control(res, f))]
    print(f"control {args.policy} at {args.speed_kmh:g} km/h, Gd(n0) = {gd:.4g} m^3, {args.seeds} training + "
          f"{args.held_out_seeds} held-out seeds x {args.duration:g} s, {elapsed:.1f} s")
    for k in ["power_electrical_W"] + list(res.constraints):
        s, o, d = (res.held_out[x][k] for x in ("start", "optimum", "difference"))
        lim = f", limit {res.constraints[k]:.4g}" if k in res.constraints else ""
        print(f"held out    {k}: start {format_pm(*s)}, optimum {format_pm(*o)}, difference {format_pm(*d)}{lim}")
    print(f"constraints {'met' if res.feasible_held_out else 'NOT met'} on the held-out seeds (within their sem)")
    print("wrote " + ", ".join(p.name for p in written) + f" in {out}")
    return 0
