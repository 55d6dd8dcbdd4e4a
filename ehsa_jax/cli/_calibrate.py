"""``ehsa-jax calibrate``: the roughness Gd(n0) at which a simulated metric matches a measured
value (Newton on ln Gd with the AD slope; the report's section 8.3)."""

from __future__ import annotations

from .._constants import SUMMARY_POINTS
from .._metrics import METRIC_NAMES, UNITS
from ._options import GRADIENT_OPTION_NAMES, CliError, add_control_variate, add_float64, add_run_options, check_output
from ._options import check_run, dtype, iterations, load_vehicle, number, positive, run_keywords, run_spec, timed
from ._options import write_output


def add_parser(sub) -> None:
    p = sub.add_parser(
        "calibrate", help="roughness Gd(n0) at which a simulated metric equals a measured value (section 8.3)",
        description="Find the ISO 8608 roughness Gd(n0) (m^3) at which the seed mean of a simulated metric at a point "
        "equals --value, by Newton's method on ln Gd with the exact AD slope, on common road seeds. Prints Gd with "
        "its standard error, the ISO class, the simulated value, the iterations and the metrics predicted there. "
        "The report's section 8.3: RMS front damper velocity 0.0301 m/s at 55.44 km/h. "
        "Example: ehsa-jax calibrate --speed-kmh 55.44 --target damper_velocity_rms_m_s --corner front --value 0.0301",
    )
    add_run_options(p, seeds_default=32, duration_default=50.0)
    p.add_argument("--target", choices=METRIC_NAMES, default="damper_velocity_rms_m_s",
                   help="the metric to match, in its SI unit (default damper_velocity_rms_m_s, m/s)")
    p.add_argument("--corner", choices=SUMMARY_POINTS, default="front",
                   help="where: front / rear axle (mean of its two corners) or CoG (a_wz only) (default front)")
    p.add_argument("--value", metavar="X", type=positive("the target metric's SI unit"), required=True,
                   help="the measured value of --target, in its SI unit (e.g. m/s; required)")
    p.add_argument("--gd0", metavar="GD", type=positive("m^3"), default=16e-6, help="first roughness of the search, m^3 (default 16e-6)")
    p.add_argument("--tol", metavar="R", type=number("a number in [1e-06, 0.1] (relative)", lo=1e-6, hi=0.1), default=1e-4,
                   help="stop when |simulated / value - 1| < R, dimensionless (default 1e-4)")
    p.add_argument("--max-iter", metavar="N", type=iterations(1), default=12, help="Newton iterations at most (default 12)")
    add_float64(p)
    add_control_variate(p, "estimate every iterate's seed mean and slope with the exact linear car as control variate (a pilot "
                        "of 8 seeds at --gd0 gives c_eq per axle; the companion runs on the same seeds): a smaller Gd "
                        "standard error at equal seeds; an RMS target at an axle is then the RMS over seeds and both "
                        "corners; needs --seeds >= 3")
    p.add_argument("--json", metavar="PATH", help="also write the result as JSON, written atomically (default: none)")
    p.set_defaults(func=run)


def prepare(args) -> dict:
    """Check the request before any work: ``json_path``, ``car``, ``spec``, ``summary``."""
    json_path = check_output("--json", args.json)
    check_run(args)
    valid = SUMMARY_POINTS if args.target == "awz_m_s2" else SUMMARY_POINTS[:2]
    if args.corner not in valid:
        raise CliError(f"--corner {args.corner}: {args.target} is reported at {', '.join(valid)}")
    if args.control_variate and args.seeds < 3:
        raise CliError(f"--control-variate needs --seeds >= 3 (a regression on the seeds); got {args.seeds}")
    spec = run_spec(args, wk=args.wk, dtype=dtype(args))
    car = load_vehicle(args.vehicle, damper=args.damper)
    summary = [(f"calibrate {args.target}[{args.corner}] = {args.value:g}: at most {args.max_iter} Newton steps from Gd "
                f"{args.gd0:g} m^3, {args.seeds} seeds from {args.seed}, {spec.n_steps} + {spec.warm_steps} steps of dt "
                f"{spec.dt:g} s, {spec.dtype}"),
               f"vehicle {args.vehicle} ({args.damper} dampers) at {args.speed_kmh:g} km/h"
               + (f"; JSON to {json_path}" if json_path else "")]
    return {"json_path": json_path, "car": car, "spec": spec, "summary": summary}


def run(args, plan: dict) -> int:
    json_path, car = plan["json_path"], plan["car"]
    from .._format import format_pm
    from .._io import write_json
    from ..analysis import calibrate

    res, elapsed = timed(lambda: calibrate(
        car, args.speed_kmh / 3.6, args.value, metric=args.target, point=args.corner, gd0=args.gd0, seeds=args.seeds,
        seed=args.seed, duration=args.duration, tol=args.tol, max_iter=args.max_iter,
        control_variate=bool(args.control_variate), **run_keywords(args)), GRADIENT_OPTION_NAMES)
    doc = dict(res.to_json(), cli={"vehicle": args.vehicle, "damper": args.damper, "speed_kmh": float(args.speed_kmh)},
               seconds=elapsed)
    unit = UNITS.get(args.target, "")
    pr = res.predicted
    print(f"calibrate {args.target}[{args.corner}] = {args.value:g} {unit} at {args.speed_kmh:g} km/h, vehicle {args.vehicle} "
          f"({args.damper} dampers), {res.inputs['seeds']} seeds x {args.duration:g} s")
    cv = res.inputs.get("control_variate")
    print(f"Gd(n0)     {res.gd_m3:.6g} m^3 ± {res.gd_sem_m3:.3g} (sem over seeds"
          + (f"; control variate, plain ± {cv['plain_gd_sem_m3']:.3g}" if cv else "") + f"), ISO 8608 class {res.iso_class}")
    print(f"simulated  {res.simulated:.6g} ± {res.simulated_sem:.3g} {unit} (target {res.target:g}); "
          f"d ln/d ln Gd = {res.elasticity:.4f}")
    print(f"iterations {res.iterations} (Newton on ln Gd; Gd: " + ", ".join(f"{g:.4g}" for g, _ in res.history) + ")")
    for axle in ("front", "rear"):
        p = pr.get(f"power_mean_W[{axle}]")
        if p:
            print(f"power      {axle} axle: mean power per damper {format_pm(p['mean'], p['sem'])} W")
    for key in ("xi_rms[front]", "xi_rms[rear]", "awz_m_s2[CoG]"):
        if key in pr:
            print(f"predicted  {key} = {format_pm(pr[key]['mean'], pr[key]['sem'])} {UNITS[key.split('[')[0]]}")
    if json_path is not None:
        write_output("--json", json_path, lambda path: write_json(path, doc))
    print(f"\n({elapsed:.1f} s{'; JSON written to ' + str(json_path) if json_path else ''})")
    return 0
