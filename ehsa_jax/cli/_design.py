"""``ehsa-jax design``: the EHSA generator load (and transmission ratio, battery voltage) that
maximises the electrical power within comfort and road-holding limits."""

from __future__ import annotations

import math

from .._constants import COMFORT_LIMIT_M_S2, DESIGN_VARIABLES, MAX_SCAN_POINTS, SUMMARY_POINTS, XI_RMS_MAX
from ._options import GRADIENT_OPTION_NAMES, CliError, add_control_variate, add_roughness, add_run_options
from ._options import check_distinct, check_out, check_run, cli_inputs, dtype, lo_hi, load_vehicle, positive, roughness
from ._options import run_keywords, run_spec, save_plot, scan_count, timed, with_option, write_output


def add_parser(sub) -> None:
    p = sub.add_parser(
        "design", help="EHSA load resistance (and transmission ratio, battery voltage) for the most electrical power within limits",
        description="Maximise the electrical power delivered by the four generator dampers (the vehicle's 'ehsa' "
        "dampers) over the external load resistance (ohm) and optionally the transmission ratio (rad/m) and the "
        "voltage of the battery behind each generator's diode bridge (V; a vehicle file with a "
        "[<axle>.damper.ehsa.load.battery] table), subject to "
        "a_wz <= --awz-limit and RMS xi <= --xi-rms-max at both axles, on common road seeds (a log-barrier BFGS "
        "with AD gradients, started from the best feasible point of a resistance scan). Writes design.json and "
        "design.png (power, a_wz and xi against the resistance) into --out. "
        "Example: ehsa-jax design --speed-kmh 60 --iso-class B --awz-limit 1.6 --out out/design; over a route: "
        "ehsa-jax design --route darwin-adelaide --seeds 4 --control-variate --out out/design-trip; a battery: "
        "ehsa-jax design --vehicle bridge.toml --route darwin-adelaide --variables battery_voltage transmission_ratio "
        "--voltage-range 2:40 --seeds 4 --out out/design-battery",
    )
    add_roughness(p, gd_alias=True, required=False)
    add_run_options(p, seeds_default=16, duration_default=30.0, damper=False, speed_required=False)
    p.add_argument("--route", metavar="ROUTE", default=None,
                   help="instead of --speed-kmh and --gd/--iso-class: a route (a TOML file of segments, or darwin-adelaide; "
                   "see ehsa-jax trip): maximise the electrical energy over it with the constraints on every segment "
                   "(default: one operating point)")
    p.add_argument("--awz-limit", metavar="A", type=positive("m/s^2"), default=COMFORT_LIMIT_M_S2,
                   help=f"comfort limit on a_wz, m/s^2 (default {COMFORT_LIMIT_M_S2:g})")
    p.add_argument("--awz-points", metavar="POINT", nargs="+", choices=SUMMARY_POINTS[::-1], default=["CoG"],
                   help="where the a_wz limit applies: CoG, front, rear (default CoG)")
    p.add_argument("--xi-rms-max", metavar="X", type=positive("dimensionless"), default=XI_RMS_MAX,
                   help="limit on RMS xi at both axles, dimensionless (default 0.333: lift-off xi = 1 at 3 sigma)")
    p.add_argument("--variables", metavar="NAME", nargs="+", choices=DESIGN_VARIABLES, default=["external_resistance"],
                   help="design variables: external_resistance (ohm; behind a bridge the wiring, behind a converter the "
                   "emulated resistance), transmission_ratio (rad/m), battery_voltage (V; needs a battery load on every "
                   "generator), supercap_voltage (V: a supercapacitor's initial voltage; needs a supercap load) "
                   "(default external_resistance)")
    p.add_argument("--per-axle", action="store_true",
                   help="design the front and rear dampers separately (default off: one value for all four dampers)")
    p.add_argument("--resistance-range", metavar="LO:HI", type=lo_hi("ohm"), default=(0.05, 20.0),
                   help="bounds of the external resistance and the scan, ohm (default 0.05:20)")
    p.add_argument("--ratio-range", metavar="LO:HI", type=lo_hi("rad/m"), default=None,
                   help="bounds of the transmission ratio, rad/m of damper travel (default 157.1:1571, ball-screw leads 40-4 mm)")
    p.add_argument("--voltage-range", metavar="LO:HI", type=lo_hi("V"), default=None,
                   help=f"bounds of the battery voltage, V (default {VOLTAGE_RANGE[0]:g}:{VOLTAGE_RANGE[1]:g})")
    p.add_argument("--n-scan", metavar="N", type=scan_count, default=12,
                   help=f"resistances in the scan, 2 to {MAX_SCAN_POINTS} (default 12)")
    p.add_argument("--float32", action="store_true", help="integrate in single precision (default off: float64, smoother for the optimiser)")
    add_control_variate(p, "optimise the control-variate estimates of the seed means, with the exact linear car as companion "
                        "on the same seeds (a pilot of 8 seeds at the best feasible scan point gives c_eq): far smaller "
                        "error bars at equal seeds, twice the simulation per step; needs --seeds >= 3")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder, required (created if missing; files in it are replaced)")
    p.set_defaults(func=run)


RATIO_RANGE = (2 * math.pi / 0.04, 2 * math.pi / 0.004)
"""Default bounds of the transmission ratio, rad/m (ball-screw leads 40 mm to 4 mm)."""
VOLTAGE_RANGE = (1.0, 60.0)
"""Default bounds of the battery voltage, V (``analysis.VOLTAGE_RANGE``, here without importing JAX)."""
OPTION_NAMES = dict(GRADIENT_OPTION_NAMES, voltage_range="--voltage-range")
"""Library input errors to the options they concern."""
UNITS = {"_ohm": "ohm", "_rad_m": "rad/m", "_V": "V"}
"""The unit suffixes of ``DesignResult.optimum``'s keys."""


def prepare(args) -> dict:
    """Check the request before any work: ``out``, ``gd``, ``letter``, ``car``, ``spec``, ``summary``."""
    out = check_out(args.out)
    check_run(args)
    route = None
    if args.route is not None:
        if args.speed_kmh is not None or args.roughness is not None or args.iso_class is not None:
            raise CliError("--route: give either --route or --speed-kmh with --gd/--iso-class, not both")
        from ..road import read_route

        try:
            route = read_route(args.route)
        except ValueError as e:
            raise CliError(f"--route: {e}") from None
        gd, letter = None, None
    elif args.speed_kmh is None or (args.roughness is None and args.iso_class is None):
        raise CliError("--speed-kmh and one of --gd / --iso-class are required (or --route)")
    else:
        gd, letter = roughness(args)
    check_distinct("--variables", args.variables, "variable")
    check_distinct("--awz-points", args.awz_points, "point")
    if args.ratio_range is not None and "transmission_ratio" not in args.variables:
        raise CliError("--ratio-range: only with --variables transmission_ratio (it bounds the transmission ratio)")
    if args.ratio_range is None:
        args.ratio_range = RATIO_RANGE
    if args.voltage_range is not None and not {"battery_voltage", "supercap_voltage"} & set(args.variables):
        raise CliError("--voltage-range: only with --variables battery_voltage or supercap_voltage (it bounds the "
                       "storage voltage)")
    if args.voltage_range is None:
        args.voltage_range = VOLTAGE_RANGE
    if args.control_variate and args.seeds < 3:
        raise CliError(f"--control-variate needs --seeds >= 3 (a regression on the seeds); got {args.seeds}")
    spec = run_spec(args, wk=args.wk, dtype=dtype(args))
    car = load_vehicle(args.vehicle, damper="ehsa")
    from ..analysis import check_design_vehicle

    try:
        check_design_vehicle(car, tuple(args.variables))
    except ValueError as e:
        raise with_option(e, OPTION_NAMES) from None
    where = (f"route {route.name} ({len(route.segments)} segments, {route.length / 1000:.0f} km)" if route is not None
             else f"{args.speed_kmh:g} km/h, Gd(n0) {gd:.4g} m^3")
    summary = [(f"design {', '.join(args.variables)}{' per axle' if args.per_axle else ''}: a scan of {args.n_scan} resistances "
                f"in {args.resistance_range[0]:g}-{args.resistance_range[1]:g} ohm, then BFGS; {args.seeds} seeds from "
                f"{args.seed}, {spec.n_steps} + {spec.warm_steps} steps of dt {spec.dt:g} s, {spec.dtype}"),
               f"vehicle {args.vehicle} (generator dampers) at {where}; folder {out}"]
    return {"out": out, "gd": gd, "letter": letter, "car": car, "spec": spec, "summary": summary, "route": route}


def run(args, plan: dict) -> int:
    out, gd, letter, car, route = (plan[k] for k in ("out", "gd", "letter", "car", "route"))
    from .._format import format_pm
    from .._io import write_json
    from ..analysis import optimise_ehsa
    from ..plots import plot_design

    point = dict(route=route) if route is not None else dict(speed=args.speed_kmh / 3.6, gd=gd)
    res, elapsed = timed(lambda: optimise_ehsa(
        car, **point, variables=tuple(args.variables), per_axle=args.per_axle,
        resistance_range=tuple(args.resistance_range), ratio_range=tuple(args.ratio_range),
        voltage_range=tuple(args.voltage_range), awz_limit=args.awz_limit, awz_points=tuple(args.awz_points),
        xi_rms_max=args.xi_rms_max, seeds=args.seeds, seed=args.seed, duration=args.duration, n_scan=args.n_scan,
        control_variate=bool(args.control_variate), **run_keywords(args)), OPTION_NAMES)
    out.mkdir(exist_ok=True)
    cli = cli_inputs(args, gd, letter) if route is None else dict(vehicle=args.vehicle, damper="ehsa", route=args.route)
    doc = dict(res.to_json(), cli=cli, seconds=elapsed)
    written = [write_output("--out", out / "design.json", lambda q: write_json(q, doc)),
               save_plot("--out", out / "design.png", lambda f: plot_design(res, f))]
    where = (f"over route {route.name} ({route.length / 1000:.0f} km, {route.duration / 3600:.1f} h)" if route is not None
             else f"at {args.speed_kmh:g} km/h, Gd(n0) = {gd:.4g} m^3 (class {res.inputs['iso_class']})")
    print(f"EHSA design {where}, vehicle {args.vehicle} (generator dampers), {args.seeds} seeds x {args.duration:g} s, "
          f"{elapsed:.1f} s")
    for k, v in res.optimum.items():
        name, unit = next((k[: -len(s)], u) for s, u in UNITS.items() if k.endswith(s))
        print(f"optimum     {name} = {v:.6g} {unit}")
    pe, pm = res.power_electrical_W, res.power_mechanical_W
    cv = res.inputs.get("control_variate")
    print(f"power       electrical {format_pm(pe['mean'], pe['sem'])} W, mechanical {format_pm(pm['mean'], pm['sem'])} W "
          f"(total of 4 dampers{', time-weighted over the route' if route is not None else ''}"
          f"{'; control-variate estimates and sems, linear companion on the same seeds' if cv else ''})")
    if route is not None:
        print(f"energy      electrical {format_pm(pe['energy_Wh'], pe['energy_sem_Wh'])} Wh over the route")
    for k, c in res.constraints.items():
        unit = "m/s^2" if k.startswith("awz") else "-"
        ok = "ok" if c["value"] <= c["limit"] else "BROKEN"
        print(f"constraint  {k} = {c['value']:.4g} ± {c['sem']:.2g} {unit}, limit {c['limit']:.4g} ({ok}, "
              f"{100 * c['value'] / c['limit']:.0f} % of it)")
    st = res.start
    design = ", ".join(f"{k} {v:.4g}" for k, v in st["design"].items())
    print(f"start       {design} (external resistance {st['external_resistance_ohm']:.4g} ohm): "
          f"{st['power_electrical_W']:.4g} W; {'feasible' if res.feasible else 'NOT feasible'} at the optimum")
    print("wrote " + ", ".join(p.name for p in written) + f" in {out}")
    return 0
