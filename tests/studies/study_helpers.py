"""Constants and helpers of the study tests (``import study_helpers`` from tests/studies)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from helpers import default_codegen_env, optimised

import ehsa_jax as ej
from ehsa_jax import studies

SPEEDS = np.array([20.0, 60.0, 140.0]) / 3.6
SMALL = dict(duration=5.0, dtype="float64", progress=False, batch_size=12)
WIDTH = 12  # calls padded to 12 columns (3 speeds x 4 seeds), run in batches of 16 (whole lanes): one compilation
REPO = Path(__file__).resolve().parents[2]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def margin(car, speeds, gds, seeds, **kw):
    """m and the constraint simulate reports for columns (speed_i m/s, gd_i m^3, seed_i), compiled
    as the session's ``study`` (XLA's default level, tests/studies/conftest.py)."""
    spec = ej.solve.run_spec(**{k: v for k, v in dict(SMALL, **kw).items() if k != "progress"})
    with optimised():
        metrics, violation, _ = studies.simulate_columns(car, speeds, gds, seeds, spec, WIDTH)
    return np.max(studies.margins(metrics, car), axis=-1), violation


# subprocesses (devices, kill and resume, jax.distributed): the same study in a fresh process
RUN = """
import json, os, sys
import jax
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_compilation_cache_dir", os.environ["STUDY_TEST_CACHE"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
import numpy as np
import ehsa_jax as ej
from ehsa_jax import studies
out, batch = sys.argv[1], int(sys.argv[2])
r = studies.cutoff_study(ej.sunswift_vii("table"), np.array([20.0, 60.0, 140.0]) / 3.6, seeds=6, chunk_seeds=2,
                         duration=5.0, dtype="float64", out=out, batch_size=batch, progress=False)
data = {k: np.asarray(v).tolist() for k, v in r.data.items() if k != "violation_hi"}
data["seeds"] = r.seeds.tolist()
print(json.dumps({"devices": jax.device_count(), "calls": r.run["simulate_calls"], "data": data}))
"""


def python(args, cache, devices=1, script=RUN, **kw):
    """A Python subprocess running ``script`` with ``devices`` host devices and the cache,
    compiling with XLA's default code generator (the results are compared bit for bit)."""
    env = default_codegen_env(dict(os.environ, STUDY_TEST_CACHE=str(cache)))
    env["XLA_FLAGS"] += f" --xla_force_host_platform_device_count={devices}"
    return subprocess.Popen([sys.executable, "-c", script, *map(str, args)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO, **kw)


def result(proc):
    """The JSON line a subprocess printed last (it must have exited 0)."""
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


def same(a, b):
    """Identical searches and results, bit for bit (every simulated Gd, count, status, binding,
    metric): a column's numbers do not depend on the batch layout (``solve.LANES``)."""
    assert a.keys() == b.keys()
    for k in a:
        x, y = np.asarray(a[k], dtype=float), np.asarray(b[k], dtype=float)
        np.testing.assert_array_equal(x, y, err_msg=k)
