"""The study subcommands of ``ehsa-jax``: ``cutoff`` and ``sweep`` (the report's section 7.1).

    ehsa-jax cutoff  cut-off roughness per speed and road seed (Table 10), break probability
    ehsa-jax sweep   any grid speed x roughness x seeds: power per damper (Figs. 20-22)

Both write CSV + JSON + figures into ``--out DIR``, one chunk of seeds at a time; a re-run
with the same arguments resumes, different arguments in DIR are refused. Speeds in km/h,
everything else SI; bad input gives a one-line message and exit status 2 (``cli.main``).
``add_parsers(subparsers)`` adds the two commands to the ``ehsa-jax`` parser; building the
parsers imports nothing heavy.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

from ._main import (
    DAMPER_CHOICES,
    ISO_LETTERS,
    MAX_SEED,
    WK_CHOICES,
    CliError,
    _count,
    _enable_compilation_cache,
    _iso_letter,
    _load_vehicle,
    _nonneg,
    _number,
    _positive,
    _seed,
    _with_option,
    format_pm,
)

REPORT_SPEEDS_KMH = (10.0, 20.0, 40.0, 60.0, 80.0, 100.0, 120.0, 140.0)  # = studies.REPORT_SPEEDS_KMH


def _number_list(desc: str, *, lo=0.0, lo_open=True):
    """argparse ``type=`` for a comma-separated list of distinct finite numbers > lo."""
    one = _number(desc, lo=lo, lo_open=lo_open)

    def parse(text: str):
        items = [t.strip() for t in str(text).split(",")]
        if not items or any(not t for t in items):
            raise argparse.ArgumentTypeError(f"must be a comma-separated list of {desc}; got {text!r}")
        values = []
        for t in items:
            try:
                values.append(one(t))
            except argparse.ArgumentTypeError:
                raise argparse.ArgumentTypeError(f"must be a comma-separated list of {desc}; got {text!r}") from None
        if len(set(values)) != len(values):
            raise argparse.ArgumentTypeError(f"must list distinct values; got {text!r}")
        return values

    parse.__name__ = "list"
    return parse


def _letters(text: str):
    out = [_iso_letter(t) for t in str(text).split(",") if t.strip()] if str(text).strip() else []
    if not out or len(set(out)) != len(out):
        raise argparse.ArgumentTypeError(f"must be a comma-separated list of distinct ISO 8608 class letters "
                                         f"({', '.join(ISO_LETTERS)}); got {text!r}")
    return out


def _gd_range(text: str):
    """LO:HI:N -> N geometrically spaced values from LO to HI (m^3)."""
    parts = str(text).split(":")
    msg = f"must be LO:HI:N (m^3, 0 < LO < HI, N an integer >= 2 geometrically spaced values); got {text!r}"
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(msg)
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise argparse.ArgumentTypeError(msg) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi and 2 <= n <= 1000):
        raise argparse.ArgumentTypeError(msg)
    return [lo * (hi / lo) ** (k / (n - 1)) for k in range(n)]


_tol = _number("a number in [1e-06, 1] (relative width of the cut-off bracket in Gd)", lo=1e-6, hi=1.0)
_count2 = _number("an integer >= 2", lo=2, integer=True)
_index = _number("an integer >= 0", lo=0, integer=True)


def _add_common(p, *, seeds_default: int):
    p.add_argument("--out", metavar="DIR", required=True,
                   help="output folder, required (created; holds the chunk files, so a re-run resumes)")
    p.add_argument("--seeds", metavar="N", type=_count, default=seeds_default, help=f"number of road seeds (default {seeds_default})")
    p.add_argument("--seed", metavar="K", type=_seed, default=0, help="first road seed; seeds K .. K+N-1 are used (default 0)")
    p.add_argument("--duration", metavar="S", type=_positive("s"), default=100.0, help="measured time per run, s (default 100)")
    p.add_argument("--dt", metavar="S", type=_positive("s"), default=1e-3, help="time step of the road grid and the integrator, s (default 0.001)")
    p.add_argument("--warmup", metavar="S", type=_nonneg("s"), default=2.0, help="simulated but unmeasured start of each run, s (default 2)")
    p.add_argument("--vehicle", metavar="NAME|FILE.toml", default="sunswift-vii", help="vehicle preset (sunswift-vii) or TOML file (default sunswift-vii)")
    p.add_argument("--damper", choices=DAMPER_CHOICES, default="table", help="damper definition (default table: the report's Table 6)")
    p.add_argument("--wk", choices=WK_CHOICES, default="iso2631", help="Wk weighting filter for a_wz (default iso2631)")
    p.add_argument("--awz-limit", metavar="A", type=_positive("m/s^2"), default=1.6, help="comfort limit on a_wz(CoG), m/s^2 (default 1.6)")
    p.add_argument("--contact-loss", action="store_true",
                   help="the tyre cannot pull on the road, so the wheel can lift off (default off: a linear tyre)")
    p.add_argument("--envelope", action="store_true",
                   help="average the road over the tyre contact patch, the vehicle's contact_length in m (default off)")
    p.add_argument("--float64", action="store_true", help="integrate in double precision (default off: float32)")
    p.add_argument("--chunk-seeds", metavar="N", type=_count, default=32, help="seeds per chunk file; the unit of resume (default 32)")
    p.add_argument("--batch-size", metavar="N", type=_count, default=128, help="columns per compiled batch (default 128; results do not depend on it)")
    p.add_argument("--process-index", metavar="I", type=_index, default=0, help="this process's index, 0 .. --process-count - 1, when several hosts share --out (default 0)")
    p.add_argument("--process-count", metavar="N", type=_count, default=1, help="number of processes sharing the study; each runs every N-th chunk (default 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr (default: shown)")
    p.add_argument("--no-figures", action="store_true", help="write CSV and JSON only, no PNG figures (default: figures too)")


def add_parsers(subparsers) -> None:
    """Add the ``cutoff`` and ``sweep`` subcommands to the ``ehsa-jax`` subparsers."""
    p = subparsers.add_parser(
        "cutoff", help="cut-off roughness per speed over many road seeds (the report's Table 10)",
        description="For each speed and road seed, find the largest ISO 8608 roughness Gd(n0) at which no "
        "constraint is broken during the run (xi >= 1, a_wz above the limit, stroke limits) by a safeguarded "
        "secant/Newton search on log Gd, to --tol. Writes cutoff.csv (per speed, with the report's Table 10), "
        "cutoff_seeds.csv, break_probability.csv, cutoff.json and figures into --out. Roughness in m^3 "
        "(ISO 8608 convention), power in W. Example: ehsa-jax cutoff --out out/cutoff --seeds 64",
    )
    p.add_argument("--speeds-kmh", metavar="U1,U2,...", type=_number_list("numbers > 0 (km/h)"),
                   default=list(REPORT_SPEEDS_KMH), help="comma-separated speeds, km/h (default the report's 10,20,40,60,80,100,120,140)")
    _add_common(p, seeds_default=256)
    p.add_argument("--tol", metavar="R", type=_tol, default=0.01, help="relative width of the final bracket in Gd, dimensionless (default 0.01 = 1 %%)")
    p.add_argument("--gd-start", metavar="GD[,GD...]", type=_number_list("numbers > 0 (m^3)"),
                   help="first roughness of the search, m^3: one value or one per speed (default 64e-6 m^3 x 60 km/h / u)")
    p.add_argument("--max-iter", metavar="N", type=_count2, default=30, help="simulations per seed and speed at most (default 30)")
    p.add_argument("--no-calibrate", action="store_true",
                   help="start every chunk's searches from --gd-start (default off: chunks after the first start from its median cut-off and slope)")
    p.set_defaults(func=cmd_cutoff)

    p = subparsers.add_parser(
        "sweep", help="simulate a grid speed x roughness x seeds (the report's Figs. 20-22)",
        description="Simulate every speed and roughness of the grid over the same road seeds; write the mean "
        "power per front and rear damper with standard errors, RMS power, the break probability and margins "
        "(sweep.csv, sweep.json) and figures: power against roughness (Figs. 20, 21) with two or more "
        "roughness values, power against speed with the proportional fit (Fig. 22) with two or more speeds. "
        "Give the roughness as --roughness, --iso-classes or --gd-range (m^3, ISO 8608 convention); power in W. "
        "Example: ehsa-jax sweep --out out/fig22 --roughness 8e-6,16e-6,48e-6 --seeds 64",
    )
    p.add_argument("--speeds-kmh", metavar="U1,U2,...", type=_number_list("numbers > 0 (km/h)"),
                   default=list(REPORT_SPEEDS_KMH), help="comma-separated speeds, km/h (default the report's 10,20,40,60,80,100,120,140)")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--roughness", metavar="GD1,GD2,...", type=_number_list("numbers > 0 (m^3)"), help="comma-separated roughness values Gd(n0), m^3 (one of --roughness, --iso-classes, --gd-range is required)")
    g.add_argument("--iso-classes", metavar="A,B,...", type=_letters, help="comma-separated ISO 8608 class letters; their geometric-mean Gd(n0), m^3")
    g.add_argument("--gd-range", metavar="LO:HI:N", type=_gd_range, help="N geometrically spaced Gd(n0) from LO to HI, m^3 (2 <= N <= 1000)")
    _add_common(p, seeds_default=64)
    p.set_defaults(func=cmd_sweep)


# --------------------------------------------------------------------------------------


def _check_out(path: str) -> Path:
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


def _check_common(args) -> None:
    if args.seed + args.seeds > MAX_SEED:
        raise CliError(f"--seed {args.seed} with --seeds {args.seeds}: seed ids must stay below 2^32 (seed + seeds <= {MAX_SEED})")
    if args.dt > args.duration:
        raise CliError(f"--dt {args.dt:g}: must be <= --duration ({args.duration:g} s)")
    if args.process_index >= args.process_count:
        raise CliError(f"--process-index {args.process_index}: must be < --process-count ({args.process_count})")


def _common_kwargs(args) -> dict:
    return dict(
        seeds=args.seeds, seed=args.seed, duration=args.duration, dt=args.dt, warmup=args.warmup, wk=args.wk,
        awz_limit=args.awz_limit, contact_loss=args.contact_loss, envelope=args.envelope,
        dtype="float64" if args.float64 else "float32", chunk_seeds=args.chunk_seeds, batch_size=args.batch_size,
        progress=not args.no_progress, process_index=args.process_index, process_count=args.process_count,
        label=f"{args.vehicle} ({args.damper} dampers)",
    )


def _fmt_gd(x) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x * 1e6:.1f}"


def format_cutoff(rows, tol: float) -> str:
    """Table 10 by Monte Carlo, with the report's values beside (Gd in 1e-6 m^3)."""
    head = ["km/h", "seeds", "Gd cut-off mean±std", "p5/p50/p95", "class", "binding", "front W", "rear W", "sims",
            "| report Gd (x2 ISO)", "class", "front W", "rear W"]
    lines = []
    for r in rows:
        rep = r.get("report") or {}
        n = r["n_converged"]
        frac = r["binding_fraction"].get(r["binding"], math.nan) if r["binding"] else math.nan
        lines.append([
            f"{r['speed_kmh']:g}", f"{n}/{r['n_seeds']}",
            f"{_fmt_gd(r['gd_cutoff_mean_m3'])} ± {_fmt_gd(r['gd_cutoff_std_m3'])}",
            f"{_fmt_gd(r['gd_cutoff_p5_m3'])}/{_fmt_gd(r['gd_cutoff_p50_m3'])}/{_fmt_gd(r['gd_cutoff_p95_m3'])}",
            r["iso_class"] or "-", f"{r['binding']} {100 * frac:.0f}%" if r["binding"] else "-",
            format_pm(r["power_front_W"], r["power_front_sem_W"]), format_pm(r["power_rear_W"], r["power_rear_sem_W"]),
            f"{r['sims_per_seed_mean']:.2f}",
            f"| {_fmt_gd(rep.get('gd_max_m3'))} ({_fmt_gd(rep.get('gd_max_iso_m3'))})" if rep else "| -",
            rep.get("iso_class", "-"), f"{rep['power_front_W']:.2f}" if rep else "-", f"{rep['power_rear_W']:.2f}" if rep else "-",
        ])
    widths = [max(len(x[i]) for x in lines + [head]) for i in range(len(head))]
    fmt = lambda row: "  ".join(c.rjust(w) for c, w in zip(row, widths))  # noqa: E731
    out = [f"cut-off roughness Gd(n0) in 1e-6 m^3 (ISO 8608 convention), to {100 * tol:g} % in Gd; power per damper at the "
           "cut-off, mean ± sem over seeds; sims = simulations per seed and speed",
           fmt(head), "  ".join("-" * w for w in widths)]
    out += [fmt(r) for r in lines]
    out.append("report: Table 10, one seed, its eq. (13) PSD convention (x2 = ISO 8608 equivalent); its power is "
               "'average (RMS)'")
    return "\n".join(out)


def cmd_cutoff(args) -> int:
    out = _check_out(args.out)
    _check_common(args)
    if args.gd_start is not None and len(args.gd_start) not in (1, len(args.speeds_kmh)):
        raise CliError(f"--gd-start: give one value or one per speed ({len(args.speeds_kmh)}); got {len(args.gd_start)}")
    _enable_compilation_cache()
    import numpy as np

    from ..studies import _studies as studies

    car = _load_vehicle(args.vehicle, damper=args.damper)
    t0 = time.perf_counter()
    try:
        res = studies.cutoff_study(
            car, np.asarray(args.speeds_kmh) / 3.6, tol=args.tol, max_iter=args.max_iter,
            gd_start=None if args.gd_start is None else np.asarray(args.gd_start if len(args.gd_start) > 1 else args.gd_start[0]),
            calibrate=not args.no_calibrate, out=out, **_common_kwargs(args),
        )
    except studies.StudyError as e:
        raise CliError(f"--out: {e}") from None
    except ValueError as e:
        raise _with_option(e) from None
    elapsed = time.perf_counter() - t0
    if not res.complete:
        print(f"this process finished its chunks; {len(res.missing_chunks)} chunk(s) of other processes are not in "
              f"{str(out)!r} yet: re-run with --process-index 0 --process-count 1 (or any index) once they are, to merge")
        return 0
    written = studies.write_cutoff_outputs(res, out, figures=not args.no_figures)
    print(format_cutoff(res.summary(), args.tol))
    print(f"\n{res.sims_per_column():.2f} simulations per seed and speed ({res.sims_per_seed():.1f} per seed, all speeds); "
          f"{elapsed:.1f} s")
    print("wrote " + ", ".join(p.name for p in written) + f" in {out}")
    return 0


def cmd_sweep(args) -> int:
    out = _check_out(args.out)
    _check_common(args)
    _enable_compilation_cache()
    import numpy as np

    from ..studies import _studies as studies
    from ..road import iso_class_gd

    if args.iso_classes is not None:
        gds = [iso_class_gd(c) for c in args.iso_classes]
    elif args.gd_range is not None:
        gds = args.gd_range
    else:
        gds = args.roughness
    car = _load_vehicle(args.vehicle, damper=args.damper)
    t0 = time.perf_counter()
    try:
        res = studies.sweep_study(car, np.asarray(args.speeds_kmh) / 3.6, np.asarray(gds), out=out, **_common_kwargs(args))
    except studies.StudyError as e:
        raise CliError(f"--out: {e}") from None
    except ValueError as e:
        raise _with_option(e) from None
    elapsed = time.perf_counter() - t0
    if not res.complete:
        print(f"this process finished its chunks; {len(res.missing_chunks)} chunk(s) of other processes are not in "
              f"{str(out)!r} yet: re-run with --process-index 0 --process-count 1 once they are, to merge")
        return 0
    written = studies.write_sweep_outputs(res, out, figures=not args.no_figures)
    rows = res.rows()
    print(f"{'km/h':>6} {'Gd (m^3)':>10} {'class':>5} {'front W':>16} {'rear W':>16} {'P(broken)':>10}")
    for r in rows:
        print(f"{r['speed_kmh']:>6g} {r['gd_m3']:>10.4g} {r['iso_class']:>5} "
              f"{format_pm(r['power_front_W'], r['power_front_sem_W']):>16} {format_pm(r['power_rear_W'], r['power_rear_sem_W']):>16} "
              f"{r['p_broken']:>10.3f}")
    if len(args.speeds_kmh) >= 2:
        fits = res.speed_fits()
        for j, g in enumerate(res.gd_m3):
            print(f"fit P = k u at Gd {g:.4g} m^3: front k = {fits['front'][0][j]:.4g} W/(m/s) (R^2 {fits['front'][1][j]:.4f}), "
                  f"rear k = {fits['rear'][0][j]:.4g} W/(m/s) (R^2 {fits['rear'][1][j]:.4f})")
    print(f"\n{elapsed:.1f} s; wrote " + ", ".join(p.name for p in written) + f" in {out}")
    return 0
