"""``ehsa-jax iri``: the International Roughness Index (ASTM E1926) and the ISO 8608 class of a
measured profile, per track and per segment."""

from __future__ import annotations

from ._options import positive


def add_parser(sub) -> None:
    p = sub.add_parser(
        "iri", help="IRI (ASTM E1926) and ISO 8608 class of a measured road profile",
        description="Read a longitudinal profile (CSV with the header distance_m,left_m,right_m, metres, uniform "
        "spacing; or an OpenCRG .crg file, with the optional package pyopencrg) and print the International "
        "Roughness Index of each wheel track (golden car at 80 km/h, 250 mm moving average, ASTM E1926), overall and "
        "per segment, and the ISO 8608 fit of Gd(n0) and the waviness w with 95 % confidence intervals and the "
        "class. Example: ehsa-jax iri profile.csv --segment-m 100",
    )
    p.add_argument("profile", metavar="PROFILE", help="profile file: .csv (distance_m,left_m,right_m) or .crg (OpenCRG); required")
    p.add_argument("--segment-m", metavar="M", type=positive("m"), default=100.0,
                   help="length of the IRI segments, m (default 100)")
    p.add_argument("--track-width", metavar="M", type=positive("m"), default=1.5,
                   help="distance between the wheel tracks read from an OpenCRG file, m; tracks at +-half of it "
                   "(default 1.5; CSV files carry their tracks)")
    p.set_defaults(func=run)


def prepare(args) -> dict:
    """Read and check the profile file and the segment length: ``profile``, ``summary``."""
    from ..road import IRI_LEAD_IN, read_crg, read_profile

    path = args.profile
    if str(path).lower().endswith(".crg"):
        profile = read_crg(path, args.track_width)
    else:
        profile = read_profile(path)
    if profile.length < IRI_LEAD_IN:
        raise ValueError(f"{path}: the profile is {profile.length:g} m long; the IRI needs at least {IRI_LEAD_IN:g} m")
    if args.segment_m < float(profile.spacing):
        raise ValueError(f"--segment-m must be >= the profile spacing ({float(profile.spacing):g} m); got {args.segment_m:g}")
    summary = [f"IRI and ISO 8608 class of {path}: {profile.n} samples at {float(profile.spacing):g} m "
               f"({profile.length:g} m), segments of {args.segment_m:g} m"]
    return {"profile": profile, "summary": summary}


def run(args, plan: dict) -> int:
    profile = plan["profile"]
    import math

    from ..road import classify, classify_profile, gd_from_iri, iri

    result = iri(profile, args.segment_m)
    dx = float(profile.spacing)
    print(f"profile   {args.profile}: {profile.n} samples at {dx:g} m, {float(profile.start):g} to "
          f"{float(profile.start) + profile.length:g} m ({profile.length:g} m)")
    print(f"IRI       left {result.total[0]:.3f} m/km, right {result.total[1]:.3f} m/km, mean {result.mean:.3f} m/km "
          f"(ASTM E1926: golden car at 80 km/h, {result.base * dx * 1000:.0f} mm moving average)")
    k = result.segments.shape[1]
    rest = result.covered - k * args.segment_m
    if k:
        print(f"segments  {k} of {args.segment_m:g} m (IRI in m/km)" + (
            f"; the last {rest:.4g} m count only in the totals" if rest > 0.5 * result.base * dx else ""))
        print(f"  {'start_m':>10} {'left':>8} {'right':>8}")
        for j in range(k):
            print(f"  {result.segment_start[j]:>10.6g} {result.segments[0, j]:>8.3f} {result.segments[1, j]:>8.3f}")
    else:
        print(f"segments  none: the profile is shorter than one segment of {args.segment_m:g} m")
    try:
        fits = classify_profile(profile)
    except ValueError as e:
        print(f"ISO 8608  no fit: {' '.join(str(e).split())}")
        return 0
    for name, f in zip(("left", "right"), fits):
        print(f"ISO 8608  {name:<5} Gd(n0) = {f.gd:.3g} m^3 [{f.gd_ci[0]:.3g}, {f.gd_ci[1]:.3g}], "
              f"w = {f.w:.3f} [{f.w_ci[0]:.3f}, {f.w_ci[1]:.3f}] (95 %), class {f.iso_class}"
              + (f" (interval {f.class_range})" if f.class_range != f.iso_class else "")
              + f"; band {f.band[0]:.3g}-{f.band[1]:.3g} cycles/m, {f.n_bins} bins")
    gd_conv = gd_from_iri(result.mean)
    gd_fit = math.exp(0.5 * (math.log(fits[0].gd) + math.log(fits[1].gd)))
    print(f"report    section 4.3's conversion of the mean IRI: Gd(n0) = {gd_conv:.3g} m^3 (class {classify(gd_conv)}); "
          f"the fit's geometric mean of both tracks: {gd_fit:.3g} m^3")
    return 0
