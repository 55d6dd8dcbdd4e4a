"""``ehsa-jax control-front``: the trade-off of a controlled regenerative suspension, the Pareto
fronts of electrical power vs a_wz(CoG) for the best passive resistance and each feedback
policy, selected on training seeds and evaluated on held-out seeds (``docs/control.md``)."""

from __future__ import annotations

from ._options import CONVERTER_OPTION_NAMES, CliError, add_converter_options, cli_inputs, converter_request, integer
from ._options import lo_hi, positive, run_keywords, save_plot, timed, write_output

POLICIES = ("passive", "skyhook", "groundhook", "hybrid")
"""``analysis.FRONT_POLICIES``, here without importing JAX."""
OPTION_NAMES = {**CONVERTER_OPTION_NAMES, "n_resistance": "--n-resistance", "n_coefficient": "--n-coefficient",
                "n_hybrid": "--n-hybrid", "coefficients": "--coefficient-range", "policies": "--policies"}


def add_parser(sub) -> None:
    p = sub.add_parser(
        "control-front", help="Pareto fronts of harvested power vs comfort: passive vs semi-active control laws",
        description="The trade-off of a semi-active regenerative suspension: every generator damper behind a "
        "resistance-emulating converter (within --resistance-range, it only takes power) run by a feedback law; each "
        "law's parameters scanned on a grid (passive R, skyhook c_sky, groundhook c_ground, hybrid on a 2-D grid), "
        "the points not dominated in electrical power and a_wz(CoG) with RMS xi <= --xi-rms-max selected on --seeds "
        "training seeds, then evaluated on --held-out-seeds other seeds, with the gain over the passive front at "
        "equal comfort and at equal power (paired seeds, mean ± sem). Writes front.json, front.csv and front.png into "
        "--out. Example: ehsa-jax control-front --speed-kmh 60 --iso-class B --seeds 16 --held-out-seeds 16 "
        "--duration 10 --out out/front",
    )
    p.add_argument("--policies", metavar="NAME", nargs="+", choices=POLICIES, default=list(POLICIES),
                   help=f"the control laws: {', '.join(POLICIES)} (default all)")
    p.add_argument("--coefficient-range", metavar="LO:HI", type=lo_hi("N s/m at the damper"), default=None,
                   help="the force laws' coefficients, N s/m (default: the damping at R_max to 3x that at R_min)")
    p.add_argument("--n-resistance", metavar="N", type=integer(2, 64, "passive resistances"), default=12,
                   help="passive resistances on the grid, 2..64 (default 12)")
    p.add_argument("--n-coefficient", metavar="N", type=integer(2, 64, "coefficients"), default=12,
                   help="skyhook and groundhook coefficients on the grid, 2..64 (default 12)")
    p.add_argument("--n-hybrid", metavar="N", type=integer(1, 16, "hybrid coefficients per axis"), default=6,
                   help="hybrid coefficients per axis besides 0, 1..16 (default 6)")
    p.add_argument("--awz-limit", metavar="A", type=positive("m/s^2"), default=None,
                   help="limit on a_wz at the CoG for a front point, m/s^2 (default none)")
    add_converter_options(p, seeds_default=16, held_out_default=16)
    p.set_defaults(func=run)


def prepare(args) -> dict:
    """Check the request before any work: ``out``, ``gd``, ``letter``, ``car``, ``spec``, ``summary``."""
    plan = converter_request(args, f"control-front {' '.join(args.policies)}")
    if len(set(args.policies)) != len(args.policies):
        raise CliError(f"--policies: must not repeat a name; got {' '.join(args.policies)}")
    return plan


def run(args, plan: dict) -> int:
    out, gd, letter, car = (plan[k] for k in ("out", "gd", "letter", "car"))
    from .._format import format_pm
    from .._io import write_csv, write_json
    from ..analysis import control_front
    from ..plots import plot_front

    res, elapsed = timed(lambda: control_front(
        car, tuple(args.policies), args.speed_kmh / 3.6, gd, resistance_range=tuple(args.resistance_range),
        efficiency=args.efficiency, lag=args.lag, xi_rms_max=args.xi_rms_max, awz_limit=args.awz_limit,
        n_resistance=args.n_resistance, n_coefficient=args.n_coefficient, n_hybrid=args.n_hybrid,
        coefficients=args.coefficient_range, seeds=args.seeds, held_out_seeds=args.held_out_seeds, seed=args.seed,
        duration=args.duration, **run_keywords(args)), OPTION_NAMES)
    out.mkdir(exist_ok=True)
    doc = dict(res.to_json(), cli=dict(cli_inputs(args, gd, letter), policies=list(args.policies)), seconds=elapsed)
    rows = res.rows()
    header = list(rows[0]) if rows else ["policy"]
    written = [write_output("--out", out / "front.json", lambda q: write_json(q, doc)),
               write_output("--out", out / "front.csv", lambda q: write_csv(q, header, [[r[h] for h in header]
                                                                                       for r in rows])),
               save_plot("--out", out / "front.png", lambda f: plot_front(res, f))]
    print(f"control-front at {args.speed_kmh:g} km/h, Gd(n0) = {gd:.4g} m^3, {args.seeds} training + "
          f"{args.held_out_seeds} held-out seeds x {args.duration:g} s, {elapsed:.1f} s")
    P, A = "power_electrical_W", "awz_m_s2[CoG]"
    for pol, pts in res.fronts.items():
        print(f"{pol}: {len(pts)} front points (held out) " + "; ".join(
            f"{format_pm(*p['held_out'][P])} W at a_wz {format_pm(*p['held_out'][A])}" for p in pts[:4])
            + (" ..." if len(pts) > 4 else ""))
    for pol, b in res.best.items():
        for k, what in (("power_gain_W", "power gain at equal a_wz, W"), ("awz_gain_m_s2", "a_wz gain at equal power, m/s^2")):
            g = b.get(k)
            text = "none (no front point within the passive front's reach)" if g is None or g["held_out"] is None else (
                f"{format_pm(*g['held_out'])} at {g['parameters']}")
            print(f"  {pol} vs passive, {what}: {text}")
    print("wrote " + ", ".join(p.name for p in written) + f" in {out}")
    return 0
