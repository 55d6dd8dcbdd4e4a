"""Benchmark of the cut-off study (the report's Table 10 by Monte Carlo).

    python benchmarks/bench_cutoff.py              # the full study + the grid baseline, writes RESULTS.md
    python benchmarks/bench_cutoff.py --quick      # 32 seeds x 20 s, no RESULTS.md
    python benchmarks/bench_cutoff.py --factors    # the measurements of docs/reproduction.md

The study: ``studies.cutoff_study`` on the Sunswift VII with its table dampers, the report's
8 speeds (10-140 km/h) x 256 road seeds x 100 s (after 2 s warm-up), float32, dt = 1 ms, cut-off
to 1 % in Gd, chunks of 32 seeds written to a temporary folder (as the CLI does). Reported:
wall time (cold: it includes the compilation), simulations per seed, peak memory (RSS).

The baseline, measured in the same run: the report's grid procedure (section 7.1: increase Gd
on a coarse grid until a constraint breaks, then refine from the last valid point) at the same
1 % resolution: coarse steps x1.1 from Gd = 1e-6 m^3 (the report's start), then x1.01 steps
from the last safe coarse point until the first break. It is run on fewer seeds
(``--grid-seeds``, all speeds) and its cost is scaled to 256 seeds by its simulations per
column; its cut-offs are checked against the study's brackets of the same seeds.

The numbers go to ``benchmarks/RESULTS.md`` between ``<!-- bench_cutoff -->`` markers.
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jax  # noqa: E402

import ehsa_jax as ej  # noqa: E402
from ehsa_jax import studies  # noqa: E402
from ehsa_jax.road import REPORT_PSD_FACTOR  # noqa: E402
from ehsa_jax.solve import run_spec  # noqa: E402
from _machine import machine_info  # noqa: E402  (benchmarks/_machine.py)
from _results import RESULTS, write_results  # noqa: E402  (benchmarks/_results.py)


def log(*a):
    print(*a, flush=True)


def load() -> tuple:
    return os.getloadavg()


def rss_mib() -> float:
    """Peak resident set size of this process so far, MiB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def current_rss_mib() -> float:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return math.nan


# --------------------------------------------------------------------------------------
# the grid baseline


def grid_search(car, speeds, seed_ids, duration, *, g_start=1e-6, coarse=1.1, fine=1.01, batch_size=16, max_steps=400):
    """The report's two-level grid at 1 % resolution, one point per column per simulate call.

    Returns (cut-off per column = last safe fine point, sims per column, wall s, calls)."""
    sp = np.repeat(speeds, seed_ids.size)
    ss = np.tile(seed_ids, speeds.size)
    n = sp.size
    g = np.full(n, g_start)
    phase = np.zeros(n, int)  # 0 coarse, 1 fine, 2 done
    last_safe = np.full(n, np.nan)
    sims = np.zeros(n, int)
    kw = run_spec(duration=duration, dtype="float32", batch_size=batch_size)
    width = batch_size
    t0 = time.perf_counter()
    calls = 0
    while np.any(phase < 2) and calls < max_steps:
        act = np.flatnonzero(phase < 2)
        metrics, _, failed = studies.simulate_columns(car, sp[act], g[act], ss[act], kw, width)
        m = np.max(studies.margins(metrics, car), axis=-1)
        broken = failed | ~(m < 1.0)
        calls += 1
        sims[act] += 1
        for k, col in enumerate(act):
            if not broken[k]:
                last_safe[col] = g[col]
                g[col] *= coarse if phase[col] == 0 else fine
            elif phase[col] == 0:
                phase[col] = 1
                if np.isnan(last_safe[col]):  # broken at the start: nothing to refine
                    phase[col] = 2
                else:
                    g[col] = last_safe[col] * fine
            else:
                phase[col] = 2
    return last_safe.reshape(speeds.size, seed_ids.size), sims.reshape(speeds.size, seed_ids.size), time.perf_counter() - t0, calls


# --------------------------------------------------------------------------------------


def run_benchmark(args) -> dict:
    car = ej.sunswift_vii("table")
    speeds = np.asarray(studies.REPORT_SPEEDS_KMH) / 3.6
    info = machine_info()
    log("machine:", info["cpu"], info["cores"], "| jax", info["jax"], "| devices", info["jax devices"])
    rss0 = current_rss_mib()
    l0 = load()
    log(f"load average before: {l0[0]:.2f} {l0[1]:.2f} {l0[2]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        c0 = resource.getrusage(resource.RUSAGE_SELF)
        res = studies.cutoff_study(car, speeds, seeds=args.seeds, duration=args.duration, tol=0.01,
                                   chunk_seeds=32, out=Path(tmp) / "study", progress=not args.no_progress)
        wall = time.perf_counter() - t0
        c1 = resource.getrusage(resource.RUSAGE_SELF)
        cpu = c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime
        peak = rss_mib()
        chunk_files = len(list((Path(tmp) / "study" / "chunks").glob("*.npz")))
        written = studies.write_cutoff_outputs(res, Path(tmp) / "study", figures=True)
        t_out = time.perf_counter() - t0 - wall
    l1 = load()
    log(f"study: {wall:.1f} s wall, {res.sims_per_column():.3f} sims per seed and speed, "
        f"{res.sims_per_seed():.2f} per seed (8 speeds); {res.run['simulate_calls']} simulate calls, "
        f"{res.run['columns_simulated']} columns simulated (with padding) in {res.run['batch_rounds']} rounds of "
        f"{res.run['workers']} parallel batches; CPU {cpu:.0f} s; peak RSS {peak:.0f} MiB "
        f"(after import {rss0:.0f} MiB); load average after {l1[0]:.2f} {l1[1]:.2f} {l1[2]:.2f}")
    n_cols_useful = int(np.sum(res.n_sims))
    ms_per_sim = wall / res.run["columns_simulated"] * 1e3 * (100.0 / args.duration)

    # the grid baseline on a few seeds of the same study
    gseeds = res.seeds[: args.grid_seeds]
    l2 = load()
    g_cut, g_sims, g_wall, g_calls = grid_search(car, speeds, gseeds, args.duration)
    l3 = load()
    lo, hi = res.gd_cutoff[:, : args.grid_seeds], res.gd_broken[:, : args.grid_seeds]
    agree = (g_cut <= hi) & (g_cut * 1.01 >= lo * (1 - 1e-9))  # both at 1 % resolution below the root
    log(f"grid ({args.grid_seeds} seeds x 8 speeds): {g_sims.mean():.1f} sims per seed and speed, {g_calls} calls, "
        f"{g_wall:.1f} s; cut-offs agree with the study's brackets in {int(agree.sum())}/{agree.size} columns")
    # one-level 1 % grid from 1e-6: grid points up to the cut-off (from the study's cut-offs)
    one_level = np.ceil(np.log(res.gd_root / 1e-6) / np.log(1.01)) + 1
    rows = res.summary()
    return dict(
        info=info, res=res, rows=rows, wall=wall, cpu=cpu, peak=peak, rss0=rss0, loads=(l0, l1, l2, l3), chunk_files=chunk_files,
        t_out=t_out, written=[p.name for p in written], ms_per_sim=ms_per_sim, n_cols_useful=n_cols_useful,
        g_sims=g_sims, g_wall=g_wall, g_calls=g_calls, agree=agree, one_level=one_level, args=args,
    )


def fmt_rows(r) -> list[str]:
    res, rows = r["res"], r["rows"]
    out = [
        "| km/h | Gd cut-off mean ± std (1e-6 m^3) | p5 / p50 / p95 | class | binding | front W (mean ± sem) | rear W | sims | report Gd (x2 = ISO) | report class | report front / rear W |",
        "|---:|---:|---:|:---:|:---|---:|---:|---:|---:|:---:|---:|",
    ]
    for row in rows:
        rep = row.get("report") or {}
        frac = row["binding_fraction"][row["binding"]] if row["binding"] else math.nan
        out.append(
            f"| {row['speed_kmh']:g} | {row['gd_cutoff_mean_m3'] * 1e6:.1f} ± {row['gd_cutoff_std_m3'] * 1e6:.1f} | "
            f"{row['gd_cutoff_p5_m3'] * 1e6:.1f} / {row['gd_cutoff_p50_m3'] * 1e6:.1f} / {row['gd_cutoff_p95_m3'] * 1e6:.1f} | "
            f"{row['iso_class']} | {row['binding']} {100 * frac:.0f} % | {row['power_front_W']:.2f} ± {row['power_front_sem_W']:.2f} | "
            f"{row['power_rear_W']:.2f} ± {row['power_rear_sem_W']:.2f} | {row['sims_per_seed_mean']:.2f} | "
            f"{rep.get('gd_max_m3', math.nan) * 1e6:.0f} ({rep.get('gd_max_iso_m3', math.nan) * 1e6:.0f}) | {rep.get('iso_class', '')} | "
            f"{rep.get('power_front_W', math.nan):.2f} / {rep.get('power_rear_W', math.nan):.2f} |"
        )
    return out


def write_section(r, total: float) -> None:
    res, args = r["res"], r["args"]
    l0, l1, l2, l3 = r["loads"]
    n_cols = len(studies.REPORT_SPEEDS_KMH) * args.seeds
    grid_sims = float(r["g_sims"].mean())
    grid_est = grid_sims * n_cols * r["ms_per_sim"] / 1e3 * (args.duration / 100.0)
    body = [
        f"`python benchmarks/bench_cutoff.py`: `studies.cutoff_study` on the Sunswift VII, table dampers, the report's "
        f"8 speeds (10-140 km/h) x {args.seeds} road seeds x {args.duration:g} s (+ 2 s warm-up), float32, dt = 1 ms, "
        "Wk iso2631, cut-off to 1 % in Gd (final bracket hi/lo <= 1.01), chunks of 32 seeds written to a folder, "
        "one simulate call per iteration for all active (speed, seed) columns. Wall time is cold: it includes the "
        "compilation (no persistent cache).",
        "",
        "| quantity | value |",
        "|---|---:|",
        f"| wall time, whole study (incl. compile, chunk files) | **{r['wall']:.1f} s** |",
        f"| target / goal | < 120 s / 60 s |",
        f"| simulations per seed and speed (mean; max) | {res.sims_per_column():.3f}; {int(res.n_sims.max())} |",
        f"| simulations per seed (8 speeds) | {res.sims_per_seed():.2f} |",
        f"| simulate calls (iterations) | {res.run['simulate_calls']} |",
        f"| columns simulated incl. padding / useful | {res.run['columns_simulated']} / {r['n_cols_useful']} |",
        f"| rounds of {res.run['workers']} parallel {res.run['batch_width']}-column batches (ideal: useful / "
        f"{res.run['workers'] * res.run['batch_width']}) | {res.run['batch_rounds']} ({r['n_cols_useful'] / (res.run['workers'] * res.run['batch_width']):.1f}) |",
        f"| wall per round | {r['wall'] / res.run['batch_rounds']:.2f} s |",
        f"| CPU time (user + system, all threads) | {r['cpu']:.0f} s |",
        f"| cost per simulated 100-s column (wall / columns) | {r['ms_per_sim']:.2f} ms |",
        f"| peak RSS (after importing jax + ehsa_jax: {r['rss0']:.0f} MiB) | {r['peak']:.0f} MiB |",
        f"| chunk files | {r['chunk_files']} |",
        f"| writing CSV + JSON + 2 figures | {r['t_out']:.1f} s |",
        f"| seeds converged | {int(res.valid.sum())} / {res.valid.size} |",
        "",
        f"Baseline, same run: the report's grid procedure at the same 1 % resolution (x1.1 steps from 1e-6 m^3 until "
        f"a constraint breaks, then x1.01 steps from the last safe point), on {args.grid_seeds} seeds x 8 speeds, "
        "one point per column per simulate call (batches of 16 columns):",
        "",
        "| search | simulations per seed and speed | wall for 8 x 256 seeds |",
        "|---|---:|---:|",
        f"| root search (this study) | {res.sims_per_column():.2f} | {r['wall']:.1f} s (measured) |",
        f"| two-level grid, 1 % | {grid_sims:.1f} | {grid_est:.0f} s (scaled: sims x {r['ms_per_sim']:.2f} ms; "
        f"measured {r['g_wall']:.1f} s for its {r['g_sims'].size} columns in {r['g_calls']} calls) |",
        f"| one-level 1 % grid from 1e-6 m^3 | {r['one_level'].mean():.0f} | "
        f"{r['one_level'].mean() * n_cols * r['ms_per_sim'] / 1e3 * (args.duration / 100.0):.0f} s (counted from the cut-offs, not run) |",
        "",
        f"The grid's cut-offs agree with the study's brackets in {int(r['agree'].sum())} of {r['agree'].size} columns "
        "(grid cut-off <= the study's smallest broken Gd and within 1 % of its largest safe Gd).",
        "",
        "Table 10 by Monte Carlo (Gd in the ISO 8608 convention; the report's eq. (13) Gd is half the PSD: x2 in brackets):",
        "",
        *fmt_rows(r),
        "",
        f"- CPU time / wall time of the study: {r['cpu'] / r['wall']:.2f} of the {os.cpu_count()} cores; on "
        f"{os.cpu_count()} free cores the study's {r['cpu']:.0f} CPU-seconds are about {r['cpu'] / (os.cpu_count() or 1):.0f} s",
        f"- 1-min load average: {l0[0]:.2f} before the study, {l1[0]:.2f} after it, {l2[0]:.2f} / {l3[0]:.2f} around the "
        "grid (2 cores shared with other engineers' test runs: timings vary with the load)",
        f"- benchmark wall time {total:.0f} s",
    ]
    write_results("bench_cutoff", "cut-off study", body, info=r["info"])
    log(f"wrote {RESULTS}")


# --------------------------------------------------------------------------------------
# the measurements of docs/reproduction.md


def run_factors(args) -> None:
    """Each factor between our Table 10 and the report's, measured on the same seeds."""
    car = ej.sunswift_vii("table")
    speeds = np.array([20.0, 60.0, 140.0]) / 3.6
    n = args.factor_seeds
    kw = dict(seeds=n, duration=100.0, chunk_seeds=n, progress=False)

    def study(label, vehicle=car, **extra):
        t = time.perf_counter()
        r = studies.cutoff_study(vehicle, speeds, **dict(kw, **extra))
        rows = r.summary()
        g = np.array([row["gd_cutoff_mean_m3"] for row in rows])
        pf = np.array([row["power_front_W"] for row in rows])
        pr = np.array([row["power_rear_W"] for row in rows])
        pfr = np.array([row["power_rms_front_W"] for row in rows])
        awz = np.nanmean(r.terms_lo[..., 1], axis=1)
        log(f"{label:<44} Gd " + " ".join(f"{x * 1e6:7.1f}" for x in g) + "   front W " + " ".join(f"{x:6.2f}" for x in pf)
            + "   rms front W " + " ".join(f"{x:6.2f}" for x in pfr) + "   a_wz/limit " + " ".join(f"{x:.3f}" for x in awz)
            + f"   ({time.perf_counter() - t:.0f} s)")
        return r, g, pf, pr, pfr

    log(f"speeds 20, 60, 140 km/h; {n} seeds x 100 s unless stated; Gd in 1e-6 m^3 (ISO convention)")
    base, g0, pf0, pr0, pfr0 = study("baseline (iso2631, +-50 mm, dt 1 ms, 100 s)")
    t10 = {round(r["speed_kmh"]): r for r in studies.report_table10()}
    rep_g = np.array([t10[round(u * 3.6)]["gd_max_m3"] for u in speeds])
    rep_pf = np.array([t10[round(u * 3.6)]["power_front_W"] for u in speeds])
    log("report Table 10: Gd " + " ".join(f"{x * 1e6:7.1f}" for x in rep_g) + " (x2 ISO: "
        + " ".join(f"{2 * x * 1e6:.0f}" for x in rep_g) + ")  front W " + " ".join(f"{x:.2f}" for x in rep_pf))
    # power per unit roughness: the quarter-car law pi^2 n0^2 Gd u k_t at each cut-off
    kt = float(car.tyre_rate_front)
    law_ours = studies.quarter_car_power(speeds, g0, kt)
    law_rep = studies.quarter_car_power(speeds, REPORT_PSD_FACTOR * rep_g, kt)
    log("  front power / quarter-car law at the cut-off: ours (mean) " + " ".join(f"{x:.3f}" for x in pf0 / law_ours)
        + ", ours (RMS) " + " ".join(f"{x:.3f}" for x in pfr0 / law_ours)
        + "; report at 2 x its Gd " + " ".join(f"{x:.3f}" for x in rep_pf / law_rep)
        + ", report at its Gd " + " ".join(f"{x:.3f}" for x in rep_pf / (law_rep / REPORT_PSD_FACTOR)))
    # single seed vs Monte Carlo
    for i, u in enumerate(speeds):
        gi = base.gd_cutoff[i]
        log(f"  {u * 3.6:.0f} km/h: seed-to-seed std/mean {np.std(gi, ddof=1) / np.mean(gi):.3f}, "
            f"5-95 % {np.percentile(gi, 5) * 1e6:.1f}-{np.percentile(gi, 95) * 1e6:.1f}; front power at cut-off "
            f"std/mean {np.std(base.power_axles()[0][i], ddof=1) / np.mean(base.power_axles()[0][i]):.3f}; "
            f"RMS/mean power {pfr0[i] / pf0[i]:.3f}")
    # coarse grid: the report's grid (1e-6 + 10e-6 k, then 1e-6 steps) applied in ITS convention to our seeds
    root_rep = base.gd_root / REPORT_PSD_FACTOR  # our cut-offs in the report's convention
    grid = np.floor((root_rep * 1e6 - 1.0)) / 1e6 + 1e-6  # last valid point of a 1e-6 grid from 1e-6
    grid = np.where(grid >= root_rep, grid - 1e-6, grid)
    log("  report grid (1e-6 m^3 steps, in its convention) vs root: mean ratio "
        + " ".join(f"{np.mean(grid[i] / root_rep[i]):.4f}" for i in range(speeds.size)))
    # Wk eq17
    study("Wk eq17 instead of iso2631", wk="eq17")
    study("Wk eq16 instead of iso2631", wk="eq16")
    # stroke limits: how far from binding
    for i, u in enumerate(speeds):
        t = base.terms_lo[i]
        log(f"  {u * 3.6:.0f} km/h at the cut-off: xi {np.mean(t[:, 0]):.3f}, a_wz/1.6 {np.mean(t[:, 1]):.3f}, "
            f"stroke c/50 mm {np.mean(t[:, 2]):.3f} (max {np.max(t[:, 2]):.3f}), e/50 mm {np.mean(t[:, 3]):.3f} (max {np.max(t[:, 3]):.3f})")
    import equinox as eqx

    loose = eqx.tree_at(lambda c: (c.stroke_compression_limit, c.stroke_extension_limit), car, (np.float32(1.0), np.float32(1.0)))
    study("stroke limits +-1 m (no stroke constraint)", vehicle=loose)
    tight = eqx.tree_at(lambda c: (c.stroke_compression_limit, c.stroke_extension_limit), car, (np.float32(0.025), np.float32(0.025)))
    study("stroke limits +-25 mm", vehicle=tight)
    # run length and road bandwidth (not stated in the report)
    study("duration 5 s", duration=5.0)
    study("duration 10 s", duration=10.0)
    study("duration 20 s", duration=20.0)
    # short waves of the road: the tyre-patch filter (a moving average over the contact length l,
    # transfer sinc(n l)) removes wavelengths below l, as a coarse road sample step would (the
    # time step cannot be coarsened: RK4 with the table dampers needs dt <= 1.6 ms)
    for length in (0.1, 0.3):
        env = eqx.tree_at(lambda c: c.contact_length, car, np.float32(length))
        study(f"enveloping, contact length {length:g} m", vehicle=env, envelope=True)
    study("contact loss (tyre cannot pull)", contact_loss=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=256)
    ap.add_argument("--duration", type=float, default=100.0)
    ap.add_argument("--grid-seeds", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="32 seeds x 20 s, no RESULTS.md")
    ap.add_argument("--no-write", action="store_true", help="do not update benchmarks/RESULTS.md")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--factors", action="store_true", help="measure the reproduction factors instead")
    ap.add_argument("--factor-seeds", type=int, default=64)
    args = ap.parse_args()
    t0 = time.perf_counter()
    if args.factors:
        run_factors(args)
        log(f"total {time.perf_counter() - t0:.0f} s")
        return
    if args.quick:
        args.seeds, args.duration, args.no_write = 32, 20.0, True
    r = run_benchmark(args)
    for line in fmt_rows(r):
        log(line)
    total = time.perf_counter() - t0
    if not args.no_write:
        write_section(r, total)
    log(f"total {total:.0f} s")


if __name__ == "__main__":
    main()
