"""``solve.xla_options``: the XLA options in force reach the programs the package compiles
itself (the Monte-Carlo run, the sensitivity Jacobian; the design solve:
``tests/analysis/test_design_optimum.py``), change results only at rounding level, and are
scoped to the context."""

import numpy as np
import pytest
from helpers import quarter

import ehsa_jax as ej
from ehsa_jax.solve import compiler_options, xla_options

CAR = quarter()
BAD = {"xla_no_such_option_for_this_test": True}
TINY = dict(seeds=2, duration=0.2, warmup=0.05)


def test_options_are_scoped_and_checked():
    assert compiler_options() is None
    with xla_options({"xla_backend_optimization_level": 2}):
        with xla_options({"xla_cpu_enable_fast_math": False}):
            assert compiler_options() == {"xla_backend_optimization_level": 2, "xla_cpu_enable_fast_math": False}
        assert compiler_options() == {"xla_backend_optimization_level": 2}
    assert compiler_options() is None
    for bad in ({"backend_optimization_level": 2}, [("xla_x", 1)], {1: 2}, {"xla_backend_optimization_level": [2]}):
        with pytest.raises(TypeError, match="options"):
            with xla_options(bad):
                pass


@pytest.mark.parametrize("entry", ["simulate", "sensitivity"])
def test_every_compiled_program_gets_the_options(entry):
    """An option XLA does not know fails the compile: so it reached the program."""
    calls = {
        "simulate": lambda: ej.simulate(CAR, 16.7, 64e-6, **TINY),
        "sensitivity": lambda: ej.sensitivity(CAR, 16.7, 64e-6, parameters=("tyre_rate",), **TINY),
    }
    with pytest.raises(Exception, match="xla_no_such_option_for_this_test"):
        with xla_options(BAD):
            calls[entry]()


def test_levels_agree_to_rounding():
    """float64 runs agree to the rounding of the road's float32 normals (measured 1-5e-8
    relative: the two levels evaluate the normals' log/sqrt/cos differently), not bit for bit."""
    a = ej.simulate(CAR, 16.7, 64e-6, seeds=8, duration=1.0, dtype="float64", control_variate=False)
    with xla_options({"xla_backend_optimization_level": 2}):
        b = ej.simulate(CAR, 16.7, 64e-6, seeds=8, duration=1.0, dtype="float64", control_variate=False)
    for k in a.metrics:
        np.testing.assert_allclose(b.metrics[k], a.metrics[k], rtol=5e-7, atol=1e-12, err_msg=k)


def test_bitwise_layout_recipe_at_the_default_level():
    """At XLA's default level a float32 column can round differently in a batch of 16 than of 8
    (measured: 1-2 of 16 columns 1 ulp apart in power_rms_W, tyre_power_W, damper velocity RMS;
    docs/scale_out.md); without XLA:CPU's fusion emitters every batch width gives the same bits
    (with simulate's CheckpointedScan; a Diffeqsolve forward run stays 1 ulp apart)."""
    car = quarter(damper=ej.sunswift_vii("table").damper_front)
    kw = dict(duration=1.0, warmup=0.25, dtype="float32")
    with xla_options({"xla_backend_optimization_level": 2, "xla_cpu_use_fusion_emitters": False}):
        one = ej.simulate(car, 40 / 3.6, 5e-5, seeds=np.arange(8), batch_size=8, control_variate=False, **kw)
        two = ej.simulate(car, 40 / 3.6, 5e-5, seeds=np.arange(16), batch_size=16, control_variate=False, **kw)
    for k in one.metrics:
        np.testing.assert_array_equal(one.metrics[k], two.metrics[k][:8], err_msg=k)
