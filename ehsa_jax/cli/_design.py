"""The gradient and design subcommands of ``ehsa-jax`` (the report's sections 7.2 and 8.3).

    ehsa-jax sensitivity  elasticities d ln(metric) / d ln(parameter) by AD; with --sweeps also
                          the one-at-a-time sweeps of Figs. 23-27 against the report's quotes
    ehsa-jax calibrate    the roughness Gd(n0) at which a simulated metric matches a measured
                          value (Newton on ln Gd with the AD slope; section 8.3)
    ehsa-jax design       the EHSA generator load (and transmission ratio) that maximises the
                          electrical power within comfort and road-holding limits

Speeds in km/h, everything else SI; bad input gives a one-line message and exit status 2
(``cli.main``). ``add_parsers(subparsers)`` adds the three commands to the ``ehsa-jax``
parser; building the parsers imports nothing heavy. ``report_sweeps``, ``quote_rows`` and
``sweeps_markdown`` are shared with the ``sensitivity`` stage of ``ehsa-jax reproduce``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

from ._main import (
    DAMPER_CHOICES,
    MAX_SEED,
    PRESET_VEHICLES,
    WK_CHOICES,
    CliError,
    _atomic_write,
    _check_output,
    _count,
    _enable_compilation_cache,
    _iso_letter,
    _json_safe,
    _load_vehicle,
    _nonneg,
    _number,
    _positive,
    _roughness,
    _seed,
    _with_option,
    format_pm,
)
from ._studies import _check_out
from .._quotes import REPORT_QUOTES, REPORT_SWEEPS

# Kept here so that building the parser imports nothing heavy; tests check them against
# ehsa_jax.gradients / ehsa_jax.design.
MODES = ("auto", "reverse", "forward")  # = gradients.MODES
METRICS = (  # = gradients.METRICS
    "power_mean_W", "power_rms_W", "power_electrical_W", "tyre_power_W", "damper_velocity_rms_m_s", "stroke_rms_m",
    "stroke_min_m", "stroke_max_m", "xi_rms", "xi_max", "awz_m_s2",
)
DEFAULT_METRICS = ("power_mean_W", "xi_rms", "awz_m_s2")  # = gradients.DEFAULT_METRICS
POINTS = ("front", "rear", "CoG")
SWEEP_FIGURES = ("fig23", "fig24", "fig25", "fig26", "fig27")  # = tuple(REPORT_SWEEPS)
DESIGN_VARIABLES = ("external_resistance", "transmission_ratio")  # = design.VARIABLES
XI_RMS_MAX = 1.0 / 3.0  # = design.XI_RMS_MAX

SWEEP_TITLES = {
    "fig23": "Fig. 23: front tyre stiffness",
    "fig24": "Fig. 24: rear tyre stiffness",
    "fig25": "Fig. 25: chassis (body) mass",
    "fig26": "Fig. 26: front wheel (unsprung) mass",
    "fig27": "Fig. 27: front linear damping coefficient",
}
SWEEP_MARKS = {"fig25": (0.67, "empty car")}
_UNITS = {"power_mean_W": "W", "power_rms_W": "W", "power_electrical_W": "W", "tyre_power_W": "W",
          "damper_velocity_rms_m_s": "m/s", "stroke_rms_m": "m", "stroke_min_m": "m", "stroke_max_m": "m",
          "xi_rms": "-", "xi_max": "-", "awz_m_s2": "m/s^2"}
# the library's messages start with the parameter's name; the options of these commands:
_NAMES = {"parameter": "--parameters", "metric": "--target", "point": "--corner", "mode": "--mode",
          "variables": "--variables", "awz_points": "--awz-points", "target": "--value", "gd0": "--gd0",
          "resistance_range": "--resistance-range", "ratio_range": "--ratio-range", "xi_rms_max": "--xi-rms-max",
          "awz_limit": "--awz-limit", "max_iter": "--max-iter", "n_scan": "--n-scan", "gd": "--gd"}

_seeds2 = _number("an integer >= 2", lo=2, integer=True)


def _range(desc: str):
    """argparse ``type=`` for LO:HI with 0 < LO < HI (finite)."""
    def parse(text: str):
        msg = f"must be LO:HI with 0 < LO < HI ({desc}); got {text!r}"
        parts = str(text).split(":")
        if len(parts) != 2:
            raise argparse.ArgumentTypeError(msg)
        try:
            lo, hi = float(parts[0]), float(parts[1])
        except ValueError:
            raise argparse.ArgumentTypeError(msg) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise argparse.ArgumentTypeError(msg)
        return (lo, hi)

    parse.__name__ = "range"
    return parse


def _option_error(e: ValueError) -> CliError:
    msg = str(e)
    first = msg.replace("=", " ").split()[0] if msg.split() else ""
    if first in _NAMES:
        return CliError(f"{_NAMES[first]}: {msg}")
    return _with_option(e)


# --------------------------------------------------------------------------------------
# parsers


def _add_road(p, *, seeds_default: int, duration_default: float):
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--gd", "--roughness", dest="roughness", metavar="GD", type=_positive("m^3"),
                   help="ISO 8608 roughness Gd(n0) at n0 = 0.1 cycles/m, m^3 (give --gd or --iso-class)")
    g.add_argument("--iso-class", metavar="A..H", type=_iso_letter,
                   help="ISO 8608 class letter; its geometric-mean Gd(n0), m^3 (A = 16e-6, x4 per class; give --gd or --iso-class)")
    _add_run(p, seeds_default=seeds_default, duration_default=duration_default)


def _add_run(p, *, seeds_default: int, duration_default: float, damper: bool = True):
    p.add_argument("--speed-kmh", metavar="U", type=_positive("km/h"), required=True, help="vehicle speed, km/h (required)")
    p.add_argument("--seeds", metavar="N", type=_seeds2, default=seeds_default,
                   help=f"number of common road seeds, >= 2 (default {seeds_default})")
    p.add_argument("--seed", metavar="K", type=_seed, default=0, help="first road seed; seeds K .. K+N-1 are used (default 0)")
    p.add_argument("--duration", metavar="S", type=_positive("s"), default=duration_default,
                   help=f"measured time per road seed, s (default {duration_default:g})")
    p.add_argument("--dt", metavar="S", type=_positive("s"), default=1e-3, help="time step of the road grid and the integrator, s (default 0.001)")
    p.add_argument("--warmup", metavar="S", type=_nonneg("s"), default=2.0, help="simulated but unmeasured start of each run, s (default 2)")
    p.add_argument("--wk", choices=WK_CHOICES, default="iso2631", help="Wk weighting filter for a_wz (default iso2631)")
    p.add_argument("--vehicle", metavar="NAME|FILE.toml", default="sunswift-vii",
                   help=f"vehicle preset ({', '.join(PRESET_VEHICLES)}) or TOML file (default sunswift-vii)")
    if damper:
        p.add_argument("--damper", choices=DAMPER_CHOICES, default="table",
                       help="damper definition of the vehicle (default table: the report's Table 6)")


def add_parsers(subparsers) -> None:
    """Add the ``sensitivity``, ``calibrate`` and ``design`` subcommands to the ``ehsa-jax`` subparsers."""
    p = subparsers.add_parser(
        "sensitivity", help="elasticities d ln(metric) / d ln(parameter) by automatic differentiation (section 7.2)",
        description="Differentiate the seed-averaged metrics (mean damper power, RMS xi, a_wz; per axle and at the "
        "CoG) with respect to every vehicle parameter, the speed and the roughness, by AD through the Monte-Carlo "
        "simulator, on common road seeds: elasticities d ln(metric) / d ln(parameter) (dimensionless) with standard "
        "errors over seeds. Writes sensitivity.json, sensitivity.csv and sensitivity.png into --out. With --sweeps, "
        "also the report's one-at-a-time sweeps (Figs. 23-27; Fig. 27 with the linear dampers) with the AD tangents: "
        "fig23.png ... fig27.png, their JSON, and sweeps.md comparing the report's quoted ratios with ours. "
        "Example: ehsa-jax sensitivity --speed-kmh 60 --iso-class B --seeds 32 --out out/sens --sweeps",
    )
    _add_road(p, seeds_default=32, duration_default=50.0)
    p.add_argument("--mode", choices=MODES, default="auto",
                   help="AD mode: reverse (one backward pass per output), forward (one tangent per parameter) or auto "
                   "(forward when parameters <= outputs) (default auto)")
    p.add_argument("--parameters", metavar="NAME", nargs="+", default=None,
                   help="parameters to differentiate by, names of the vehicle's leaves (e.g. tyre_rate_front body_mass "
                   "damper_front.force_values) or speed, gd (default: all)")
    p.add_argument("--metrics", metavar="NAME", nargs="+", choices=METRICS, default=list(DEFAULT_METRICS),
                   help=f"metrics to differentiate, of {', '.join(METRICS)} (default {' '.join(DEFAULT_METRICS)})")
    p.add_argument("--float64", action="store_true", help="integrate in double precision (default off: float32)")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder, required (created if missing; files in it are replaced)")
    p.add_argument("--sweeps", metavar="FIG", nargs="*", choices=SWEEP_FIGURES, default=None,
                   help="also run the report's one-at-a-time sweeps (no value: all of fig23 ... fig27; or name some) "
                   "(default: none)")
    p.add_argument("--sweep-seeds", metavar="N", type=_seeds2, default=None,
                   help="common road seeds of the sweeps, >= 2 (default: --seeds)")
    p.set_defaults(func=cmd_sensitivity)

    p = subparsers.add_parser(
        "calibrate", help="roughness Gd(n0) at which a simulated metric equals a measured value (section 8.3)",
        description="Find the ISO 8608 roughness Gd(n0) (m^3) at which the seed mean of a simulated metric at a point "
        "equals --value, by Newton's method on ln Gd with the exact AD slope, on common road seeds. Prints Gd with "
        "its standard error, the ISO class, the simulated value, the iterations and the metrics predicted there. "
        "The report's section 8.3: RMS front damper velocity 0.0301 m/s at 55.44 km/h. "
        "Example: ehsa-jax calibrate --speed-kmh 55.44 --target damper_velocity_rms_m_s --corner front --value 0.0301",
    )
    _add_run(p, seeds_default=32, duration_default=50.0)
    p.add_argument("--target", choices=METRICS, default="damper_velocity_rms_m_s",
                   help="the metric to match, in its SI unit (default damper_velocity_rms_m_s, m/s)")
    p.add_argument("--corner", choices=POINTS, default="front",
                   help="where: front / rear axle (mean of its two corners) or CoG (a_wz only) (default front)")
    p.add_argument("--value", metavar="X", type=_positive("the target metric's SI unit"), required=True,
                   help="the measured value of --target, in its SI unit (e.g. m/s; required)")
    p.add_argument("--gd0", metavar="GD", type=_positive("m^3"), default=16e-6, help="first roughness of the search, m^3 (default 16e-6)")
    p.add_argument("--tol", metavar="R", type=_number("a number in [1e-06, 0.1] (relative)", lo=1e-6, hi=0.1), default=1e-4,
                   help="stop when |simulated / value - 1| < R, dimensionless (default 1e-4)")
    p.add_argument("--max-iter", metavar="N", type=_count, default=12, help="Newton iterations at most (default 12)")
    p.add_argument("--float64", action="store_true", help="integrate in double precision (default off: float32)")
    p.add_argument("--json", metavar="PATH", help="also write the result as JSON, written atomically (default: none)")
    p.set_defaults(func=cmd_calibrate)

    p = subparsers.add_parser(
        "design", help="EHSA load resistance (and transmission ratio) for the most electrical power within limits",
        description="Maximise the electrical power delivered by the four generator dampers (the vehicle's 'ehsa' "
        "dampers) over the external load resistance (ohm) and optionally the transmission ratio (rad/m), subject to "
        "a_wz <= --awz-limit and RMS xi <= --xi-rms-max at both axles, on common road seeds (a log-barrier BFGS "
        "with AD gradients, started from the best feasible point of a resistance scan). Writes design.json and "
        "design.png (power, a_wz and xi against the resistance) into --out. "
        "Example: ehsa-jax design --speed-kmh 60 --iso-class B --awz-limit 1.6 --out out/design",
    )
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--gd", "--roughness", dest="roughness", metavar="GD", type=_positive("m^3"),
                   help="ISO 8608 roughness Gd(n0) at n0 = 0.1 cycles/m, m^3 (give --gd or --iso-class)")
    g.add_argument("--iso-class", metavar="A..H", type=_iso_letter,
                   help="ISO 8608 class letter; its geometric-mean Gd(n0), m^3 (A = 16e-6, x4 per class; give --gd or --iso-class)")
    _add_run(p, seeds_default=16, duration_default=30.0, damper=False)
    p.add_argument("--awz-limit", metavar="A", type=_positive("m/s^2"), default=1.6, help="comfort limit on a_wz, m/s^2 (default 1.6)")
    p.add_argument("--awz-points", metavar="POINT", nargs="+", choices=POINTS[::-1], default=["CoG"],
                   help="where the a_wz limit applies: CoG, front, rear (default CoG)")
    p.add_argument("--xi-rms-max", metavar="X", type=_positive("dimensionless"), default=XI_RMS_MAX,
                   help="limit on RMS xi at both axles, dimensionless (default 0.333: lift-off xi = 1 at 3 sigma)")
    p.add_argument("--variables", metavar="NAME", nargs="+", choices=DESIGN_VARIABLES, default=["external_resistance"],
                   help="design variables: external_resistance (ohm), transmission_ratio (rad/m) (default external_resistance)")
    p.add_argument("--per-axle", action="store_true", help="design the front and rear dampers separately (default off: one value "
                   "for all four dampers)")
    p.add_argument("--resistance-range", metavar="LO:HI", type=_range("ohm"), default=(0.05, 20.0),
                   help="bounds of the external resistance and the scan, ohm (default 0.05:20)")
    p.add_argument("--ratio-range", metavar="LO:HI", type=_range("rad/m"), default=(2 * math.pi / 0.04, 2 * math.pi / 0.004),
                   help="bounds of the transmission ratio, rad/m of damper travel (default 157.1:1571, ball-screw leads 40-4 mm)")
    p.add_argument("--n-scan", metavar="N", type=_seeds2, default=12, help="resistances in the scan, >= 2 (default 12)")
    p.add_argument("--float32", action="store_true", help="integrate in single precision (default off: float64, smoother for the optimiser)")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder, required (created if missing; files in it are replaced)")
    p.set_defaults(func=cmd_design)


# --------------------------------------------------------------------------------------
# helpers


def _check_run(args) -> None:
    if args.seed + args.seeds > MAX_SEED:
        raise CliError(f"--seed {args.seed} with --seeds {args.seeds}: seed ids must stay below 2^32 (seed + seeds <= {MAX_SEED})")
    if getattr(args, "sweep_seeds", None) and args.seed + args.sweep_seeds > MAX_SEED:
        raise CliError(f"--seed {args.seed} with --sweep-seeds {args.sweep_seeds}: seed ids must stay below 2^32")
    if args.dt > args.duration:
        raise CliError(f"--dt {args.dt:g}: must be <= --duration ({args.duration:g} s)")


def _make_dir(out: Path) -> Path:
    out.mkdir(exist_ok=True)
    return out


def _write_json(path: Path, doc) -> Path:
    doc = _json_safe(doc)
    _atomic_write(path, lambda fh: (json.dump(doc, fh, indent=2, allow_nan=False), fh.write("\n")))
    return path


def _write_csv(path: Path, rows: list[dict]) -> Path:
    cols = list(rows[0]) if rows else []

    def cell(v):
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            return ""
        return repr(v) if isinstance(v, float) else str(v)

    _atomic_write(path, lambda fh: fh.write("\n".join([",".join(cols)] + [",".join(cell(r[c]) for c in cols) for r in rows]) + "\n"))
    return path


def _run_kw(args, dtype: str) -> dict:
    return dict(dt=args.dt, warmup=args.warmup, wk=args.wk, dtype=dtype)


def _cli_inputs(args, gd: float, letter) -> dict:
    from ..road import classify

    return dict(vehicle=args.vehicle, damper=getattr(args, "damper", "ehsa"), speed_kmh=float(args.speed_kmh),
                gd_m3=float(gd), iso_class=classify(gd), iso_class_option=letter)


# --------------------------------------------------------------------------------------
# the report's one-at-a-time sweeps (Figs. 23-27), shared with ``ehsa-jax reproduce``


def _stable_dt(cars: dict, figures, dt: float, duration: float, wk: str) -> float:
    """The largest dt / k (k = 1, 2, ...; a divisor of ``duration``) at which RK4 is stable for
    every swept car (Fig. 26's light front wheels need a shorter step than the default)."""
    from ..analysis import _sensitivity as gradients
    from ..comfort import wk_filter
    from .._simulate import check_dt
    from .._validate import InputError
    from ..vehicle import corner_model

    wkf = wk_filter(wk)
    models = [corner_model(gradients._with_factor(cars[REPORT_SWEEPS[n]["damper"]], REPORT_SWEEPS[n]["parameter"], f))
              for n in figures for f in REPORT_SWEEPS[n]["factors"]]
    for k in range(1, 33):
        step = dt / k
        n_steps = round(duration / step)
        if not math.isclose(n_steps * step, duration, rel_tol=1e-9, abs_tol=1e-12):
            continue
        try:
            for m in models:
                check_dt(m, wkf, step)
        except InputError:
            continue
        return step
    raise InputError(f"dt: no step dt/k (k <= 32, a divisor of duration = {duration:g} s) is stable for the swept cars")


def _tangent_source_ok(src, params, outputs, seed_ids, duration, step, kw) -> bool:
    import numpy as np

    if src is None or not all(p in src.parameters for p in params) or not all(o in src.outputs for o in outputs):
        return False
    inp = src.inputs
    same = dict(dt=1e-3, warmup=2.0, wk="iso2631", dtype="float32")
    return (np.array_equal(np.asarray(src.seeds), seed_ids) and math.isclose(inp["duration_s"], duration)
            and math.isclose(inp.get("dt", same["dt"]), step)
            and all(inp.get(k, same[k]) == kw.get(k, same[k]) for k in ("warmup", "wk", "dtype")))


def report_sweeps(cars: dict, speed: float, gd: float, *, figures=None, seeds: int = 16, seed: int = 0,
                  duration: float = 50.0, dt: float = 1e-3, reuse: dict | None = None, log=None, **kw):
    """The report's Figs. 23-27 (``REPORT_SWEEPS``) at ``speed`` (m/s) and ``gd`` (m^3).

    ``cars`` maps a damper kind ("table", "linear") to the vehicle with those dampers (each
    figure's own, as REPORT_SWEEPS gives it). All sweeps run on the same ``seeds`` common road
    seeds at one time step (``dt`` or the largest dt / k that every swept car needs) and one
    batch width (so the compiled simulator is shared); the AD tangents come from one forward
    sensitivity per damper kind, or from ``reuse[kind]`` (a ``SensitivityResult``) when it
    was computed on the same seeds, duration and step. Returns ({figure: OneAtATimeResult}, dt).
    """
    import numpy as np

    from ..analysis import _sensitivity as gradients

    figures = list(figures or REPORT_SWEEPS)
    step = _stable_dt(cars, figures, dt, duration, kw.get("wk", "iso2631"))
    kw = dict(kw, dt=step)
    batch = min(int(kw.pop("batch_size", 128)), seeds * min(len(REPORT_SWEEPS[n]["factors"]) for n in figures))
    results = {}
    for name in figures:
        sw = REPORT_SWEEPS[name]
        t0 = time.perf_counter()
        results[name] = gradients.one_at_a_time(cars[sw["damper"]], sw["parameter"], speed, gd, factors=sw["factors"],
                                                seeds=seeds, seed=seed, duration=duration, gradient=False,
                                                batch_size=batch, **kw)
        if log:
            log(f"sweep {name} ({sw['parameter']}, {sw['damper']} dampers): {time.perf_counter() - t0:.1f} s")
    seed_ids = np.arange(seed, seed + seeds)
    for damper in dict.fromkeys(REPORT_SWEEPS[n]["damper"] for n in figures):
        names = [n for n in figures if REPORT_SWEEPS[n]["damper"] == damper]
        params = tuple(dict.fromkeys(REPORT_SWEEPS[n]["parameter"] for n in names))
        outputs = results[names[0]].outputs
        src = (reuse or {}).get(damper)
        if not _tangent_source_ok(src, params, outputs, seed_ids, duration, step, kw):
            t0 = time.perf_counter()
            src = gradients.sensitivity(cars[damper], speed, gd, parameters=params, seeds=seeds, seed=seed,
                                        duration=duration, mode="forward", **kw)
            if log:
                log(f"sweep tangents ({damper} dampers, {len(params)} parameters): {time.perf_counter() - t0:.1f} s")
        e, es = src.elasticity, src.elasticity_sem
        for n in names:
            o = results[n]
            j = src.parameters.index(REPORT_SWEEPS[n]["parameter"])
            idx = [src.outputs.index(out) for out in o.outputs]
            results[n] = dataclasses.replace(o, elasticity=np.asarray(e)[idx, j], elasticity_sem=np.asarray(es)[idx, j])
    return results, step


def _why(fig, factor, metric, point, report, ours, sem, res) -> str:
    """One line on why our ratio differs from the report's quoted one ("" when they agree)."""
    if abs(ours - report) <= max(2.0 * sem, 0.02 * abs(report)):
        return ""
    from .._quotes import REPORT_SWEEPS

    param = REPORT_SWEEPS[fig]["parameter"]
    if metric == "awz_m_s2" and ("awz_m_s2", "CoG") in res.outputs:
        cog = res.at(factor, "awz_m_s2", "CoG")[0]
        if abs(cog - report) < abs(ours - report) / 2:
            return (f"ours at the CoG is {cog:.2f}, the report's value: its 'chassis acceleration' is the body heave "
                    "at the CoG; above the axle pitch and roll (inertias kept nominal) dilute it")
    if metric == "power_mean_W" and param.startswith("tyre_rate") and point == param.rsplit("_", 1)[-1]:
        return (f"ours follows the quarter-car law P ∝ k_t ({factor:g}^1 = {factor:g}); the report's is one road, "
                "its RMS power, at an unstated speed and roughness")
    if metric == "power_mean_W" and param == "damper_front.coefficient":
        return ("quarter-car law: P independent of c; the report's (Simulink, one road, RMS power) moves more, "
                "which it puts down to its white noise")
    if metric == "power_mean_W":
        return "the report's is one road's RMS power at an unstated speed and roughness; ours: mean power, many seeds"
    return "the report's sweep is one road at an unstated speed and roughness; small effects are within its noise"


def quote_rows(results: dict) -> list[dict]:
    """Every ``gradients.REPORT_QUOTES`` ratio of the swept figures: the report's, ours (ratio ±
    sem over common seeds), the AD tangent prediction 1 + E (f - 1) and a one-line why."""
    from .._quotes import REPORT_QUOTES, REPORT_SWEEPS

    rows = []
    for fig, factor, metric, point, report in REPORT_QUOTES:
        res = results.get(fig)
        if res is None:
            continue
        r, s = res.at(factor, metric, point)
        o = res.outputs.index((metric, point))
        e = float(res.elasticity[o]) if res.elasticity is not None else math.nan
        es = float(res.elasticity_sem[o]) if res.elasticity_sem is not None else math.nan
        rows.append(dict(figure=fig, parameter=REPORT_SWEEPS[fig]["parameter"], damper=REPORT_SWEEPS[fig]["damper"],
                         factor=float(factor), metric=metric, point=point, report=float(report), ours=r, ours_sem=s,
                         tangent=1.0 + e * (factor - 1.0), tangent_sem=es * abs(factor - 1.0), elasticity=e,
                         elasticity_sem=es, why=_why(fig, factor, metric, point, report, r, s, res)))
    return rows


def sweeps_markdown(rows: list[dict], results: dict, *, speed: float, gd: float, dt: float, files=None) -> str:
    """sweeps.md: the report's quoted ratios against ours and the AD tangents."""
    import numpy as np

    from ..road import classify

    any_res = next(iter(results.values()))
    n_seeds = any_res.values.shape[-1]
    n_ok = int(np.sum(~np.any(np.asarray(any_res.failed), axis=0)))
    lines = ["# Figs. 23-27: one-at-a-time sweeps against the report's quoted ratios (section 7.2)", "",
             f"Operating point {speed * 3.6:.4g} km/h, Gd(n0) = {gd:.4g} m^3 (ISO 8608 class {classify(gd)}); "
             f"{n_seeds} common road seeds ({n_ok} finite in every run) x {any_res.inputs.get('duration_s', math.nan):g} s, "
             f"dt = {dt:g} s. Ratio = metric / its nominal value, mean ± sem over seeds (paired); "
             "tangent = 1 + E (f - 1) with the AD elasticity E at the nominal point, same seeds. "
             "Power: mean F v per damper (the report: RMS power); 'front' = mean of the two front corners.", "",
             "| figure | parameter | factor | metric [point] | report | ehsa-jax | AD tangent | why they differ |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['figure']} | {r['parameter']} | {r['factor']:g} | {r['metric']} [{r['point']}] | "
                     f"{r['report']:g} | {format_pm(r['ours'], r['ours_sem'])} | {format_pm(r['tangent'], r['tangent_sem'])} | "
                     f"{r['why'].replace('|', '/')} |")
    if files:
        lines += ["", "Figures: " + ", ".join(f"[{Path(f).name}]({f})" for f in files)]
    return "\n".join(lines) + "\n"


def write_sweeps(results: dict, rows: list[dict], out: Path, *, speed: float, gd: float, dt: float, rel=None) -> list[Path]:
    """fig23.png ... fig27.png, fig23.json ..., sweeps.md and sweeps.json in ``out``."""
    from ..plots import _plots as plots
    from .._quotes import REPORT_SWEEPS

    written, figs = [], []
    for name, res in results.items():
        sw = REPORT_SWEEPS[name]
        quotes = [(r["factor"], r["metric"], r["point"], r["report"]) for r in rows if r["figure"] == name]
        title = f"{SWEEP_TITLES.get(name, name)} ({sw['parameter']}, {sw['damper']} dampers)"
        png = Path(plots.plot_one_at_a_time(res, out / f"{name}.png", mark=SWEEP_MARKS.get(name), title=title, report=quotes))
        doc = dict(res.to_json(), figure=name, damper=sw["damper"], title=title, dt_s=dt,
                   report_quotes=[r for r in rows if r["figure"] == name])
        written += [png, _write_json(out / f"{name}.json", doc)]
        figs.append(png)
    names = [rel(p) if rel else p.name for p in figs]
    md = out / "sweeps.md"
    text = sweeps_markdown(rows, results, speed=speed, gd=gd, dt=dt, files=names)
    _atomic_write(md, lambda fh: fh.write(text))
    written += [md, _write_json(out / "sweeps.json", dict(speed_m_s=speed, gd_m3=gd, dt_s=dt, quotes=rows))]
    return written


# --------------------------------------------------------------------------------------
# commands


def cmd_sensitivity(args) -> int:
    out = _check_out(args.out)
    _check_run(args)
    gd, letter = _roughness(args)
    _enable_compilation_cache()
    from ..analysis import _sensitivity as gradients
    from ..plots import _plots as plots

    car = _load_vehicle(args.vehicle, damper=args.damper)
    names = gradients.parameter_names(car)
    if args.parameters is not None:
        bad = [p for p in args.parameters if p not in names]
        if bad:
            raise CliError(f"--parameters: {bad[0]!r} is not a parameter of this vehicle; choose from {', '.join(names)}")
        if len(set(args.parameters)) != len(args.parameters):
            raise CliError(f"--parameters: list each parameter once; got {' '.join(args.parameters)}")
    if len(set(args.metrics)) != len(args.metrics):
        raise CliError(f"--metrics: list each metric once; got {' '.join(args.metrics)}")
    cars = {}
    if args.sweeps is not None:  # load the sweeps' vehicles first: a missing damper fails now
        for name in args.sweeps or SWEEP_FIGURES:
            d = REPORT_SWEEPS[name]["damper"]
            cars.setdefault(d, car if d == args.damper else _load_vehicle(args.vehicle, damper=d))
    speed = args.speed_kmh / 3.6
    kw = _run_kw(args, "float64" if args.float64 else "float32")
    t0 = time.perf_counter()
    try:
        res = gradients.sensitivity(car, speed, gd, parameters=args.parameters, metrics=args.metrics, mode=args.mode,
                                    seeds=args.seeds, seed=args.seed, duration=args.duration, **kw)
    except ValueError as e:
        raise _option_error(e) from None
    elapsed = time.perf_counter() - t0
    _make_dir(out)
    doc = dict(res.to_json(), cli=_cli_inputs(args, gd, letter))
    written = [_write_json(out / "sensitivity.json", doc), _write_csv(out / "sensitivity.csv", res.rows()),
               Path(plots.plot_sensitivity(res, out / "sensitivity.png"))]
    inp = res.inputs
    print(f"sensitivity at {args.speed_kmh:g} km/h, Gd(n0) = {gd:.4g} m^3 (class {inp['iso_class']}), vehicle {args.vehicle} "
          f"({args.damper} dampers); {res.failed.size - int(res.failed.sum())} of {res.failed.size} seeds x "
          f"{args.duration:g} s, {res.mode} mode, {elapsed:.1f} s")
    print(res.table())
    if args.sweeps is not None:
        seeds = args.sweep_seeds or args.seeds
        try:
            results, step = report_sweeps(cars, speed, gd, figures=args.sweeps or None, seeds=seeds, seed=args.seed,
                                          duration=args.duration, reuse={args.damper: res},
                                          log=lambda m: print(m, flush=True), **kw)
        except ValueError as e:
            raise _option_error(e) from None
        rows = quote_rows(results)
        written += write_sweeps(results, rows, out, speed=speed, gd=gd, dt=step)
        print(f"\nreport's quoted ratios (section 7.2) against ours, {seeds} seeds, dt {step:g} s:")
        print(f"{'figure':<7} {'parameter':<26} {'factor':>6} {'metric [point]':<22} {'report':>7} {'ours':>16} {'AD tangent':>16}")
        for r in rows:
            print(f"{r['figure']:<7} {r['parameter']:<26} {r['factor']:>6g} {r['metric'] + ' [' + r['point'] + ']':<22} "
                  f"{r['report']:>7g} {format_pm(r['ours'], r['ours_sem']):>16} {format_pm(r['tangent'], r['tangent_sem']):>16}")
    print("wrote " + ", ".join(p.name for p in written) + f" in {out}")
    return 0


def cmd_calibrate(args) -> int:
    json_path = _check_output("--json", args.json)
    _check_run(args)
    valid = ("CoG", "front", "rear") if args.target == "awz_m_s2" else ("front", "rear")
    if args.corner not in valid:
        raise CliError(f"--corner {args.corner}: {args.target} is reported at {', '.join(valid)}")
    _enable_compilation_cache()
    from ..analysis import _sensitivity as gradients

    car = _load_vehicle(args.vehicle, damper=args.damper)
    speed = args.speed_kmh / 3.6
    t0 = time.perf_counter()
    try:
        res = gradients.calibrate(car, speed, args.value, metric=args.target, point=args.corner, gd0=args.gd0,
                                  seeds=args.seeds, seed=args.seed, duration=args.duration, tol=args.tol,
                                  max_iter=args.max_iter, **_run_kw(args, "float64" if args.float64 else "float32"))
    except ValueError as e:
        raise _option_error(e) from None
    elapsed = time.perf_counter() - t0
    doc = dict(res.to_json(), cli=dict(vehicle=args.vehicle, damper=args.damper, speed_kmh=float(args.speed_kmh)),
               seconds=elapsed)
    unit = _UNITS.get(args.target, "")
    pr = res.predicted
    print(f"calibrate {args.target}[{args.corner}] = {args.value:g} {unit} at {args.speed_kmh:g} km/h, vehicle {args.vehicle} "
          f"({args.damper} dampers), {res.inputs['seeds']} seeds x {args.duration:g} s")
    print(f"Gd(n0)     {res.gd_m3:.6g} m^3 ± {res.gd_sem_m3:.3g} (sem over seeds), ISO 8608 class {res.iso_class}")
    print(f"simulated  {res.simulated:.6g} ± {res.simulated_sem:.3g} {unit} (target {res.target:g}); "
          f"d ln/d ln Gd = {res.elasticity:.4f}")
    print(f"iterations {res.iterations} (Newton on ln Gd; Gd: " + ", ".join(f"{g:.4g}" for g, _ in res.history) + ")")
    for axle in ("front", "rear"):
        p = pr.get(f"power_mean_W[{axle}]")
        if p:
            print(f"power      {axle} axle: mean power per damper {format_pm(p['mean'], p['sem'])} W")
    for key in ("xi_rms[front]", "xi_rms[rear]", "awz_m_s2[CoG]"):
        if key in pr:
            print(f"predicted  {key} = {format_pm(pr[key]['mean'], pr[key]['sem'])} {_UNITS[key.split('[')[0]]}")
    if json_path is not None:
        _write_json(json_path, doc)
    print(f"\n({elapsed:.1f} s{'; JSON written to ' + str(json_path) if json_path else ''})")
    return 0


def cmd_design(args) -> int:
    out = _check_out(args.out)
    _check_run(args)
    gd, letter = _roughness(args)
    if len(set(args.variables)) != len(args.variables):
        raise CliError(f"--variables: list each variable once; got {' '.join(args.variables)}")
    if len(set(args.awz_points)) != len(args.awz_points):
        raise CliError(f"--awz-points: list each point once; got {' '.join(args.awz_points)}")
    _enable_compilation_cache()
    from ..plots import _plots as plots
    from ..analysis import optimise_ehsa

    car = _load_vehicle(args.vehicle, damper="ehsa")
    t0 = time.perf_counter()
    try:
        res = optimise_ehsa(car, args.speed_kmh / 3.6, gd, variables=tuple(args.variables), per_axle=args.per_axle,
                            resistance_range=tuple(args.resistance_range), ratio_range=tuple(args.ratio_range),
                            awz_limit=args.awz_limit, awz_points=tuple(args.awz_points), xi_rms_max=args.xi_rms_max,
                            seeds=args.seeds, seed=args.seed, duration=args.duration, n_scan=args.n_scan,
                            **_run_kw(args, "float32" if args.float32 else "float64"))
    except ValueError as e:
        raise _option_error(e) from None
    elapsed = time.perf_counter() - t0
    _make_dir(out)
    doc = dict(res.to_json(), cli=_cli_inputs(args, gd, letter), seconds=elapsed)
    written = [_write_json(out / "design.json", doc), Path(plots.plot_design(res, out / "design.png"))]
    print(f"EHSA design at {args.speed_kmh:g} km/h, Gd(n0) = {gd:.4g} m^3 (class {res.inputs['iso_class']}), vehicle "
          f"{args.vehicle} (generator dampers), {args.seeds} seeds x {args.duration:g} s, {elapsed:.1f} s")
    for k, v in res.optimum.items():
        unit = "ohm" if k.endswith("_ohm") else "rad/m"
        print(f"optimum     {k[: -len('_ohm') if unit == 'ohm' else -len('_rad_m')]} = {v:.6g} {unit}")
    pe, pm = res.power_electrical_W, res.power_mechanical_W
    print(f"power       electrical {format_pm(pe['mean'], pe['sem'])} W, mechanical {format_pm(pm['mean'], pm['sem'])} W "
          f"(total of 4 dampers)")
    for k, c in res.constraints.items():
        unit = "m/s^2" if k.startswith("awz") else "-"
        ok = "ok" if c["value"] <= c["limit"] else "BROKEN"
        print(f"constraint  {k} = {c['value']:.4g} ± {c['sem']:.2g} {unit}, limit {c['limit']:.4g} ({ok}, "
              f"{100 * c['value'] / c['limit']:.0f} % of it)")
    st = res.start
    print(f"start       best feasible scan point {st['external_resistance_ohm']:.4g} ohm: {st['power_electrical_W']:.4g} W; "
          f"{'feasible' if res.feasible else 'NOT feasible'} at the optimum")
    print("wrote " + ", ".join(p.name for p in written) + f" in {out}")
    return 0
