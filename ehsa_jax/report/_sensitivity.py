"""Stage ``sensitivity`` (the report's section 7.2, Figs. 23-27): the one-at-a-time sweeps with
their AD tangents, every quoted ratio against ours, and the elasticities of every parameter by
AD (``ehsa_jax.sensitivity``)."""

from __future__ import annotations

from pathlib import Path

from .._io import write_csv, write_json
from .._quotes import REPORT_QUOTES, REPORT_SWEEPS, SWEEP_TITLES
from ._stages import Context, Entry, car_signature
from ._sweeps import quote_rows, report_sweeps, stable_dt, write_sweeps


SENS_SPEED_KMH = 60.0
"""Speed of the sensitivity and design stages, km/h."""
SENS_GD_M3 = 64e-6
"""Roughness of the sensitivity and design stages, m^3 (ISO 8608 class B, geometric mean)."""
SENS_MODE = "forward"
"""AD mode of the elasticities: 19 tangents are faster than 7 reverse passes here (benchmarks/RESULTS.md)."""


def _sens_cars(ctx: Context) -> dict:
    """The vehicle with each damper kind the sweeps use (REPORT_SWEEPS: table; Fig. 27 linear)."""
    from ..vehicle import load_vehicle

    return {d: load_vehicle(ctx.vehicle_spec, damper=d) for d in dict.fromkeys(s["damper"] for s in REPORT_SWEEPS.values())}


def sensitivity_params(ctx: Context) -> dict:
    cars = _sens_cars(ctx)
    duration = 5.0 if ctx.quick else 50.0
    return dict(
        vehicles={d: car_signature(ctx.vehicle_spec, c) for d, c in cars.items()},
        speed_kmh=SENS_SPEED_KMH, gd_m3=SENS_GD_M3, seeds=max(2, ctx.n_seeds(64, 4)), duration_s=duration,
        sweep_seeds=max(2, ctx.n_seeds(16, 4)), sweep_duration_s=duration, warmup_s=2.0, mode=SENS_MODE,
        dt_s=stable_dt(cars, list(REPORT_SWEEPS), 1e-3, duration, "iso2631"),
        sweeps={k: dict(v, factors=list(v["factors"])) for k, v in REPORT_SWEEPS.items()},
        quotes=[list(q) for q in REPORT_QUOTES],
    )


def sensitivity_run(ctx: Context) -> list[Entry]:
    import numpy as np

    from ..analysis import sensitivity
    from ..plots import plot_sensitivity
    from ..road import classify

    p = sensitivity_params(ctx)
    cars = _sens_cars(ctx)
    out = ctx.folder
    speed, gd = p["speed_kmh"] / 3.6, p["gd_m3"]
    kw = dict(dt=p["dt_s"], warmup=p["warmup_s"], wk="iso2631", dtype="float32")
    # one elasticity table of the table-damper car: every parameter, speed and Gd (the step
    # of the sweeps, so that with equal seeds it also gives their tangents)
    sens = sensitivity(cars["table"], speed, gd, seeds=p["seeds"], duration=p["duration_s"], mode=p["mode"], **kw)
    js = write_json(out / "sensitivity.json", sens.to_json())
    rows = sens.rows()
    csv_path = write_csv(out / "sensitivity.csv", list(rows[0]), [list(r.values()) for r in rows])
    png = plot_sensitivity(sens, out / "sensitivity.png")
    log = (lambda m: ctx.log(f"  sensitivity: {m}")) if ctx.progress else None
    results, step = report_sweeps(cars, speed, gd, seeds=p["sweep_seeds"], duration=p["sweep_duration_s"],
                                  reuse={"table": sens}, log=log, **kw)
    quotes = quote_rows(results)
    written = write_sweeps(results, quotes, out, speed=speed, gd=gd, dt=step, rel=lambda q: Path(q).name)
    md = next(w for w in written if w.name == "sweeps.md")
    sweeps_js = next(w for w in written if w.name == "sweeps.json")
    sens_files = ctx.files(png, js, csv_path)
    run = (f"{p['sweep_seeds']} seeds x {p['sweep_duration_s']:g} s at {p['speed_kmh']:g} km/h, "
           f"class {classify(gd)}")
    entries = []
    for q in quotes:
        fig = q["figure"]
        files = ctx.files(out / f"{fig}.png", out / f"{fig}.json", md, sweeps_js)
        entries.append(Entry(
            f"{SWEEP_TITLES[fig]} ({q['parameter']} x {q['factor']:g}): {q['metric']} [{q['point']}] / nominal",
            q["report"], q["ours"], f"AD tangent {q['tangent']:.3f}" + (f"; {q['why']}" if q["why"] else ""), "",
            q["ours_sem"], files))

    def el(metric, point, parameter):
        return sens.of(metric, point, parameter)

    note = f"({p['seeds']} seeds x {p['duration_s']:g} s, AD {p['mode']} mode)"
    e, s = el("power_mean_W", "front", "tyre_rate_front")
    entries.append(Entry("elasticity d ln P[front] / d ln k_t,front (tyre stiffness)", 1.0, e,
                         "quarter-car law P ∝ k_t (eq. 22); the body couples the axles " + note if abs(e - 1) > 2 * s + 0.02
                         else note, "", s, sens_files))
    e, s = el("power_mean_W", "front", "gd")
    entries.append(Entry("elasticity d ln P[front] / d ln Gd (roughness)", 1.0, e,
                         "P ∝ Gd for a linear car (Figs. 20-21); the table dampers are nonlinear " + note
                         if abs(e - 1) > 2 * s + 0.02 else note, "", s, sens_files))
    e, s = el("power_mean_W", "front", "speed")
    entries.append(Entry("elasticity d ln P[front] / d ln u (speed)", 1.0, e,
                         "P ∝ u (Fig. 22) holds for the seed mean; per seed a longer road per second adds scatter " + note
                         if abs(e - 1) > 2 * s + 0.02 else note, "", s, sens_files))
    e, s = el("power_mean_W", "front", "damper_front.force_values")
    entries.append(Entry("elasticity d ln P[front] / d ln (front damper force scale)", "≈ 0 (insensitive, Fig. 27)", e,
                         "quarter-car law: P independent of the damping " + note, "", s, sens_files))
    e, s = el("awz_m_s2", "CoG", "body_mass")
    entries.append(Entry("elasticity d ln a_wz[CoG] / d ln m_body", "-1 (a ∝ 1/m, section 7.2)", e,
                         "" if abs(e + 1) <= 2 * s + 0.05 else "the body's suspension frequency moves with the mass " + note,
                         "", s, sens_files))
    row = np.abs(sens.elasticity[sens.index("power_mean_W", "front")])
    vehicle_only = [j for j, p in enumerate(sens.parameters) if p not in ("speed", "gd")]
    j = max(vehicle_only, key=lambda k: row[k])
    name = sens.parameters[j]
    entries.append(Entry("vehicle parameter with the largest |elasticity| of P[front]", "tyre stiffness (section 9)",
                         f"{name} ({sens.elasticity[sens.index('power_mean_W', 'front'), j]:+.2f})",
                         "" if "tyre_rate" in name else "see the elasticity table", files=sens_files))
    if log:
        log(f"dt {step:g} s, sweeps on {run}")
    return entries
