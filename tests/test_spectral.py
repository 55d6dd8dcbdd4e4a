"""The exact frequency-domain engine (ehsa_jax.spectral): exact laws, agreement with the Monte
Carlo simulator, grid convergence, an independent quadrature of the delay terms, gradients,
errors and the CLI.

The Monte Carlo runs are batched: one ``simulate`` call for the eight full-car parameter sets
(64 seeds x 100 s, float64), one for the quarter cars and one with enveloping.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate

import ehsa_jax as ej
from ehsa_jax.cli import _main as cli
from ehsa_jax.comfort import wk_transfer
from ehsa_jax.dampers import LinearDamper
from ehsa_jax.road import shape_filter
from ehsa_jax._spectral import N_FREQ, SPECTRAL_METRICS, spectral_metrics
from ehsa_jax.vehicle import corner_model, linear_matrices
from helpers import SIM, optimised, quarter, quarter_car_power

PASSENGER = Path(__file__).parent / "data" / "passenger_car.toml"
MC_METRICS = (
    "power_mean_W", "power_rms_W", "damper_velocity_rms_m_s", "stroke_rms_m", "xi_rms", "awz_m_s2", "tyre_power_W",
)
MC_SEEDS, MC_DURATION = 64, 100.0
REL, N_SEM = 0.015, 3.0  # the tolerances: within 1.5 % AND 3 standard errors


def kmh(x):
    return x / 3.6


def passenger_car():
    return ej.load_vehicle(PASSENGER)


def as_f64(tree):
    return jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), tree)


def rel_change(a: dict, b: dict) -> dict:
    """Largest relative difference per metric (power_electrical_W is 0 for passive dampers)."""
    return {k: float(np.max(np.abs(a[k] - b[k]) / np.abs(b[k]))) for k in a if k != "power_electrical_W"}


def mc_disagreements(res, i, spec: dict, names=MC_METRICS):
    """Every (metric, point, relative difference, difference in sem) that breaks a tolerance."""
    bad = []
    for name in names:
        mc, se, sp = res.mean(name)[i], res.sem(name)[i], spec[name]
        for j in range(len(sp)):
            rel = (mc[j] - sp[j]) / sp[j]
            z = (mc[j] - sp[j]) / se[j]
            if not (abs(rel) <= REL and abs(z) <= N_SEM):
                bad.append((name, j, round(float(rel), 5), round(float(z), 2)))
    return bad


# --------------------------------------------------------------------------------------
# Exact laws


@pytest.mark.parametrize(
    "kw, speed, gd",
    [
        (dict(), 60.0, 64e-6),
        (dict(ms=300, mu=40, k=20000, kt=200000, c=1500), 30.0, 16e-6),
        (dict(ms=250, mu=30, k=60000, kt=300000, c=8000, mr=1.3), 100.0, 256e-6),
        (dict(ms=400, mu=50, k=25000, kt=180000, c=600), 10.0, 1024e-6),  # lightly damped
    ],
)
def test_quarter_car_law_is_exact(kw, speed, gd):
    """Zuo & Zhang: mean damper power = tyre power = pi^2 n0^2 Gd u k_t (pure ISO road)."""
    car = quarter(**kw)
    r = ej.spectral(car, kmh(speed), gd, cutoff=0.0)
    target = quarter_car_power(kmh(speed), gd, float(car.tyre_rate))
    assert abs(r.metrics["power_mean_W"][0] / target - 1) < 1e-4, r.metrics["power_mean_W"][0] / target
    assert abs(r.metrics["tyre_power_W"][0] / target - 1) < 1e-4, r.metrics["tyre_power_W"][0] / target
    assert r.metrics["power_rms_W"][0] == pytest.approx(math.sqrt(3) * r.metrics["power_mean_W"][0], rel=1e-12)
    # with the default cut-off the longest waves are missing: a little less, not the law
    low = ej.spectral(car, kmh(speed), gd).metrics["power_mean_W"][0]
    assert 0.97 * target < low < target


def test_quarter_car_elasticities_by_grad():
    """d ln P / d ln k_t = 1 and d ln P / d ln x = 0 for damping, masses and spring (and
    d ln P / d ln u = d ln P / d ln gd = 1), from jax.grad of the spectral power."""
    car = as_f64(quarter(ms=250, mu=30, k=40000, kt=220000, c=2500, mr=1.2))
    u, gd = kmh(50.0), 64e-6

    def log_p(v, u, gd):
        return jnp.log(spectral_metrics(v, u, gd, cutoff=0.0)["power_mean_W"][0])

    g_car, g_u, g_gd = jax.jit(jax.grad(log_p, argnums=(0, 1, 2)))(car, u, gd)
    el = lambda get: float(get(g_car) * get(car))  # noqa: E731
    assert el(lambda c: c.tyre_rate) == pytest.approx(1.0, abs=1e-6)
    for get in (lambda c: c.damper.coefficient, lambda c: c.sprung_mass, lambda c: c.unsprung_mass,
                lambda c: c.spring_rate, lambda c: c.motion_ratio):
        assert abs(el(get)) < 1e-6
    assert float(g_u * u) == pytest.approx(1.0, abs=1e-6)
    assert float(g_gd * gd) == pytest.approx(1.0, abs=1e-9)


def test_linear_scalings_and_wk_kinds():
    car = ej.sunswift_vii("linear")
    a = ej.spectral(car, kmh(60), 16e-6).metrics
    b = ej.spectral(car, kmh(60), 64e-6).metrics
    for name in SPECTRAL_METRICS:
        power = 2 if name.startswith(("power", "tyre")) else 1
        np.testing.assert_allclose(b[name], 2**power * a[name], rtol=1e-12, err_msg=name)
    # the Wk kinds only change a_wz; eq17 is a close fit of the standard's filter, eq16 coarse
    w = {k: ej.spectral(car, kmh(60), 16e-6, wk=k).metrics for k in ej.WK_KINDS}
    np.testing.assert_allclose(w["eq17"]["xi_rms"], w["iso2631"]["xi_rms"], rtol=1e-13)  # two programs: to rounding
    assert np.all(np.abs(w["eq17"]["awz_m_s2"] / w["iso2631"]["awz_m_s2"] - 1) < 0.06)
    assert not np.allclose(w["eq16"]["awz_m_s2"], w["iso2631"]["awz_m_s2"], rtol=0.01)
    # symmetric car: left and right corners agree
    for name in SPECTRAL_METRICS:
        x = a[name][1:] if name == "awz_m_s2" else a[name]
        np.testing.assert_allclose(x[[1, 3]], x[[0, 2]], rtol=1e-12, err_msg=name)


# --------------------------------------------------------------------------------------
# Monte Carlo agreement

FULL_SETS = [("sunswift", s, g) for s in (20.0, 60.0, 120.0) for g in (16e-6, 128e-6)] + [
    ("passenger", 50.0, 64e-6),
    ("passenger", 100.0, 256e-6),
]


@pytest.fixture(scope="module")
def full_mc():
    """One batched Monte Carlo run of all full-car parameter sets (float64, linear dampers)."""
    cars = {"sunswift": ej.sunswift_vii("linear"), "passenger": passenger_car()}
    vehicles = [cars[n] for n, _, _ in FULL_SETS]
    speeds = np.array([kmh(s) for _, s, _ in FULL_SETS])
    gds = np.array([g for _, _, g in FULL_SETS])
    with optimised():  # (runtime-bound: 8 sets x 64 seeds x 1e5 steps)
        res = ej.simulate(vehicles, speeds, gds, seeds=MC_SEEDS, duration=MC_DURATION, dtype="float64",
                          control_variate=False)
    spec = [ej.spectral(v, s, g).metrics for v, s, g in zip(vehicles, speeds, gds)]
    return res, spec


@pytest.mark.parametrize("i", range(len(FULL_SETS)), ids=[f"{n}-{s:g}kmh-{g:g}" for n, s, g in FULL_SETS])
def test_monte_carlo_agrees_with_spectral_full_car(full_mc, i):
    res, spec = full_mc
    assert not np.any(res.failed[i])
    bad = mc_disagreements(res, i, spec[i])
    assert not bad, bad


def test_monte_carlo_agrees_with_spectral_quarter_car():
    cars = [ej.QuarterCar.from_full(ej.sunswift_vii("linear"), "front"), ej.QuarterCar.from_full(passenger_car(), "rear")]
    speeds, gds = np.array([kmh(40.0), kmh(90.0)]), np.array([64e-6, 256e-6])
    with optimised():
        res = ej.simulate(cars, speeds, gds, seeds=MC_SEEDS, duration=MC_DURATION, dtype="float64", control_variate=False)
    for i, car in enumerate(cars):
        bad = mc_disagreements(res, i, ej.spectral(car, speeds[i], gds[i]).metrics)
        assert not bad, (i, bad)


def test_monte_carlo_agrees_with_spectral_enveloping():
    """The contact-patch filter sinc(n l) (5-23 % less power at 20 km/h) matches the simulator's
    moving average of the profile."""
    cars = [ej.sunswift_vii("linear"), passenger_car()]
    speeds, gd = np.array([kmh(20.0), kmh(60.0)]), np.array([64e-6, 64e-6])
    with optimised():
        res = ej.simulate(cars, speeds, gd, seeds=MC_SEEDS, duration=60.0, envelope=True, dtype="float64",
                          control_variate=False)
    for i, car in enumerate(cars):
        env = ej.spectral(car, speeds[i], gd[i], envelope=True).metrics
        plain = ej.spectral(car, speeds[i], gd[i]).metrics
        assert np.all(env["xi_rms"] < 0.96 * plain["xi_rms"])  # a visible effect ...
        bad = mc_disagreements(res, i, env)  # ... that the Monte Carlo reproduces
        assert not bad, (i, bad)


def test_full_car_power_split_is_not_the_quarter_car_law(full_mc):
    """Energy flows through the body and the rear input repeats the front one: the front and
    rear mean powers of the full car differ from pi^2 n0^2 Gd u k_t (Sunswift, 60 km/h), and
    the Monte Carlo shows the same split."""
    res, spec = full_mc
    i = FULL_SETS.index(("sunswift", 60.0, 128e-6))
    car = ej.sunswift_vii("linear")
    law = quarter_car_power(kmh(60.0), 128e-6, np.array([float(car.tyre_rate_front)] * 2 + [float(car.tyre_rate_rear)] * 2))
    ratio = spec[i]["power_mean_W"] / law
    assert np.all(ratio[:2] > 1.02), ratio  # front: +2.2 %
    assert np.all(ratio[2:] < 0.95), ratio  # rear: -10 %
    mc, se = res.mean("power_mean_W")[i], res.sem("power_mean_W")[i]
    assert np.all(np.abs(mc - spec[i]["power_mean_W"]) <= N_SEM * se)
    # the Monte Carlo alone rejects the quarter-car law at both axles ...
    assert np.all(np.abs(mc - law) > 2 * N_SEM * se), (mc / law, se / law)
    # ... and reproduces the spectral front/rear split
    split_mc = mc[:2].sum() / mc[2:].sum()
    split_sp = spec[i]["power_mean_W"][:2].sum() / spec[i]["power_mean_W"][2:].sum()
    assert split_mc == pytest.approx(split_sp, rel=0.01)
    assert abs(split_sp / (law[:2].sum() / law[2:].sum()) - 1) > 0.1


# --------------------------------------------------------------------------------------
# Numerics


GRID_CASES = {
    "sunswift-60": (lambda: ej.sunswift_vii("linear"), 60.0, {}),
    "sunswift-10 (tau 1.1 s)": (lambda: ej.sunswift_vii("linear"), 10.0, {}),
    "sunswift-120": (lambda: ej.sunswift_vii("linear"), 120.0, {}),
    "sunswift-10-envelope": (lambda: ej.sunswift_vii("linear"), 10.0, dict(envelope=True)),
    "sunswift-60-pure-iso": (lambda: ej.sunswift_vii("linear"), 60.0, dict(cutoff=0.0)),
    "sunswift-60-eq17": (lambda: ej.sunswift_vii("linear"), 60.0, dict(wk="eq17")),
    "passenger-30": (passenger_car, 30.0, {}),
    "passenger-soft-10": (lambda: eqx.tree_at(lambda c: (c.damper_front, c.damper_rear), passenger_car(),
                                              (LinearDamper(500.0), LinearDamper(400.0))), 10.0, {}),
    "quarter-10": (lambda: ej.QuarterCar.from_full(ej.sunswift_vii("linear")), 10.0, {}),
}


@pytest.mark.parametrize("case", list(GRID_CASES))
def test_grid_is_converged(case):
    make, speed, kw = GRID_CASES[case]
    car = make()
    a = ej.spectral(car, kmh(speed), 64e-6, **kw).metrics
    b = ej.spectral(car, kmh(speed), 64e-6, n_freq=2 * N_FREQ, **kw).metrics
    change = rel_change(a, b)
    assert max(change.values()) < 1e-4, change


def test_filon_rule_makes_slow_speeds_cheap():
    """At 5 km/h (tau = 2.2 s) the delay phase advances by 0.1 rad per grid step already at 1 Hz
    on a 1024-point grid; with the exact (Filon) treatment of e^{j w tau} that grid is still
    within 1e-4 of the converged result (summing the whole integrand with the trapezoid rule
    instead is 6e-3 off)."""
    car = ej.sunswift_vii("linear")
    coarse = ej.spectral(car, kmh(5.0), 64e-6, n_freq=1024).metrics
    fine = ej.spectral(car, kmh(5.0), 64e-6, n_freq=4 * N_FREQ).metrics
    assert max(rel_change(coarse, fine).values()) < 1e-4


def test_grid_convergence_check_can_fail():
    """A coarse grid does change the full car's metrics by more than 1e-4 when doubled."""
    car = ej.sunswift_vii("linear")
    a = ej.spectral(car, kmh(10.0), 64e-6, n_freq=128).metrics
    b = ej.spectral(car, kmh(10.0), 64e-6, n_freq=256).metrics
    assert max(rel_change(a, b).values()) > 1e-4


def _quadpack_oracle(car, speed, gd, cutoff=0.01, f_osc=2000.0, f_max=1e4):
    """Independent integration of var(v_d, FL), var(xi, FL), var(a_w, CoG): numpy responses,
    adaptive quadrature of the smooth part and QUADPACK's Fourier-weighted rule (QAWO) for
    2 Re(a b* G e^{j w tau}); delay terms above f_osc and the xi tail above f_max (analytic)
    are below 1e-9 of the totals."""
    model = corner_model(car, np.float64)
    m, c, k, b = (np.asarray(x)[..., 0] for x in linear_matrices(model))
    nb, nc = model.n_body, model.n_corners
    kin = np.asarray(model.kinematics)[..., 0]
    mr, kt, load = (np.asarray(x)[:, 0] for x in (model.motion_ratio, model.tyre_rate, model.static_load))
    num, den = wk_transfer("iso2631")
    w0, bb, _ = (float(x) for x in shape_filter(speed, gd, cutoff))
    tau = float(car.wheelbase) / speed

    def response(f, name):
        w = 2 * np.pi * f
        h = np.linalg.solve(k - w**2 * np.diag(m) + 1j * w * c, b)
        if name == "vd":
            return 1j * w * (h[nb] - kin[0] @ h[:nb]) / mr[0]
        if name == "xi":
            return kt[0] / load[0] * (h[nb] - np.eye(nc)[0])
        return np.polyval(num, 1j * w) / np.polyval(den, 1j * w) * (-(w**2)) * h[0]

    def parts(f, name):
        r = response(f, name)
        psd = 2 * bb**2 / (w0**2 + (2 * np.pi * f) ** 2)
        a, br = r[[0, 1]], r[[2, 3]]  # front and rear corners of the left and right tracks
        return np.sum(np.abs(a) ** 2 + np.abs(br) ** 2) * psd, np.sum(2 * a * np.conj(br)) * psd

    out = {}
    for name in ("vd", "xi", "awz"):
        edges = [0.0, 0.05, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100, 300, 1000, 3000, f_max]
        smooth = sum(integrate.quad(lambda f: parts(f, name)[0], lo, hi, limit=500, epsabs=0, epsrel=1e-12)[0]
                     for lo, hi in zip(edges[:-1], edges[1:]))
        osc = 0.0
        oedges = [0.0, 1.0, 5.0, 20.0, 100.0, 500.0, f_osc]
        for lo, hi in zip(oedges[:-1], oedges[1:]):
            kw = dict(wvar=2 * np.pi * tau, limit=2000, epsabs=0, epsrel=1e-11)
            osc += integrate.quad(lambda f: parts(f, name)[1].real, lo, hi, weight="cos", **kw)[0]
            osc -= integrate.quad(lambda f: parts(f, name)[1].imag, lo, hi, weight="sin", **kw)[0]
        out[name] = smooth + osc
    out["xi"] += (kt[0] / load[0]) ** 2 * bb**2 / (2 * np.pi**2 * f_max)
    return {k: math.sqrt(v) for k, v in out.items()}


@pytest.mark.parametrize("speed", [10.0, 60.0])
def test_delay_terms_match_an_independent_quadrature(speed):
    """The Filon/trapezoid rule against QUADPACK (the delay terms are 45 % of var(xi) at
    10 km/h, 14 % at 60 km/h): agreement to 1e-6."""
    car = ej.sunswift_vii("linear")
    ref = _quadpack_oracle(car, kmh(speed), 64e-6)
    got = ej.spectral(car, kmh(speed), 64e-6).metrics
    assert got["damper_velocity_rms_m_s"][0] == pytest.approx(ref["vd"], rel=1e-6)
    assert got["xi_rms"][0] == pytest.approx(ref["xi"], rel=1e-6)
    assert got["awz_m_s2"][0] == pytest.approx(ref["awz"], rel=1e-6)


def test_float32_and_vmap():
    car = ej.sunswift_vii("linear")
    a = ej.spectral(car, kmh(60), 64e-6).metrics
    b = ej.spectral(car, kmh(60), 64e-6, dtype="float32").metrics
    assert max(rel_change(b, a).values()) < 1e-4
    speeds = jnp.array([kmh(30.0), kmh(90.0)])
    batch = jax.jit(jax.vmap(lambda u: spectral_metrics(as_f64(car), u, 64e-6)["power_mean_W"]))(speeds)
    for j, u in enumerate(speeds):
        np.testing.assert_allclose(batch[j], ej.spectral(car, float(u), 64e-6).metrics["power_mean_W"], rtol=1e-10)


# --------------------------------------------------------------------------------------
# Gradients

GRAD_PARAMS = {
    "tyre_rate_front": lambda c: c.tyre_rate_front,
    "body_mass": lambda c: c.body_mass,
    "damper_front.coefficient": lambda c: c.damper_front.coefficient,
    "damper_rear.coefficient": lambda c: c.damper_rear.coefficient,
    "l_front": lambda c: c.l_front,
    "pitch_inertia": lambda c: c.pitch_inertia,
    "motion_ratio_rear": lambda c: c.motion_ratio_rear,
    "unsprung_mass_front": lambda c: c.unsprung_mass_front,
}


def _probe(v, u, gd):
    m = spectral_metrics(v, u, gd)
    return jnp.stack([m["power_mean_W"][0], m["xi_rms"][0], m["awz_m_s2"][0], m["stroke_rms_m"][2], m["tyre_power_W"][3]])


@pytest.fixture(scope="module")
def jacobian():
    car = as_f64(ej.sunswift_vii("linear"))
    u, gd = kmh(60.0), 64e-6
    jac = jax.jit(jax.jacrev(_probe, argnums=(0, 1, 2)))(car, u, gd)
    return car, u, gd, jac


_PROBE = jax.jit(_probe)
"""The probe's one compiled program for every finite difference below: the perturbed leaf is a
strong float64 array, as in the float64 car (``jnp.asarray(x)`` of a Python float is weakly
typed: a program per perturbed leaf; the values are the same, bit for bit)."""


def _fd(fn, x, rel=1e-4):
    d = rel * x
    return (np.asarray(fn(x + d)) - np.asarray(fn(x - d))) / (2 * d)


@pytest.mark.parametrize("name", list(GRAD_PARAMS))
def test_gradient_matches_finite_differences_vehicle(jacobian, name):
    """Front mean power, front xi_rms, CoG a_wz, rear stroke and rear tyre power."""
    car, u, gd, jac = jacobian
    get = GRAD_PARAMS[name]
    fd = _fd(lambda x: _PROBE(eqx.tree_at(get, car, jnp.asarray(x, jnp.float64)), u, gd), float(get(car)))
    np.testing.assert_allclose(np.asarray(get(jac[0])), fd, rtol=1e-5)


def test_gradient_matches_finite_differences_speed_gd(jacobian):
    car, u, gd, jac = jacobian
    np.testing.assert_allclose(np.asarray(jac[1]), _fd(lambda x: _PROBE(car, x, gd), u), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(jac[2]), _fd(lambda x: _PROBE(car, u, x), gd), rtol=1e-5)


def test_gradient_with_respect_to_every_leaf_is_finite():
    car = as_f64(passenger_car())
    g = jax.jit(jax.grad(lambda v: jnp.sum(spectral_metrics(v, kmh(40.0), 64e-6, envelope=True)["awz_m_s2"])))(car)
    leaves = jax.tree.leaves(g)
    assert len(leaves) == len(jax.tree.leaves(car)) and all(np.isfinite(np.asarray(x)).all() for x in leaves)
    assert float(g.contact_length) < 0  # a longer contact patch filters more


# --------------------------------------------------------------------------------------
# Errors, result object, CLI


@pytest.mark.parametrize(
    "car, kw, match",
    [
        (lambda: ej.sunswift_vii("table"), {}, "damper_front is a TableDamper.*linear"),
        (lambda: ej.sunswift_vii("ehsa"), {}, "damper_front is a GeneratorDamper.*linear"),
        (lambda: ej.QuarterCar.from_full(ej.sunswift_vii("table")), {}, "vehicle.damper is a TableDamper"),
        (lambda: ej.sunswift_vii("linear"), dict(contact_loss=True), "contact_loss"),
        (lambda: ej.sunswift_vii("linear"), dict(wk="iso"), "wk"),
        (lambda: ej.sunswift_vii("linear"), dict(cutoff=-0.01), "cutoff"),
        (lambda: ej.sunswift_vii("linear"), dict(n_freq=4), "n_freq"),
        (lambda: ej.sunswift_vii("linear"), dict(dtype="float16"), "dtype"),
        (lambda: ej.sunswift_vii("linear"), dict(speed=-1.0), "speed must be > 0 m/s"),
        (lambda: ej.sunswift_vii("linear"), dict(gd=-1e-6), "roughness"),
        (lambda: ej.sunswift_vii("linear"), dict(speed=np.array([10.0, 20.0])), "scalars"),
    ],
)
def test_clear_errors(car, kw, match):
    args = dict(speed=kmh(60.0), gd=64e-6)
    args.update(kw)
    with pytest.raises(ej.InputError, match=match):
        ej.spectral(car(), args.pop("speed"), args.pop("gd"), **args)


def test_nonlinear_damper_raises_inside_the_pure_function():
    with pytest.raises(ej.InputError, match="nonlinear"):
        spectral_metrics(ej.sunswift_vii("table"), kmh(60.0), 64e-6)


def test_result_summary_and_json():
    full = ej.spectral(ej.sunswift_vii("linear"), kmh(60.0), 64e-6)
    doc = json.loads(json.dumps(full.to_json()))
    assert set(doc) == {"inputs", "metrics"} and list(doc["metrics"]) == list(SPECTRAL_METRICS)
    assert list(doc["metrics"]["awz_m_s2"]) == ["CoG", "FL", "FR", "RL", "RR"]
    assert list(doc["metrics"]["power_mean_W"]) == ["FL", "FR", "RL", "RR"]
    assert all(v == {"mean": v["mean"], "sem": 0.0} for per in doc["metrics"].values() for v in per.values())
    assert doc["inputs"]["speed_m_s"] == pytest.approx(kmh(60.0)) and doc["inputs"]["engine"] == "spectral"
    # same names as the simulator, less the extremes and the harvester's loss breakdown
    losses = {"loss_coil_W", "loss_wiring_W", "loss_diode_W", "loss_converter_W", "loss_transmission_W"}
    storage = {"power_drawn_W", "storage_voltage_V", "storage_energy_J"}  # a supercapacitor's state (nonlinear)
    nonlinear = {"loss_friction_W", "stop_force_max_N"}  # friction and stops (docs/suspension.md)
    assert set(SPECTRAL_METRICS) == (set(SIM.PER_CORNER) - {"xi_max", "stroke_min_m", "stroke_max_m"} - losses
                                     - storage - nonlinear | {"awz_m_s2"})
    assert np.all(full.metrics["power_electrical_W"] == 0) and np.all(full.sem("xi_rms") == 0)
    q = ej.spectral(ej.QuarterCar.from_full(ej.sunswift_vii("linear"), "rear"), kmh(60.0), 64e-6).to_json()
    assert list(q["metrics"]["awz_m_s2"]) == ["Q"] and list(q["metrics"]["xi_rms"]) == ["Q"]


def test_cli_spectral(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv(cli.CACHE_ENV, "off")
    base = ["spectral", "--speed-kmh", "60", "--iso-class", "B"]
    rc = cli.main(base + ["--damper", "table"])
    _, err = capsys.readouterr()
    assert rc == 2 and "--damper linear" in err and len(err.strip().splitlines()) == 1
    assert cli.main(base + ["--contact-loss"]) == 2
    capsys.readouterr()
    path = tmp_path / "s.json"
    rc = cli.main(base + ["--damper", "linear", "--seeds", "7", "--duration", "3", "--json", str(path)])
    out, _ = capsys.readouterr()
    assert rc == 0 and "power_mean_W" in out
    doc = json.loads(path.read_text())
    assert set(doc) == {"inputs", "metrics"} and list(doc["metrics"]) == list(SPECTRAL_METRICS)
    for per in doc["metrics"].values():
        for v in per.values():
            assert set(v) == {"mean", "sem"} and v["sem"] == 0.0 and math.isfinite(v["mean"])
    assert doc["inputs"]["iso_class"] == "B" and doc["inputs"]["damper"] == "linear"
    expected = ej.spectral(ej.sunswift_vii("linear"), kmh(60.0), ej.iso_class_gd("B")).metrics["power_mean_W"][0]
    assert doc["metrics"]["power_mean_W"]["FL"]["mean"] == pytest.approx(expected, rel=1e-12)
    rc = cli.main(["spectral", "--speed-kmh", "40", "--roughness", "16e-6", "--model", "quarter", "--corner", "rear",
                   "--vehicle", str(PASSENGER), "--json", str(path)])
    capsys.readouterr()
    assert rc == 0 and list(json.loads(path.read_text())["metrics"]["xi_rms"]) == ["Q"]
