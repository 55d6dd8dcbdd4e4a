"""``ehsa-jax cutoff``: cut-off roughness per speed and road seed (Table 10), break probability.

Writes CSV + JSON + figures into ``--out DIR``, one chunk of seeds at a time; a re-run with the
same arguments resumes, different arguments in DIR are refused.
"""

from __future__ import annotations

import math

from .._constants import REPORT_SPEEDS_KMH
from ._options import CliError, add_study_options, check_out, check_study, iterations, load_vehicle, number, number_list
from ._options import run_study, study_spec


def add_speeds(p) -> None:
    p.add_argument("--speeds-kmh", metavar="U1,U2,...", type=number_list("numbers > 0 (km/h)"), default=list(REPORT_SPEEDS_KMH),
                   help="comma-separated speeds, km/h (default the report's 10,20,40,60,80,100,120,140)")


def add_parser(sub) -> None:
    p = sub.add_parser(
        "cutoff", help="cut-off roughness per speed over many road seeds (the report's Table 10)",
        description="For each speed and road seed, find the largest ISO 8608 roughness Gd(n0) at which no "
        "constraint is broken during the run (xi >= 1, a_wz above the limit, stroke limits) by a safeguarded "
        "secant/Newton search on log Gd, to --tol. Writes cutoff.csv (per speed, with the report's Table 10), "
        "cutoff_seeds.csv, break_probability.csv, cutoff.json and figures into --out. Roughness in m^3 "
        "(ISO 8608 convention), power in W. Example: ehsa-jax cutoff --out out/cutoff --seeds 64",
    )
    add_speeds(p)
    add_study_options(p, seeds_default=256)
    p.add_argument("--tol", metavar="R", type=number("a number in [1e-06, 1] (relative width of the cut-off bracket in Gd)", lo=1e-6, hi=1.0),
                   default=0.01, help="relative width of the final bracket in Gd, dimensionless (default 0.01 = 1 %%)")
    p.add_argument("--gd-start", metavar="GD[,GD...]", type=number_list("numbers > 0 (m^3)"),
                   help="first roughness of the search, m^3: one value or one per speed (default 64e-6 m^3 x 60 km/h / u)")
    p.add_argument("--max-iter", metavar="N", type=iterations(2), default=30,
                   help="simulations per seed and speed at most (default 30)")
    p.add_argument("--no-calibrate", action="store_true",
                   help="start every chunk's searches from --gd-start (default off: chunks after the first start from its median cut-off and slope)")
    p.set_defaults(func=run)


def _gd(x) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x * 1e6:.1f}"


def format_cutoff(rows, tol: float) -> str:
    """Table 10 by Monte Carlo, with the report's values beside (Gd in 1e-6 m^3)."""
    from .._format import format_pm

    head = ["km/h", "seeds", "Gd cut-off mean±std", "p5/p50/p95", "class", "binding", "front W", "rear W", "sims",
            "| report Gd (x2 ISO)", "class", "front W", "rear W"]
    lines = []
    for r in rows:
        rep = r.get("report") or {}
        frac = r["binding_fraction"].get(r["binding"], math.nan) if r["binding"] else math.nan
        lines.append([
            f"{r['speed_kmh']:g}", f"{r['n_converged']}/{r['n_seeds']}",
            f"{_gd(r['gd_cutoff_mean_m3'])} ± {_gd(r['gd_cutoff_std_m3'])}",
            f"{_gd(r['gd_cutoff_p5_m3'])}/{_gd(r['gd_cutoff_p50_m3'])}/{_gd(r['gd_cutoff_p95_m3'])}",
            r["iso_class"] or "-", f"{r['binding']} {100 * frac:.0f}%" if r["binding"] else "-",
            format_pm(r["power_front_W"], r["power_front_sem_W"]), format_pm(r["power_rear_W"], r["power_rear_sem_W"]),
            f"{r['sims_per_seed_mean']:.2f}",
            f"| {_gd(rep.get('gd_max_m3'))} ({_gd(rep.get('gd_max_iso_m3'))})" if rep else "| -",
            rep.get("iso_class", "-"), f"{rep['power_front_W']:.2f}" if rep else "-", f"{rep['power_rear_W']:.2f}" if rep else "-",
        ])
    widths = [max(len(x[i]) for x in lines + [head]) for i in range(len(head))]

    def fmt(row):
        return "  ".join(c.rjust(w) for c, w in zip(row, widths))

    out = [f"cut-off roughness Gd(n0) in 1e-6 m^3 (ISO 8608 convention), to {100 * tol:g} % in Gd; power per damper at the "
           "cut-off, mean ± sem over seeds; sims = simulations per seed and speed",
           fmt(head), "  ".join("-" * w for w in widths)]
    out += [fmt(r) for r in lines]
    out.append("report: Table 10, one seed, its eq. (13) PSD convention (x2 = ISO 8608 equivalent); its power is "
               "'average (RMS)'")
    return "\n".join(out)


def prepare(args) -> dict:
    """Check the request before any work: ``out``, ``car``, ``spec``, ``summary``."""
    out = check_out(args.out)
    check_study(args)
    if args.gd_start is not None and len(args.gd_start) not in (1, len(args.speeds_kmh)):
        raise CliError(f"--gd-start: give one value or one per speed ({len(args.speeds_kmh)}); got {len(args.gd_start)}")
    spec = study_spec(args)
    car = load_vehicle(args.vehicle, damper=args.damper)
    summary = [(f"cut-off study: {len(args.speeds_kmh)} speeds x {args.seeds} seeds from {args.seed}, at most {args.max_iter} "
                f"simulations each of {spec.n_steps} + {spec.warm_steps} steps of dt {spec.dt:g} s, {spec.dtype}"),
               f"vehicle {args.vehicle} ({args.damper} dampers); folder {out}"]
    return {"out": out, "car": car, "spec": spec, "summary": summary}


def run(args, plan: dict) -> int:
    out, car = plan["out"], plan["car"]
    import numpy as np

    from ..studies import cutoff_study, write_cutoff_outputs

    gd_start = None if args.gd_start is None else np.asarray(args.gd_start if len(args.gd_start) > 1 else args.gd_start[0])
    res, elapsed = run_study(cutoff_study, args, out, car, np.asarray(args.speeds_kmh) / 3.6, tol=args.tol,
                             max_iter=args.max_iter, gd_start=gd_start, calibrate=not args.no_calibrate)
    if res is None:
        return 0
    written = write_cutoff_outputs(res, out, figures=not args.no_figures)
    print(format_cutoff(res.summary(), args.tol))
    print(f"\n{res.sims_per_column():.2f} simulations per seed and speed ({res.sims_per_seed():.1f} per seed, all speeds); "
          f"{elapsed:.1f} s")
    print("wrote " + ", ".join(p.name for p in written) + f" in {out}")
    return 0
