#!/usr/bin/env python
"""Benchmark: the report's studies (``ehsa-jax reproduce``) with and without the control variate
(issue 17): wall time and the headline number's standard error, per stage, in one run.

    python benchmarks/bench_reproduce_cv.py [--quick] [--no-write]

Each row runs one stage's computation as ``reproduce`` runs it (the full run's settings: the
Sunswift VII, dt 1 ms, 2 s warm-up) twice, the way it did before (plain Monte Carlo, its seeds)
and the way it does now (the control variate, fewer seeds), each from a cold start of its own
programs (compiling included, as a reproduce run does):

* calibration (section 8.3): the Gd at which the RMS front damper velocity is 0.0301 m/s at
  55.44 km/h, 100-s runs: 64 plain seeds vs 16 with the control variate; the sem of Gd;
* design: the EHSA load over the generator dampers at 60 km/h, class B, float64: 16 plain
  seeds x 30 s vs 4 seeds x 10 s with the control variate; the sem of the electrical power at
  the optimum;
* the Figs. 20-22 sweep (one grid, 8 speeds x 4 roughness values, 100-s runs, float32): 64
  plain seeds vs 16 with the control variate (what reproduce's cut-off stage switched to); the
  median sem of the mean front damper power over the grid.

The ratio of wall times and of sems is the claim: faster at equal or smaller error bars.
"""

from __future__ import annotations

import shutil
import tempfile
import time

import numpy as np

import ehsa_jax as ej
from _results import bench_parser, write_results  # noqa: E402  (benchmarks/_results.py)


def log(*a):
    print(*a, flush=True)


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def calibration(seeds: int, cv: bool, duration: float):
    car = ej.sunswift_vii("table")
    r = ej.calibrate(car, 55.44 / 3.6, 0.0301, metric="damper_velocity_rms_m_s", point="front", seeds=seeds,
                     duration=duration, control_variate=cv)
    return r.gd_m3, r.gd_sem_m3


def design(seeds: int, cv: bool, duration: float):
    car = ej.sunswift_vii("ehsa")
    r = ej.optimise_ehsa(car, 60 / 3.6, 64e-6, seeds=seeds, duration=duration, control_variate=cv, batch_size=seeds)
    return r.power_electrical_W["mean"], r.power_electrical_W["sem"]


def sweep(seeds: int, cv: bool, duration: float):
    from ehsa_jax import studies

    car = ej.sunswift_vii("table")
    speeds = np.array([20, 40, 60, 80, 100, 120, 140, 160]) / 3.6
    gds = np.array([2e-6, 8e-6, 32e-6, 128e-6])
    folder = tempfile.mkdtemp(prefix="bench_sweep_")
    try:
        res = studies.sweep_study(car, speeds, gds, seeds=seeds, duration=duration, out=folder, chunk_seeds=min(32, seeds),
                                  control_variate=cv, progress=False)
        rows = res.rows()
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    sem = np.array([r["power_front_sem_W"] for r in rows])
    mean = np.array([r["power_front_W"] for r in rows])
    return float(np.median(mean)), float(np.median(sem / mean))


STAGES = (
    ("calibration: Gd for 0.0301 m/s at 55.44 km/h", calibration, (64, 16), ((100.0, 100.0), (10.0, 10.0)), "Gd (m^3)"),
    ("design: load at 60 km/h, class B (float64)", design, (16, 4), ((30.0, 10.0), (5.0, 5.0)), "P_el at the optimum (W)"),
    ("Figs. 20-22 sweep: 8 speeds x 4 Gd", sweep, (64, 16), ((100.0, 100.0), (5.0, 5.0)), "front power, median relative sem"),
)
"""(title, function, (plain seeds, CV seeds), ((plain s, CV s) per run, the same --quick), quantity)."""


def main(argv=None):
    args = bench_parser(__doc__, "short runs (10 / 5 / 5 s instead of 100 / 30 / 100 s)").parse_args(argv)
    rows = []
    for title, fn, (n_plain, n_cv), (full, quick), what in STAGES:
        d_p, d_c = quick if args.quick else full
        t_p, (m_p, s_p) = timed(lambda: fn(n_plain, False, d_p))
        t_c, (m_c, s_c) = timed(lambda: fn(n_cv, True, d_c))
        rows.append((title, what, f"{n_plain} x {d_p:g} s", f"{n_cv} x {d_c:g} s", t_p, t_c, m_p, s_p, m_c, s_c))
        log(f"{title}: plain {n_plain} seeds {t_p:.1f} s, {m_p:.4g} ± {s_p:.3g}; control variate {n_cv} seeds "
            f"{t_c:.1f} s, {m_c:.4g} ± {s_c:.3g}")
    lines = ["| stage | quantity | plain: seeds x run, wall s | plain: value ± sem | CV: seeds x run, wall s | "
             "CV: value ± sem | time CV / plain | sem CV / plain |", "|---|---|---|---|---|---|---:|---:|"]
    for title, what, n_p, n_c, t_p, t_c, m_p, s_p, m_c, s_c in rows:
        lines.append(f"| {title} | {what} | {n_p}, {t_p:.1f} | {m_p:.4g} ± {s_p:.2g} | {n_c}, {t_c:.1f} | "
                     f"{m_c:.4g} ± {s_c:.2g} | {t_c / t_p:.2f} | {s_c / s_p:.3f} |")
    log("\n".join(lines))
    body = [f"`python benchmarks/bench_reproduce_cv.py{' --quick' if args.quick else ''}`: each stage's computation as "
            "`ehsa-jax reproduce` runs it, before (plain Monte Carlo) and now (the control variate, fewer seeds), each "
            "from a cold start of its programs (compiling included); same machine, same run.", "", *lines]
    if not args.no_write:
        write_results("bench_reproduce_cv", "reproduce's studies with and without the control variate", body,
                      quick=args.quick)


if __name__ == "__main__":
    main()
