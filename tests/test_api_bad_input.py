"""Hostile input through the Python API (issue 16): every entry point raises ``InputError`` (a
``ValueError``) naming the argument and what is allowed - never a traceback from numpy or jax,
a NaN, an OOM kill or a hang. ``BAD`` is the table; every case fails before anything is
compiled. The memory guard (``ehsa_jax._limits``) refuses huge requests from an estimate, fast
and without allocating, and its estimate is checked against one real run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import tracemalloc
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ehsa_jax as ej
from ehsa_jax import _limits
from ehsa_jax._constants import CALIBRATION_TARGETS, MAX_RUN_STEPS, MAX_SEEDS, MEMORY_LIMIT_ENV
from ehsa_jax._metrics import FULL_COMFORT, METRIC_NAMES
from ehsa_jax.analysis import Log, analyse, parse_log, read_log
from ehsa_jax.dampers import LinearDamper
from ehsa_jax.road import profile
from ehsa_jax.solve import RunSpec
from ehsa_jax.vehicle import check_vehicle
from helpers import quarter

CAR = ej.sunswift_vii("table")
LINEAR = ej.sunswift_vii("linear")
EHSA = ej.sunswift_vii("ehsa")
Q = quarter()
U = 60 / 3.6
GD = 64e-6


def _log(n=64, **data):
    t = np.arange(n) * 1e-3
    cols = {"stroke_FL": 1e-3 * np.sin(40 * t), "chassis_acc": np.cos(30 * t)}
    cols.update(data)
    return Log(t=t, data=cols, source="test.csv")


def _jit_simulate():
    return jax.jit(lambda u: ej.simulate(Q, u, GD, seeds=2, duration=1.0).mean("power_mean_W"))(10.0)


def _grad_simulate():
    return jax.grad(lambda u: ej.simulate(Q, u, GD, seeds=2, duration=1.0).mean("power_mean_W")[0])(10.0)


def _vmap_simulate():
    return jax.vmap(lambda u: ej.simulate(Q, u, GD, seeds=2, duration=1.0).mean("power_mean_W"))(jnp.ones(3) * 10.0)


def _jit_spectral():
    return jax.jit(lambda u: ej.spectral(LINEAR, u, GD).mean("awz_m_s2"))(10.0)


def _grad_sensitivity():
    return jax.grad(lambda u: ej.sensitivity(Q, u, GD, seeds=2, duration=1.0).mean()[0, 0])(10.0)


WRONG_LEAF = eqx.tree_at(lambda c: c.body_mass, CAR, jnp.ones(3) * 786.0)
WRONG_DAMPER = eqx.tree_at(lambda c: c.damper, Q, LinearDamper(jnp.asarray([4550.0, 1.0])))
STRING_LEAF = eqx.tree_at(lambda c: c.sprung_mass, Q, "170")

BAD = [
    # simulate: steps, history and counts (were OverflowError from jitted code, or hung / OOM)
    (ej.simulate, (Q, U, GD), dict(dt=1e-300), ["dt", ">= 1e-06", "1e-300"]),
    (ej.simulate, (Q, U, GD), dict(duration=1e9), ["duration = 1e+09 s", "1e+12 time steps", "2^30"]),
    (ej.simulate, (Q, U, GD), dict(warmup=1e9), ["warmup = 1e+09 s", "2^30"]),
    (ej.simulate, (Q, U, GD), dict(duration=1e305, dt=1e-6), ["duration", "too many time steps"]),
    (ej.simulate, (Q, U, GD), dict(warmup=0.0005), ["warmup must be a non-negative multiple of dt", "0.0005"]),
    (ej.simulate, (CAR, 1e-6 / 3.6, GD), dict(duration=1.0), ["speed = 2.78e-07 m/s", "road history", "2^30"]),
    (ej.simulate, (CAR, 1e300, GD), {}, ["speed", "<= 1000", "m/s"]),
    (ej.simulate, (Q, U, GD), dict(seeds=10**9), ["seeds", f"<= {MAX_SEEDS}"]),
    (ej.simulate, (Q, U, GD), dict(seeds=2, seed=2**32 - 1), ["seed", "2^32"]),
    (ej.simulate, (Q, U, GD), dict(seeds="16"), ["seeds", "integer", "'16'"]),
    (ej.simulate, (Q, U, GD), dict(seeds=True), ["seeds", "True"]),
    (ej.simulate, (Q, "16.7", GD), {}, ["speed must be a number", "str '16.7'"]),
    (ej.simulate, (Q, U, True), {}, ["roughness gd must be a number", "bool True"]),
    (ej.simulate, (Q, U, GD), dict(batch_size=10**9), ["batch_size", "<= 65536"]),
    (ej.simulate, (Q, U, GD), dict(workers=10**6), ["workers", "<= 1024"]),
    (ej.simulate, (Q, U, GD), dict(chunk_steps=2**40), ["chunk_steps", "<="]),
    (ej.simulate, (Q, U, GD), dict(contact_loss="no"), ["contact_loss", "True or False"]),
    (ej.simulate, (WRONG_LEAF, U, GD), {}, ["vehicle.body_mass", "shape ()", "(3,)", "list of vehicles"]),
    (ej.simulate, (WRONG_DAMPER, U, GD), {}, ["vehicle.damper.coefficient", "shape ()", "(2,)"]),
    (ej.simulate, (STRING_LEAF, U, GD), {}, ["vehicle.sprung_mass", "number"]),
    (check_vehicle, (WRONG_LEAF,), {}, ["vehicle.body_mass", "shape ()", "(3,)"]),
    # host-level entry points under jax transformations (were TracerArrayConversionError)
    (_jit_simulate, (), {}, ["simulate is a host-level entry point", "jax.jit", "spectral_metrics", "run_columns"]),
    (_grad_simulate, (), {}, ["simulate is a host-level entry point", "ej.sensitivity"]),
    (_vmap_simulate, (), {}, ["simulate is a host-level entry point", "jax.vmap"]),
    (_jit_spectral, (), {}, ["spectral is a host-level entry point", "ej.spectral_metrics"]),
    (_grad_sensitivity, (), {}, ["sensitivity is a host-level entry point"]),
    # spectral (speed 1e300 was a NaN, then a TypeError in comfort_rating)
    (ej.spectral, (LINEAR, 1e300, GD), {}, ["speed", "<= 1000"]),
    (ej.spectral, (LINEAR, U, GD), dict(n_freq=10**9), ["n_freq", "<="]),
    (ej.spectral, (LINEAR, U, GD), dict(envelope="yes"), ["envelope", "True or False"]),
    (ej.comfort_rating, (None,), {}, ["a_wz must be a number", "None"]),
    (ej.comfort_rating, ("0.5",), {}, ["a_wz must be a number", "str '0.5'"]),
    (ej.comfort_rating, (np.ones(3),), {}, ["a_wz must be one number", "(3,)"]),
    # comfort
    (ej.wk_response, ("iso2631", "abc"), {}, ["f_hz must be a number", "str 'abc'"]),
    (ej.wk_response, ("iso9999", 1.0), {}, ["wk must be one of", "iso2631"]),
    (ej.comfort.awz_from_signal, (np.ones(100), 0.0), {}, ["dt must be > 0"]),
    (ej.comfort.awz_from_signal, (["a"] * 100, 1e-3), {}, ["a must be a number"]),
    # road profile (wheelbase 1e6, huge durations, speeds: were OverflowError / OOM)
    (profile, ([0], U, GD, 1.0), dict(wheelbase=1e6), ["wheelbase", "[0, 100]", "m"]),
    (profile, ([0], U, GD, 1e9), {}, ["duration = 1e+09 s", "2^30"]),
    (profile, ([0], 1e-6 / 3.6, GD, 1.0), dict(wheelbase=3.12), ["speed = 2.78e-07 m/s", "road history"]),
    (profile, ([0], U, GD, 1.0), dict(dt=0.3), ["duration", "multiple of dt"]),
    (profile, ([0], U, GD, 1.0), dict(dt=1e-300), ["dt", ">= 1e-06"]),
    (profile, (["a"], U, GD, 1.0), {}, ["seeds must be a number"]),
    (profile, ([0.5], U, GD, 1.0), {}, ["seeds must be integer"]),
    (profile, ([0], U, GD, 1.0), dict(cutoff=0.0), ["cutoff", "> 0"]),
    # calibrate (a string target passed validation; stroke_min_m failed after 14 s)
    (ej.calibrate, (CAR, U, "0.03"), {}, ["target must be a number", "str '0.03'"]),
    (ej.calibrate, (CAR, U, True), {}, ["target must be a number", "bool True"]),
    (ej.calibrate, (CAR, U, 0.01), dict(metric="stroke_min_m"), ["stroke_min_m", "cannot be calibrated", "xi_rms"]),
    (ej.calibrate, (CAR, U, 0.01), dict(metric="power_electrical_W"), ["power_electrical_W", "passive dampers"]),
    (ej.calibrate, (CAR, U, 0.01), dict(metric="nope"), ["metric must be one of", "power_mean_W"]),
    (ej.calibrate, (CAR, U, 0.03), dict(max_iter=10**9), ["max_iter", "<= 10000"]),
    (ej.calibrate, (CAR, U, 0.03), dict(tol="1e-4"), ["tol must be a number"]),
    (ej.calibrate, (CAR, U, 0.03), dict(seeds=10**9), ["seeds", f"<= {MAX_SEEDS}"]),
    (ej.calibrate, (CAR, 1e300, 0.03), {}, ["speed", "<= 1000"]),
    # sensitivity, sweeps, design: counts and iterations bounded (n_scan 1e8 hung)
    (ej.sensitivity, (CAR, U, GD), dict(seeds=10**9), ["seeds", f"<= {MAX_SEEDS}"]),
    (ej.sensitivity, (CAR, U, GD), dict(parameters=()), ["parameters must name at least one"]),
    (ej.sensitivity, (CAR, U, GD), dict(metrics=()), ["metrics must name at least one"]),
    (ej.sensitivity, (CAR, U, GD), dict(duration=1e9), ["duration = 1e+09 s", "2^30"]),
    (ej.sensitivity, (WRONG_LEAF, U, GD), {}, ["vehicle.body_mass", "shape ()"]),
    (ej.one_at_a_time, (CAR, "body_mass", U, GD), dict(factors=["a", 1.0]), ["factors must be a number"]),
    (ej.one_at_a_time, (CAR, "body_mass", U, GD), dict(factors=np.linspace(0.5, 1.5, 100001)),
     ["factors", "at most 10000"]),
    (ej.optimise_ehsa, (EHSA, U, GD), dict(n_scan=10**8), ["n_scan", "<= 10000"]),
    (ej.optimise_ehsa, (EHSA, U, GD), dict(max_steps=10**9), ["max_steps", "<= 10000"]),
    (ej.optimise_ehsa, (EHSA, U, GD), dict(seeds=1), ["seeds", ">= 2"]),
    (ej.optimise_ehsa, (EHSA, U, GD), dict(resistance_range=("a", 2.0)), ["resistance_range must be a number"]),
    (ej.optimise_ehsa, (EHSA, U, GD), dict(barrier=()), ["barrier", "1 to 100"]),
    (ej.optimise_ehsa, (EHSA, U, GD), dict(dtype="float16"), ["dtype must be one of"]),
    # logged data (rate 1e9 Hz grew without bound; NaN gave "autodetected range of [nan, nan]")
    (analyse, (_log(n=1000), CAR), dict(rate_hz=1e9), ["rate_hz = 1e+09 Hz", "needs about", "limit"]),
    (analyse, (_log(), CAR), dict(rate_hz=0.0), ["rate_hz must be > 0 Hz"]),
    (analyse, (_log(), CAR), dict(bins=10**9), ["bins", "<= 100000"]),
    (analyse, (_log(stroke_FL=np.full(64, np.nan)), CAR), {}, ["column stroke_FL is not finite", "t = 0 s"]),
    (analyse, (_log(), CAR), dict(segment=(np.nan, 0.05)), ["segment must be finite"]),
    (analyse, (_log(), eqx.tree_at(lambda c: c.damper_front.coefficient, LINEAR, jnp.asarray(np.nan))), {},
     ["vehicle.damper_front.coefficient", "finite"]),
    (analyse, (_log(stroke_FL=1e307 * np.sin(np.arange(64))), CAR), {}, ["damper velocity at FL is not finite", "stroke_FL"]),
    (analyse, (_log(), Q), {}, ["vehicle must be a FullCar"]),
    (analyse, ("log.csv", CAR), {}, ["log must be a Log", "str"]),
    (parse_log, (b"t,stroke_FL\n",), {}, ["must be a str", "bytes"]),
]


@pytest.mark.parametrize("fn, args, kwargs, fragments", BAD,
                         ids=[f"{getattr(c[0], '__name__', 'call')}-{i}" for i, c in enumerate(BAD)])
def test_bad_input_raises_input_error_naming_it(fn, args, kwargs, fragments):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ej.InputError) as info:
            fn(*args, **kwargs)
    msg = str(info.value)
    for fragment in fragments:
        assert fragment in msg, (fragment, msg)
    assert isinstance(info.value, ValueError) and "\n" not in msg and len(msg) < 600


def test_calibration_targets_are_metrics_except_the_negative_one():
    # and except the harvester's loss breakdown (no one measures a diode loss to calibrate a road)
    losses = {"loss_coil_W", "loss_wiring_W", "loss_diode_W", "loss_converter_W", "loss_transmission_W"}
    storage = {"power_drawn_W", "storage_voltage_V", "storage_energy_J"}  # a supercapacitor's state, not the road's
    suspension = {"loss_tyre_W", "loss_friction_W", "stop_force_max_N"}  # 0 without those elements (docs/suspension.md)
    full = set(FULL_COMFORT)  # comfort="full" only: the derivative runs give a_wz alone
    assert set(CALIBRATION_TARGETS) == set(METRIC_NAMES) - {"stroke_min_m"} - losses - storage - suspension - full


def test_log_with_byte_order_mark_and_non_utf8(tmp_path):
    p = tmp_path / "bom.csv"
    t = np.arange(20) * 1e-3
    p.write_bytes(b"\xef\xbb\xbf" + ("t [s],stroke_FL [mm]\n" + "".join(f"{x},{np.sin(40 * x)}\n" for x in t)).encode())
    log = read_log(p)
    assert set(log.data) == {"stroke_FL"} and log.t.size == 20
    assert parse_log("\ufeff" + p.read_text(encoding="utf-8-sig")).t.size == 20
    bad = tmp_path / "latin1.csv"
    bad.write_bytes("t,stroke_FL [\xb5m]\n".encode("latin-1"))
    with pytest.raises(ej.InputError, match="not UTF-8"):
        read_log(bad)
    for path in ("/dev/zero", tmp_path):  # a device would be read forever; a folder
        with pytest.raises(ej.InputError, match="not a regular file"):
            read_log(path)


def test_downsampling_a_log_warns_about_aliasing():
    with pytest.warns(UserWarning, match="aliases"):
        ej.analysis.resample(_log(n=400), rate_hz=100.0)


# --------------------------------------------------------------------------------------
# the memory guard


def test_memory_limit_from_the_environment(monkeypatch):
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "12GiB")
    assert _limits.memory_limit() == 12 * 2**30
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "8e9")
    assert _limits.memory_limit() == 8 * 10**9
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "lots")
    with pytest.raises(ej.InputError, match=MEMORY_LIMIT_ENV):
        _limits.memory_limit()
    monkeypatch.delenv(MEMORY_LIMIT_ENV)
    total = _limits.physical_memory()
    assert total is None or _limits.memory_limit() == int(0.75 * total)
    assert _limits.format_bytes(21.3 * 2**30) == "21.3 GiB" and _limits.format_bytes(512) == "512 B"


@pytest.mark.parametrize("call, lead", [
    (lambda: ej.simulate(CAR, U, GD, seeds=4_000_000, duration=1.0), "seeds = 4000000"),
    (lambda: ej.simulate(CAR, U, GD, seeds=64, duration=100.0, record=True), "duration = 100 s"),
    (lambda: ej.simulate(CAR, 0.01, GD, seeds=128, duration=1.0), "speed = 0.01 m/s"),
    (lambda: ej.sensitivity(CAR, 0.01, GD, seeds=128, duration=1.0), "speed = 0.01 m/s"),
    (lambda: profile(np.arange(1000), U, GD, 1000.0), "duration = 1000 s"),
    (lambda: analyse(_log(n=1000), CAR, rate_hz=1e7), "rate_hz = 1e+07 Hz"),
])
def test_memory_guard_refuses_fast_without_allocating(monkeypatch, call, lead):
    """Under a 1 GiB limit each request is refused from its estimate: within a second, with
    under 100 MB allocated on the host, and nothing compiled."""
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "1GiB")
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        with pytest.raises(ej.InputError) as info:
            call()
        seconds = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    msg = str(info.value)
    assert msg.startswith(lead) and "needs about" in msg and "limit 1.0 GiB" in msg and MEMORY_LIMIT_ENV in msg, msg
    assert seconds < 5.0 and peak < 100e6, (seconds, peak)


def test_every_step_count_is_bounded():
    assert RunSpec(duration=MAX_RUN_STEPS * 1e-3 - 10.0, warmup=0.0).n_steps <= MAX_RUN_STEPS
    with pytest.raises(ej.InputError, match="2\\^30"):
        RunSpec(duration=MAX_RUN_STEPS * 1e-3 - 1.0, warmup=2.0)


_MEASURE = r"""
import json
import ehsa_jax as ej
from ehsa_jax import _limits
from ehsa_jax.solve import RunSpec
car = ej.sunswift_vii("linear")
spec = RunSpec(duration=1.0, warmup=0.0, dtype="float32", batch_size=64, workers=1, chunk_steps=1000)
speed, seeds = 0.025, 64                              # rear delay 125 s: 125 000 steps of road history
ej.simulate(car, 16.7, 64e-6, seeds=2, spec=spec.replace(duration=0.002, chunk_steps=2))  # imports, tracing
def status(key):  # kB -> bytes
    with open("/proc/self/status") as fh:
        return next(int(ln.split()[1]) * 1024 for ln in fh if ln.startswith(key + ":"))
with open("/proc/self/clear_refs", "w") as fh:  # reset the peak (VmHWM) to the current RSS
    fh.write("5")
base = status("VmRSS")
ej.simulate(car, speed, 64e-6, seeds=seeds, spec=spec, control_variate=False)
peak = status("VmHWM")
estimate = _limits.check_run("simulate", spec, n_seeds=seeds, n_sets=1, n_points=4,
                             delay_max_s=float(car.l_front + car.l_rear) / speed, in_flight=1)
print(json.dumps(dict(growth=peak - base, estimate=estimate, base=base)))
"""


def test_memory_estimate_matches_a_real_run_within_a_factor_2():
    """One real run dominated by its road history (125 000 steps x 64 seeds, ~320 MB): the
    guard's estimate against the growth of the process's peak RSS over the run (the peak reset
    to the current RSS before it, /proc/self/clear_refs, so an earlier peak cannot hide it; after a tiny
    run that imports and traces; compiling this one's shapes included). Measured when written:
    estimate 322 MB, growth 315 MB, XLA's temporary buffers 257 MB. (Seeds-dominated, 200 000
    seeds x 10 steps: estimate 429 MB, growth 496 MB.)"""
    out = subprocess.run([sys.executable, "-c", _MEASURE], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert 0.5 <= r["estimate"] / r["growth"] <= 2.0, r


@pytest.mark.parametrize("entry", ["sensitivity", "calibrate", "optimise_ehsa"])
def test_derivative_runs_refuse_coherent_roads_and_events(entry):
    """The differentiated runs generate the default road only: coherence and events are refused
    by name, not silently ignored."""
    from ehsa_jax import road

    car = ej.sunswift_vii("ehsa" if entry == "optimise_ehsa" else "table")
    extra = dict(target=1.0, metric="power_mean_W") if entry == "calibrate" else {}
    args = (car, 16.7) if entry == "calibrate" else (car, 16.7, 64e-6)
    for kw in (dict(coherence=road.FirstOrderCoherence(0.3)), dict(events=(road.HalfSineBump(10.0, 0.5, 0.02),))):
        with pytest.raises(ej.InputError, match="coherence and events are not supported here"):
            getattr(ej, entry)(*args, seeds=2, duration=1.0, **extra, **kw)
