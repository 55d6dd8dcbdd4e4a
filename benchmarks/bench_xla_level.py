#!/usr/bin/env python
"""Compile time against run time at XLA's optimisation levels 0 and 2, with and without XLA:CPU's
fusion emitters (``solve.xla_options``).

    python benchmarks/bench_xla_level.py [--quick]

For each program and option set, in a fresh process with the compilation cache off: the first call
(trace, compile and run) and the second call (run only) at level 2 (XLA's default) and at
level 0; compile = first - second (tracing and lowering included). Programs: ``simulate`` of the linear Sunswift VII, 2 parameter sets x 64 seeds x
20 s, float64; ``sensitivity`` of the table-damper car, forward mode, 4 seeds x 5 s, float64.
Writes its section of ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

os.environ["EHSA_JAX_CACHE_DIR"] = "off"  # every first call compiles

import jax  # noqa: E402
import numpy as np  # noqa: E402
from _results import write_results  # noqa: E402

import ehsa_jax as ej  # noqa: E402

jax.config.update("jax_enable_x64", True)


CONFIGS = [  # (label, options)
    ("level 2 (default)", {"xla_backend_optimization_level": 2}),
    ("level 0", {"xla_backend_optimization_level": 0}),
    ("level 2, no fusion emitters", {"xla_backend_optimization_level": 2, "xla_cpu_use_fusion_emitters": False}),
    ("level 0, no fusion emitters (the test suite)", {"xla_backend_optimization_level": 0, "xla_cpu_use_fusion_emitters": False}),
]


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="shorter runs (a check of the script)")
    ap.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--config", type=int, default=0, help=argparse.SUPPRESS)
    a = ap.parse_args()
    dur, sdur = (2.0, 1.0) if a.quick else (20.0, 5.0)
    lin, tab = ej.sunswift_vii("linear"), ej.sunswift_vii("table")
    u, gd = ej.kmh(60), 64e-6
    programs = {
        f"simulate, linear full car, 2 sets x 64 seeds x {dur:g} s, float64":
            lambda: ej.simulate([lin, lin], np.full(2, u), np.full(2, gd), seeds=64, duration=dur, dtype="float64",
                                control_variate=False),
        f"sensitivity, table dampers, forward mode, 4 seeds x {sdur:g} s, float64":
            lambda: ej.sensitivity(tab, u, gd, seeds=4, duration=sdur, warmup=1.0, dtype="float64", mode="forward"),
    }
    if a.one is not None:  # a child process: one program with one option set
        name = list(programs)[a.one]
        with ej.solve.xla_options(CONFIGS[a.config][1]):
            first, second = timed(programs[name]), timed(programs[name])
        print(json.dumps(dict(first=first, second=second)))
        return
    rows = ["| program | XLA options | first call, s | second call (run), s | compile, s |", "|---|---|---|---|---|"]
    for k, name in enumerate(programs):
        for c, (label, _) in enumerate(CONFIGS):
            cmd = [sys.executable, __file__, "--one", str(k), "--config", str(c)] + (["--quick"] if a.quick else [])
            r = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1])
            rows.append(f"| {name} | {label} | {r['first']:.2f} | {r['second']:.2f} | {r['first'] - r['second']:.2f} |")
            print(rows[-1], flush=True)
    body = ["`python benchmarks/bench_xla_level.py" + (" --quick`" if a.quick else "`"), "", *rows, "",
            "Level 0 (`XLA_FLAGS=--xla_backend_optimization_level=0`, or `ej.solve.xla_options`) saves "
            "little compile time and runs the programs several times slower: the default suits real "
            "studies. Without the fusion emitters (`xla_cpu_use_fusion_emitters: False`) XLA:CPU "
            "compiles faster; it contracts multiply-adds into FMAs differently in a batch's vector "
            "and remainder loops, so a column's results then depend on the batch width at ~1e-10 "
            "(float64): not the default, because studies promise bitwise layout invariance "
            "(docs/scale_out.md)."]
    write_results("bench_xla_level", "XLA optimisation level: compile vs run", body, quick=a.quick)


if __name__ == "__main__":
    main()
