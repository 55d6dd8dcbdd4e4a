"""``ehsa-jax analyse``: logged data (section 8): damper velocity, power, a_wz, calibration."""

from __future__ import annotations

from .._constants import DAMPER_KINDS
from ._options import PLOT_SUFFIXES, CliError, check_output, count, load_vehicle, positive


def add_parser(sub) -> None:
    p = sub.add_parser(
        "analyse", help="analyse a logged CSV (stroke, accelerations, speed) as in the report's section 8",
        description="Damper velocity (Savitzky-Golay differentiator), force and power from the vehicle's "
        "damper maps, histograms, ISO 2631 a_wz of the chassis acceleration with every Wk filter and the "
        "average speed; with --calibrate, the roughness at which the simulator matches the measured RMS "
        "front damper velocity (section 8.3) and the simulated metrics there. Log format: see "
        "'python -c \"import ehsa_jax.analysis as a; help(a.read_log)\"' or docs/logged_data.md.",
    )
    p.add_argument("log", metavar="LOG.csv", help="the logged data")
    p.add_argument("--columns", metavar="NAME=ROLE", nargs="+", default=[],
                   help="map CSV column names to quantities, e.g. pot_left=stroke_FL (default: the names of docs/logged_data.md)")
    p.add_argument("--segment", metavar="T0:T1", help="time window to analyse, from T0 to T1 s (default: the whole log)")
    p.add_argument("--rate-hz", metavar="HZ", type=positive("Hz"), help="resampling rate, Hz (default: 1 / the median sample interval)")
    p.add_argument("--stroke-at", choices=("damper", "wheel"), default="damper",
                   help="where the stroke was measured: at the damper, or at the wheel (divided by the motion ratio) (default damper)")
    p.add_argument("--vehicle", default="sunswift-vii", metavar="NAME|FILE.toml", help="vehicle whose damper maps give the force (default sunswift-vii)")
    p.add_argument("--damper", choices=DAMPER_KINDS, default=None, help="damper definition of the vehicle (default: the file's)")
    p.add_argument("--calibrate", action="store_true",
                   help="also find the roughness Gd(n0), m^3, at which the simulator matches the measured RMS front damper "
                   "velocity, at the measured mean speed (default off)")
    p.add_argument("--seeds", metavar="N", type=count, default=16, help="road seeds per simulation of --calibrate (default 16)")
    p.add_argument("--json", metavar="PATH", help="write the results as JSON (default: none)")
    p.add_argument("--plot", metavar="PATH.png", help="figure to write, time histories, power and histograms; .png, .pdf or .svg (default: none)")
    p.set_defaults(func=run)


def parse_columns(items) -> dict[str, str]:
    columns = {}
    for item in items:
        if "=" not in item:
            raise CliError(f"--columns: expected NAME=ROLE, got {item!r}")
        name, role = item.split("=", 1)
        columns[name] = role
    return columns


def parse_segment(text: str | None):
    if not text:
        return None
    try:
        t0, t1 = (float(x) for x in text.split(":"))
    except ValueError:
        raise CliError(f"--segment: expected T0:T1 in s, got {text!r}") from None
    return (t0, t1)


def run(args) -> int:
    json_path = check_output("--json", args.json, (".json",))
    plot_path = check_output("--plot", args.plot, PLOT_SUFFIXES)
    columns = parse_columns(args.columns)
    segment = parse_segment(args.segment)
    from .._io import write_json
    from ..analysis import analyse, read_log

    car = load_vehicle(args.vehicle, args.damper)
    log = read_log(args.log, columns)
    a = analyse(log, car, segment=segment, rate_hz=args.rate_hz, stroke_at=args.stroke_at)
    s = a.summary
    print(f"{args.log}: {s['segment_s'][0]:g}-{s['segment_s'][1]:g} s at {s['rate_hz']:.4g} Hz"
          + (f", {len(s['gaps_s'])} gap(s) interpolated" if s["gaps_s"] else ""))
    if "speed_mean_kmh" in s:
        print(f"average speed {s['speed_mean_kmh']:.2f} km/h")
    for c, d in s["corners"].items():
        print(f"{c}: damper velocity RMS {d['damper_velocity_rms_m_s']:.4g} m/s, mean power {d['power_mean_W']:.4g} W, "
              f"RMS power {d['power_rms_W']:.4g} W, force RMS {d['force_rms_N']:.4g} N")
    if "awz_m_s2" in s:
        print("a_wz (chassis): " + ", ".join(f"{k} {v:.3g} m/s^2" for k, v in s["awz_m_s2"].items()))
    if args.calibrate:
        front = [c for c in ("FL", "FR") if c in s["corners"]]
        if not front or "speed_mean_m_s" not in s:
            raise CliError("--calibrate needs front stroke (stroke_FL/stroke_FR) and speed columns")
        target = sum(s["corners"][c]["damper_velocity_rms_m_s"] for c in front) / len(front)
        from .._cache import enable_compilation_cache
        from ..analysis import calibrate

        enable_compilation_cache()
        cal = calibrate(car, s["speed_mean_m_s"], target, metric="damper_velocity_rms_m_s", point="front", seeds=args.seeds)
        s["calibration"] = cal.to_json()
        print(f"calibrated roughness Gd = {cal.gd_m3:.3g} +- {cal.gd_sem_m3:.2g} m^3 (ISO class {cal.iso_class}); "
              f"simulated front mean power there {cal.predicted['power_mean_W[front]']['mean']:.4g} W")
    if json_path is not None:
        write_json(json_path, s)
        print(f"wrote {json_path}")
    if plot_path is not None:
        from ..plots import plot_log

        plot_log(a, plot_path)
        print(f"wrote {plot_path}")
    return 0
