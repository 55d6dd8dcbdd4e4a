"""Session-scoped fixtures of the study tests: each xdist worker builds them at most once,
and every in-process run compiles one program (batches of ``WIDTH`` columns)."""

import pytest
from study_helpers import SMALL, SPEEDS, python, result

import ehsa_jax as ej
from ehsa_jax import studies


@pytest.fixture(scope="session")
def table_car():
    return ej.sunswift_vii("table")


@pytest.fixture(scope="session")
def study(table_car, tmp_path_factory):
    """A finished cut-off study (3 speeds x 2 chunks of 4 seeds x 5 s) and its folder."""
    out = tmp_path_factory.mktemp("cutoff")
    res = studies.cutoff_study(table_car, SPEEDS, seeds=8, chunk_seeds=4, out=out, **SMALL)
    return res, out


@pytest.fixture(scope="session")
def cache(tmp_path_factory):
    """A compilation cache shared by the subprocesses of a worker."""
    return tmp_path_factory.mktemp("jax-cache")


@pytest.fixture(scope="session")
def reference(tmp_path_factory, cache):
    """The subprocess study (6 seeds in chunks of 2, 1 device, batches of up to 128)."""
    return result(python([tmp_path_factory.mktemp("ref") / "study", 128], cache))
