#!/usr/bin/env python
"""Benchmark of the exact frequency-domain engine ``ehsa_jax.spectral`` against Monte Carlo.

    python benchmarks/bench_spectral.py [--quick] [--no-write]

Sunswift VII full car with its linear dampers, 60 km/h, Gd = 64e-6 m^3, Wk iso2631:

1. ``spectral_metrics`` jitted (float64, default grid), time per evaluation after compilation;
2. ``jax.grad`` of the front mean damper power with respect to every vehicle leaf, speed and
   gd (jitted), time per gradient; also the full Jacobian of all metrics (``jax.jacfwd``);
3. the same for the quarter car;
4. ``simulate`` (the Monte-Carlo engine, default float32 and float64) of the same vehicle,
   100 s per realisation (+ the default 2 s warm-up), with seeds=1 and seeds=128, wall time
   per realisation after compilation, and the standard error it reaches on the mean power.

Everything is measured in the same run. The table and the machine info are printed and
written into ``benchmarks/RESULTS.md`` between ``<!-- bench_spectral -->`` markers (other
sections are left alone).
"""

from __future__ import annotations

import os
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import ehsa_jax  # noqa: E402
from ehsa_jax import spectral_metrics  # noqa: E402
from ehsa_jax._spectral import N_FREQ  # noqa: E402
from _machine import machine_info  # noqa: E402  (benchmarks/_machine.py)
from _results import RESULTS, bench_parser, write_results  # noqa: E402  (benchmarks/_results.py)

SPEED = 60.0 / 3.6
GD = 64e-6


def log(*a):
    print(*a, flush=True)


def timed(fn, reps: int):
    """(first call s, best of ``reps`` further calls s, last result); blocks on the result."""
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn())
    first = time.perf_counter() - t0
    best = np.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t0)
    return first, best, out


def f64(tree):
    return jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), tree)


def main(argv=None):
    ap = bench_parser(__doc__, "fewer repetitions, 10-s Monte Carlo runs (scaled)")
    args = ap.parse_args(argv)
    reps = 3 if args.quick else 20
    mc_reps = 1 if args.quick else 2
    mc_dur = 10.0 if args.quick else 100.0
    info = machine_info()
    log("# ehsa_jax spectral benchmark" + (" (--quick)" if args.quick else ""))
    for k, v in info.items():
        log(f"  {k:12s} {v}")
    log("  load average %.2f %.2f %.2f" % os.getloadavg())
    t_start = time.perf_counter()
    loads = [os.getloadavg()[0]]
    car = ehsa_jax.sunswift_vii("linear")
    quarter = ehsa_jax.QuarterCar.from_full(car, "front")
    rows, notes = [], []

    # 1-3. spectral: evaluation, gradient, Jacobian (float64, default grid)
    for label, veh in (("full car", car), ("quarter car", quarter)):
        v = f64(veh)
        ev = jax.jit(lambda v, u, g: spectral_metrics(v, u, g))
        gr = jax.jit(jax.grad(lambda v, u, g: spectral_metrics(v, u, g)["power_mean_W"][0], argnums=(0, 1, 2)))
        jac = jax.jit(jax.jacfwd(lambda v, u, g: spectral_metrics(v, u, g), argnums=(0, 1, 2)))
        n_leaves = len(jax.tree.leaves(v)) + 2
        c_e, t_e, out = timed(lambda: ev(v, SPEED, GD), reps)
        c_g, t_g, _ = timed(lambda: gr(v, SPEED, GD), reps)
        c_j, t_j, _ = timed(lambda: jac(v, SPEED, GD), max(3, reps // 2))
        n_out = sum(int(np.size(x)) for x in out.values())
        log(f"\n[spectral, {label}] n_freq {N_FREQ}: evaluation {1e3 * t_e:.2f} ms (first call {c_e:.2f} s), "
            f"gradient wrt {n_leaves} inputs {1e3 * t_g:.2f} ms (first {c_g:.2f} s), "
            f"Jacobian {n_out} x {n_leaves} {1e3 * t_j:.2f} ms (first {c_j:.2f} s); "
            f"front mean power {float(out['power_mean_W'][0]):.4f} W")
        rows.append((f"spectral {label}: all metrics, float64", "exact", 1e3 * t_e, c_e))
        rows.append((f"spectral {label}: grad of P_FL wrt {n_leaves} inputs", "exact", 1e3 * t_g, c_g))
        rows.append((f"spectral {label}: Jacobian {n_out} x {n_leaves}", "exact", 1e3 * t_j, c_j))
        if label == "full car":
            p_exact = float(out["power_mean_W"][0])
            t_eval_full, t_grad_full = t_e, t_g

    loads.append(os.getloadavg()[0])

    # 4. Monte Carlo of the same vehicle, same run
    scale = 100.0 / mc_dur
    mc = {}
    for dtype in ("float32", "float64"):
        for n in (1, 128):
            call = lambda n=n, dtype=dtype: ehsa_jax.simulate(car, SPEED, GD, seeds=n, duration=mc_dur, dtype=dtype, control_variate=False)  # noqa: E731
            t0 = time.perf_counter()
            r = call()
            first = time.perf_counter() - t0
            best = np.inf
            for _ in range(mc_reps):
                t0 = time.perf_counter()
                r = call()
                best = min(best, time.perf_counter() - t0)
            per = 1e3 * best / n * scale
            p = r.mean("power_mean_W")[0]
            sem = r.sem("power_mean_W")[0]
            acc = (f"P_FL {p:.3f} +- {sem:.3f} W ({100 * sem / p_exact:.2f} %), "
                   f"{100 * (p / p_exact - 1):+.2f} % from exact") if n > 1 else f"P_FL {p:.3f} W (one road)"
            log(f"\n[simulate {dtype}, {n} seed{'s' if n > 1 else ''} x {mc_dur:g} s] first call {first:.2f} s, "
                f"best {best:.3f} s -> {per:.1f} ms per 100-s realisation{' (scaled)' if scale != 1 else ''}; {acc}")
            rows.append((f"simulate full car, {dtype}, seeds={n}", acc, per, first - best))
            mc[(dtype, n)] = (per, sem / p_exact, best)
    per128, sem128, wall128 = mc[("float32", 128)]
    per1 = mc[("float32", 1)][0]
    ms_e = 1e3 * t_eval_full
    notes.append(f"one spectral evaluation of the full car ({ms_e:.1f} ms, all metrics, grid-converged to < 1e-5) "
                 f"costs {per128 / ms_e:.1f}x less than one 100-s Monte-Carlo realisation inside a 128-seed "
                 f"float32 batch ({per128:.1f} ms) and {per1 / ms_e:.0f}x less than a lone realisation ({per1:.0f} ms)")
    notes.append(f"for its precision: 128 seeds x 100 s (float32, {128 * per128 / 1e3:.1f} s of run time) give the "
                 f"front mean power to a standard error of {100 * sem128:.2f} %; the spectral value is exact, "
                 f"{128 * per128 / ms_e:.0f}x faster; its gradient with respect to all 22 inputs costs "
                 f"{1e3 * t_grad_full:.1f} ms")
    total = time.perf_counter() - t_start
    loads.append(os.getloadavg()[0])
    notes.append(f"1-min load average during the run {min(loads):.1f} .. {max(loads):.1f} "
                 f"({os.cpu_count()} logical cores; other jobs share the machine, so times are noisy)")
    log(f"\n  load average %.2f %.2f %.2f; benchmark wall time {total:.0f} s" % os.getloadavg())

    table = ["| case | accuracy | ms per evaluation / per 100-s realisation | first call - best, s (compile) |",
             "|---|---|---:|---:|"]
    for name, acc, ms, comp in rows:
        table.append(f"| {name} | {acc} | {ms:,.2f} | {comp:.2f} |")
    log("\n" + "\n".join(table))
    for n in notes:
        log(f"- {n}")
    if not args.no_write:
        write_section(info, table, notes, args.quick, total, mc_dur)
        log(f"\nwrote {RESULTS}")


def write_section(info, table, notes, quick, total, mc_dur):
    body = [
        "`python benchmarks/bench_spectral.py" + (" --quick" if quick else "") + "`: Sunswift VII with its linear "
        f"dampers, 60 km/h, Gd = 64e-6 m^3, Wk iso2631. Spectral: jitted `spectral_metrics` (float64, "
        f"{N_FREQ} frequencies), time per call after compilation (best of the repeated calls); the gradient "
        "is `jax.grad` of the front mean damper power with respect to every vehicle leaf, speed and gd. "
        f"Monte Carlo: `simulate` of the same vehicle, {mc_dur:g} s measured (+2 s warm-up) per realisation"
        + (" scaled to 100 s" if mc_dur != 100.0 else "") + ", time per realisation, in the same run.",
        "",
        *table,
        "",
        *[f"- {n}" for n in notes],
        f"- benchmark wall time {total:.0f} s",
    ]
    write_results("bench_spectral", "spectral", body, info=info, quick=quick)


if __name__ == "__main__":
    main()
