"""``ehsa-jax analyse``: logged data (section 8): damper velocity, power, a_wz, calibration."""

from __future__ import annotations

import csv
import io
import math
import re
from pathlib import Path

from .._constants import DAMPER_KINDS
from ._options import PLOT_SUFFIXES, CliError, check_output, load_vehicle, positive, save_plot, seeds_count, with_option
from ._options import write_output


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
    p.add_argument("--seeds", metavar="N", type=seeds_count, default=None,
                   help="road seeds per simulation of --calibrate, only with --calibrate (default 16)")
    p.add_argument("--json", metavar="PATH", help="write the results as JSON (default: none)")
    p.add_argument("--plot", metavar="PATH.png", help="figure to write, time histories, power and histograms; .png, .pdf or .svg (default: none)")
    p.set_defaults(func=run)


def parse_columns(items) -> dict[str, str]:
    columns = {}
    for item in items:
        name, eq, role = item.partition("=")
        if not eq or not name.strip() or not role.strip():
            raise CliError(f"--columns: expected NAME=ROLE (a column of the log and a quantity), got {item!r}")
        if name.strip().lower() in {k.strip().lower() for k in columns}:
            raise CliError(f"--columns: column {name.strip()!r} mapped twice")
        columns[name] = role
    return columns


def parse_segment(text: str | None):
    if text is None:
        return None
    msg = f"--segment: expected T0:T1 in s with T0 < T1 (finite numbers), got {text!r}"
    try:
        t0, t1 = (float(x) for x in text.split(":"))
    except ValueError:
        raise CliError(msg) from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
        raise CliError(msg)
    return (t0, t1)


def log_columns(path: str) -> list[str]:
    """The column names of the log's header line (as ``read_log`` reads it), for messages."""
    text = Path(path).read_text(encoding="utf-8-sig", errors="replace")
    for ln in text.splitlines():
        if ln.strip() and not ln.lstrip().startswith("#"):
            delim = ";" if ln.count(";") > ln.count(",") else ","
            return [c.strip() for c in next(csv.reader(io.StringIO(ln), delimiter=delim))]
    return []


def check_columns(columns: dict[str, str], names: list[str]) -> None:
    """Every --columns NAME is a column of the log (by name, with or without its unit)."""
    known = set()
    for raw in names:
        known |= {raw.lower(), re.sub(r"\s*[\[\(].*$", "", raw).strip().lower()}
    for name, role in columns.items():
        if name.strip().lower() not in known:
            raise CliError(f"--columns {name}={role}: the log has no column {name.strip()!r}; its columns are "
                           + ", ".join(repr(n) for n in names))


MIN_RATE_FRACTION = 0.99
"""--rate-hz below this fraction of the log's own sample rate is refused (no anti-alias filter)."""


def prepare(args) -> dict:
    """Check the request before the analysis: output paths, --columns (against the log's header),
    --segment, the vehicle, the log itself, --rate-hz against the log's sample rate, what
    --calibrate needs; ``json_path``, ``plot_path``, ``segment``, ``car``, ``log``, ``summary``."""
    json_path = check_output("--json", args.json, (".json",))
    plot_path = check_output("--plot", args.plot, PLOT_SUFFIXES)
    columns = parse_columns(args.columns)
    segment = parse_segment(args.segment)
    if args.seeds is not None and not args.calibrate:
        raise CliError(f"--seeds {args.seeds}: only with --calibrate (the road seeds of its simulations)")
    if args.seeds is None:
        args.seeds = 16
    import numpy as np

    from ..analysis import read_log

    car = load_vehicle(args.vehicle, args.damper)
    if Path(args.log).exists() and not Path(args.log).is_file():  # a device or FIFO would be read forever
        raise CliError(f"LOG.csv {args.log!r}: not a regular file (the log is a CSV file)")
    log = read_log(args.log, columns)
    if columns:
        check_columns(columns, log_columns(args.log))
    log_rate = 1.0 / float(np.median(np.diff(log.t)))
    if args.rate_hz is not None and args.rate_hz < MIN_RATE_FRACTION * log_rate:
        raise CliError(
            f"--rate-hz {args.rate_hz:g}: below the log's sample rate ({log_rate:.4g} Hz); resampling interpolates without "
            f"a low-pass filter, so content above {args.rate_hz / 2:.4g} Hz would alias and the damper velocity would be "
            f"wrong: give --rate-hz >= {log_rate:.4g} or leave it out (the log's rate)")
    if args.calibrate and (not any(f"stroke_{c}" in log.data for c in ("FL", "FR")) or "speed" not in log.data):
        raise CliError("--calibrate needs front stroke (stroke_FL/stroke_FR) and speed columns")
    summary = [f"analyse {args.log}: {log.t.size} samples, {log.t[0]:g}-{log.t[-1]:g} s at {log_rate:.4g} Hz, columns "
               + ", ".join(log.data) + (f"; resampled at {args.rate_hz:g} Hz" if args.rate_hz else ""),
               f"vehicle {args.vehicle}" + (f"; calibrate with {args.seeds} seeds" if args.calibrate else "")]
    return {"json_path": json_path, "plot_path": plot_path, "segment": segment, "car": car, "log": log, "summary": summary}


def run(args, plan: dict) -> int:
    json_path, plot_path, segment, car, log = (plan[k] for k in ("json_path", "plot_path", "segment", "car", "log"))
    from .._io import write_json
    from ..analysis import analyse

    try:
        a = analyse(log, car, segment=segment, rate_hz=args.rate_hz, stroke_at=args.stroke_at)
    except ValueError as e:
        raise with_option(e) from None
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
        from ..analysis import calibrate

        cal = calibrate(car, s["speed_mean_m_s"], target, metric="damper_velocity_rms_m_s", point="front", seeds=args.seeds)
        s["calibration"] = cal.to_json()
        print(f"calibrated roughness Gd = {cal.gd_m3:.3g} +- {cal.gd_sem_m3:.2g} m^3 (ISO class {cal.iso_class}); "
              f"simulated front mean power there {cal.predicted['power_mean_W[front]']['mean']:.4g} W")
    if json_path is not None:
        write_output("--json", json_path, lambda path: write_json(path, s))
        print(f"wrote {json_path}")
    if plot_path is not None:
        from ..plots import plot_log

        save_plot("--plot", plot_path, lambda f: plot_log(a, f))
        print(f"wrote {plot_path}")
    return 0
