"""``ehsa-jax drive``: the vehicle over a measured road (a CSV or OpenCRG profile at a speed or
along a speed profile, or a 4-post rig drive file), with the metrics of ``simulate``."""

from __future__ import annotations

from pathlib import Path

from ._options import CliError, add_float64, add_time, add_vehicle, add_wk, check_output, integer, load_vehicle, nonneg
from ._options import positive, run_spec, with_option, write_output


def add_parser(sub) -> None:
    p = sub.add_parser(
        "drive", help="the vehicle over a measured road profile or a rig drive file",
        description="Drive the vehicle over a measured road: a longitudinal profile (CSV with the header "
        "distance_m,left_m,right_m; or an OpenCRG .crg file, the tracks at the vehicle's track width, with the "
        "optional package pyopencrg) at --speed-kmh or along --speed-profile (CSV distance_m,speed_m_s: the rear axle "
        "follows a wheelbase behind, so its delay follows the speed), or a 4-post rig drive file (CSV "
        "time_s,fl_m,fr_m,rl_m,rr_m) replayed in time. The run starts with the rear axle at the record's start "
        "(--offset-m; a drive file: s) at rest in equilibrium; --windows N runs N windows of --window-m side by side "
        "(mean +- sem over the windows: the road's spread). Prints the metrics of simulate. "
        "Example: ehsa-jax drive profile.csv --speed-kmh 60 --duration 20",
    )
    p.add_argument("road", metavar="ROAD", help="profile (.csv distance_m,left_m,right_m or .crg) or rig drive file "
                   "(.csv time_s,fl_m,fr_m,rl_m,rr_m); required")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--speed-kmh", metavar="U", type=positive("km/h"), default=None,
                   help="constant speed over a profile, km/h (give --speed-kmh or --speed-profile for a profile)")
    g.add_argument("--speed-profile", metavar="FILE", default=None,
                   help="speed vs distance, CSV with the header distance_m,speed_m_s (give --speed-kmh or "
                   "--speed-profile for a profile; none for a rig drive file)")
    add_time(p, duration=10.0, what="measured time of the run")
    p.add_argument("--windows", metavar="N", type=integer(1, 4096, "windows"), default=1,
                   help="number of windows of the record, run side by side (default 1)")
    p.add_argument("--window-m", metavar="L", type=positive("m (a drive file: s)"), default=None,
                   help="distance between the windows' starts, m (a drive file: s); required with --windows > 1")
    p.add_argument("--offset-m", metavar="X", type=nonneg("m (a drive file: s)"), default=0.0,
                   help="where the first window starts after the record's start, m (a drive file: s; default 0)")
    add_vehicle(p)
    add_wk(p)
    add_float64(p)
    p.add_argument("--json", metavar="PATH", help="also write the inputs and metrics as JSON, written atomically (default: none)")
    p.set_defaults(func=run)


def _kind(path: str) -> str:
    """"crg", "profile" or "drive" from the file name and its header line."""
    p = Path(path)
    if p.suffix.lower() == ".crg":
        return "crg"
    from ..road import DRIVE_HEADER

    try:
        with open(p, encoding="utf-8") as fh:
            head = next((ln.strip() for ln in fh if ln.strip() and not ln.lstrip().startswith("#")), "")
    except (OSError, UnicodeDecodeError):
        return "profile"  # (read_profile names the problem)
    return "drive" if head.lower().replace(" ", "").startswith(DRIVE_HEADER[0] + ",") else "profile"


def prepare(args) -> dict:
    """Read and check everything before the run: ``car``, ``road``, ``speed``, ``spec``, ``summary``."""
    json_path = check_output("--json", args.json, (".json",))
    if args.windows > 1 and args.window_m is None:
        raise CliError("--windows > 1 needs --window-m (the distance between the windows' starts)")
    car = load_vehicle(args.vehicle, damper=args.damper)
    from ..road import read_crg, read_drive, read_profile, read_speed_profile

    kind = _kind(args.road)
    if kind == "drive":
        if args.speed_kmh is not None or args.speed_profile is not None:
            raise CliError("ROAD is a rig drive file (time_s,...): it prescribes the wheels' motion in time; give no "
                           "--speed-kmh or --speed-profile")
        road, speed = read_drive(args.road), None
    else:
        if args.speed_kmh is None and args.speed_profile is None:
            raise CliError("a profile needs --speed-kmh or --speed-profile")
        width = float(car.l_left + car.l_right)
        road = read_crg(args.road, width) if kind == "crg" else read_profile(args.road)
        speed = args.speed_kmh / 3.6 if args.speed_kmh is not None else read_speed_profile(args.speed_profile)
    spec = run_spec(args, wk=args.wk, dtype="float64" if args.float64 else "float32")
    how = ("rig drive replay" if kind == "drive" else
           f"{'OpenCRG' if kind == 'crg' else 'CSV'} profile at " +
           (f"{args.speed_kmh:g} km/h" if args.speed_kmh is not None else f"the speed profile {args.speed_profile}"))
    summary = [f"drive {args.road}: {how}; {args.windows} window(s), {args.duration:g} s after {args.warmup:g} s "
               f"warm-up, dt {args.dt:g} s, {spec.dtype}; vehicle {args.vehicle} ({args.damper} dampers)"]
    return {"car": car, "road": road, "speed": speed, "spec": spec, "json": json_path, "summary": summary}


def run(args, plan: dict) -> int:
    from ..analysis import drive
    from ._simulate import metric_table

    try:
        res = drive(plan["car"], plan["road"], plan["speed"], windows=args.windows, window_length=args.window_m,
                    offset=args.offset_m, spec=plan["spec"])
    except ValueError as e:
        raise with_option(e) from None
    doc = res.to_json()
    doc["inputs"].update(vehicle=args.vehicle, damper=args.damper, road_file=str(args.road),
                         speed_kmh=args.speed_kmh, speed_profile_file=args.speed_profile)
    print(plan["summary"][0])
    n = args.windows
    table, _ = metric_table(doc["metrics"], "metric (mean ± sem over windows)" if n > 1 else "metric", sem=n > 1)
    print("\n".join(table))
    if doc["n_failed"]:
        print(f"failed windows (non-finite state): {doc['n_failed']} of {n}")
    if plan["json"] is not None:
        from .._io import write_json

        write_output("--json", plan["json"], lambda q: write_json(q, doc))
    return 0
