"""Controlled regenerative suspension (issue 21): the controlled load (``dampers._control``), the
wheel accelerometer's filtered signal, and the optimisation by gradient
(``analysis.optimise_control``).

Quarter car with the Sunswift front generator, 60 km/h, class B, 2 seeds x 0.6 s: cheap runs."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ehsa_jax as ej
from ehsa_jax import dampers as D
from ehsa_jax.analysis import controlled_car, optimise_control
from ehsa_jax.analysis._control import control_outputs, policy_filter
from ehsa_jax.analysis._problem import set_up
from ehsa_jax.cli import main
from ehsa_jax.solve import run_spec
from ehsa_jax.vehicle import RideState, corner_model
from helpers import quarter

SPEED, GD = 60 / 3.6, 64e-6
GEN = D.sunswift_generator("front")
R0 = float(GEN.external_resistance)
RANGE = (0.05, 20.0)
RUN = dict(seeds=2, duration=0.6, warmup=0.2)


def test_a_constant_policy_is_the_passive_generator_damper_exactly():
    """The force law bit for bit (the clip is exact inside the bounds: R(t) = R0); a run to
    rounding (two compiled programs: XLA contracts their multiply-adds differently, and the
    controlled load accumulates its flows at every step, the passive one takes a constant share
    of the mean)."""
    d = D.controlled_generator(GEN, D.Passive(R0), RANGE).batch_last(jnp.float64)
    v = jnp.linspace(-1.0, 1.0, 101)[None]
    sig = D.Signals(v, 0.3 * v, 1.3 * v, 0.01 * v)
    b = D.controlled_at(d, sig)
    assert np.all(np.asarray(b.external_resistance) == R0)
    # the same law at the same R (to the last bit of the batch layout: XLA:CPU's vector loops)
    np.testing.assert_allclose(np.asarray(b.force(v)), np.asarray(GEN.batch_last(jnp.float64).force(v)), rtol=1e-14)
    passive = ej.simulate(quarter(damper=GEN), SPEED, GD, dtype="float64", **RUN)
    ctl = ej.simulate(controlled_car(quarter(damper=GEN), D.Passive(R0), RANGE), SPEED, GD, dtype="float64", **RUN)
    for k in ("power_mean_W", "awz_m_s2", "xi_rms", "stroke_rms_m", "power_electrical_W", "loss_coil_W",
              "loss_transmission_W"):
        np.testing.assert_allclose(np.asarray(ctl.metrics[k]), np.asarray(passive.metrics[k]), rtol=1e-12, err_msg=k)


def _random_policy(kind, rng):
    c = 4000.0
    if kind == "passive":
        return D.Passive(float(rng.uniform(0.01, 40.0)))
    if kind == "skyhook":
        return D.Skyhook(sky=jnp.asarray(rng.normal() * c))
    if kind == "groundhook":
        return D.Groundhook(ground=jnp.asarray(rng.normal() * c))
    if kind == "hybrid":
        return D.Hybrid(sky=jnp.asarray(rng.normal() * c), ground=jnp.asarray(rng.normal() * c))
    if kind in ("linear", "linear+a"):  # +a: a weight on the filtered wheel acceleration (kg)
        w = jnp.asarray(rng.normal(size=4) * np.array([c, c, c, 1e5]))
        return D.Linear(weights=w, acceleration=rng.normal() * 50.0 if kind == "linear+a" else None)
    pol = D.MLP(relative=float(abs(rng.normal()) * c), seed=int(rng.integers(100)),
                acceleration_scale=10.0 if kind == "mlp+a" else None)
    return eqx.tree_at(lambda p: p.params, pol, jax.tree.map(lambda x: jnp.asarray(rng.normal(size=x.shape)), pol.params))


@pytest.mark.parametrize("lag", [0.0, 0.01])
def test_passivity_the_converter_only_takes_power(lag):
    """Property test: random policies (coefficients of either sign: active demands), random
    signals and lagged states (without a lag, also the laws that read the filtered wheel
    acceleration, at random filter states); the power into storage and every loss is >= 0 and
    R stays in its bounds, at every point."""
    rng = np.random.default_rng(7)
    for kind in D.POLICIES + (() if lag else ("linear+a", "mlp+a")):
        for _ in range(3):
            pol = _random_policy(kind, rng)
            assert pol.reads_acceleration == kind.endswith("+a")
            d = D.controlled_generator(GEN, pol, RANGE, efficiency=0.9, lag=lag).batch_last(float)
            sig = D.Signals(*(jnp.asarray(rng.normal(size=(1, 256)) * s) for s in (0.3, 0.3, 0.3, 0.02)))
            sig = eqx.tree_at(lambda s: s.relative, sig, sig.wheel - sig.body)
            if lag:
                d = d.with_state(jnp.asarray(rng.uniform(*RANGE, size=(1, 256))))
            elif pol.reads_acceleration:
                d = d.with_state(jnp.asarray(rng.normal(size=(1, 256)) * 30.0))  # a_f, m/s^2
            b = D.controlled_at(d, sig)
            r = np.asarray(b.external_resistance)
            assert np.all((r >= RANGE[0]) & (r <= RANGE[1])), kind
            flows = b.power_flows(sig.relative)
            for k, v in flows.items():
                assert np.all(np.asarray(v) >= 0.0), (kind, k)
            assert np.all(np.asarray(b.force(sig.relative)) * np.asarray(sig.relative) >= 0.0), kind


W_RANDOM = [-3000.0, 5000.0, -2000.0, 2e5]  # N s/m x 3, N/m: a negative skyhook, asking for active forces
ACCEL_SETS = ((0.0, 1e-3), (0.0, None), (20.0, None))
"""(acceleration weight w_a kg, filter tau_a s; None: the default) of the recorded run's parameter sets."""


@pytest.fixture(scope="module")
def recorded():
    """One recorded run (1 seed x 0.5 s, efficiency 0.9) of the random linear law with a
    weight on the filtered wheel acceleration, three parameter sets (``ACCEL_SETS``): the filter
    a pure observer (w_a = 0) at a short and at the default tau_a, and w_a = 20 kg."""
    cars = [controlled_car(quarter(damper=GEN), D.Linear(weights=jnp.asarray(W_RANDOM), acceleration=wa), RANGE,
                           efficiency=0.9, accel_filter=tau) for wa, tau in ACCEL_SETS]
    res = ej.simulate(cars, SPEED, GD, seeds=1, duration=0.5, warmup=0.1, record=True)
    return cars, res.record


def test_passivity_at_every_step_of_a_recorded_run(recorded):
    """A random linear law (negative skyhook: it asks for active forces; a weight on the
    filtered wheel acceleration, 0 or 20 kg) on a random road: the electrical power into
    storage, rebuilt from the recorded states (mechanical and filter), is >= 0 at every step."""
    cars, rec = recorded

    @eqx.filter_jit  # one program for the three sets (same structure)
    def power(model, q, v, e):
        return jax.vmap(lambda qi, vi, ei: model.with_electrical(ei).with_signals(RideState(qi, vi, ei)).power_flows(
            (vi[1:] - vi[:1]) / model.motion_ratio)["power_electrical_W"])(q, v, e)

    for i, car in enumerate(cars):
        q, v, e = (jnp.asarray(np.transpose(np.asarray(rec[k][i]), (1, 2, 0))) for k in ("q", "v", "storage_voltage"))
        p = np.asarray(power(corner_model(car, jnp.float64), q, v, e))  # q, v (steps, 2, n); e: a_f (steps, 1, n)
        assert p.shape[0] > 400 and np.all(p >= 0.0) and np.max(p) > 0.0, ACCEL_SETS[i]


def test_the_filtered_wheel_acceleration_obeys_the_first_order_law(recorded):
    """The accelerometer's filter, tau_a da_f/dt = a_w - a_f with a_w = a_u / MR (MR = 1 here):
    (1) in a recorded run a_f (the controlled load's state, ``storage_voltage``) is the exact
    first-order response to the recorded wheel acceleration a_u (``wheel_acc``, from the
    equations), taken linear between steps: within 5 % RMS (measured 1.3-3.3 %: RK4 sees a_u at
    its stages, not the interpolant); (2) it tracks a_u as the first-order law bounds it:
    |1 - H(j w)| <= w tau_a, so RMS(a_f - a_u) <= tau_a RMS(da_u/dt) (finite differences, +10 %),
    and closer for the shorter tau_a; (3) with w_a = 0 the filter only observes: the mechanics
    are those of the same law at another tau_a (to rounding: one program, two columns)."""
    cars, rec = recorded
    af, au = (np.asarray(rec[k])[:, 0, :, 0] for k in ("storage_voltage", "wheel_acc"))  # (sets, steps)
    dt = float(np.diff(rec["t_s"][:2])[0])
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    errs = []
    for i, car in enumerate(cars):
        tau = float(car.damper.load.accel_filter)  # ACCEL_SETS's, or the default (2 ms)
        a = np.exp(-dt / tau)  # the exact law over a step, a_u linear between the steps' ends
        b1 = 1.0 - tau / dt * (1.0 - a)
        pred = a * af[i, :-1] + (1.0 - a - b1) * au[i, :-1] + b1 * au[i, 1:]
        assert rms(af[i, 1:] - pred) < 0.05 * rms(af[i]), ACCEL_SETS[i]
        err = rms(af[i] - au[i])
        assert err <= 1.1 * tau * rms(np.diff(au[i]) / dt), ACCEL_SETS[i]
        errs.append(err / rms(au[i]))
    assert errs[0] < 0.7 * errs[1] and np.corrcoef(af[0], au[0])[0, 1] > 0.95  # tau_a 1 ms vs the default 2 ms
    for k in ("q", "v"):
        np.testing.assert_allclose(np.asarray(rec[k][0]), np.asarray(rec[k][1]), rtol=1e-9, atol=1e-12, err_msg=k)
    assert rms(af[0] - af[1]) > 0.1 * rms(af[0])  # the filter states differ


def test_the_filter_rate_at_a_state_is_the_first_order_law():
    """At random states of the quarter car (the wheel accelerometer reading a_f from the state),
    ``ride_forces`` gives the filter's rate (a_u / MR - a_f) / tau_a with a_u the wheel
    acceleration of the same forces (``ride_accelerations``), to rounding; and a law with
    w_a = 0 realises the 4-weight law's resistance bit for bit."""
    from ehsa_jax.vehicle import ride_accelerations, ride_forces

    rng = np.random.default_rng(3)
    w = jnp.asarray(W_RANDOM)
    car = controlled_car(quarter(damper=GEN, mr=0.8), D.Linear(weights=w, acceleration=20.0), RANGE, accel_filter=3e-3)
    model = corner_model(car, jnp.float64)
    n = 64
    q, v = jnp.asarray(rng.normal(size=(2, n)) * 0.01), jnp.asarray(rng.normal(size=(2, n)) * 0.3)
    e = jnp.asarray(rng.normal(size=(1, n)) * 20.0)

    @eqx.filter_jit
    def rates(model, state, zg):  # (the filter's rate, the wheel accelerations a_u of the same forces)
        f = ride_forces(model, state, zg)
        return f["de"], ride_accelerations(model, f)[1]

    de, au = rates(model, RideState(q, v, e), jnp.asarray(rng.normal(size=(1, n)) * 0.01))
    np.testing.assert_allclose(np.asarray(de), np.asarray((au / 0.8 - e) / 3e-3), rtol=1e-12, atol=1e-9)
    assert np.std(np.asarray(au)) > 10.0  # a_u varies over the states (not a trivial 0 = 0)
    # w_a = 0: the resistance of the 4-weight law, bit for bit (signals from the same state)
    sig = D.Signals(*(jnp.asarray(rng.normal(size=(1, n)) * s) for s in (0.3, 0.3, 0.3, 0.02)))
    four = D.controlled_generator(GEN, D.Linear(weights=w), RANGE).batch_last(jnp.float64)
    five = D.controlled_generator(GEN, D.Linear(weights=w, acceleration=0.0), RANGE).batch_last(jnp.float64)
    r4 = np.asarray(D.controlled_at(four, sig).external_resistance)
    r5 = np.asarray(D.controlled_at(five.with_state(e), sig).external_resistance)
    assert not four.has_state and five.has_state and np.array_equal(r4, r5) and np.ptp(r4) > 0


@pytest.fixture(scope="module")
def gradient_problem():
    """A linear law with the hybrid's skyhook and groundhook terms (-3000 v_b + 1500 v_w), small
    relative-velocity and stroke terms and a weight on the filtered wheel acceleration (8 kg):
    its gradient runs through the accelerometer filter's state too."""
    law = D.Linear(weights=jnp.asarray([300.0, -3000.0, 1500.0, 2e4]), acceleration=8.0)
    car = controlled_car(quarter(damper=GEN), law, RANGE)
    spec = run_spec(None, duration=0.3, warmup=0.1, dtype="float64").replace(contact_loss=False, envelope=False)
    setup = set_up(car, SPEED, GD, seeds=2, seed=0, spec=spec)
    problem = setup.problem(car, np.array([SPEED]), np.array([GD]))
    params, static = eqx.partition(problem.vehicle, policy_filter(problem.vehicle))
    x0, unravel = jax.flatten_util.ravel_pytree(params)
    outs = (("power_electrical_W", "Q"), ("awz_m_s2", "CoG"))

    @jax.jit
    def f(x):
        return jnp.mean(control_outputs(problem, static, unravel, x, outs, 1, 2), axis=-1)[:, 0]

    return f, x0


def test_ad_gradient_agrees_with_central_differences(gradient_problem):
    """Reverse mode through the checkpointed scan against central differences on the same 2
    seeds, for every weight, the acceleration weight's (through the filter state) included."""
    f, x0 = gradient_problem
    jac = np.asarray(jax.jacrev(f)(x0))  # (2 outputs, 5 parameters): W and m/s^2 per N s/m, N/m, kg
    for j in range(x0.size):
        h = 1e-4 * float(x0[j])
        e = jnp.zeros_like(x0).at[j].set(h)
        cd = (np.asarray(f(x0 + e)) - np.asarray(f(x0 - e))) / (2 * h)
        np.testing.assert_allclose(jac[:, j], cd, rtol=2e-4, atol=1e-12)
    assert np.all(np.abs(jac) > 0)


def test_a_small_optimisation_meets_its_constraints_on_held_out_seeds():
    """Skyhook from the passive-equivalent coefficient, 2 training + 2 held-out seeds: the
    optimum gains on the training seeds, keeps its constraints there, meets them on the held-out
    seeds within their sem, and its held-out power is reported against the start's (paired)."""
    res = optimise_control(quarter(damper=GEN), D.make_policy("skyhook", GEN), SPEED, GD, awz_limit=3.0,
                           xi_rms_max=0.5, seeds=2, held_out_seeds=2, duration=0.3, warmup=0.1, barrier=(1e-2,),
                           max_steps=4)
    tr = res.training
    assert tr["optimum"]["power_electrical_W"] >= tr["start"]["power_electrical_W"]
    assert tr["optimum"]["awz_m_s2[CoG]"] < 3.0 and tr["optimum"]["xi_rms[Q]"] < 0.5
    assert res.feasible_held_out
    assert set(res.held_out) == {"start", "optimum", "difference"}
    d = res.held_out["difference"]["power_electrical_W"]
    o, s = res.held_out["optimum"]["power_electrical_W"][0], res.held_out["start"]["power_electrical_W"][0]
    assert d[0] == pytest.approx(o - s, rel=1e-9) and d[1] >= 0
    assert res.to_json()["parameters"]["damper"]["sky"] != pytest.approx(float(D.make_policy("skyhook", GEN).sky))


def test_bad_input(capsys):
    with pytest.raises(ej.InputError, match="resistance_min must be < resistance_max"):
        D.ControlledResistance(D.Passive(1.0), 5.0, 1.0)
    with pytest.raises(ej.InputError, match="lag"):
        D.ControlledResistance(D.Passive(1.0), lag=-0.1)
    with pytest.raises(ej.InputError, match="policy must be one of"):
        D.make_policy("bang-bang", GEN)
    with pytest.raises(ej.InputError, match="generator dampers"):
        controlled_car(quarter(), D.Passive(1.0))
    base = ["control", "--speed-kmh", "60", "--iso-class", "B", "--out", "out-never"]
    for extra, needle in ((["--policy", "bang-bang"], "invalid choice"), (["--policy", "skyhook", "--lag", "-1"], "--lag"),
                          (["--policy", "skyhook", "--resistance-range", "5:1"], "--resistance-range"),
                          (["--policy", "skyhook", "--wheel-acceleration"], "--wheel-acceleration: only the linear and mlp"),
                          (["--policy", "linear", "--accel-filter", "0.001"], "--accel-filter needs --wheel-acceleration"),
                          (["--policy", "linear", "--wheel-acceleration", "--accel-filter", "0"], "--accel-filter"),
                          (["--policy", "mlp", "--wheel-acceleration", "--lag", "0.01"], "--wheel-acceleration with --lag")):
        assert main(base + extra) == 2
        err = capsys.readouterr().err.strip()
        assert needle in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert main(base + ["--policy", "linear", "--wheel-acceleration", "--accel-filter", "0.001", "--check"]) == 0
    assert "the law reads the wheel acceleration through a first-order filter of 0.001 s" in capsys.readouterr().out


def test_bad_input_wheel_accelerometer():
    """The filter's time constant, the linear law's weights, the MLP's scale and the lag with an
    acceleration-reading law: one-line InputErrors naming the parameter and its range."""
    five = D.Linear(weights=jnp.zeros(4), acceleration=0.0)
    for bad in (0.0, -1e-3, float("nan"), float("inf"), "2 ms", [1e-3, -1.0]):
        with pytest.raises(ej.InputError, match=r"accel_filter must be a finite number > 0 \(s"):
            D.ControlledResistance(five, accel_filter=bad)
    with pytest.raises(ej.InputError, match="accel_filter must be a finite number > 0"):
        controlled_car(quarter(damper=GEN), five, RANGE, accel_filter=0.0)
    with pytest.raises(ej.InputError, match="control lag must be 0 with a policy that reads the wheel acceleration"):
        D.controlled_generator(GEN, five, RANGE, lag=0.01)
    for shape in ((3,), (5,)):
        with pytest.raises(ej.InputError, match=r"linear weights must be 4 numbers .*got shape"):
            D.Linear(weights=jnp.zeros(shape))
    with pytest.raises(ej.InputError, match="mlp acceleration_scale must be > 0"):
        D.MLP(acceleration_scale=0.0)
    with pytest.raises(ej.InputError, match="wheel_acceleration applies to the linear and mlp policies"):
        D.make_policy("skyhook", GEN, wheel_acceleration=True)
    lin, mlp = (D.make_policy(k, GEN, wheel_acceleration=True) for k in ("linear", "mlp"))
    assert lin.reads_acceleration and mlp.reads_acceleration and float(lin.acceleration) == 0.0
    assert not D.make_policy("linear", GEN).reads_acceleration and D.make_policy("linear", GEN).acceleration is None
