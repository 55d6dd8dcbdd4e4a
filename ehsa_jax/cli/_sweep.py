"""``ehsa-jax sweep``: any grid speed x roughness x seeds: power per damper (Figs. 20-22).

Writes CSV + JSON + figures into ``--out DIR``, one chunk of seeds at a time; a re-run with the
same arguments resumes, different arguments in DIR are refused.
"""

from __future__ import annotations

from .._constants import ISO_CLASSES
from ._cutoff import add_speeds
from ._options import add_control_variate, add_study_options, check_out, check_study, gd_range, letters, load_vehicle
from ._options import number_list, run_study, study_spec


def add_parser(sub) -> None:
    p = sub.add_parser(
        "sweep", help="simulate a grid speed x roughness x seeds (the report's Figs. 20-22)",
        description="Simulate every speed and roughness of the grid over the same road seeds; write the mean "
        "power per front and rear damper with standard errors, RMS power, the break probability and margins "
        "(sweep.csv, sweep.json) and figures: power against roughness (Figs. 20, 21) with two or more "
        "roughness values, power against speed with the proportional fit (Fig. 22) with two or more speeds. "
        "Give the roughness as --roughness, --iso-classes or --gd-range (m^3, ISO 8608 convention); power in W. "
        "Example: ehsa-jax sweep --out out/fig22 --roughness 8e-6,16e-6,48e-6 --seeds 64",
    )
    add_speeds(p)
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--roughness", metavar="GD1,GD2,...", type=number_list("numbers > 0 (m^3)"),
                   help="comma-separated roughness values Gd(n0), m^3 (one of --roughness, --iso-classes, --gd-range is required)")
    g.add_argument("--iso-classes", metavar="A,B,...", type=letters, help="comma-separated ISO 8608 class letters; their geometric-mean Gd(n0), m^3 (give --roughness, --iso-classes or --gd-range)")
    g.add_argument("--gd-range", metavar="LO:HI:N", type=gd_range, help="N geometrically spaced Gd(n0) from LO to HI, m^3 (2 <= N <= 1000; give --roughness, --iso-classes or --gd-range)")
    add_study_options(p, seeds_default=64)
    add_control_variate(p, "estimate the mean power per damper with one linear companion car on the same seeds (c_eq from a "
                        "pilot of 8 seeds at the middle speed and roughness) and its exact power at each grid point as "
                        "control variate: the table and sweep.csv then give that estimate and its sem, the plain one "
                        "beside it")
    p.set_defaults(func=run)


def prepare(args) -> dict:
    """Check the request before any work: ``out``, ``gds``, ``car``, ``spec``, ``summary``."""
    out = check_out(args.out)
    check_study(args)
    spec = study_spec(args)
    if args.iso_classes is not None:
        gds = [ISO_CLASSES[c][1] for c in args.iso_classes]
    else:
        gds = args.gd_range if args.gd_range is not None else args.roughness
    car = load_vehicle(args.vehicle, damper=args.damper)
    summary = [(f"sweep: {len(args.speeds_kmh)} speeds x {len(gds)} roughness values x {args.seeds} seeds from {args.seed}, "
                f"each {spec.n_steps} + {spec.warm_steps} steps of dt {spec.dt:g} s, {spec.dtype}"),
               f"vehicle {args.vehicle} ({args.damper} dampers); folder {out}"]
    return {"out": out, "gds": gds, "car": car, "spec": spec, "summary": summary}


def run(args, plan: dict) -> int:
    out, gds, car = plan["out"], plan["gds"], plan["car"]
    import numpy as np

    from .._format import format_pm
    from ..studies import sweep_study, write_sweep_outputs

    res, elapsed = run_study(sweep_study, args, out, car, np.asarray(args.speeds_kmh) / 3.6, np.asarray(gds),
                             control_variate=bool(args.control_variate))
    if res is None:
        return 0
    written = write_sweep_outputs(res, out, figures=not args.no_figures)
    print(f"{'km/h':>6} {'Gd (m^3)':>10} {'class':>5} {'front W':>16} {'rear W':>16} {'P(broken)':>10}")
    for r in res.rows():
        print(f"{r['speed_kmh']:>6g} {r['gd_m3']:>10.4g} {r['iso_class']:>5} "
              f"{format_pm(r['power_front_W'], r['power_front_sem_W']):>16} {format_pm(r['power_rear_W'], r['power_rear_sem_W']):>16} "
              f"{r['p_broken']:>10.3f}")
    if res.companion_exact_power is not None:
        print("(mean power: control-variate estimate with a linear companion on the same seeds; plain estimates in "
              "sweep.csv, columns *_plain_*)")
    if len(args.speeds_kmh) >= 2:
        fits = res.speed_fits()
        for j, g in enumerate(res.gd_m3):
            print(f"fit P = k u at Gd {g:.4g} m^3: front k = {fits['front'][0][j]:.4g} W/(m/s) (R^2 {fits['front'][1][j]:.4f}), "
                  f"rear k = {fits['rear'][0][j]:.4g} W/(m/s) (R^2 {fits['rear'][1][j]:.4f})")
    print(f"\n{elapsed:.1f} s; wrote " + ", ".join(p.name for p in written) + f" in {out}")
    return 0
