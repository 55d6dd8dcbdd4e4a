#!/usr/bin/env python
"""Host-side fixed cost of one ``ehsa_jax.simulate`` call.

    python benchmarks/bench_overhead.py [--reps N]

A warm (already compiled) 4-seed, 2-s run of the Sunswift VII (table dampers, 60 km/h, Gd
64e-6 m^3, float32), median wall time per call, against the compiled program called alone on
the same inputs: the difference is what ``simulate`` adds on the host (input checks, vehicle
set-up, the RK4 stability probe, seed keys, batching, result assembly). Printed only.
"""

from __future__ import annotations

import argparse
import importlib
import time

import jax
import jax.numpy as jnp
import numpy as np

import ehsa_jax as ej
from ehsa_jax.road import history_length

sim = importlib.import_module("ehsa_jax._simulate")  # its internals: the batch the call compiles


def median_time(fn, reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=20)
    a = ap.parse_args()
    car = ej.sunswift_vii("table")
    kw = dict(seeds=4, duration=2.0)
    ej.simulate(car, ej.kmh(60), 64e-6, **kw)  # compile
    t_call = median_time(lambda: ej.simulate(car, ej.kmh(60), 64e-6, **kw).metrics["power_mean_W"], a.reps)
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
    t_compiled = median_time(lambda: fn(*batch), a.reps)
    print(f"simulate, 4 seeds x 2 s, warm: {1e3 * t_call:.2f} ms per call; compiled program alone: "
          f"{1e3 * t_compiled:.2f} ms; host-side fixed cost: {1e3 * (t_call - t_compiled):.2f} ms "
          f"(median of {a.reps}; {jax.devices()[0].platform})")


if __name__ == "__main__":
    main()
