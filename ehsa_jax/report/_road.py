"""Stage ``road`` (the report's Figs. 14 and 19): an ISO 8608 road profile with the rear
wheels' delay, and its spatial PSD against the ISO 8608 law."""

from __future__ import annotations

import math

from .._constants import ROAD_MAX_SEEDS
from .._io import write_csv
from .._quotes import FIG14_GD_M3, FIG14_SPEED_KMH
from .._stats import mean_sem
from ._stages import Context, Entry, write_table

"""At most this many road seeds for the profiles (their PSD needs no more)."""


def road_params(ctx: Context) -> dict:
    return dict(gd_m3=FIG14_GD_M3, speed_kmh=FIG14_SPEED_KMH, seeds=min(ctx.n_seeds(16, 4), ROAD_MAX_SEEDS),
                duration_s=100.0 if ctx.quick else 200.0, dt_s=1e-3, wheelbase_m=float(ctx.vehicle.wheelbase),
                band_cycles_m=[0.05, 5.0], n_bands=7, segment_min_m=200.0)


def road_run(ctx: Context) -> list[Entry]:
    import jax
    import numpy as np

    from ..plots import dress, plot_road, save_figure, subplots, welch_psd
    from ..road import DEFAULT_CUTOFF, N0, classify, filter_psd, profile

    p = road_params(ctx)
    u, gd, dt = p["speed_kmh"] / 3.6, p["gd_m3"], p["dt_s"]
    with jax.enable_x64(True):
        t, front, rear = profile(np.arange(p["seeds"]), u, gd, p["duration_s"], dt, p["wheelbase_m"])
        iso_ratio_theory = lambda n: np.asarray(filter_psd(n, gd, DEFAULT_CUTOFF)) / (gd * (n / N0) ** -2)  # noqa: E731
    n_samp = t.size
    nperseg = min(2 ** math.ceil(math.log2(p["segment_min_m"] / (u * dt))), 2 ** int(math.log2(n_samp)))
    x = np.moveaxis(front, 1, -1).reshape(-1, n_samp)  # (tracks * seeds, samples)
    f, s = welch_psd(x, 1.0 / dt, nperseg)
    n, g_each = f / u, s * u  # per-profile spatial PSD, m^3
    g = g_each.mean(axis=0)
    lo, hi = p["band_cycles_m"]
    edges = np.geomspace(lo, hi, p["n_bands"] + 1)
    rows, per_band = [], []
    with np.errstate(divide="ignore"):
        ratio_bins = g_each / (gd * (n / N0) ** -2)  # (profiles, bins), PSD / ISO
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (n >= a) & (n < b)
        per_band.append(np.mean(ratio_bins[:, sel], axis=1))  # arithmetic means: unbiased
        rows.append([float(a), float(b), float(math.sqrt(a * b)), int(sel.sum()), float(np.mean(g[sel])),
                     float(np.mean(per_band[-1])), float(np.mean(iso_ratio_theory(n[sel])))])
    band_ratio = np.array([r[5] for r in rows])
    ratio, ratio_sem = mean_sem(np.mean(per_band, axis=0))  # per profile: every band counts the same (log-spaced)
    out = ctx.folder
    tab = write_table(out, "road_psd_bands", ["n_lo_cycles_m", "n_hi_cycles_m", "n_centre_cycles_m", "n_bins",
                                              "welch_psd_mean_m3", "ratio_to_iso", "ratio_to_iso_shape_filter_theory"],
                      rows, dict(gd_m3=gd, speed_kmh=p["speed_kmh"], profiles=int(x.shape[0]), nperseg=nperseg,
                                 fitted_gd_m3=ratio * gd, fitted_gd_sem_m3=ratio_sem * gd))
    # the first seed's profiles over the first 200 m, as the figure shows them
    show = u * t <= 200.0
    cols = [t[show], u * t[show], front[0, show, 0], front[1, show, 0], rear[0, show, 0], rear[1, show, 0]]
    prof = write_csv(out / "road_profile.csv", ["t_s", "x_m", "left_m", "right_m", "rear_left_m", "rear_right_m"],
                     np.column_stack(cols).tolist())
    fig = plot_road(t, front, rear, u, gd, out / "road.png", wheelbase=p["wheelbase_m"], nperseg=nperseg)
    fg, ax = subplots(figsize=(7.5, 4.2))
    keep = n > 0
    ax.semilogx(n[keep], g[keep] / (gd * (n[keep] / N0) ** -2), lw=0.6, color="0.6", label="Welch / ISO, every bin")
    ax.semilogx([r[2] for r in rows], band_ratio, "o-", color="C0", label=f"band means ({len(rows)} bands)")
    nn = np.geomspace(n[keep][0], n[keep][-1], 300)
    ax.semilogx(nn, iso_ratio_theory(nn), "--", color="C3", label=f"shape filter / ISO (cut-off {DEFAULT_CUTOFF:g} cycles/m)")
    ax.axvspan(lo, hi, color="C2", alpha=0.08, label=f"compared band {lo:g}-{hi:g} cycles/m")
    ax.set_ylim(0.0, 2.0)
    dress(ax, "spatial frequency n (cycles/m)", "PSD / ISO 8608 Gd(n) (-)",
          f"road PSD against ISO 8608, Gd(n0) = {gd:.3g} m$^3$, {x.shape[0]} profiles")
    fig2 = save_figure(fg, out / "road_psd_ratio.png")
    # rear input = front delayed by the wheelbase / u (Fig. 19)
    tau = p["wheelbase_m"] / u
    shift = int(round(tau / dt))
    corr = float(np.corrcoef(rear[0, shift:, :].ravel(), front[0, : n_samp - shift, :].ravel())[0, 1]) if shift < n_samp else math.nan
    files = ctx.files(fig, fig2, *tab, prof)
    lo_theory = float(iso_ratio_theory(np.array([lo]))[0])
    return [
        Entry(f"Gd(n0) fitted to the road PSD over {lo:g}-{hi:g} cycles/m (Fig. 14: class A mean)", gd, ratio * gd,
              f"ISO 8608 law Gd(n) = Gd(n0)(n/0.1)^-2 in both; Welch scatter of {x.shape[0]} profiles; the 0.01 cycles/m cut-off "
              f"lowers the PSD by {100 * (1 - lo_theory):.0f} % at {lo:g} cycles/m", "m^3", ratio_sem * gd, files),
        Entry(f"road PSD / ISO 8608 over {lo:g}-{hi:g} cycles/m (mean of {len(rows)} log-spaced bands)", 1.0, ratio,
              "the report shows agreement by eye (Fig. 14); ours is measured", "", ratio_sem, files),
        Entry(f"road PSD / ISO 8608, range of {len(rows)} band means", "1 (Fig. 14)",
              f"{band_ratio.min():.3f} - {band_ratio.max():.3f}", "Welch scatter and the cut-off at the lowest band",
              files=files),
        Entry("ISO 8608 class of the fitted roughness", "A", classify(ratio * gd), "", files=files),
        Entry(f"Fig. 19: corr(rear left(t), front left(t - tau)), tau = (L_F+L_B)/u = {tau:.4g} s", 1.0, corr,
              "rear samples are exact bridge samples between front samples (delay not a multiple of dt)"
              if abs(corr - 1) > 1e-9 else "", "", files=files),
    ]
