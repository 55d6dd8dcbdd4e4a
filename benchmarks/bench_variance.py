#!/usr/bin/env python
"""Benchmark of control-variate Monte Carlo (issue 17): the efficiency of the estimator with
the exact linear car as companion against plain Monte Carlo.

    python benchmarks/bench_variance.py [--quick] [--no-write] [--seeds N] [--duration S]

Sunswift VII full car, table dampers, float32, dt 1 ms, Wk iso2631, at the issue's three
operating points: class A at 20 km/h, class B at 60 km/h, class D at 120 km/h with contact
loss. Per point, in one run:

1. plain ``simulate`` of N seeds, wall time after a first (compiling) call: t_plain;
2. ``simulate(..., control_variate=True)`` on the same seeds (a pilot of 8 other seeds for
   c_eq = E[F v] / E[v^2] per axle, then the car and its companion in one call, or two calls
   with contact loss, plus the companion's exact spectral statistics), wall time after a first
   call: t_cv. Its result gives both standard errors on the same seeds: sem_plain (the plain
   estimate of the same quantity: for RMS metrics sqrt(mean(rms^2)), delta method) and sem_cv;
3. efficiency = (sem_plain^2 x t_plain) / (sem_cv^2 x t_cv): how many times fewer CPU seconds
   the control variate needs for the same error bar.

The table is printed and written into ``benchmarks/RESULTS.md`` between
``<!-- bench_variance -->`` markers (the other sections are left alone).
"""

from __future__ import annotations

import argparse
import math
import os
import time

import ehsa_jax as ej
from _machine import machine_info  # noqa: E402  (benchmarks/_machine.py)
from _results import write_results  # noqa: E402  (benchmarks/_results.py)

POINTS = (("A", 20.0, False), ("B", 60.0, False), ("D", 120.0, True))
"""(ISO class, speed km/h, contact loss)."""

METRICS = ("power_mean_W", "xi_rms", "awz_m_s2", "damper_velocity_rms_m_s", "stroke_rms_m", "tyre_power_W",
           "power_rms_W", "xi_max")
GOALS = {"power_mean_W": 20.0, "xi_rms": 20.0, "awz_m_s2": 20.0, "damper_velocity_rms_m_s": 8.0}
"""The issue's goals at the two lower points (a_wz at the CoG)."""


def log(*a):
    print(*a, flush=True)


def timed(fn):
    """(wall s of a second call, its result) after a first call that compiles."""
    fn()
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def measure(car, letter: str, kmh: float, contact_loss: bool, seeds: int, duration: float, batch: int) -> list[dict]:
    gd = ej.iso_class_gd(letter)
    kw = dict(seeds=seeds, duration=duration, contact_loss=contact_loss, batch_size=batch)
    t_plain, _ = timed(lambda: ej.simulate(car, kmh / 3.6, gd, control_variate=False, **kw))
    t_cv, res = timed(lambda: ej.simulate(car, kmh / 3.6, gd, control_variate=True, **kw))
    cv = res.control_variate
    rows = []
    for name in METRICS:
        e = cv.estimates[name]
        for j, point in enumerate(cv.points(name)):
            sp, sc = float(e["plain_sem"][j]), float(e["sem"][j])
            eff = (sp**2 * t_plain) / (sc**2 * t_cv) if e["method"] != "plain" and sc > 0 else t_plain / t_cv
            rows.append(dict(point=f"{letter} {kmh:g} km/h" + (", contact loss" if contact_loss else ""), metric=name,
                             at=point, method=e["method"], rho=float(e["rho"][j]), reduction=float(e["reduction"][j]),
                             t_plain=t_plain, t_cv=t_cv, efficiency=eff, mean=float(e["mean"][j]),
                             plain_mean=float(e["plain_mean"][j]), sem=sc, plain_sem=sp))
    log(f"{letter} {kmh:g} km/h: t_plain {t_plain:.2f} s, t_cv {t_cv:.2f} s, c_eq {cv.coefficients}")
    return rows


def _ratio(reduction: float) -> str:
    """variance / plain MC at equal seeds: "1/x" (or "x (worse)")."""
    if not math.isfinite(reduction):
        return "0 (exact)"
    return f"1/{reduction:.3g}" if reduction >= 1 else f"{1 / reduction:.3g} (worse)"


def table(rows: list[dict]) -> list[str]:
    out = ["| operating point | metric | point | rho | variance / plain (equal seeds) | t_plain s | t_cv s | "
           "efficiency | goal |", "|---|---|---|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        cv = r["method"] != "plain"
        goal = GOALS.get(r["metric"]) if not r["point"].startswith("D") and r["at"] in ("FL", "FR", "RL", "RR", "CoG") \
            and (r["metric"] != "awz_m_s2" or r["at"] == "CoG") else None
        met = "" if goal is None else ("met" if r["efficiency"] >= goal else f"missed ({goal:g}x)")
        out.append(f"| {r['point']} | {r['metric']} | {r['at']} | {r['rho']:.4f} | "
                   f"{_ratio(r['reduction'])} | "
                   f"{r['t_plain']:.2f} | {r['t_cv']:.2f} | {r['efficiency']:.3g} | {met} |"
                   if cv else f"| {r['point']} | {r['metric']} | {r['at']} | | plain MC (no exact mean) | "
                   f"{r['t_plain']:.2f} | {r['t_cv']:.2f} | {r['efficiency']:.3g} | |")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="16 seeds x 2 s instead of 128 x 20 s")
    ap.add_argument("--no-write", action="store_true", help="do not update benchmarks/RESULTS.md")
    ap.add_argument("--seeds", type=int, default=None, help="seeds per estimate (default 128; --quick 16)")
    ap.add_argument("--duration", type=float, default=None, help="measured seconds per seed (default 20; --quick 2)")
    args = ap.parse_args(argv)
    seeds = args.seeds or (16 if args.quick else 128)
    duration = args.duration or (2.0 if args.quick else 20.0)
    # plain runs use every core too: batches of seeds / cores columns (one batch runs on one core)
    batch = max(8, seeds // (os.cpu_count() or 1))
    car = ej.sunswift_vii("table")
    rows = []
    for letter, kmh, cl in POINTS:
        rows += measure(car, letter, kmh, cl, seeds, duration, batch)
    lines = table(rows)
    log("\n".join(lines))
    body = [f"`python benchmarks/bench_variance.py{' --quick' if args.quick else ''}`: Sunswift VII full car, table "
            f"dampers, float32, dt 1 ms, Wk iso2631, {seeds} seeds x {duration:g} s (+ 2 s warm-up) per estimate, batch_size {batch} (seeds / cores: the plain run uses every core too). "
            "t_plain: plain `simulate`; t_cv: `simulate(..., control_variate=True)` (a pilot of 8 other seeds for "
            "c_eq per axle, the car and its linear companion on the same seeds, the exact spectral means); both "
            "after a compiling call. Both sems from the same seeds (RMS metrics: sqrt of the mean square, delta "
            "method). efficiency = (sem_plain^2 t_plain) / (sem_cv^2 t_cv); the goal column is the issue's (at "
            "least 20x for mean power, xi_rms and a_wz(CoG), 8x for damper velocity RMS, at the two lower points).",
            "", *lines]
    if not args.no_write:
        write_results("bench_variance", "control-variate Monte Carlo", body, info=machine_info(), quick=args.quick)


if __name__ == "__main__":
    main()
