"""``ehsa-jax road``: ISO 8608 road profiles to CSV, with an optional profile/PSD figure."""

from __future__ import annotations

import io
import math

from ._options import PLOT_SUFFIXES, add_roughness, add_seeds, add_speed, add_time, add_vehicle, add_waviness
from ._options import check_output, check_run, load_vehicle, nonneg, roughness, run_spec, save_plot, with_option
from ._options import write_output


def add_parser(sub) -> None:
    p = sub.add_parser(
        "road", help="generate ISO 8608 road profiles (CSV, optional figure)",
        description="Generate the road seen by the wheels and write the first seed as CSV "
        "(t_s, x_m, left_m, right_m and, with a wheelbase > 0, rear_left_m, rear_right_m). "
        "(heights in m, time in s, distance in m). The figure shows the profile and the Welch PSD over "
        "all seeds against ISO 8608. Example: ehsa-jax road --iso-class B --speed-kmh 60 --csv road.csv --plot road.png",
    )
    add_roughness(p)
    add_speed(p)
    add_seeds(p, default=8)
    add_time(p, duration=20.0, warmup=False)
    add_vehicle(p, damper=None)
    add_waviness(p)
    p.add_argument("--wheelbase", metavar="M", type=nonneg("m"),
                   help="front-rear distance for the rear profile, m (default: the vehicle's l_front + l_rear; 0: no rear)")
    p.add_argument("--csv", metavar="PATH", required=True, help="CSV file to write (required)")
    p.add_argument("--plot", metavar="PATH.png", help="figure to write, profile and spatial PSD; .png, .pdf or .svg (default: none)")
    p.set_defaults(func=run)


def prepare(args) -> dict:
    """Check the request before any work: the output paths, the roughness, the time grid (a whole
    number of steps, as ``simulate``), the wheelbase; ``csv_path``, ``plot_path``, ``gd``,
    ``wheelbase``, ``spec``, ``summary``."""
    csv_path = check_output("--csv", args.csv)
    plot_path = check_output("--plot", args.plot, PLOT_SUFFIXES)
    gd, _ = roughness(args)
    check_run(args)
    spec = run_spec(args, waviness=args.waviness)  # the rule of simulate: --duration a whole number of --dt steps
    wheelbase = args.wheelbase
    if wheelbase is None:
        wheelbase = float(load_vehicle(args.vehicle).wheelbase)
    summary = [(f"road profiles of {args.seeds} seeds from {args.seed}: {spec.n_steps + 1} samples of dt {spec.dt:g} s "
                f"(0 to {spec.n_steps * spec.dt:g} s) at {args.speed_kmh:g} km/h, Gd(n0) {gd:.4g} m^3, wheelbase {wheelbase:g} m"),
               f"CSV to {csv_path}" + (f", figure to {plot_path}" if plot_path else "")]
    return {"csv_path": csv_path, "plot_path": plot_path, "gd": gd, "wheelbase": wheelbase, "spec": spec, "summary": summary}


def run(args, plan: dict) -> int:
    csv_path, plot_path, gd, wheelbase = plan["csv_path"], plan["plot_path"], plan["gd"], plan["wheelbase"]
    import jax
    import numpy as np

    from .._io import atomic_write_text
    from ..plots import road_psd
    from ..road import classify, profile

    speed = args.speed_kmh / 3.6
    seeds = np.arange(args.seed, args.seed + args.seeds)
    try:
        with jax.enable_x64(True):  # profile() works in float64
            t, front, rear = profile(seeds, speed, gd, args.duration, args.dt, wheelbase, waviness=args.waviness)
    except ValueError as e:
        raise with_option(e) from None
    t = np.asarray(t, dtype=float)
    cols = [t, speed * t, front[0, :, 0], front[1, :, 0]]
    names = ["t_s", "x_m", "left_m", "right_m"]
    if wheelbase > 0:
        cols += [rear[0, :, 0], rear[1, :, 0]]
        names += ["rear_left_m", "rear_right_m"]
    table = np.column_stack(cols)
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", fmt="%.10g", header=",".join(names), comments="")
    write_output("--csv", csv_path, lambda path: atomic_write_text(path, buf.getvalue()))

    n, g = road_psd(front, speed, args.dt, axis=1)
    band = (n >= 0.05) & (n <= min(2.83, 0.25 / (speed * args.dt)))  # ISO band, clear of cut-off and aliasing
    w = args.waviness  # the fit's exponent: the road's own
    fit = float(np.exp(np.mean(np.log(g[band] * (n[band] / 0.1) ** w)))) if np.any(band) else math.nan
    print(f"road      Gd(n0) = {gd:.4g} m^3 (ISO 8608 class {classify(gd)}), speed {args.speed_kmh:g} km/h, "
          f"{args.duration:g} s at dt {args.dt:g} s ({args.duration * speed:.4g} m, spacing {speed * args.dt:.3g} m)")
    print(f"profiles  {args.seeds} seeds from {args.seed}; wheelbase {wheelbase:g} m"
          + (f" (rear delay {wheelbase / speed:.4g} s)" if wheelbase > 0 else " (no rear columns)"))
    print(f"rms       left {np.std(front[0]) * 1e3:.4g} mm, right {np.std(front[1]) * 1e3:.4g} mm (all seeds)")
    if math.isfinite(fit):
        print(f"PSD       Welch estimate of Gd(n0) over {n[band][0]:.3g}-{n[band][-1]:.3g} cycles/m: {fit:.4g} m^3 (target {gd:.4g}"
              + (f", waviness {w:g})" if w != 2.0 else ")"))
    print(f"wrote     {csv_path} ({table.shape[0]} rows: {','.join(names)}; first seed)")
    if plot_path is not None:
        from ..plots import plot_road

        save_plot("--plot", plot_path,
                  lambda f: plot_road(t, front, rear, speed, gd, f, wheelbase=wheelbase if wheelbase > 0 else None))
        print(f"wrote     {plot_path}")
    return 0
