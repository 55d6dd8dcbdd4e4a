"""Stage ``calibration`` (the report's section 8.3): the roughness at which the simulated RMS
front damper velocity equals the logged one (``ehsa_jax.calibrate``: Newton on ln Gd with the
AD slope)."""

from __future__ import annotations

from .._io import write_csv, write_json
from .._quotes import CAL_SPEED_KMH, CAL_TARGET_M_S, REPORT_CAL_GD_M3, REPORT_CAL_POWER_W
from .._stats import mean_sem
from ._stages import Context, Entry


CAL_TOL = 1e-4
"""Relative tolerance of the calibrated RMS damper velocity."""


def calibration_params(ctx: Context) -> dict:
    """The full run calibrates with the control variate (issue 17; ``benchmarks/bench_reproduce_cv.py``:
    16 seeds gave a 3x smaller sem of Gd than the 64 plain seeds used before); ``--quick`` stays
    plain."""
    seeds = max(2, ctx.n_seeds(16, 8))
    return dict(vehicle=ctx.vehicle_signature(), speed_kmh=CAL_SPEED_KMH, target_m_s=CAL_TARGET_M_S,
                seeds=seeds, control_variate=not ctx.quick and seeds >= 3, duration_s=5.0 if ctx.quick else 100.0,
                corners=[0, 1], method="ehsa_jax.calibrate (Newton on ln Gd, AD slope)", tol=CAL_TOL)


def _front_cv(res, name: str, corners) -> tuple[float, float]:
    """(mean, sem) of ``name`` over the front ``corners`` of a ``simulate(..., control_variate=...)``
    result: the control-variate estimate of their mean (an RMS metric: of their mean square, then
    the square root, delta method)."""
    import numpy as np

    from ..analysis import adjusted_values

    cv = res.control_variate
    rms = name != "power_mean_W"
    sq = (lambda a: np.asarray(a, float) ** 2) if rms else (lambda a: np.asarray(a, float))  # noqa: E731
    y = np.mean(sq(res.metrics[name])[:, corners], axis=1)
    x = np.mean(sq(cv.companion_metrics[name])[:, corners], axis=1)
    mu = float(np.mean(sq(cv.exact[name])[corners]))
    _, mean, sem = adjusted_values(y, x, mu, ~np.asarray(res.failed, bool))
    if rms:
        root = float(np.sqrt(max(mean, 0.0)))
        return root, (sem / (2 * root) if root > 0 else 0.0)
    return mean, sem


def calibration_run(ctx: Context) -> list[Entry]:
    import numpy as np

    from ..analysis import calibrate
    from ..plots import dress, save_figure, subplots
    from ..road import REPORT_PSD_FACTOR, classify
    from .._control_variate import FixedLinear
    from .._simulate import simulate

    p = calibration_params(ctx)
    result = calibrate(ctx.vehicle, p["speed_kmh"] / 3.6, p["target_m_s"], metric="damper_velocity_rms_m_s",
                       point="front", seeds=p["seeds"], duration=p["duration_s"], tol=p["tol"],
                       control_variate=p["control_variate"])
    cal = result.to_json()
    # the same seeds at the calibrated roughness, per seed (figure, RMS power); with the control
    # variate the calibration's companion on them too (no new pilot)
    coeff = (cal["inputs"].get("control_variate") or {}).get("coefficients")
    res = simulate(ctx.vehicle, p["speed_kmh"] / 3.6, result.gd_m3, seeds=p["seeds"], duration=p["duration_s"],
                   control_variate=FixedLinear(coeff["damper_front"], coeff["damper_rear"]) if coeff else False)
    ok = ~np.asarray(res.failed)
    idx = list(p["corners"])
    per_seed = {k: np.mean(np.asarray(res.metrics[k])[:, idx], axis=1)[ok]
                for k in ("damper_velocity_rms_m_s", "power_mean_W", "power_rms_W")}
    stat = {k: mean_sem(v) for k, v in per_seed.items()}
    if coeff:  # the front axle's estimates: control variate (RMS metrics over seeds and the two corners)
        stat = {k: _front_cv(res, k, idx) for k in per_seed}
    awz = np.asarray(res.metrics["awz_m_s2"])[:, 0][ok]
    out = ctx.folder
    summary = dict(cal, seeds=p["seeds"], duration_s=p["duration_s"], speed_kmh=p["speed_kmh"],
                   front_damper_velocity_rms_m_s=stat["damper_velocity_rms_m_s"], front_power_mean_W=stat["power_mean_W"],
                   front_power_rms_W=stat["power_rms_W"], awz_cog_m_s2=float(np.mean(awz)),
                   report=dict(gd_m3=REPORT_CAL_GD_M3, gd_iso_m3=REPORT_CAL_GD_M3 * REPORT_PSD_FACTOR,
                               power_rms_front_W=REPORT_CAL_POWER_W))
    js = write_json(out / "calibration.json", summary)
    seeds = np.asarray(res.seeds)[ok] if np.ndim(res.seeds) else np.arange(ok.sum())
    csv_path = write_csv(out / "calibration_seeds.csv", ["seed", "front_damper_velocity_rms_m_s", "front_power_mean_W",
                                                          "front_power_rms_W", "awz_cog_m_s2"],
                          [[int(s), float(a), float(b), float(c), float(d)] for s, a, b, c, d in
                           zip(seeds, per_seed["damper_velocity_rms_m_s"], per_seed["power_mean_W"], per_seed["power_rms_W"], awz)])
    fig, (a1, a2) = subplots(1, 2, figsize=(10.0, 4.2))
    k = np.arange(seeds.size)
    a1.plot(k, per_seed["damper_velocity_rms_m_s"], "o", ms=4, label="simulated, per seed")
    a1.axhline(p["target_m_s"], color="k", ls="--", label=f"logged {p['target_m_s']:g} m/s (target)")
    a1.axhline(stat["damper_velocity_rms_m_s"][0], color="C0", lw=1, label="mean over seeds")
    dress(a1, "road seed", "RMS front damper velocity (m/s)", f"Gd(n0) = {cal['gd_m3']:.3g} m$^3$ at {p['speed_kmh']:g} km/h",
          grid=0.3, which="major")
    a2.plot(k, per_seed["power_mean_W"], "o", ms=4, label="mean power F v")
    a2.plot(k, per_seed["power_rms_W"], "s", ms=4, label="RMS power sqrt(mean (F v)^2)")
    a2.axhline(REPORT_CAL_POWER_W, color="k", ls="--", label=f"report {REPORT_CAL_POWER_W:g} W (RMS)")
    a2.set_ylim(bottom=0)
    dress(a2, "road seed", "power per front damper (W)", grid=0.3, which="major")
    files = ctx.files(save_figure(fig, out / "calibration.png"), js, csv_path)
    gd, gd_sem = cal["gd_m3"], cal["gd_sem_m3"]
    run = f"{p['seeds']} seeds x {p['duration_s']:g} s" + (", control-variate estimates" if p["control_variate"] else "")
    return [
        Entry(f"roughness Gd(n0) for RMS front damper velocity {p['target_m_s']:g} m/s at {p['speed_kmh']:g} km/h",
              REPORT_CAL_GD_M3, gd,
              f"its Gd is in its eq. (13) convention (= {REPORT_CAL_GD_M3 * REPORT_PSD_FACTOR:.3g} m^3 ISO, x2); "
              f"ours is ISO; {run}", "m^3", gd_sem, files),
        Entry("ISO 8608 class", "A", classify(gd), "", files=files),
        Entry("simulated RMS front damper velocity there (target: the logged value)", p["target_m_s"],
              result.simulated, f"Newton on ln Gd with the AD slope (d ln v / d ln Gd = {result.elasticity:.3f}), "
              f"{result.iterations} iterations, to {100 * p['tol']:g} % on {run}", "m/s", result.simulated_sem, files),
        Entry("RMS power per front damper sqrt(mean (F v)^2)", REPORT_CAL_POWER_W, stat["power_rms_W"][0],
              "the report's 8.3 W is the logged RMS power its simulation matched; ours is simulated at our Gd",
              "W", stat["power_rms_W"][1], files),
        Entry("mean (harvestable) power per front damper mean(F v)", None, stat["power_mean_W"][0],
              "the report quotes only the RMS power; mean = RMS / "
              f"{stat['power_rms_W'][0] / stat['power_mean_W'][0]:.2f} here", "W", stat["power_mean_W"][1], files),
    ]
