"""Monte Carlo simulator: physics invariants and exact laws the metrics must obey."""

import numpy as np
import pytest

import ehsa_jax as ej
from ehsa_jax.dampers import TableDamper, sunswift_table
from ehsa_jax.vehicle import RideState, corner_model, stored_energy
from helpers import SIM, default_codegen, optimised, quarter, quarter_car_power, within

U = 60 / 3.6


def test_quarter_car_law_any_linear_parameters():
    """Zuo & Zhang: mean damper power = pi^2 n0^2 Gd u k_t, whatever masses, spring, damping."""
    cars = [
        quarter(),
        quarter(ms=300, mu=40, k=20000, kt=200000, c=1500),
        quarter(ms=250, mu=30, k=60000, kt=300000, c=8000, mr=1.3),
    ]
    kt = np.array([262300.0, 200000.0, 300000.0])
    with optimised():  # a long Monte-Carlo run (3 cars x 64 seeds x 50 s): XLA's default level (conftest.py)
        r = ej.simulate(cars, U, 64e-6, seeds=64, duration=50.0, cutoff=1e-3, dtype="float64", control_variate=False)
    target = quarter_car_power(U, 64e-6, kt)
    p, s = r.mean("power_mean_W")[:, 0], r.sem("power_mean_W")[:, 0]
    assert within(p, target, 0.02, s), (p / target, s / target)
    # in a quarter car everything the tyre feeds in is dissipated in the damper
    assert within(r.mean("tyre_power_W")[:, 0], target, 0.02, r.sem("tyre_power_W")[:, 0])


def test_quarter_car_law_table_damper():
    for car in (
        quarter(damper=sunswift_table("front")),
        quarter(ms=220, mu=24, k=72000, kt=255200, mr=1.09, damper=sunswift_table("rear")),
    ):
        with optimised():  # a long Monte-Carlo run: XLA's default level (conftest.py)
            r = ej.simulate(car, 40 / 3.6, 128e-6, seeds=64, duration=50.0, cutoff=1e-3, dtype="float64",
                            control_variate=False)
        target = quarter_car_power(40 / 3.6, 128e-6, float(car.tyre_rate))
        p, s = r.mean("power_mean_W")[0], r.sem("power_mean_W")[0]
        assert within(p, target, 0.02, s), (p / target, s / target)


def _energy_error(car, dt):
    """Max |E(t) - E(0) - work(0..t)| and the energy dissipated, from recorded step ends."""
    r = ej.simulate(car, U, 256e-6, seeds=1, duration=2.0, warmup=0.0, dt=dt, chunk=500,
                    dtype="float64", record=True)
    rec = r.record
    model = corner_model(car, np.float64)
    q, v = rec["q"][0].T, rec["v"][0].T  # (nq, steps)
    e = np.asarray(stored_energy(model, RideState(q, v)))
    net = np.sum(rec["ft"][0] * v[model.n_body :].T, axis=1) - np.sum(rec["power"][0], axis=1)
    work = np.concatenate([[0.0], np.cumsum(0.5 * dt * (net[1:] + net[:-1]))])
    dissipated = np.sum(rec["power"][0]) * dt
    # the online statistics are the trapezoidal integrals of the same step-end values
    assert np.allclose(r.metrics["power_mean_W"][0], rec["power"][0].mean(0), rtol=5e-3)
    return np.max(np.abs(e - e[0] - work)), dissipated


def test_energy_balance_over_a_run():
    """Tyre work into the wheels = damper dissipation + change of kinetic and spring energy,
    to the accuracy of the discretisation: the residual is small and shrinks as dt^2."""
    car = ej.sunswift_vii("table")
    err1, diss1 = _energy_error(car, 1e-3)
    err2, diss2 = _energy_error(car, 5e-4)
    assert diss1 > 100.0 and diss2 > 100.0  # hundreds of joules flow through the dampers
    assert err1 < 5e-3 * diss1, (err1, diss1)
    assert err2 < err1 / 2.5, (err1, err2)  # second order convergence of the balance


def test_linear_metrics_scale_with_sqrt_gd():
    car = ej.sunswift_vii("linear")
    kw = dict(seeds=3, duration=5.0, dtype="float64")
    a = ej.simulate(car, U, 16e-6, **kw)
    b = ej.simulate(car, U, 4 * 16e-6, **kw)
    for name, power in [("power_mean_W", 2), ("power_rms_W", 2), ("damper_velocity_rms_m_s", 1),
                        ("xi_rms", 1), ("xi_max", 1), ("stroke_min_m", 1), ("stroke_max_m", 1), ("awz_m_s2", 1)]:
        np.testing.assert_allclose(b.metrics[name], 2**power * a.metrics[name], rtol=1e-9, err_msg=name)


def test_nonlinear_metrics_do_not_scale_with_sqrt_gd():
    car = ej.sunswift_vii("table")
    kw = dict(seeds=2, duration=5.0, dtype="float64")
    a = ej.simulate(car, U, 16e-6, **kw)
    b = ej.simulate(car, U, 16 * 16e-6, **kw)
    ratio = b.metrics["damper_velocity_rms_m_s"] / a.metrics["damper_velocity_rms_m_s"]
    assert np.all(np.abs(ratio - 4) > 0.05)  # the digressive table stiffens the response


def test_same_seed_alone_or_in_batch():
    car = ej.sunswift_vii("table")
    kw = dict(duration=3.0, dtype="float64")
    with default_codegen():  # as users compile
        alone = ej.simulate(car, U, 64e-6, seeds=[5], **kw)
        batch = ej.simulate(car, U, 64e-6, seeds=[1, 2, 3, 4, 5, 6, 7], batch_size=3, chunk=700, **kw)
    for name in alone.metrics:
        np.testing.assert_allclose(batch.metrics[name][4], alone.metrics[name][0], rtol=1e-12, err_msg=name)


def test_float32_and_float64_agree():
    car = ej.sunswift_vii("table")
    kw = dict(seeds=4, duration=20.0)
    a = ej.simulate(car, U, 64e-6, dtype="float32", **kw)
    b = ej.simulate(car, U, 64e-6, dtype="float64", **kw)
    for name in ("power_mean_W", "power_rms_W", "damper_velocity_rms_m_s", "xi_rms", "xi_max", "awz_m_s2"):
        np.testing.assert_allclose(a.mean(name), b.mean(name), rtol=5e-3, err_msg=name)


def test_generator_damper_delivers_its_share_to_the_load():
    car = ej.sunswift_vii("ehsa")
    r = ej.simulate(car, U, 64e-6, seeds=2, duration=5.0, dtype="float64")
    d = car.damper_front
    share = float(d.efficiency * d.external_resistance / (d.internal_resistance + d.external_resistance))
    np.testing.assert_allclose(r.metrics["power_electrical_W"][:, :2], share * r.metrics["power_mean_W"][:, :2])
    assert np.all(r.metrics["power_mean_W"] > 0)
    passive = ej.simulate(ej.sunswift_vii("table"), U, 64e-6, seeds=2, duration=5.0, dtype="float64")
    assert np.all(passive.metrics["power_electrical_W"] == 0)


def test_constraints_are_detected_and_timed():
    car = ej.sunswift_vii("table")
    rough = ej.simulate(car, 100 / 3.6, 1024e-6, seeds=4, duration=10.0, dtype="float64")
    assert np.all(rough.metrics["xi_max"].max(axis=1) >= 1.0)
    assert set(rough.violation) <= {"xi", "stroke"} and np.all(rough.violation_time_s <= 10.0)
    smooth = ej.simulate(car, 100 / 3.6, 1e-6, seeds=2, duration=5.0, dtype="float64")
    assert np.all(smooth.violation == "none") and np.all(np.isinf(smooth.violation_time_s))
    import equinox as eqx
    tight = eqx.tree_at(lambda c: c.stroke_compression_limit, car, np.float64(1e-4))
    r = ej.simulate(tight, 100 / 3.6, 16e-6, seeds=2, duration=5.0, dtype="float64")
    assert np.all(r.violation == "stroke") and np.all(r.violation_time_s < 5.0)
    assert np.all(r.metrics["stroke_max_m"].max(axis=1) > 1e-4)
    low_limit = ej.simulate(car, 100 / 3.6, 16e-6, seeds=2, duration=5.0, awz_limit=1e-3, dtype="float64")
    assert np.all(low_limit.violation == "awz") and np.all(low_limit.violation_time_s == 5.0)


def test_contact_loss_tyre_cannot_pull():
    car = ej.sunswift_vii("table")
    r = ej.simulate(car, 100 / 3.6, 2048e-6, seeds=1, duration=3.0, contact_loss=True, dtype="float64", record=True)
    load = np.asarray(corner_model(car, np.float64).static_load)[:, 0]
    ft = r.record["ft"][0]
    assert np.all(ft >= -load - 1e-9) and np.any(np.isclose(ft, -load))
    assert r.metrics["xi_max"].max() > 1.0  # wheels leave the ground


def test_failed_seeds_are_flagged_not_averaged():
    # an active (energy-injecting) table makes the quarter car unstable: the state overflows
    bad = quarter(damper=TableDamper([-1.0, 1.0], [5000.0, -5000.0]))
    r = ej.simulate(bad, U, 16e-6, seeds=3, duration=20.0, dtype="float32")
    assert np.all(r.failed) and np.all(r.violation == "failed")
    assert np.all(np.isnan(r.metrics["power_mean_W"]))
    assert r.to_json()["n_failed"] == 3


def test_quarter_and_full_outputs_and_json():
    r = ej.simulate(ej.QuarterCar.from_full(ej.sunswift_vii("table")), U, 16e-6, seeds=3, duration=2.0)
    doc = r.to_json()
    assert list(doc["metrics"]["power_mean_W"]) == ["Q"] and list(doc["metrics"]["awz_m_s2"]) == ["Q"]
    r = ej.simulate(ej.sunswift_vii("table"), U, 16e-6, seeds=3, duration=2.0)
    doc = r.to_json()
    assert list(doc["metrics"]["awz_m_s2"]) == ["CoG", "FL", "FR", "RL", "RR"]
    assert doc["metrics"]["power_mean_W"]["FL"]["sem"] > 0


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(speed=-1.0), "speed"),
        (dict(gd=-1e-6), "roughness"),
        (dict(duration=0.0), "duration"),
        (dict(dt=0.05), "dt"),
        (dict(seeds=0), "seeds"),
        (dict(wk="iso"), "wk"),
        (dict(dtype="float16"), "dtype"),
        (dict(duration=1.0005), "multiple of dt"),
    ],
)
def test_bad_input_is_rejected_with_the_parameter_name(kw, match):
    args = dict(speed=U, gd=16e-6, seeds=2, duration=1.0)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        ej.simulate(ej.sunswift_vii("table"), args.pop("speed"), args.pop("gd"), **args)


def test_run_starts_at_rest_in_equilibrium_on_the_delayed_rear_road():
    """With no warm-up, the first step shows no start-up transient at the rear wheels either:
    their dynamic tyre force is only what one step of road motion causes, as at the front."""
    car = ej.sunswift_vii("linear")
    r = ej.simulate(car, U, 64e-6, seeds=32, duration=0.01, warmup=0.0, dtype="float64", record=True)
    model = corner_model(car, np.float64)
    tyre = np.asarray(model.tyre_rate)[:, 0] * (r.record["zg"][:, 0] - r.record["q"][:, 0, model.n_body :])
    rms = np.sqrt(np.mean(tyre**2, axis=0))  # (corners,) over seeds
    assert np.all(rms[2:] < 1.5 * rms[:2].mean()), rms  # starting on the wrong road: ~5x


_EXPORT_RUN = """
import sys
import numpy as np
import ehsa_jax as ej
from ehsa_jax._cache import enable_compilation_cache
enable_compilation_cache()
r = ej.simulate(ej.sunswift_vii("table"), 16.0, 64e-6, seeds=3, duration=0.25, warmup=0.05)
sys.stdout.write(repr({k: v.tobytes().hex() for k, v in sorted(r.metrics.items())}))
"""


def test_exported_program_gives_the_traced_results_bit_for_bit_and_survives_a_corrupt_file(tmp_path):
    """simulate's program cache (``jax.export`` beside the compilation cache): a fresh process
    that traces and exports, one that loads the stored program, and one that finds the file
    corrupt (and traces again) all give the metrics of the plain traced path, bit for bit."""
    import os
    import subprocess
    import sys

    jax_cache = tmp_path / "jax"

    def run(cache) -> str:
        env = dict(os.environ, EHSA_JAX_CACHE_DIR=str(cache), JAX_COMPILATION_CACHE_DIR=str(jax_cache))
        out = subprocess.run([sys.executable, "-c", _EXPORT_RUN], env=env, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr[-2000:]
        return out.stdout

    traced = run("off")  # no program cache: traced (the compilation cache still shared)
    exported = jax_cache / "ehsa-exported"
    assert not exported.exists()
    assert run(jax_cache) == traced  # traced, exported, stored
    files = sorted(exported.glob("*.jaxexport"))
    assert len(files) == 1
    assert run(jax_cache) == traced  # loaded: no tracing
    blob = bytearray(files[0].read_bytes())
    blob[len(blob) // 2] ^= 0xFF  # a corrupt file is traced again and rewritten
    files[0].write_bytes(bytes(blob))
    assert run(jax_cache) == traced
    assert files[0].read_bytes() != bytes(blob)
