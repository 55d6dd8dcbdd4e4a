"""Stage ``cutoff`` (the report's Table 10 and Figs. 20-22): the cut-off roughness per speed
(``studies.cutoff_study``) and the power against roughness and speed (``studies.sweep_study``)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

from .._constants import REPORT_SPEEDS_KMH
from .._format import format_pm
from ._stages import Context, Entry, write_table


def _gd_grid(lo: float, hi: float, n: int) -> list[float]:
    return [lo * (hi / lo) ** (k / (n - 1)) for k in range(n)]


def cutoff_params(ctx: Context) -> dict:
    q = ctx.quick
    seeds = ctx.n_seeds(256, 4)
    return dict(
        vehicle=ctx.vehicle_signature(), speeds_kmh=list(REPORT_SPEEDS_KMH), seeds=seeds, sweep_seeds=ctx.n_seeds(16, 4),
        sweep_control_variate=True,
        duration_s=4.0 if q else 100.0, dt_s=1e-3, warmup_s=1.0 if q else 2.0, tol=0.05 if q else 0.01,
        chunk_seeds=4 if q else 32,
        # --quick: Fig. 20's grid has Fig. 22's 4 points, so both sweeps share their programs
        fig20_gd_m3=_gd_grid(4e-6, 512e-6, 4 if q else 15), fig22_gd_m3=[8e-6, 16e-6, 48e-6, 96e-6],
    )


def run_study(run, folder: Path):
    """Run a chunked study in ``folder``; a folder left by other arguments is cleared first."""
    from ..studies import StudyError

    try:
        return run(folder)
    except StudyError:
        if not (folder / "study.json").is_file():
            raise
        shutil.rmtree(folder)
        return run(folder)


def _loglog_slopes(gd, mean, p_broken):
    """Slope of log P against log Gd per speed over the points where most seeds break nothing."""
    import numpy as np

    out = []
    for i in range(mean.shape[0]):
        ok = (p_broken[i] < 0.5) & np.isfinite(mean[i]) & (mean[i] > 0)
        out.append(float(np.polyfit(np.log(gd[ok]), np.log(mean[i, ok]), 1)[0]) if ok.sum() >= 2 else math.nan)
    return np.array(out)


def cutoff_run(ctx: Context) -> list[Entry]:
    import numpy as np

    from .. import studies
    from ..road import REPORT_PSD_FACTOR

    p = cutoff_params(ctx)
    car, out = ctx.vehicle, ctx.folder
    speeds = np.asarray(p["speeds_kmh"]) / 3.6
    common = dict(duration=p["duration_s"], dt=p["dt_s"], warmup=p["warmup_s"], progress=ctx.progress,
                  label=f"{ctx.vehicle_spec} (its default dampers)")
    res = run_study(lambda d: studies.cutoff_study(car, speeds, seeds=p["seeds"], tol=p["tol"], chunk_seeds=p["chunk_seeds"],
                                                out=d, **common), out / "table10")
    written = studies.write_cutoff_outputs(res, out / "table10")
    # the sweeps' mean power: control-variate estimates (one linear companion per sweep, docs/control_variate.md);
    # 16 seeds with it give 3-5x smaller error bars on the power than the 64 plain seeds used before, in half the time
    sweep_kw = dict(common, seeds=p["sweep_seeds"], chunk_seeds=min(32, p["sweep_seeds"]),
                    control_variate=p["sweep_control_variate"])
    if ctx.quick:  # the sweeps in the cut-off search's batch width: one compiled program of the car for all three
        sweep_kw["batch_size"] = speeds.size * p["chunk_seeds"]  # (a column's result does not depend on it: solve.LANES)
    s20 = run_study(lambda d: studies.sweep_study(car, speeds, np.asarray(p["fig20_gd_m3"]), out=d, **sweep_kw), out / "fig20_21")
    w20 = studies.write_sweep_outputs(s20, out / "fig20_21")
    s22 = run_study(lambda d: studies.sweep_study(car, speeds, np.asarray(p["fig22_gd_m3"]), out=d, **sweep_kw), out / "fig22")
    w22 = studies.write_sweep_outputs(s22, out / "fig22")

    rows = res.summary()
    header = ["speed_kmh", "report_gd_m3", "report_gd_iso_m3", "report_class", "gd_cutoff_mean_m3", "gd_cutoff_std_m3",
              "gd_cutoff_p50_m3", "iso_class", "binding", "report_power_front_W", "power_front_W", "power_front_sem_W",
              "report_power_rear_W", "power_rear_W", "power_rear_sem_W", "power_rms_front_W", "power_rms_rear_W", "n_seeds"]
    table = []
    for r in rows:
        rep = r.get("report") or {}
        table.append([round(r["speed_kmh"], 9), rep.get("gd_max_m3"), rep.get("gd_max_iso_m3"), rep.get("iso_class"),
                      r["gd_cutoff_mean_m3"], r["gd_cutoff_std_m3"], r["gd_cutoff_p50_m3"], r["iso_class"], r["binding"],
                      rep.get("power_front_W"), r["power_front_W"], r["power_front_sem_W"], rep.get("power_rear_W"),
                      r["power_rear_W"], r["power_rear_sem_W"], r["power_rms_front_W"], r["power_rms_rear_W"],
                      r["n_converged"]])
    side = write_table(out, "table10_vs_report", header, table,
                        dict(note="report: one seed, its eq. (13) Gd (report_gd_iso_m3 = x2, ISO 8608); "
                                  f"ours: ISO 8608, {p['seeds']} seeds x {p['duration_s']:g} s, mean F_d v_d"))
    t10_files = ctx.files(out / "table10" / "cutoff.png", out / "table10" / "break_probability.png", *side,
                          *[w for w in written if w.suffix != ".png"])
    entries = []
    for r in rows:
        rep = r.get("report")
        if not rep:
            continue
        u = round(r["speed_kmh"], 9)
        g, iso_rep = r["gd_cutoff_mean_m3"], rep["gd_max_m3"] * REPORT_PSD_FACTOR
        spread = r["gd_cutoff_std_m3"] / g if g and math.isfinite(r["gd_cutoff_std_m3"]) else math.nan
        entries.append(Entry(
            f"Table 10, {u:g} km/h: cut-off Gd(n0), mean ± std over seeds", f"{1e6 * rep['gd_max_m3']:.0f} ({rep['iso_class']})",
            f"{1e6 * g:.1f} ± {1e6 * r['gd_cutoff_std_m3']:.1f} ({r['iso_class']})",
            f"ours {g / rep['gd_max_m3']:.2f} x its printed Gd, {g / iso_rep:.2f} x its road's ISO Gd (eq. 13: x2); "
            f"one seed: ±{100 * spread:.0f} % per seed; " + (
                "its run length is unknown (10-s runs raise ours x1.37)" if p["duration_s"] >= 100 else
                f"our {p['duration_s']:g}-s runs raise the cut-off (x1.52 at 5 s, x1.37 at 10 s vs 100 s)"),
            "1e-6 m^3", files=t10_files))
        entries.append(Entry(
            f"Table 10, {u:g} km/h: power per front / rear damper at the cut-off",
            f"{rep['power_front_W']:.2f} / {rep['power_rear_W']:.2f}",
            f"{format_pm(r['power_front_W'], r['power_front_sem_W'])} / {format_pm(r['power_rear_W'], r['power_rear_sem_W'])}",
            "ours at our lower cut-off (row above; power ∝ Gd); if its 'average (RMS)' is an RMS power: "
            f"RMS/mean = {r['power_rms_front_W'] / r['power_front_W']:.2f} here", "W", files=t10_files))
    pf = np.array([r["power_front_W"] for r in rows])
    pr = np.array([r["power_rear_W"] for r in rows])
    rep_rows = [r["report"] for r in rows if r.get("report")]
    frac = [r["binding_fraction"].get("xi", math.nan) for r in rows]
    entries.append(Entry("largest mean power per front / rear damper (Table 10, mean over speeds)",
                         f"{np.mean([r['power_front_W'] for r in rep_rows]):.2f} / {np.mean([r['power_rear_W'] for r in rep_rows]):.2f}",
                         f"{np.nanmean(pf):.2f} / {np.nanmean(pr):.2f}",
                         "lower cut-off roughness (PSD convention x2, run length, short waves) and mean vs RMS power",
                         "W", files=t10_files))
    lo_f, hi_f = 100 * np.nanmin(frac), 100 * np.nanmax(frac)
    entries.append(Entry("binding constraint at the cut-off", "xi, always",
                         f"xi in {lo_f:.0f} % of seeds at every speed" if round(lo_f) == round(hi_f) else
                         f"xi in {lo_f:.0f}-{hi_f:.0f} % of seeds", "", files=t10_files))
    # Figs. 20-21: power against roughness
    (f20, _), (r20, _) = s20.axle_stats()
    pb20 = s20.break_probability()[0]
    slopes = _loglog_slopes(s20.gd_m3, f20, pb20)
    law = studies.quarter_car_power(s20.speeds_m_s[:, None], s20.gd_m3[None, :], float(car.tyre_rate_front))
    ok = pb20 < 0.5
    law_ratio = (f20 / law)[ok]
    fig20_files = ctx.files(out / "fig20_21" / "power_front_vs_roughness.png", out / "fig20_21" / "power_rear_vs_roughness.png",
                            out / "fig20_21" / "break_probability.png", *[w for w in w20 if w.suffix != ".png"])
    sweep_note = f"{p['sweep_seeds']} seeds x {p['duration_s']:g} s, control-variate mean power"
    entries.append(Entry("Figs. 20-21: slope of log(front power) against log Gd, per speed", "1 (linear in Gd)",
                         f"{np.nanmin(slopes):.3f} - {np.nanmax(slopes):.3f}", f"({sweep_note})",
                         files=fig20_files))
    entries.append(Entry("Figs. 20-21: front power / quarter-car law pi^2 n0^2 Gd u k_t (unbroken grid points)",
                         None, f"{np.min(law_ratio):.3f} - {np.max(law_ratio):.3f}" if law_ratio.size else "n/a",
                         "not in the report (Zuo & Zhang's law, its section 6); the body couples the axles", files=fig20_files))
    # Fig. 22: power against speed
    fits = s22.speed_fits()
    fig22_files = ctx.files(out / "fig22" / "power_vs_speed.png", *[w for w in w22 if w.suffix != ".png"])
    r2 = np.concatenate([fits["front"][1], fits["rear"][1]])
    entries.append(Entry("Fig. 22: fit P = k u through the origin, R^2 (front and rear, 4 roughnesses)", "proportional to u",
                         f"{np.nanmin(r2):.4f} - {np.nanmax(r2):.4f}", f"({sweep_note})", files=fig22_files))
    k16 = [fits["front"][0][j] for j, g in enumerate(s22.gd_m3) if abs(g - 16e-6) < 1e-12]
    if k16:
        entries.append(Entry("Fig. 22: front slope k at Gd = 16e-6 m^3 (class A)", None, float(k16[0]),
                             "the report plots it without a number; quarter-car law: "
                             f"{float(studies.quarter_car_power(1.0, 16e-6, float(car.tyre_rate_front))):.3g} W/(m/s)",
                             "W/(m/s)", files=fig22_files))
    return entries
