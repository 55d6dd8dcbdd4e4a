"""A seed's cut-off does not depend on how the study is laid out, bit for bit: the batch
size (compiled batches of one or two lanes of columns), the worker threads, the seeds per chunk
file and so the order and company the columns run in; in float32 and in float64 (``solve.LANES``:
every compiled batch is a whole number of lanes, so every column goes through the same code)."""

import numpy as np
import pytest
from helpers import default_codegen, quarter

import ehsa_jax as ej
from ehsa_jax import studies
from ehsa_jax.solve import LANES, batch_width

SPEEDS2 = np.array([40.0, 100.0]) / 3.6
N_SEEDS = LANES // 2 + 1  # 2 speeds x N_SEEDS columns: more than one lane
TINY = dict(seeds=N_SEEDS, duration=1.0, warmup=0.25, tol=0.05, max_iter=8, progress=False)
LAYOUTS = {
    "batch size 1": dict(batch_size=1, chunk_seeds=N_SEEDS, workers=1),
    "batch size 3, 2 workers": dict(batch_size=3, chunk_seeds=N_SEEDS, workers=2),
    "chunks of 2 seeds, 2 workers": dict(chunk_seeds=2, workers=2),
}


def test_batch_widths_are_whole_lanes():
    assert batch_width(1, 1) == batch_width(3, 3) == batch_width(LANES, 128) == LANES
    assert batch_width(2 * N_SEEDS, 128) == 2 * LANES and batch_width(2 * N_SEEDS, 1) == LANES
    assert batch_width(1000, 128) == 128 and batch_width(1000, 100) == -(-100 // LANES) * LANES


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_cutoffs_are_bitwise_the_same_in_every_layout(dtype):
    car = quarter(damper=ej.sunswift_vii("table").damper_front)  # a nonlinear (table) damper; compiles fast
    with default_codegen():  # as users compile
        ref = studies.cutoff_study(car, SPEEDS2, dtype=dtype, chunk_seeds=N_SEEDS, workers=1, **TINY)
        others = {name: studies.cutoff_study(car, SPEEDS2, dtype=dtype, **TINY, **kw) for name, kw in LAYOUTS.items()}
    assert ref.run["batch_width"] == 2 * LANES and ref.complete  # the default batch size: one batch of 2 lanes
    assert np.all(ref.status >= 0) and np.any(ref.valid)
    for name, other in others.items():
        for k in ref.data:
            np.testing.assert_array_equal(other.data[k], ref.data[k], err_msg=f"{name}: {k}")
    assert other.run["batch_width"] == LANES and other.run["workers"] == 2  # chunks of 4 columns: one lane


def test_contact_window_is_sized_by_the_study_not_the_call():
    """With the enveloping filter the road's window history is sized by the lowest speed: a
    study passes its own (``speed_min``), so a column does not depend on the speeds beside it
    (without it: 3e-5 relative apart in float32)."""
    car = quarter(damper=ej.sunswift_vii("table").damper_front)
    spec = ej.solve.run_spec(duration=0.5, warmup=0.1, dtype="float32", envelope=True)
    u = np.array([60.0, 10.0]) / 3.6
    alone, _, _ = studies.simulate_columns(car, u[:1], [5e-5], [0], spec, LANES, speed_min=u[1])
    beside, _, _ = studies.simulate_columns(car, u, [5e-5, 5e-5], [0, 0], spec, LANES, speed_min=u[1])
    for k in alone:
        np.testing.assert_array_equal(alone[k][0], beside[k][0], err_msg=k)
