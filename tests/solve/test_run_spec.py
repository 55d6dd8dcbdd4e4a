"""The one run specification (solve.RunSpec / run_spec): validated once, naming the bad field;
the entry points take it as ``spec=`` and keep the older keywords."""

import dataclasses

import numpy as np
import pytest

import ehsa_jax as ej
from ehsa_jax.solve import RunSpec, run_spec
from helpers import quarter


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(duration=-1.0), "duration"),
        (dict(dt=0.0), "dt"),
        (dict(warmup=-0.5), "warmup"),
        (dict(wk="nope"), "wk"),
        (dict(road_cutoff=0.0), "road_cutoff"),
        (dict(awz_limit=-1.0), "awz_limit"),
        (dict(dtype="float16"), "dtype"),
        (dict(batch_size=0), "batch_size"),
        (dict(chunk_steps=1.5), "chunk_steps"),
        (dict(workers=0), "workers"),
        (dict(duration=1.0005, dt=1e-3), "multiple of dt"),
    ],
)
def test_run_spec_rejects_bad_input_naming_the_field(kw, match):
    with pytest.raises(ej.InputError, match=match):
        RunSpec(**kw)


def test_run_spec_keywords_and_older_names():
    spec = run_spec(duration=2.0, cutoff=0.02, chunk=250)
    assert (spec.duration, spec.road_cutoff, spec.chunk_steps) == (2.0, 0.02, 250)
    assert spec.n_steps == 2000 and spec.warm_steps == 2000
    assert run_spec(spec) is spec and run_spec(spec, dt=5e-4).dt == 5e-4
    with pytest.raises(ej.InputError, match="unknown run setting.*speed_kmh"):
        run_spec(speed_kmh=3)
    with pytest.raises(ej.InputError, match="twice"):
        run_spec(cutoff=0.01, road_cutoff=0.02)
    with pytest.raises(ej.InputError, match="spec must be a RunSpec"):
        run_spec({"duration": 1.0})
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.dt = 1.0


def test_simulate_takes_a_spec_or_the_old_keywords_alike():
    car = quarter()
    spec = RunSpec(duration=0.5, warmup=0.25, chunk_steps=200)
    a = ej.simulate(car, 10.0, 16e-6, seeds=2, spec=spec)
    b = ej.simulate(car, 10.0, 16e-6, seeds=2, duration=0.5, warmup=0.25, chunk=200)
    for k in a.metrics:
        np.testing.assert_array_equal(a.metrics[k], b.metrics[k])
    assert a.inputs == b.inputs and a.inputs["duration_s"] == 0.5
    with pytest.raises(ej.InputError, match="chunk_steps"):
        ej.simulate(car, 10.0, 16e-6, seeds=2, spec=spec, chunk=0)
    with pytest.raises(ej.InputError, match="unknown run setting"):
        ej.simulate(car, 10.0, 16e-6, seeds=2, durations=1.0)
