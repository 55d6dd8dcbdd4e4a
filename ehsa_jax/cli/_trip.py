"""``ehsa-jax trip``: the energy the dampers deliver over a route of stationary segments, net of
the harvester's added mass (issue 18)."""

from __future__ import annotations

from ._options import CliError, add_control_variate, add_float64, add_seeds, add_time, add_vehicle, add_wk, check_out
from ._options import check_run, dtype, load_vehicle, nonneg, number, run_spec, save_plot, timed, write_output


def add_parser(sub) -> None:
    p = sub.add_parser(
        "trip", help="energy harvested over a route of road segments, net of the harvester's mass (Wh)",
        description="Simulate every segment of a route (a TOML file of segments: length_km, speed_kmh, iso_class or "
        "gd_m3; or a shipped route: darwin-adelaide) as a stationary ride on common road seeds, with error bars (by "
        "default with the exact linear car as control variate), and sum the four dampers' electrical energy into "
        "the generators' loads over the route (Wh, Wh/km). The net balance subtracts the rolling resistance of the "
        "harvester's added mass (--added-sprung-kg and --added-unsprung-kg per corner, --rolling-resistance); the "
        "change of a_wz and RMS xi the mass causes is simulated too. Writes trip.json, trip.csv and trip.png into "
        "--out. Example: ehsa-jax trip darwin-adelaide --damper ehsa --added-unsprung-kg 1.5 --out out/trip",
    )
    p.add_argument("route", metavar="ROUTE", help="route TOML file, or a shipped route (darwin-adelaide)")
    add_seeds(p, default=16, what="number of common road seeds per segment")
    add_time(p, duration=20.0)
    add_wk(p)
    add_vehicle(p, damper="ehsa", damper_help="damper definition of the vehicle (ehsa: the generator dampers)")
    p.add_argument("--added-sprung-kg", metavar="KG", type=nonneg("kg"), default=0.0,
                   help="the harvester's mass added to the body at each corner, kg (default 0)")
    p.add_argument("--added-unsprung-kg", metavar="KG", type=nonneg("kg"), default=0.0,
                   help="the harvester's mass added to each wheel, kg (default 0)")
    p.add_argument("--rolling-resistance", metavar="C", type=number("a number in [0, 0.1] (dimensionless)", lo=0.0, hi=0.1),
                   default=0.005, help="rolling-resistance coefficient of the tyres, for the cost of the added mass "
                   "(default 0.005, a solar-car tyre: an assumption)")
    add_control_variate(p, "estimate each segment with the exact linear car as control variate (--no-control-variate: plain "
                        "Monte Carlo)", default=True)
    add_float64(p)
    p.add_argument("--out", metavar="DIR", required=True, help="output folder, required (created if missing; files in it are replaced)")
    p.set_defaults(func=run)


def prepare(args) -> dict:
    """Check the request before any work: ``out``, ``route``, ``car``, ``spec``, ``summary``."""
    out = check_out(args.out)
    check_run(args)
    if args.control_variate and args.seeds < 3:
        raise CliError(f"--control-variate needs --seeds >= 3 (a regression on the seeds); got {args.seeds}")
    if args.added_sprung_kg > 1000 or args.added_unsprung_kg > 1000:
        raise CliError("--added-sprung-kg / --added-unsprung-kg: at most 1000 kg per corner")
    from ..road import read_route

    try:
        route = read_route(args.route)
    except ValueError as e:
        raise CliError(f"ROUTE: {e}") from None
    spec = run_spec(args, wk=args.wk, dtype=dtype(args))
    car = load_vehicle(args.vehicle, damper=args.damper)
    summary = [f"trip {route.name}: {len(route.segments)} segments, {route.length / 1000:.0f} km; {args.seeds} seeds x "
               f"{args.duration:g} s per segment, {spec.dtype}" + ("; control variate" if args.control_variate else ""),
               f"vehicle {args.vehicle} ({args.damper} dampers); added mass per corner {args.added_sprung_kg:g} kg sprung, "
               f"{args.added_unsprung_kg:g} kg unsprung; folder {out}"]
    return {"out": out, "route": route, "car": car, "spec": spec, "summary": summary}


def run(args, plan: dict) -> int:
    out, route, car, spec = (plan[k] for k in ("out", "route", "car", "spec"))
    from .._io import atomic_write_text, csv_text, write_json
    from ..analysis import AddedMass, trip
    from ..plots import plot_trip

    res, elapsed = timed(lambda: trip(
        car, route, seeds=args.seeds, seed=args.seed, spec=spec, control_variate=bool(args.control_variate),
        rolling_resistance=args.rolling_resistance, added_mass=AddedMass(args.added_sprung_kg, args.added_unsprung_kg)))
    out.mkdir(exist_ok=True)
    doc = dict(res.to_json(), cli={"route": args.route, "vehicle": args.vehicle, "damper": args.damper}, seconds=elapsed)
    cols = list(res.segments[0])
    written = [write_output("--out", out / "trip.json", lambda q: write_json(q, doc)),
               write_output("--out", out / "trip.csv",
                            lambda q: atomic_write_text(q, csv_text(cols, [[s[c] for c in cols] for s in res.segments]))),
               save_plot("--out", out / "trip.png", lambda f: plot_trip(res, f))]
    print(res.table())
    print(f"({res.inputs['estimator']}; {res.inputs['seeds_used']} of {res.inputs['seeds']} seeds x {args.duration:g} s "
          f"per segment, {elapsed:.1f} s)")
    print("wrote " + ", ".join(p.name for p in written) + f" in {out}")
    return 0
