"""``ehsa-jax sensitivity``: elasticities d ln(metric) / d ln(parameter) by AD; with --sweeps also
the report's one-at-a-time sweeps of Figs. 23-27 against its quoted ratios (section 7.2)."""

from __future__ import annotations

from .._constants import DEFAULT_GRADIENT_METRICS, GRADIENT_MODES, REPORT_SWEEP_FIGURES
from .._metrics import METRIC_NAMES
from ._options import GRADIENT_OPTION_NAMES, CliError, add_control_variate, add_float64, add_roughness, add_run_options
from ._options import check_distinct, check_out, check_run, cli_inputs, dtype, load_vehicle, roughness, run_keywords
from ._options import run_spec, save_plot, seeds_count2, timed, with_option


def add_parser(sub) -> None:
    p = sub.add_parser(
        "sensitivity", help="elasticities d ln(metric) / d ln(parameter) by automatic differentiation (section 7.2)",
        description="Differentiate the seed-averaged metrics (mean damper power, RMS xi, a_wz; per axle and at the "
        "CoG) with respect to every vehicle parameter, the speed and the roughness, by AD through the Monte-Carlo "
        "simulator, on common road seeds: elasticities d ln(metric) / d ln(parameter) (dimensionless) with standard "
        "errors over seeds. Writes sensitivity.json, sensitivity.csv and sensitivity.png into --out. With --sweeps, "
        "also the report's one-at-a-time sweeps (Figs. 23-27; Fig. 27 with the linear dampers) with the AD tangents: "
        "fig23.png ... fig27.png, their JSON, and sweeps.md comparing the report's quoted ratios with ours. "
        "Example: ehsa-jax sensitivity --speed-kmh 60 --iso-class B --seeds 32 --out out/sens --sweeps",
    )
    add_roughness(p, gd_alias=True)
    add_run_options(p, seeds_default=32, duration_default=50.0)
    p.add_argument("--mode", choices=GRADIENT_MODES, default="auto",
                   help="AD mode: reverse (one backward pass per output), forward (one tangent per parameter) or auto "
                   "(chosen from the measured costs) (default auto)")
    p.add_argument("--parameters", metavar="NAME", nargs="+", default=None,
                   help="parameters to differentiate by, names of the vehicle's leaves (e.g. tyre_rate_front body_mass "
                   "damper_front.force_values) or speed, gd (default: all)")
    p.add_argument("--metrics", metavar="NAME", nargs="+", choices=METRIC_NAMES, default=list(DEFAULT_GRADIENT_METRICS),
                   help=f"metrics to differentiate, of {', '.join(METRIC_NAMES)} (default {' '.join(DEFAULT_GRADIENT_METRICS)})")
    add_float64(p)
    add_control_variate(p, "also estimate every elasticity with the exact linear car as control variate (a pilot of 8 seeds "
                        "gives c_eq per axle; the companion is differentiated on the same seeds and corrected by its "
                        "exact spectral gradient): the table then shows those estimates and the variance reduction, the "
                        "JSON and CSV both; needs --seeds >= 3")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder, required (created if missing; files in it are replaced)")
    p.add_argument("--sweeps", metavar="FIG", nargs="*", choices=REPORT_SWEEP_FIGURES, default=None,
                   help="also run the report's one-at-a-time sweeps (no value: all of fig23 ... fig27; or name some) "
                   "(default: none)")
    p.add_argument("--sweep-seeds", metavar="N", type=seeds_count2, default=None,
                   help="common road seeds of the sweeps, >= 2 (default: --seeds)")
    p.set_defaults(func=run)


def print_quotes(rows, seeds: int, step: float) -> None:
    from .._format import format_pm

    print(f"\nreport's quoted ratios (section 7.2) against ours, {seeds} seeds, dt {step:g} s:")
    print(f"{'figure':<7} {'parameter':<26} {'factor':>6} {'metric [point]':<22} {'report':>7} {'ours':>16} {'AD tangent':>16}")
    for r in rows:
        print(f"{r['figure']:<7} {r['parameter']:<26} {r['factor']:>6g} {r['metric'] + ' [' + r['point'] + ']':<22} "
              f"{r['report']:>7g} {format_pm(r['ours'], r['ours_sem']):>16} {format_pm(r['tangent'], r['tangent_sem']):>16}")


def prepare(args) -> dict:
    """Check the request before any work: ``out``, ``gd``, ``letter``, ``car``, ``cars`` (the sweeps'
    vehicles by damper), ``spec``, ``summary``."""
    out = check_out(args.out)
    check_run(args)
    gd, letter = roughness(args)
    check_distinct("--metrics", args.metrics, "metric")
    check_distinct("--sweeps", args.sweeps, "figure")
    if args.control_variate and args.seeds < 3:
        raise CliError(f"--control-variate needs --seeds >= 3 (a regression on the seeds); got {args.seeds}")
    if args.sweep_seeds is not None and args.sweeps is None:
        raise CliError(f"--sweep-seeds {args.sweep_seeds}: only with --sweeps (it sets the sweeps' seeds)")
    spec = run_spec(args, wk=args.wk, dtype=dtype(args))
    from .._quotes import REPORT_SWEEPS
    from ..analysis import parameter_names

    car = load_vehicle(args.vehicle, damper=args.damper)
    if args.parameters is not None:
        names = parameter_names(car)
        bad = [p for p in args.parameters if p not in names]
        if bad:
            raise CliError(f"--parameters: {bad[0]!r} is not a parameter of this vehicle; choose from {', '.join(names)}")
        check_distinct("--parameters", args.parameters, "parameter")
    cars = {}
    if args.sweeps is not None:  # load the sweeps' vehicles first: a missing damper fails now
        for name in args.sweeps or REPORT_SWEEP_FIGURES:
            d = REPORT_SWEEPS[name]["damper"]
            cars.setdefault(d, car if d == args.damper else load_vehicle(args.vehicle, damper=d))
    summary = [f"sensitivity of {', '.join(args.metrics)} to {len(args.parameters) if args.parameters else 'all'} parameters, "
               f"{args.seeds} seeds from {args.seed}, {spec.n_steps} + {spec.warm_steps} steps of dt {spec.dt:g} s, {spec.dtype}"
               + (f"; sweeps {', '.join(args.sweeps or REPORT_SWEEP_FIGURES)}" if args.sweeps is not None else "")
               + ("; control variate: a pilot of 8 seeds, the linear companion on the same seeds" if args.control_variate
                  else ""),
               f"vehicle {args.vehicle} ({args.damper} dampers) at {args.speed_kmh:g} km/h, Gd(n0) {gd:.4g} m^3; folder {out}"]
    return {"out": out, "gd": gd, "letter": letter, "car": car, "cars": cars, "spec": spec, "summary": summary}


def run(args, plan: dict) -> int:
    out, gd, letter, car, cars = (plan[k] for k in ("out", "gd", "letter", "car", "cars"))
    from .._io import write_json
    from ..analysis import sensitivity
    from ..plots import plot_sensitivity

    speed = args.speed_kmh / 3.6
    kw = run_keywords(args)
    res, elapsed = timed(lambda: sensitivity(
        car, speed, gd, parameters=args.parameters, metrics=args.metrics, mode=args.mode, seeds=args.seeds,
        seed=args.seed, duration=args.duration, control_variate=bool(args.control_variate), **kw), GRADIENT_OPTION_NAMES)
    out.mkdir(exist_ok=True)
    rows = res.rows()
    cols = list(rows[0]) if rows else []
    written = [write_json(out / "sensitivity.json", dict(res.to_json(), cli=cli_inputs(args, gd, letter))),
               write_full_csv(out / "sensitivity.csv", cols, [[r[c] for c in cols] for r in rows]),
               save_plot("--out", out / "sensitivity.png", lambda f: plot_sensitivity(res, f))]
    inp = res.inputs
    print(f"sensitivity at {args.speed_kmh:g} km/h, Gd(n0) = {gd:.4g} m^3 (class {inp['iso_class']}), vehicle {args.vehicle} "
          f"({args.damper} dampers); {res.failed.size - int(res.failed.sum())} of {res.failed.size} seeds x "
          f"{args.duration:g} s, {res.mode} mode, {elapsed:.1f} s")
    print(res.table())
    if args.sweeps is not None:
        from ..report import quote_rows, report_sweeps, write_sweeps

        seeds = args.sweep_seeds or args.seeds
        try:
            results, step = report_sweeps(cars, speed, gd, figures=args.sweeps or None, seeds=seeds, seed=args.seed,
                                          duration=args.duration, reuse={args.damper: res},
                                          log=lambda m: print(m, flush=True), **kw)
        except ValueError as e:
            raise with_option(e, GRADIENT_OPTION_NAMES) from None
        quotes = quote_rows(results)
        written += write_sweeps(results, quotes, out, speed=speed, gd=gd, dt=step)
        print_quotes(quotes, seeds, step)
    print("wrote " + ", ".join(p.name for p in written) + f" in {out}")
    return 0


def write_full_csv(path, header, rows):
    """CSV with every float at full precision (repr), empty cells for NaN/inf/None."""
    import math

    from .._io import atomic_write_text, csv_text

    def cell(v):
        if isinstance(v, float) and math.isfinite(v):
            return repr(v)
        return v

    atomic_write_text(path, csv_text(header, [[cell(v) for v in r] for r in rows]))
    return path
