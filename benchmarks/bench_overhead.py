#!/usr/bin/env python
"""Host-side fixed cost of one ``ehsa_jax.simulate`` call.

    python benchmarks/bench_overhead.py [--reps N]

A warm (already compiled) 4-seed, 2-s run of the Sunswift VII (table dampers, 60 km/h, Gd
64e-6 m^3, float32), median wall time per call, against the compiled program called alone on
the same inputs: the difference is what ``simulate`` adds on the host (input checks, vehicle
set-up, the RK4 stability probe, seed keys, batching, result assembly). The two are timed in
alternation and the fixed cost is the median of the per-pair differences (so a change in the
machine's load between them does not enter it). Target (issue 15): at most 5 ms. Writes its
section of ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import argparse
import importlib
import time

import jax
import jax.numpy as jnp
import numpy as np
from _results import write_results

import ehsa_jax as ej
from ehsa_jax.road import history_length

sim = importlib.import_module("ehsa_jax._simulate")  # its internals: the batch the call compiles


def timed(fn) -> float:
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=100)
    a = ap.parse_args()
    car = ej.sunswift_vii("table")
    kw = dict(seeds=4, duration=2.0)
    ej.simulate(car, ej.kmh(60), 64e-6, control_variate=False, **kw)  # compile
    # the compiled program of the run, called alone on the same inputs
    spec = ej.solve.RunSpec(duration=2.0)
    vehicle, p = sim._stack_vehicles(car, np.asarray(ej.kmh(60)), np.asarray(64e-6))
    cols = sim._columns(vehicle, p, np.asarray(ej.kmh(60)), np.asarray(64e-6), np.arange(4), spec.envelope)
    wkf, _ = sim._set_up(vehicle, p, spec, jnp.float32)
    cfg = sim.Settings.of(spec, history_length(float(np.max(cols.delay)), spec.dt, 0))
    width = ej.solve.batch_width(cols.n, spec.batch_size)  # whole lanes, as simulate pads them
    take = np.arange(width).clip(max=cols.n - 1)
    batch = sim._batch(vehicle, p, cols, take, spec, wkf, jnp.float32, 0, sim._run_settings(cfg, spec), width)
    fn = sim.compiled_run(*batch)
    pairs = np.array([(timed(lambda: ej.simulate(car, ej.kmh(60), 64e-6, control_variate=False, **kw).metrics["power_mean_W"]),
                       timed(lambda: fn(*batch))) for _ in range(a.reps)])
    t_call, t_compiled = np.median(pairs, axis=0)
    fixed = np.median(pairs[:, 0] - pairs[:, 1])
    q1, q3 = np.percentile(pairs[:, 0] - pairs[:, 1], [25, 75])
    line = (f"simulate, 4 seeds x 2 s, warm: {1e3 * t_call:.2f} ms per call; compiled program alone: "
            f"{1e3 * t_compiled:.2f} ms; host-side fixed cost: {1e3 * fixed:.2f} ms (median of {a.reps} "
            f"alternating pairs, quartiles {1e3 * q1:.2f}-{1e3 * q3:.2f} ms; {jax.devices()[0].platform}; target 5 ms)")
    print(line)
    write_results("bench_overhead", "host-side fixed cost of a `simulate` call (`bench_overhead.py`)",
                  [f"`python benchmarks/bench_overhead.py --reps {a.reps}`", "", line])


if __name__ == "__main__":
    main()
