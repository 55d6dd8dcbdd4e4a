"""Session-scoped fixtures of the study tests: each xdist worker builds them at most once,
and every in-process run compiles one program (batches of 16 columns: ``WIDTH`` in whole lanes).

The cut-off study of ``study`` and every run compared with it (``study_helpers.margin``, the
sweeps and re-runs in test_cutoff_study.py, test_margin.py and test_study_store.py) compile at
XLA's default level (``helpers.optimised``): run time dominated them at the suite's level 0
(test_cutoff_study.py: ~23 s of its 31 s simulating). All of them alike, so the comparisons of
the search's numbers with independent runs (rtol 1e-12, bit for bit) compare programs compiled
alike, as before."""

import fcntl
import json
import os
from pathlib import Path

import pytest
from helpers import optimised
from study_helpers import SMALL, SPEEDS, python, result

import ehsa_jax as ej
from ehsa_jax import studies


@pytest.fixture(scope="session")
def table_car():
    return ej.sunswift_vii("table")


def _shared(tmp_path_factory, worker_id):
    """The test session's folder, shared by the xdist workers (pytest's own without xdist)."""
    base = tmp_path_factory.getbasetemp()
    return base if worker_id == "master" else base.parent


@pytest.fixture(scope="session")
def study(table_car, tmp_path_factory, worker_id):
    """A finished cut-off study (3 speeds x 2 chunks of 4 seeds x 5 s) and its folder. The
    first xdist worker computes it; the other resumes it from the folder (no simulation)."""
    root = _shared(tmp_path_factory, worker_id)
    out = root / "cutoff_study"
    with open(root / "cutoff_study.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        with optimised():  # run-time bound (module docstring)
            res = studies.cutoff_study(table_car, SPEEDS, seeds=8, chunk_seeds=4, out=out, **SMALL)
    return res, out


@pytest.fixture(scope="session")
def cache():
    """The test session's persistent compilation cache (tests/conftest.py), shared by the
    subprocesses of both xdist workers: a program one of them compiled, the others load."""
    return Path(os.environ["EHSA_JAX_CACHE_DIR"])


@pytest.fixture(scope="session")
def reference(tmp_path_factory, cache, worker_id):
    """The subprocess study (6 seeds in chunks of 2, 1 device, batches of up to 128), run once
    per test session: the first xdist worker computes it, the other reads it."""
    root = _shared(tmp_path_factory, worker_id)
    done = root / "study_reference.json"
    with open(root / "study_reference.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            done.write_text(json.dumps(result(python([root / "study_reference", 128], cache))))
    return json.loads(done.read_text())
