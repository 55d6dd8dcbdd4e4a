"""The gradient API (issue #5): ``sensitivity``, ``one_at_a_time`` and ``calibrate``.

* AD elasticities of the Monte Carlo simulator against central finite differences of
  ``simulate`` on the same road seeds (common random numbers), for every parameter of the
  table-damper Sunswift VII, and reverse mode against forward mode.
* With linear dampers: the seed-averaged AD elasticities against the exact ones of the
  spectral engine (``jax.jacfwd`` of ``spectral_metrics``), within Monte Carlo error; the
  quarter-car law P = pi^2 n0^2 Gd u k_t in elasticity form.
* The one-at-a-time sweep's slope at the nominal point against its AD tangent.
* Calibration recovers a known roughness from synthetic "measured" data.

Expensive runs are module-scoped fixtures (float64 throughout).
"""

from __future__ import annotations

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ehsa_jax as ej
from ehsa_jax.report import REPORT_QUOTES, REPORT_SWEEPS
from ehsa_jax._spectral import spectral_metrics

DT = 1e-3
GD = 64e-6  # class B, m^3
TABLE = ej.sunswift_vii("table")
WHEELBASE = float(TABLE.l_front + TABLE.l_rear)  # 3.12 m
# The rear input is the front one delayed by tau = wheelbase / u, taken from the Ornstein-Uhlenbeck
# bridge inside grid step floor(tau / dt) (see tests/solve/test_integration_strategies.py). The sample paths are
# continuous in tau but the bridge noise switches to the next step where tau / dt crosses an
# integer, so finite differences must not straddle one: put the delay half-way between two
# whole steps (187.5 steps, u = 16.64 m/s ~ 59.9 km/h); a step h in ln(speed) or ln(l_front)
# moves it by at most 187.5 h steps (0.09 for h = 5e-4).
SPEED = WHEELBASE / (187.5 * DT)
FD_H = 5e-4  # central differences at exp(+-h): truncation below ~1e-3 relative (h = 1e-3 gives 9e-3 for speed)
FD_KW = dict(seeds=4, duration=5.0, warmup=1.0, dtype="float64")
# AD vs FD: 2 % relative (the issue) plus an absolute floor for elasticities near 0. The
# table damper makes the RK4 map only piecewise smooth in the parameters (a stage crossing a
# table breakpoint), which leaves an h-independent AD - FD residual of up to ~2e-4 for the
# geometry parameters (measured for h = 2e-4 .. 1e-3); 1e-3 covers it with margin and is still
# 1/20 of the smallest physically interesting elasticities (~0.02).
FD_REL, FD_ABS = 0.02, 1e-3
LINEAR_PARAMS = ("tyre_rate_front", "tyre_rate_rear", "body_mass", "damper_front.coefficient",
                 "damper_rear.coefficient", "gd")


def leaf(car, name: str):
    """The vehicle leaf at a dotted name, e.g. ``damper_front.force_values``."""
    return functools.reduce(getattr, name.split("."), car)


def scale(car, name: str, factor):
    """``car`` with leaf ``name`` multiplied by ``factor`` (a whole damper table for force_values)."""
    return eqx.tree_at(lambda c: leaf(c, name), car, jnp.asarray(leaf(car, name)) * factor)


def axle_points(metrics: dict, outputs) -> list:
    """Values at (metric, point) outputs from per-corner metrics (..., points): ``front`` /
    ``rear`` are the mean of the two corners of the axle, ``CoG`` (and a quarter car's ``Q``)
    the first point (written here independently of ehsa_jax.gradients; numpy or jax arrays)."""
    rows = []
    for name, point in outputs:
        x = metrics[name]
        off = 1 if name == "awz_m_s2" else 0
        if point in ("CoG", "Q"):
            rows.append(x[..., 0])
        else:
            i = off + (0 if point == "front" else 2)
            rows.append(0.5 * (x[..., i] + x[..., i + 1]))
    return rows


def axle_values(metrics: dict, outputs) -> np.ndarray:
    """Per-seed values (O, ..., N) of a ``SimResult``'s metrics (..., N, points)."""
    return np.array(axle_points(metrics, outputs))


# --------------------------------------------------------------------------------------
# 1. AD against finite differences on common seeds (table dampers, every parameter)


@pytest.fixture(scope="module")
def table_forward():
    return ej.sensitivity(TABLE, SPEED, GD, mode="forward", **FD_KW)


@pytest.fixture(scope="module")
def table_fd(table_forward):
    """Seed means (O, P) at exp(+h), exp(-h) of every parameter, and the nominal values (O, N),
    from one batched ``simulate`` call on the fixture's seeds."""
    names = table_forward.parameters
    sets = []  # (car, speed, gd)
    for name in names:
        for sign in (1.0, -1.0):
            f = math.exp(sign * FD_H)
            if name == "speed":
                sets.append((TABLE, SPEED * f, GD))
            elif name == "gd":
                sets.append((TABLE, SPEED, GD * f))
            else:
                sets.append((scale(TABLE, name, f), SPEED, GD))
    sets.append((TABLE, SPEED, GD))
    res = ej.simulate([s[0] for s in sets], np.array([s[1] for s in sets]), np.array([s[2] for s in sets]),
                      **dict(FD_KW, seeds=table_forward.seeds))
    assert not res.failed.any()
    delay_steps = [math.floor(float(c.l_front + c.l_rear) / (u * DT)) for c, u, _ in sets]
    vals = axle_values(res.metrics, table_forward.outputs)  # (O, 2P+1, N)
    means = vals.mean(-1)
    return means[:, 0:-1:2], means[:, 1:-1:2], vals[:, -1], delay_steps


def test_parameter_names_cover_the_car_speed_and_gd():
    names = ej.parameter_names(TABLE)
    assert names[-2:] == ("speed", "gd")
    assert {"tyre_rate_front", "body_mass", "l_front", "damper_front.force_values", "damper_rear.force_values",
            "motion_ratio_rear", "roll_inertia"} <= set(names)
    assert not any("stroke" in n or "contact_length" in n or n.endswith("velocity") for n in names)
    assert "contact_length" in ej.parameter_names(TABLE, envelope=True)
    linear = ej.parameter_names(ej.sunswift_vii("linear"))
    assert "damper_front.coefficient" in linear and "damper_rear.coefficient" in linear
    quarter = ej.parameter_names(ej.QuarterCar.from_full(ej.sunswift_vii("linear")))
    assert set(quarter) == {"sprung_mass", "unsprung_mass", "spring_rate", "motion_ratio", "tyre_rate",
                            "damper.coefficient", "speed", "gd"}


def test_ad_elasticities_match_central_differences_for_every_parameter(table_forward, table_fd):
    r = table_forward
    up, dn, nominal, delay_steps = table_fd
    assert r.parameters == ej.parameter_names(TABLE)
    assert not r.failed.any() and r.values.shape == (7, 4) and r.derivatives.shape == (7, len(r.parameters), 4)
    # the differentiated run is the simulator: same values seed by seed
    np.testing.assert_allclose(r.values, nominal, rtol=1e-10)
    # no perturbation moved the rear delay across a whole step
    assert len(set(delay_steps)) == 1, delay_steps
    fd = (np.log(up) - np.log(dn)) / (2 * FD_H)  # d ln M / d ln p, M the seed mean
    ad = r.elasticity
    bad = [(p, r.outputs[o], round(float(ad[o, j]), 5), round(float(fd[o, j]), 5))
           for j, p in enumerate(r.parameters) for o in range(len(r.outputs))
           if not abs(ad[o, j] - fd[o, j]) <= FD_REL * abs(fd[o, j]) + FD_ABS]
    assert not bad, bad
    # the comparison is not vacuous: most elasticities are far from 0 and from each other
    assert np.sum(np.abs(fd) > 0.05) > 60
    # physics on the way: P ~ Gd (nearly: the dampers are nonlinear), xi and a_wz ~ sqrt(Gd)
    j = r.parameters.index("gd")
    assert np.all(np.abs(ad[:2, j] - 1.0) < 0.05) and np.all(np.abs(ad[2:, j] - 0.5) < 0.05)


def test_reverse_mode_gives_the_forward_mode_derivatives(table_forward):
    fwd = table_forward
    rev = ej.sensitivity(TABLE, SPEED, GD, mode="reverse", **FD_KW)
    assert rev.mode == "reverse" and fwd.mode == "forward"
    np.testing.assert_array_equal(rev.seeds, fwd.seeds)
    # two programs: equal to rounding (1e-10 when XLA contracts multiply-adds differently, conftest.py)
    np.testing.assert_allclose(rev.values, fwd.values, rtol=1e-9)
    # per seed and output, relative to that output's largest derivative (entries near 0): the
    # issue asks for 1e-6; in float64 the two modes differ by rounding only (measured 4e-14)
    scale_o = np.max(np.abs(fwd.derivatives), axis=(1, 2), keepdims=True)
    err = np.abs(rev.derivatives - fwd.derivatives) / scale_o
    assert err.max() < 1e-9, err.max()
    np.testing.assert_allclose(rev.elasticity, fwd.elasticity, rtol=1e-6, atol=1e-8)


def test_result_accessors(table_forward):
    r = table_forward
    e, s = r.of("power_mean_W", "front", "tyre_rate_front")
    o, p = r.outputs.index(("power_mean_W", "front")), r.parameters.index("tyre_rate_front")
    assert e == r.elasticity[o, p] and s == r.elasticity_sem[o, p] and s > 0
    # elasticity = seed mean of dm/dln p over the seed mean of m
    assert e == pytest.approx(r.derivatives[o, p].mean() / r.values[o].mean(), rel=1e-12)
    assert r.nominal[p] == pytest.approx(float(TABLE.tyre_rate_front))
    assert r.nominal[r.parameters.index("speed")] == pytest.approx(SPEED)
    assert np.isnan(r.nominal[r.parameters.index("damper_front.force_values")])
    doc = r.to_json()
    assert doc["elasticity"]["power_mean_W[front]"]["tyre_rate_front"]["value"] == pytest.approx(e)
    assert doc["parameters"]["damper_front.force_values"] is None and doc["n_seeds"] == 4
    assert len(r.rows()) == len(r.parameters) and "tyre_rate_front" in r.table()
    with pytest.raises(ej.InputError, match="parameter"):
        r.of("power_mean_W", "front", "wing_span")
    with pytest.raises(ej.InputError, match="not computed"):
        r.of("power_mean_W", "CoG", "gd")


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(parameters=("wing_span",)), "parameter"),
        (dict(metrics=("power_peak_W",)), "metric"),
        (dict(mode="sideways"), "mode"),
        (dict(seeds=1), "seeds"),
        (dict(seeds=[3]), "seeds"),
        (dict(duration=0.0105), "duration"),
        (dict(dtype="float16"), "dtype"),
    ],
)
def test_sensitivity_input_errors(kw, match):
    with pytest.raises(ej.InputError, match=match):
        ej.sensitivity(TABLE, SPEED, GD, **dict(dict(seeds=2, duration=1.0), **kw))


# --------------------------------------------------------------------------------------
# 2. linear dampers: Monte Carlo elasticities against the exact spectral ones


LIN_KW = dict(seeds=16, duration=10.0, warmup=2.0, dtype="float64")
N_SEM = 3.0
MC_BIAS = 5e-3  # xi and a_wz are square roots of 10-s mean squares: an O(1/(N T)) ratio bias, well below this


def _as_f64(tree):
    return jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), tree)


def exact_elasticities(car, speed, gd, names, outputs):
    """d ln(metric at point) / d ln(parameter) (O, P) by jax.jacfwd of ``spectral_metrics`` (exact,
    same road model and cut-off as the simulator)."""
    car = _as_f64(car)

    def log_metrics(theta):
        v, u, g = car, speed, gd
        for i, name in enumerate(names):
            f = jnp.exp(theta[i])
            if name == "speed":
                u = u * f
            elif name == "gd":
                g = g * f
            else:
                v = eqx.tree_at(lambda c, name=name: leaf(c, name), v, leaf(v, name) * f)
        return jnp.log(jnp.stack(axle_points(spectral_metrics(v, u, g), outputs)))

    return np.asarray(jax.jit(jax.jacfwd(log_metrics))(jnp.zeros(len(names))))


@pytest.fixture(scope="module")
def linear_case():
    car = ej.sunswift_vii("linear")
    speed = 60 / 3.6
    r = ej.sensitivity(car, speed, GD, parameters=LINEAR_PARAMS, **LIN_KW)
    exact = exact_elasticities(car, speed, GD, LINEAR_PARAMS, r.outputs)
    return r, exact


def test_linear_car_elasticities_agree_with_the_spectral_engine(linear_case):
    r, exact = linear_case
    assert r.outputs == tuple((m, p) for m in ("power_mean_W", "xi_rms", "awz_m_s2")
                              for p in (("CoG", "front", "rear") if m == "awz_m_s2" else ("front", "rear")))
    assert not r.failed.any()
    e, s = r.elasticity, r.elasticity_sem
    vehicle = [j for j, p in enumerate(r.parameters) if p != "gd"]
    # a meaningful test: the standard errors resolve a few hundredths of an elasticity
    assert np.all(s[:, vehicle] < 0.02) and np.all(s[:, vehicle] > 0), s
    z = (e - exact) / np.where(s > 0, s, np.inf)
    bad = [(r.parameters[j], r.outputs[o], round(float(e[o, j]), 4), round(float(exact[o, j]), 4),
            round(float(z[o, j]), 2))
           for o in range(len(r.outputs)) for j in vehicle
           if not abs(e[o, j] - exact[o, j]) <= N_SEM * s[o, j] + MC_BIAS]
    assert not bad, bad
    # the exact values are not trivial: d ln P_F / d ln k_tF ~ 1, body mass lowers xi and the CoG a_wz
    assert exact[0, 0] == pytest.approx(0.99, abs=0.02) and np.all(exact[2:5, 2] < -0.9)


def test_linear_car_is_exactly_proportional_to_gd_seed_by_seed(linear_case):
    """A linear car on a profile proportional to sqrt(Gd) (same noise): per seed P ~ Gd and
    xi, a_wz ~ sqrt(Gd), so d m_s / d ln Gd = m_s (power) and m_s / 2 exactly."""
    r, exact = linear_case
    j = r.parameters.index("gd")
    power = np.array([m == "power_mean_W" for m, _ in r.outputs])
    expect = np.where(power, 1.0, 0.5)
    np.testing.assert_allclose(r.derivatives[:, j, :], expect[:, None] * r.values, rtol=1e-8)
    np.testing.assert_allclose(exact[:, j], expect, atol=1e-9)
    assert np.all(r.elasticity_sem[:, j] < 1e-8)


# --------------------------------------------------------------------------------------
# 3. the quarter-car law in elasticity form


QUARTER_LAW = {"tyre_rate": 1.0, "damper.coefficient": 0.0, "sprung_mass": 0.0, "unsprung_mass": 0.0,
               "spring_rate": 0.0, "motion_ratio": 0.0, "gd": 1.0, "speed": 1.0}


def test_quarter_car_law_elasticities():
    """P = pi^2 n0^2 Gd u k_t: d ln P / d ln k_t = d ln P / d ln Gd = d ln P / d ln u = 1 and 0
    for damping, masses, spring and motion ratio, for the damper and the tyre power. The road's
    low-frequency cut-off (0.01 cycles/m) moves the exact values slightly off the law; the
    spectral engine gives that bias (at most 1.5e-3, for speed)."""
    car = ej.QuarterCar.from_full(ej.sunswift_vii("linear"), "front")
    speed = 60 / 3.6
    names = tuple(QUARTER_LAW)
    assert set(names) == set(ej.parameter_names(car))
    r = ej.sensitivity(car, speed, GD, parameters=names, metrics=("power_mean_W", "tyre_power_W"), mode="forward",
                       **LIN_KW)
    assert r.outputs == (("power_mean_W", "Q"), ("tyre_power_W", "Q"))
    law = np.array([QUARTER_LAW[p] for p in names])
    exact = exact_elasticities(car, speed, GD, names, r.outputs)
    bias = np.abs(exact - law)
    assert bias.max() < 2e-3, bias  # the cut-off hardly matters ...
    assert bias[0, names.index("speed")] > 1e-4  # ... but it is there (longer waves at higher speed)
    e, s = r.elasticity, r.elasticity_sem
    assert np.all(s[:, :6] < 0.03), s  # the sem resolves the law's 0 and 1
    bad = [(p, r.outputs[o][0], round(float(e[o, j]), 4), round(float(s[o, j]), 4))
           for o in range(2) for j, p in enumerate(names)
           if not abs(e[o, j] - law[j]) <= N_SEM * s[o, j] + bias[o, j] + 1e-3]
    assert not bad, bad
    # and the level itself: the seed mean of P is the law within Monte Carlo error
    law_p = np.pi**2 * ej.N0**2 * GD * speed * float(car.tyre_rate)
    exact_p = ej.spectral(car, speed, GD).metrics["power_mean_W"][0]
    assert abs(r.mean[0] - exact_p) <= N_SEM * r.sem[0] and abs(exact_p / law_p - 1) < 0.01


# --------------------------------------------------------------------------------------
# 4. one-at-a-time sweep against the gradient


@pytest.mark.parametrize("parameter, gradient", [("tyre_rate_front", True), ("body_mass", False)])
def test_one_at_a_time_slope_matches_the_gradient(parameter, gradient, table_forward):
    """The sweep's central difference at the nominal point against the AD elasticity on the same
    seeds: the sweep's own (``gradient=True``; it equals the full sensitivity's) or, to spare a
    compilation, the full sensitivity's."""
    res = ej.one_at_a_time(TABLE, parameter, SPEED, GD, factors=(0.95, 1.0, 1.05), gradient=gradient, **FD_KW)
    assert res.outputs == table_forward.outputs and res.parameter == parameter
    # factor 1: same roads and car, another program (equal to rounding: 1e-10 with the suite's XLA flags)
    np.testing.assert_allclose(res.values[1], table_forward.values, rtol=1e-9)
    np.testing.assert_allclose(res.ratio[1], 1.0, rtol=1e-14)
    np.testing.assert_allclose(res.ratio_sem[1], 0.0, atol=1e-14)
    j = table_forward.parameters.index(parameter)
    if gradient:
        np.testing.assert_allclose(res.elasticity, table_forward.elasticity[:, j], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(res.elasticity_sem, table_forward.elasticity_sem[:, j], rtol=1e-9, atol=1e-12)
        assert "elasticity_at_nominal" in res.to_json()
        e = res.elasticity
    else:
        assert res.elasticity is None and "elasticity_at_nominal" not in res.to_json()
        e = table_forward.elasticity[:, j]
    # central difference of ln(ratio) in ln(factor): d ln M / d ln p + O(0.05^2)
    slope = (np.log(res.ratio[2]) - np.log(res.ratio[0])) / math.log(1.05 / 0.95)
    assert np.all(np.abs(slope - e) <= FD_REL * np.abs(slope) + 2e-3), (slope, e)
    assert np.sum(np.abs(slope) > 0.1) >= 3  # not a flat response
    # the tangent line 1 + E (f - 1) is close to the ratio at f = 1.05
    assert np.all(np.abs(res.ratio[2] - (1 + 0.05 * e)) < 5e-3)
    r, s = res.at(1.05, "power_mean_W", "front")
    assert r == res.ratio[2, 0] and s == res.ratio_sem[2, 0] and s > 0
    assert res.to_json()["factors"] == [0.95, 1.0, 1.05]


def test_one_at_a_time_input_errors():
    with pytest.raises(ej.InputError, match="factors"):
        ej.one_at_a_time(TABLE, "body_mass", SPEED, GD, factors=(0.9, 1.1), seeds=2, duration=1.0)
    with pytest.raises(ej.InputError, match="parameter"):
        ej.one_at_a_time(TABLE, "wing_span", SPEED, GD, seeds=2, duration=1.0)


def test_report_sweeps_name_real_parameters():
    """Figs. 23-27: each sweep names a parameter of the car with its damper, includes the
    nominal factor 1, and every quoted ratio is at a swept factor, metric and point."""
    assert set(REPORT_SWEEPS) == {"fig23", "fig24", "fig25", "fig26", "fig27"}
    for fig, sw in REPORT_SWEEPS.items():
        assert sw["parameter"] in ej.parameter_names(ej.sunswift_vii(sw["damper"])), fig
        assert 1.0 in sw["factors"] and all(f > 0 for f in sw["factors"]), fig
    fig27 = REPORT_SWEEPS["fig27"]
    assert fig27["parameter"].startswith("damper_front") and fig27["damper"] == "linear"
    for fig, factor, metric, point, ratio in REPORT_QUOTES:
        assert factor in REPORT_SWEEPS[fig]["factors"], (fig, factor)
        assert metric in ("power_mean_W", "xi_rms", "awz_m_s2") and point in ("front", "rear", "CoG")
        assert 0.5 < ratio < 2.0


# --------------------------------------------------------------------------------------
# 5. calibration


CAL_KW = dict(duration=5.0, warmup=1.0, dtype="float64")
SEEDS = np.arange(128).reshape(2, 64)
SEEDS_B = SEEDS.flat[:8]  # the calibration's road seeds
SEEDS_A = SEEDS.flat[8:]  # the "measurement": 120 other roads, so its own error is small


@pytest.fixture(scope="module")
def measured():
    """Synthetic measurements at a known roughness, per seed: the table-damper car at Gd = 64e-6.
    Two identical parameter sets with one row of 64 seeds each make 128 columns, the batch of
    the finite-difference run, so its compilation is reused."""
    res = ej.simulate([TABLE, TABLE], np.full(2, SPEED), np.full(2, GD), seeds=SEEDS, control_variate=False, **CAL_KW)
    assert not res.failed.any()
    m = {k: v.reshape((-1,) + v.shape[2:]) for k, v in res.metrics.items()}  # (128 seeds, points)
    vd = 0.5 * (m["damper_velocity_rms_m_s"][:, 0] + m["damper_velocity_rms_m_s"][:, 1])
    awz = m["awz_m_s2"][:, 0]
    n = SEEDS_B.size
    return {"vd_B": vd[:n], "vd_A": vd[n:], "awz_B": awz[:n], "awz_A": awz[n:]}


@pytest.mark.parametrize("metric, point, key", [("damper_velocity_rms_m_s", "front", "vd"), ("awz_m_s2", "CoG", "awz")])
def test_calibration_recovers_the_roughness(measured, metric, point, key):
    # on other roads: within the calibration's stated uncertainty
    a = measured[f"{key}_A"]
    target = float(a.mean())
    target_rel_sem = a.std(ddof=1) / math.sqrt(a.size) / target
    cal = ej.calibrate(TABLE, SPEED, target, metric=metric, point=point, gd0=16e-6, seeds=SEEDS_B, **CAL_KW)
    assert (cal.metric, cal.point) == (metric, point)
    assert abs(cal.simulated / target - 1) < 1e-4 and cal.iterations >= 2  # Newton from 4x too smooth
    assert cal.gd_sem_m3 > 0 and abs(cal.gd_m3 - GD) <= 3 * cal.gd_sem_m3, (cal.gd_m3, cal.gd_sem_m3)
    # the measurement (120 roads) is much less noisy than the calibration (8 roads), so 3 stated
    # sem is a fair bound for the difference
    assert target_rel_sem / cal.elasticity < 0.5 * cal.gd_sem_m3 / cal.gd_m3
    # the stated sem is the metric's sem carried through the slope d ln m / d ln Gd
    assert cal.gd_sem_m3 == pytest.approx(cal.gd_m3 * cal.simulated_sem / cal.simulated / cal.elasticity, rel=1e-12)
    assert 0.4 < cal.elasticity < 0.6  # an RMS ~ sqrt(Gd) (nearly: table dampers)
    assert cal.iso_class == "B" and cal.history[-1] == (cal.gd_m3, cal.simulated)
    assert f"{metric}[{point}]" in cal.predicted and "power_mean_W[front]" in cal.predicted
    assert cal.predicted[f"{metric}[{point}]"]["mean"] == pytest.approx(cal.simulated, rel=1e-12)
    # on the same roads the root is Gd itself, to the tolerance: |ln m/target| < tol, m ~ Gd^e
    same = ej.calibrate(TABLE, SPEED, float(measured[f"{key}_B"].mean()), metric=metric, point=point, gd0=16e-6,
                        seeds=SEEDS_B, **CAL_KW)
    assert abs(same.gd_m3 / GD - 1) <= 1.5e-4 / same.elasticity, same.gd_m3 / GD - 1
    assert same.gd_m3 != cal.gd_m3


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(point="middle"), "point"),
        (dict(target=-1.0), "target"),
        (dict(metric="comfort"), "metric"),
        (dict(metric="awz_m_s2", point="Q"), "point"),
        (dict(gd0=-1e-6), "roughness"),
        (dict(max_iter=0), "max_iter"),
    ],
)
def test_calibration_input_errors(kw, match):
    args = dict(target=0.03)
    args.update(kw)
    with pytest.raises(ej.InputError, match=match):
        ej.calibrate(TABLE, SPEED, args.pop("target"), seeds=2, duration=1.0, **args)


def test_calibration_that_cannot_converge_says_so():
    with pytest.raises(ej.InputError, match="max_iter"):
        ej.calibrate(TABLE, SPEED, 0.05, gd0=1e-6, max_iter=1, seeds=SEEDS_B, **CAL_KW)
