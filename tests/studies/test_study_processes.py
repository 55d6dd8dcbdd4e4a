"""A study's results do not depend on the number of devices or the batch size, survive a kill
and resume, and can be shared by jax.distributed processes (docs/scale_out.md); each run in
a fresh Python process."""

import json
import os
import socket
import subprocess
import sys
import time

from helpers import default_codegen_env
from study_helpers import REPO, python, result, same

DISTRIBUTED = """
import json, os, sys
import jax
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_compilation_cache_dir", os.environ["STUDY_TEST_CACHE"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
port, pid, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
jax.distributed.initialize(coordinator_address=f"localhost:{port}", num_processes=2, process_id=pid,
                           initialization_timeout=120)
import numpy as np
import ehsa_jax as ej
from ehsa_jax import studies
from jax.experimental import multihost_utils
car = ej.sunswift_vii("table")
speeds = np.array([20.0, 60.0, 140.0]) / 3.6
kw = dict(seeds=6, chunk_seeds=2, duration=5.0, dtype="float64", out=out, progress=False)
mine = studies.cutoff_study(car, speeds, process_index=jax.process_index(), process_count=jax.process_count(), **kw)
multihost_utils.sync_global_devices("every chunk written")
if jax.process_index() == 0:
    r = studies.cutoff_study(car, speeds, **kw)  # the merge: nothing left to simulate
    data = {k: np.asarray(v).tolist() for k, v in r.data.items() if k != "violation_hi"}
    data["seeds"] = r.seeds.tolist()
    print(json.dumps({"calls": r.run["simulate_calls"], "mine": mine.run["chunks_computed"], "data": data}))
jax.distributed.shutdown()
"""


def test_results_do_not_depend_on_devices_or_batch_size(reference, cache, tmp_path):
    two = result(python([tmp_path / "study", 2], cache, devices=2))  # batches of 4 columns, not 6
    assert reference["devices"] == 1 and two["devices"] == 2
    same(two["data"], reference["data"])


def test_killed_study_resumes_to_identical_results(reference, cache, tmp_path):
    out = tmp_path / "study"
    proc = python([out, 128], cache)
    first = out / "chunks" / "chunk_00000.npz"
    t0 = time.time()
    while not first.exists() and proc.poll() is None and time.time() - t0 < 600:
        time.sleep(0.01)
    proc.kill()
    proc.communicate()
    done = sorted((out / "chunks").glob("chunk_*.npz"))
    assert first in done and len(done) < 3, done  # killed after the first chunk, before the last
    resumed = result(python([out, 128], cache))
    assert resumed["calls"] > 0
    same(resumed["data"], reference["data"])


def test_jax_distributed_processes_share_a_study(reference, cache, tmp_path):
    """docs/scale_out.md: two jax.distributed processes each take their chunks; the merge is
    the single-process result."""
    with socket.socket() as sock:
        sock.bind(("localhost", 0))
        port = sock.getsockname()[1]
    env = default_codegen_env(dict(os.environ, STUDY_TEST_CACHE=str(cache)))
    env["XLA_FLAGS"] += " --xla_force_host_platform_device_count=1"
    procs = [subprocess.Popen([sys.executable, "-c", DISTRIBUTED, str(port), str(i), str(tmp_path / "study")], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO) for i in (0, 1)]
    outs = [p.communicate(timeout=600) for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err[-3000:]
    merged = json.loads(outs[0][0].strip().splitlines()[-1])
    assert merged["calls"] == 0 and 1 <= merged["mine"] < 3  # process 0: chunks 0 and 2
    same(merged["data"], reference["data"])
