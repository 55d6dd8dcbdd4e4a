#!/usr/bin/env python
"""Seeds on demand (issue 17): how many seeds, and how many seconds, ``simulate(...,
target_sem=...)`` takes to reach a relative standard error, plain against control variate.

    python benchmarks/bench_target_sem.py [--quick] [--no-write]

Sunswift VII full car, table dampers, float32, dt 1 ms, Wk iso2631, class B at 60 km/h, 20-s
runs after 2 s (``--quick``: 5 s): blocks of 16 seeds until sem / |mean| <= 0.5 % and 0.1 % for
mean power and xi_rms at every corner (``TargetSem(rel, ("power_mean_W", "xi_rms"))``, at most
8192 seeds), once without and once with ``control_variate=True``. Each after a compiling call
of one block; wall time of the whole sequential run. Writes its section of
``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import time

import ehsa_jax as ej
from _results import bench_parser, write_results  # noqa: E402  (benchmarks/_results.py)

BLOCK = 16


def main(argv=None):
    ap = bench_parser(__doc__, "5-s runs instead of 20 s")
    a = ap.parse_args(argv)
    duration = 5.0 if a.quick else 20.0
    car, u, gd = ej.sunswift_vii("table"), ej.kmh(60), ej.iso_class_gd("B")
    rows = ["| target | estimate | seeds | wall, s | rel. sem reached (power, xi_rms) | met | plain MC would need |",
            "|---:|---|---:|---:|---|---|---:|"]
    summary = []
    for target in (0.005, 0.001):
        rule = ej.TargetSem(target, ("power_mean_W", "xi_rms"), max_seeds=8192)
        out = {}
        for label, cv in (("plain Monte Carlo", False), ("control variate", True)):
            ej.simulate(car, u, gd, seeds=BLOCK, duration=duration, control_variate=cv)  # compiles the block's programs
            t0 = time.perf_counter()
            res = ej.simulate(car, u, gd, seeds=BLOCK, duration=duration, control_variate=cv, target_sem=rule)
            wall = time.perf_counter() - t0
            st = res.stopping
            out[label] = (st["seeds"], wall)
            rel = ", ".join(f"{st['rel_sem'][m]:.4f}" for m in rule.metrics)
            rows.append(f"| {target:.1%} | {label} | {st['seeds']} | {wall:.1f} | {rel} | {st['met']} | {st['seeds_plain']} |")
            print(rows[-1], flush=True)
        (n_p, t_p), (n_c, t_c) = out["plain Monte Carlo"], out["control variate"]
        summary.append(f"At {target:.1%} the control variate took {n_p / n_c:.3g}x fewer seeds and {t_p / t_c:.3g}x less "
                       "wall time (its pilot of 8 seeds, the companion's columns and the exact spectral means included; "
                       f"it cannot stop before its first block of {BLOCK}).")
        print(summary[-1])
    body = [f"`python benchmarks/bench_target_sem.py{' --quick' if a.quick else ''}`: Sunswift VII full car, table "
            f"dampers, float32, class B at 60 km/h, {duration:g}-s runs after 2 s, blocks of {BLOCK} seeds until "
            "sem/|mean| <= 0.5 % and 0.1 % for mean power and xi_rms at every corner (at most 8192 seeds); wall "
            "time after a compiling call of one block.", "", *rows, "", *summary]
    if not a.no_write:
        write_results("bench_target_sem", "seeds on demand: plain vs control variate", body, quick=a.quick)


if __name__ == "__main__":
    main()
