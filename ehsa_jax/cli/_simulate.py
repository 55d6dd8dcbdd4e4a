"""``ehsa-jax simulate``: Monte Carlo ride simulation over random ISO 8608 roads."""

from __future__ import annotations

import math

from .._constants import MAX_SEEDS, SEATS
from .._metrics import METRIC_NAMES
from ._options import CliError, add_control_variate, add_simulate_options, check_corner, check_output, check_run, dtype
from ._options import integer, load_vehicle, memory_estimate, number, roughness, run_spec, timed, write_output


def add_parser(sub) -> None:
    p = sub.add_parser(
        "simulate", help="Monte Carlo ride simulation over random ISO 8608 roads",
        description="Simulate the vehicle over N random ISO 8608 roads and report per corner the mean "
        "and RMS damper power (W), damper velocity (m/s), stroke (m), road holding xi (-) and ISO 2631 "
        "comfort a_wz (m/s^2), mean +- standard error over seeds, and the first constraint broken. "
        "Example: ehsa-jax simulate --iso-class A --speed-kmh 60 --seeds 64",
    )
    add_simulate_options(p)
    p.add_argument("--seats", metavar="SEAT", nargs="+", choices=tuple(SEATS), default=None,
                   help=f"also a_wz and the ISO 2631-1 comfort set (VDV, MTVV, ...) at the Sunswift VII's seats, by "
                   f"name ({', '.join(SEATS)}; assumed positions, docs/comfort.md), full car only (default none)")
    add_control_variate(p, "also estimate every metric with the exact linear car as control variate (a pilot run of 8 seeds "
                        "gives c_eq = E[F v]/E[v^2] per axle; the companion runs on the same seeds): prints the plain and "
                        "the control-variate mean +- sem and the variance reduction; with --contact-loss the companion "
                        "runs in a second call without it", default=None)
    p.add_argument("--target-rel-sem", metavar="R", type=number("a number in [1e-06, 0.5] (relative standard error)",
                                                                  lo=1e-6, hi=0.5), default=None,
                   help="seeds on demand: run blocks of --seeds seeds until every point of the --target-metric "
                   "metrics has sem/|mean| <= R (the control-variate sem with --control-variate); prints how many "
                   "seeds it took and how many plain Monte Carlo would need (default off: --seeds seeds)")
    p.add_argument("--target-metric", metavar="NAME", nargs="+", choices=METRIC_NAMES, default=None,
                   help=f"the metrics --target-rel-sem applies to, of {', '.join(METRIC_NAMES)} (default power_mean_W)")
    p.add_argument("--max-seeds", metavar="N", type=integer(3, MAX_SEEDS, "road seeds"), default=None,
                   help="with --target-rel-sem: stop after this many seeds even if the target is not met (default 4096)")
    p.set_defaults(func=run)


def model_vehicle(args):
    """The --vehicle / --damper car, or its --corner quarter car with --model quarter."""
    car = load_vehicle(args.vehicle, damper=args.damper)
    if args.model != "quarter":
        return car
    from ..vehicle import QuarterCar

    return QuarterCar.from_full(car, args.corner)


def record_inputs(doc: dict, args, gd: float, letter) -> None:
    """Add the command-line inputs (km/h, class letter, ...) to a result's JSON ``inputs``."""
    from ..road import classify

    doc["inputs"].update(
        vehicle=args.vehicle, model=args.model, damper=args.damper, speed_kmh=float(args.speed_kmh),
        roughness_m3=gd, iso_class=classify(gd), iso_class_option=letter,
        corner=args.corner if args.model == "quarter" else None,
    )


def metric_table(metrics: dict, header: str, *, sem: bool = True) -> tuple[list[str], list[str]]:
    """(table lines, the a_wz points): metric rows, one column per corner and point."""
    from .._format import format_pm

    points = list(metrics["awz_m_s2"])
    corners = list(next(m for k, m in metrics.items() if k != "awz_m_s2"))
    cols = points if set(corners) <= set(points) else corners + [p for p in points if p not in corners]
    head = [header] + cols
    rows = [[name] + [format_pm(per[c]["mean"], per[c]["sem"] if sem else 0.0) if c in per else "" for c in cols]
            for name, per in metrics.items()]
    widths = [max(len(r[i]) for r in rows + [head]) for i in range(len(head))]

    def line(r):
        return "  ".join((cell.ljust(w) if i == 0 else cell.rjust(w)) for i, (cell, w) in enumerate(zip(r, widths)))

    return [line(head), "  ".join("-" * w for w in widths)] + [line(r) for r in rows], points


def describe_model(inp: dict) -> str:
    model = f"quarter car ({inp.get('corner')} corner)" if inp.get("model") == "quarter" else "full car"
    return f"vehicle   {inp.get('vehicle')}, {model}, damper {inp.get('damper')}"


def describe_road(inp: dict) -> str:
    return (f"road      ISO 8608 Gd(n0) = {inp['gd_m3']:.4g} m^3 (class {inp.get('iso_class')}), "
            f"speed {inp.get('speed_kmh'):.4g} km/h = {inp['speed_m_s']:.4g} m/s")


def format_simulation(doc: dict) -> str:
    """The human-readable report of ``ehsa-jax simulate`` from its JSON document."""
    from .._format import format_pm
    from ..comfort import comfort_rating

    inp, metrics = doc["inputs"], doc["metrics"]
    table, points = metric_table(metrics, "metric (mean ± sem over seeds)")
    lines = [
        describe_model(inp), describe_road(inp),
        f"run       {doc['n_seeds']} seeds from {inp['seed']}, {inp['duration_s']:g} s measured after "
        f"{inp['warmup_s']:g} s warm-up, dt {inp['dt_s']:g} s, {inp['dtype']}, Wk {inp['wk']}"
        + (", contact loss" if inp.get("contact_loss") else "") + (", enveloping" if inp.get("envelope") else ""),
        "", *table, "", f"ISO 2631-1 comfort (a_wz, limit {inp.get('awz_limit_m_s2', 1.6):g} m/s^2):",
    ]
    for p in points:
        m = metrics["awz_m_s2"][p]["mean"]
        rating = comfort_rating(m) if m is not None and math.isfinite(m) else "n/a (every seed failed)"
        lines.append(f"  {p:<4} a_wz = {format_pm(m, metrics['awz_m_s2'][p]['sem'])} m/s^2: {rating}")
    if doc.get("control_variate"):
        lines += format_control_variate(doc["control_variate"])
    elif str(inp.get("control_variate", "")).startswith("off (default"):
        lines += ["", f"control variate: {inp['control_variate']}; --control-variate to ask for it"]
    if doc.get("stopping"):
        lines += format_stopping(doc["stopping"])
    counts = doc["first_violation_counts"]
    lines += ["", f"failed seeds (non-finite state): {doc['n_failed']} of {doc['n_seeds']}",
              "first constraint violated: " + ", ".join(f"{k} {v}" for k, v in counts.items())
              + "  (xi >= 1: wheel lift-off; stroke: beyond the limits; awz: a_wz(CoG) above the limit)"]
    return "\n".join(lines)


def run_simulation(vehicle, args, gd: float, spec):
    """``ehsa_jax.simulate`` with the options of ``ehsa-jax simulate`` (speed in m/s) and the
    run specification ``prepare`` built from them."""
    from .._simulate import simulate

    target = None
    if getattr(args, "target_rel_sem", None) is not None:
        from .._sequential import TargetSem

        target = TargetSem(args.target_rel_sem, tuple(args.target_metric), args.max_seeds)
    return simulate(vehicle, speed=args.speed_kmh / 3.6, gd=gd, seeds=args.seeds, seed=args.seed, spec=spec,
                    control_variate=getattr(args, "control_variate", False), target_sem=target)


def format_stopping(st: dict) -> list[str]:
    """The lines of ``ehsa-jax simulate --target-rel-sem``: seeds used, the sem reached, and
    the seeds plain Monte Carlo would need."""
    how = "control-variate" if st["control_variate"] else "plain"
    got = ", ".join(f"{k} {v:.3g}" for k, v in st["rel_sem"].items())
    plain = st.get("seeds_plain")
    lines = ["", f"seeds on demand: target sem/|mean| <= {st['target_rel_sem']:g} ({how} sem) for "
             f"{', '.join(st['metrics'])}: " + ("met" if st["met"] else f"NOT met (max {st['max_seeds']} seeds)")
             + f" after {st['seeds']} seeds in blocks of {st['block']} (checked at {', '.join(map(str, st['checked_at']))})",
             f"  reached: {got}"]
    if st["control_variate"] and plain is not None:
        lines.append(f"  plain Monte Carlo would need about {plain} seeds for the same target "
                     f"({plain / max(st['seeds'], 1):.3g}x; from the plain sem on the same seeds)")
    return lines


def check_control_variate(args) -> None:
    """--control-variate needs at least 3 seeds (a regression on the seeds). Every damper kind
    of the command line (table, linear, ehsa) has a companion."""
    if getattr(args, "control_variate", False) and args.seeds < 3:
        raise CliError(f"--control-variate needs --seeds >= 3 (a regression on the seeds); got {args.seeds}")


def check_target(args) -> None:
    """--target-metric and --max-seeds only with --target-rel-sem; it needs a first block of
    >= 2 seeds, within --max-seeds (default 4096)."""
    if getattr(args, "target_rel_sem", None) is None:
        for option, value in (("--target-metric", args.target_metric), ("--max-seeds", args.max_seeds)):
            if value is not None:
                raise CliError(f"{option} needs --target-rel-sem (seeds on demand)")
        return
    args.target_metric = args.target_metric or ["power_mean_W"]
    args.max_seeds = 4096 if args.max_seeds is None else args.max_seeds
    if args.seeds < 2:
        raise CliError(f"--target-rel-sem needs --seeds >= 2 (a standard error per block); got {args.seeds}")
    if args.seeds > args.max_seeds:
        raise CliError(f"--seeds {args.seeds} (the first block) exceeds --max-seeds {args.max_seeds}")


def format_control_variate(cv: dict) -> list[str]:
    """The lines of the control-variate table of ``ehsa-jax simulate --control-variate``."""
    from .._format import format_pm

    head = ["metric", "point", "plain mean ± sem", "control variate mean ± sem", "variance / plain", "rho", "method"]
    rows = []
    for name, per in cv["metrics"].items():
        method = per["method"]
        for point, e in per.items():
            if point == "method":
                continue
            if method == "plain":
                rows.append([name, point, format_pm(e["plain_mean"], e["plain_sem"]), "", "", "",
                             "plain MC (no exact companion mean)"])
                continue
            red = e["reduction"]
            ratio = ("0 (exact)" if red is None or not math.isfinite(red) else f"1/{red:.3g}" if red >= 1
                     else f"{1 / red:.3g} (worse)")
            rho = "" if e["rho"] is None or not math.isfinite(e["rho"]) else f"{e['rho']:.4f}"
            rows.append([name, point, format_pm(e["plain_mean"], e["plain_sem"]), format_pm(e["mean"], e["sem"]),
                         ratio, rho, method])
    widths = [max(len(r[i]) for r in rows + [head]) for i in range(len(head))]

    def line(r):
        return "  ".join(c.ljust(w) if i < 2 or i == 6 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))

    coeff = cv.get("coefficients")
    where = ", ".join(f"{k.replace('damper_', '')} {v:.5g} N s/m" for k, v in coeff.items()) \
        if coeff else "none (the car's own linear dampers)"
    return ["", "control variate (linear companion on the same seeds; RMS metrics: sqrt of the mean square, "
            "delta-method sem)", f"companion: {cv.get('companion')}; c_eq {where}", "", line(head),
            "  ".join("-" * w for w in widths), *[line(r) for r in rows]]


def prepare(args) -> dict:
    """Check the request before any work (options, their combinations, --json, the vehicle, the
    run specification): ``json_path``, ``gd``, ``letter``, ``vehicle``, ``spec``, ``summary``."""
    json_path = check_output("--json", args.json)
    gd, letter = roughness(args)
    check_run(args)
    args.corner = check_corner(args)
    if args.seats and args.model != "full":
        raise CliError("--seats: seats need the full car (--model full): a seat's motion combines heave, pitch and roll")
    spec = run_spec(args, wk=args.wk, contact_loss=args.contact_loss, envelope=args.envelope, dtype=dtype(args),
                    waviness=args.waviness, seats=tuple(args.seats or ()))
    vehicle = model_vehicle(args)
    model = f"quarter car ({args.corner} corner)" if args.corner else "full car"
    summary = [(f"simulate {args.seeds} seeds from {args.seed}: {spec.n_steps} measured steps after {spec.warm_steps} "
                f"warm-up steps of dt {spec.dt:g} s, {spec.dtype}"),
               f"vehicle {args.vehicle} ({model}, {args.damper} dampers) at {args.speed_kmh:g} km/h, Gd(n0) {gd:.4g} m^3",
               f"JSON to {json_path}" if json_path else "no JSON"]
    check_control_variate(args)
    if getattr(args, "control_variate", False) and args.waviness != 2.0:
        raise CliError(f"--waviness {args.waviness:g}: the control variate needs waviness 2 (its exact means are the "
                       "shape-filter road's); run plain Monte Carlo")
    check_target(args)
    if getattr(args, "control_variate", False) is None:
        summary.append("control variate: on where it applies (basic comfort, the default road, >= 8 seeds; "
                       "--no-control-variate: plain Monte Carlo)")
    elif getattr(args, "control_variate", False):
        summary.append("control variate: a pilot of 8 seeds, then the car and its linear companion on the same seeds "
                       "(twice the columns of the estimate below, checked again when it runs)")
    summary.append(memory_estimate("simulate", spec, vehicle, args.speed_kmh / 3.6, args.seeds))
    return {"json_path": json_path, "gd": gd, "letter": letter, "vehicle": vehicle, "spec": spec, "summary": summary}


def run(args, plan: dict) -> int:
    json_path, gd, letter = plan["json_path"], plan["gd"], plan["letter"]
    vehicle = plan["vehicle"]
    result, elapsed = timed(lambda: run_simulation(vehicle, args, gd, plan["spec"]))
    doc = result.to_json()
    record_inputs(doc, args, gd, letter)
    if doc["n_failed"] >= doc["n_seeds"]:  # no seed left to average: no numbers at all
        for per_point in doc["metrics"].values():
            for v in per_point.values():
                v["mean"] = v["sem"] = None
    return finish(doc, json_path, format_simulation, f"{elapsed:.1f} s")


def finish(doc: dict, json_path, format_doc, took: str) -> int:
    """Write the JSON document (strict: NaN as null) and print its report and the time taken."""
    from .._io import json_safe, write_json

    doc = json_safe(doc)
    if json_path is not None:
        write_output("--json", json_path, lambda path: write_json(path, doc))
    print(format_doc(doc))
    print(f"\n({took}{'; JSON written to ' + str(json_path) if json_path else ''})")
    return 0
