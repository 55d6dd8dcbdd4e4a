"""``ehsa-jax spectral``: the simulate metrics, exact, for linear dampers (frequency domain)."""

from __future__ import annotations

from ._options import CliError, add_simulate_options, check_corner, check_output, check_run, roughness, timed
from ._simulate import describe_model, describe_road, finish, metric_table, model_vehicle, record_inputs


def add_parser(sub) -> None:
    p = sub.add_parser(
        "spectral", help="exact stationary statistics of the linear car (frequency domain)",
        description="Exact stationary per-corner damper power, stroke, road holding (xi) and ISO 2631 "
        "comfort (a_wz) of the car with linear dampers, from its frequency response (no road seeds). "
        "Takes the options of 'simulate' and writes the same JSON (sem = 0); --seeds, --seed, "
        "--duration, --dt and --warmup are accepted and have no effect. Nonlinear dampers and "
        "--contact-loss are rejected. Example: ehsa-jax spectral --roughness 64e-6 --speed-kmh 60",
    )
    add_simulate_options(
        p, damper="linear",
        float64_help="accepted for compatibility, no effect: the spectral engine always computes in double precision (default off)",
    )
    p.set_defaults(func=run)


def format_spectral(doc: dict) -> str:
    """The human-readable report of ``ehsa-jax spectral`` from its JSON document."""
    from .._format import format_pm
    from ..comfort import comfort_rating

    inp, metrics = doc["inputs"], doc["metrics"]
    table, points = metric_table(metrics, "metric (exact)", sem=False)
    lines = [
        describe_model(inp), describe_road(inp),
        f"engine    spectral (exact stationary statistics, {inp['n_freq']} frequencies, {inp['dtype']}), "
        f"Wk {inp['wk']}" + (", enveloping" if inp.get("envelope") else ""),
        "", *table, "", "ISO 2631-1 comfort (a_wz):",
    ]
    for p in points:
        m = metrics["awz_m_s2"][p]["mean"]
        lines.append(f"  {p:<4} a_wz = {format_pm(m, 0.0)} m/s^2: {comfort_rating(m)}")
    return "\n".join(lines)


def prepare(args) -> dict:
    """Check the request before any work: ``json_path``, ``gd``, ``letter``, ``vehicle``, ``summary``."""
    json_path = check_output("--json", args.json)
    gd, letter = roughness(args)
    check_run(args)
    args.corner = check_corner(args)
    if args.contact_loss:
        raise CliError("--contact-loss: the spectral engine is linear and cannot model a tyre that lifts off; use 'ehsa-jax simulate'")
    if args.damper != "linear":
        raise CliError(
            f"--damper {args.damper}: the {args.damper} damper is nonlinear; the spectral engine needs "
            "--damper linear (use 'ehsa-jax simulate' for nonlinear dampers)"
        )
    vehicle = model_vehicle(args)
    model = f"quarter car ({args.corner} corner)" if args.corner else "full car"
    summary = [(f"spectral: exact stationary statistics, vehicle {args.vehicle} ({model}, linear dampers) at "
                f"{args.speed_kmh:g} km/h, Gd(n0) {gd:.4g} m^3"), f"JSON to {json_path}" if json_path else "no JSON"]
    return {"json_path": json_path, "gd": gd, "letter": letter, "vehicle": vehicle, "summary": summary}


def run(args, plan: dict) -> int:
    json_path, gd, letter, vehicle = plan["json_path"], plan["gd"], plan["letter"], plan["vehicle"]
    from .._spectral import spectral

    result, elapsed = timed(lambda: spectral(
        vehicle, speed=args.speed_kmh / 3.6, gd=gd, wk=args.wk, envelope=args.envelope, contact_loss=args.contact_loss,
        dtype="float64", waviness=args.waviness))
    doc = result.to_json()
    record_inputs(doc, args, gd, letter)
    return finish(doc, json_path, format_spectral, f"{elapsed:.2f} s")
