"""The output files of the studies: ``cutoff.json``, ``cutoff.csv`` (Table 10 with the
report's values), ``cutoff_seeds.csv``, ``break_probability.csv``, ``sweep.json``,
``sweep.csv`` and their figures (each written atomically; SI units named in the columns)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .._io import write_csv, write_json
from ._cutoff import CutoffResult
from ._margin import MARGIN_TERMS
from ._search import STATUS
from ._sweep import SweepResult


CUTOFF_CSV_COLUMNS = (
    "speed_kmh", "n_converged", "gd_cutoff_mean_m3", "gd_cutoff_std_m3", "gd_cutoff_p5_m3", "gd_cutoff_p50_m3",
    "gd_cutoff_p95_m3", "iso_class", "binding", "binding_xi", "binding_awz", "binding_stroke_compression",
    "binding_stroke_extension", "power_front_W", "power_front_sem_W", "power_rear_W", "power_rear_sem_W",
    "power_rms_front_W", "power_rms_rear_W", "sims_per_seed_mean", "report_gd_max_m3", "report_gd_max_iso_m3",
    "report_iso_class", "report_power_front_W", "report_power_rear_W",
)


def default_probability_grid(result: CutoffResult, n: int = 60) -> np.ndarray:
    """n log-spaced roughness values Gd(n0), m^3, spanning the per-seed cut-offs (x1/1.5 to
    x1.5; 1e-6 to 1e-3 m^3 when none converged): the grid of ``break_probability.csv``."""
    g = result.gd_root[np.isfinite(result.gd_root) & (result.gd_root > 0)]
    if g.size == 0:
        return np.geomspace(1e-6, 1e-3, n)
    return np.geomspace(g.min() / 1.5, g.max() * 1.5, n)


def write_cutoff_outputs(result: CutoffResult, out, figures: bool = True) -> list[Path]:
    """``cutoff.json``, ``cutoff.csv`` (Table 10 and the report's values), ``cutoff_seeds.csv``,
    ``break_probability.csv`` and the figures, in folder ``out`` (each written atomically)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    rows = result.summary()
    doc = result.to_json()
    write_json(out / "cutoff.json", doc)
    written.append(out / "cutoff.json")
    table = []
    for r in rows:
        rep = r.get("report", {})
        bc = r["binding_counts"]
        table.append([r["speed_kmh"], r["n_converged"], r["gd_cutoff_mean_m3"], r["gd_cutoff_std_m3"], r["gd_cutoff_p5_m3"],
                      r["gd_cutoff_p50_m3"], r["gd_cutoff_p95_m3"], r["iso_class"] or "", r["binding"] or "",
                      bc["xi"], bc["awz"], bc["stroke_compression"], bc["stroke_extension"], r["power_front_W"],
                      r["power_front_sem_W"], r["power_rear_W"], r["power_rear_sem_W"], r["power_rms_front_W"],
                      r["power_rms_rear_W"], r["sims_per_seed_mean"], rep.get("gd_max_m3", math.nan),
                      rep.get("gd_max_iso_m3", math.nan), rep.get("iso_class", ""), rep.get("power_front_W", math.nan),
                      rep.get("power_rear_W", math.nan)])
    write_csv(out / "cutoff.csv", CUTOFF_CSV_COLUMNS, table)
    written.append(out / "cutoff.csv")
    front, rear = result.power_axles()
    seed_rows = []
    for i, u in enumerate(result.speeds_m_s):
        for j, s in enumerate(result.seeds):
            st = int(result.status[i, j])
            b = int(result.binding[i, j])
            seed_rows.append([float(u * 3.6), int(s), STATUS[st] if st >= 0 else "missing",
                              float(result.gd_cutoff[i, j]), float(result.gd_broken[i, j]),
                              float(result.gd_root[i, j]), float(result.margin_lo[i, j]),
                              float(result.margin_hi[i, j]), MARGIN_TERMS[b] if b >= 0 else "",
                              str(result.violation_hi[i, j]), int(result.n_sims[i, j]),
                              float(front[i, j]), float(rear[i, j])])
    write_csv(
        out / "cutoff_seeds.csv", ("speed_kmh", "seed", "status", "gd_cutoff_m3", "gd_broken_m3", "gd_root_m3", "margin_at_cutoff",
         "margin_at_broken", "binding", "first_violation_at_broken", "n_sims", "power_front_W", "power_rear_W"),
        seed_rows)
    written.append(out / "cutoff_seeds.csv")
    grid = default_probability_grid(result)
    p, lo, hi, n = result.break_probability(grid)
    prob_rows = [[float(u * 3.6), float(g), float(p[i, k]), float(lo[i, k]), float(hi[i, k]), int(n[i, k])]
                 for i, u in enumerate(result.speeds_m_s) for k, g in enumerate(grid)]
    write_csv(out / "break_probability.csv",
              ("speed_kmh", "gd_m3", "p_broken", "p_broken_lo95", "p_broken_hi95", "n_seeds"), prob_rows)
    written.append(out / "break_probability.csv")
    if figures:
        from .. import plots

        written.append(Path(plots.plot_cutoff(result.speeds_m_s, rows, out / "cutoff.png")))
        written.append(Path(plots.plot_break_probability(result.speeds_m_s, grid, p, lo, hi, out / "break_probability.png")))
    return written


def write_sweep_outputs(result: SweepResult, out, figures: bool = True, cutoff_gd=None) -> list[Path]:
    """``sweep.json``, ``sweep.csv`` and the figures (Figs. 20-22 when the grid allows) in ``out``.

    ``cutoff_gd``: roughness per speed (m^3) above which the power curves are drawn faint, as
    the report's curves end at the cut-off; default: the largest grid Gd with P(broken) < 0.5.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    doc = result.to_json()
    write_json(out / "sweep.json", doc)
    written.append(out / "sweep.json")
    rows = result.rows()
    header = list(rows[0]) if rows else []
    write_csv(out / "sweep.csv", header, [[r[k] for k in header] for r in rows])
    written.append(out / "sweep.csv")
    if figures:
        from .. import plots

        (pf, pf_se), (pr, pr_se) = result.axle_stats()
        p, lo, hi, _ = result.break_probability()
        if cutoff_gd is None:  # end each curve where most seeds break, as the report's figures end at the cut-off
            below = np.where(p < 0.5, result.gd_m3[None, :], -np.inf)
            cutoff_gd = np.max(below, axis=1)
        if result.gd_m3.size >= 2:
            written.append(Path(plots.plot_power_vs_roughness(result.speeds_m_s, result.gd_m3, pf, pf_se,
                                                              out / "power_front_vs_roughness.png", axle="front",
                                                              cutoff_gd=cutoff_gd)))
            written.append(Path(plots.plot_power_vs_roughness(result.speeds_m_s, result.gd_m3, pr, pr_se,
                                                              out / "power_rear_vs_roughness.png", axle="rear",
                                                              cutoff_gd=cutoff_gd)))
            written.append(Path(plots.plot_break_probability(result.speeds_m_s, result.gd_m3, p, lo, hi,
                                                             out / "break_probability.png", markers=True)))
        if result.speeds_m_s.size >= 2:
            fits = result.speed_fits()
            written.append(Path(plots.plot_power_vs_speed(result.speeds_m_s, result.gd_m3, (pf, pf_se), (pr, pr_se),
                                                          (fits["front"][0], fits["rear"][0]), out / "power_vs_speed.png")))
    return written
