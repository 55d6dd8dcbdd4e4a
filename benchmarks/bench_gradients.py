#!/usr/bin/env python
"""Cost of gradients through the Monte-Carlo simulator, relative to one forward run.

    python benchmarks/bench_gradients.py [--quick] [--no-write]

Sunswift VII, table dampers, 60 km/h, Gd = 64e-6 m^3, float32, one compiled batch of 64 road
seeds (one XLA program on one core), ``duration`` s per realisation + 2 s warm-up. Measured in
the same run, after compilation, best of several calls (the first four rows interleaved, so
a slow spell of the machine hits the baseline and the gradients alike):

1. forward: the metrics of every seed (the Monte-Carlo run itself, ``run_columns`` with
   ``diffeqsolve``, as ``simulate`` runs it), and the same run with the solver stepped in a
   ``lax.scan`` (``Settings.scan``, the primal of every gradient);
2. gradient: ``jax.grad`` of one scalar w.r.t. all 19 parameters (17 vehicle leaves, speed,
   gd), reverse mode, checkpointed chunks: the seed-mean front damper power (the Wk filters
   drop out of its reverse pass), and the sum of all 7 sensitivity outputs (every part of the
   model is differentiated);
3. sensitivity reverse: all 7 outputs (power, xi front/rear, a_wz CoG/front/rear) per seed
   w.r.t. all 19 parameters per seed (``mode="reverse"``: 7 backward passes one after another);
4. sensitivity forward: the same Jacobian with ``jacfwd``-style tangents (19 of them) through
   the scan (``mode="forward"``).

Memory: XLA's own accounting of each compiled program (temporary buffers) for 10 s and 100 s
(1e5 steps) runs: the checkpointed reverse pass keeps one chunk of steps plus one carry per
chunk, so it grows only by the per-chunk carries.
Results are printed and written into ``benchmarks/RESULTS.md`` between ``<!-- bench_gradients -->``.
"""

from __future__ import annotations

import argparse
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import ehsa_jax as ej
import ehsa_jax.analysis._parameters as P  # the column problem's internals: the compiled programs timed one by one
import ehsa_jax.analysis._problem as S
from ehsa_jax.solve import CheckpointedScan, Diffeqsolve, RunSpec
from _results import write_results  # noqa: E402  (benchmarks/_results.py)

N_SEEDS = 64


def problem(car, duration, forward_mode=False, scan=True):
    """The column problem of 64 seeds; ``scan``: the gradients' ``CheckpointedScan`` (tangents of
    either mode go through its scan), else ``Diffeqsolve`` (what simulate runs)."""
    spec = RunSpec(duration=duration, dt=1e-3, warmup=2.0, wk="iso2631", road_cutoff=0.01, dtype="float32",
                   chunk_steps=1000)
    setup = S.set_up(car, ej.kmh(60), 64e-6, seeds=N_SEEDS, seed=0, spec=spec,
                     integration=CheckpointedScan() if scan else Diffeqsolve())
    return setup.problem(car, ej.kmh(60), 64e-6)


def interleaved(calls, rounds):
    """Best wall time of each ``(fn, args)`` over ``rounds`` rounds that call each once."""
    for fn, args in calls:
        jax.block_until_ready(fn(*args))
    best = [np.inf] * len(calls)
    for _ in range(rounds):
        for i, (fn, args) in enumerate(calls):
            t0 = time.perf_counter()
            jax.block_until_ready(fn(*args))
            best[i] = min(best[i], time.perf_counter() - t0)
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args()
    duration, reps = (5.0, 1) if a.quick else (20.0, 2)
    car = ej.sunswift_vii("table")
    names = P.parameter_names(car)
    outputs = P.output_points(car, P.DEFAULT_METRICS)
    p_mc = problem(car, duration, scan=False)  # what simulate runs: diffeqsolve's loop
    p_rev, p_fwd = problem(car, duration), problem(car, duration, forward_mode=True)
    n_p = len(names)

    forward = eqx.filter_jit(lambda pb: S.column_metrics(pb, names, jnp.zeros((n_p, N_SEEDS), jnp.float32)))

    @eqx.filter_jit
    def grad_scalar(pb):
        def f(theta):
            m, _ = S.column_metrics(pb, names, theta)
            return jnp.mean(0.5 * (m["power_mean_W"][0] + m["power_mean_W"][1]))
        return jax.grad(f)(jnp.zeros((n_p, N_SEEDS), jnp.float32))

    @eqx.filter_jit
    def grad_all(pb):  # a scalar that needs every part of the model: power, xi and the Wk filters
        def f(theta):
            m, _ = S.column_metrics(pb, names, theta)
            return jnp.sum(jnp.mean(P.reduce_outputs(m, outputs, True), axis=1))
        return jax.grad(f)(jnp.zeros((n_p, N_SEEDS), jnp.float32))

    # the cheap rows interleaved, best of several rounds: the baseline is timed beside the
    # gradient in every round, so a slow spell of the machine hits both
    cheap = [("forward Monte-Carlo run (metrics of 64 seeds, diffeqsolve as in simulate)", forward, (p_mc,)),
             ("forward run, solver steps in lax.scan (the gradient's primal)", forward, (p_rev,)),
             ("gradient of one scalar (mean front damper power) w.r.t. 19 parameters (reverse)", grad_scalar, (p_rev,)),
             (f"gradient of one scalar using all {len(outputs)} outputs (power, xi, a_wz) w.r.t. 19 parameters",
              grad_all, (p_rev,))]
    times = interleaved([(fn, args) for _, fn, args in cheap], 3 * reps + 1)
    rows = [(label, t) for (label, _, _), t in zip(cheap, times)]
    t_fwd = rows[0][1]
    rows.append((f"sensitivity, {len(outputs)} outputs x {n_p} parameters per seed, reverse",
                 interleaved([(S.jacobian, (p_rev, names, outputs, "reverse"))], reps)[0]))
    rows.append((f"sensitivity, {len(outputs)} outputs x {n_p} parameters per seed, forward (ForwardMode)",
                 interleaved([(S.jacobian, (p_fwd, names, outputs, "forward"))], reps)[0]))

    mem = []
    for dur in (10.0, 100.0):
        for label, fn, pb, extra in (
            ("forward (diffeqsolve)", forward, problem(car, dur, scan=False), ()),
            ("grad (reverse)", grad_scalar, problem(car, dur), ()),
            ("sensitivity reverse", S.jacobian, problem(car, dur), (names, outputs, "reverse")),
            ("sensitivity forward", S.jacobian, problem(car, dur, True), (names, outputs, "forward")),
        ):
            ma = fn.lower(pb, *extra).compile().compiled.memory_analysis()
            mem.append((label, int(dur / 1e-3), (ma.temp_size_in_bytes + ma.output_size_in_bytes) / 2**20))

    steps = N_SEEDS * (duration + 2.0) / 1e-3
    lines = [f"`python benchmarks/bench_gradients.py{' --quick' if a.quick else ''}`: {N_SEEDS} seeds x {duration:g} s "
             "(+2 s warm-up) in one compiled batch (one core), Sunswift VII table dampers, 60 km/h, Gd 64e-6 m^3, float32.", "",
             "| computation | wall (s) | / forward run | us per seed-step |", "|---|---:|---:|---:|"]
    for label, t in rows:
        lines.append(f"| {label} | {t:.3f} | {t / t_fwd:.2f} | {1e6 * t / steps:.2f} |")
    lines += ["", "XLA memory of the compiled programs (temporary + output buffers):", "",
              "| program | steps | MiB |", "|---|---:|---:|"]
    lines += [f"| {label} | {n:,} | {mb:.1f} |" for label, n, mb in mem]
    print("\n".join(lines))
    if not a.no_write:
        write_results("bench_gradients", "Gradients through the simulator", lines, quick=a.quick)

if __name__ == "__main__":
    main()
