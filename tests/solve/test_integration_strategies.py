"""The integration strategies (solve.Diffeqsolve, CheckpointedScan, ForwardMode): gradients through the
Monte-Carlo simulator (diffrax + MonitoredRK4 + road generator) and the three derivative routes agree."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import ehsa_jax as ej
from ehsa_jax.solve import CheckpointedScan, Diffeqsolve, ForwardMode
from ehsa_jax.comfort import wk_discrete
from ehsa_jax.road import Road, history_length, seed_keys
from helpers import SIM

N, DT = 4, 1e-3
CFG = SIM.Settings(dt=DT, chunk=500, warm_steps=500, n_steps=2000, history=history_length(3.12 / 10, DT, 0),
                   contact_loss=False, record=False)


CAR = ej.sunswift_vii("table")


def _objective(params):
    """Seed-averaged front mean power and CoG a_wz of the table-damper Sunswift (common seeds)."""
    car = eqx.tree_at(lambda c: (c.tyre_rate_front, c.body_mass), CAR, (params["kt"], params["mass"]))
    speed = params["speed"]
    road = Road(speed=jnp.full((N,), speed), gd=jnp.full((N,), params["gd"]), cutoff=jnp.asarray(0.01),
                delay=car.wheelbase / speed * jnp.ones(N), contact_length=jnp.zeros(N), keys=seed_keys(np.arange(N)))
    m, _, _ = SIM.run_columns(SIM.corner_model(car, jnp.float64), wk_discrete("iso2631", CFG.dt, jnp.float64, "rk4"), road, CFG)
    return jnp.mean(m["power_mean_W"][:2]), jnp.mean(m["awz_m_s2"][0])


def test_gradients_match_central_differences_with_common_random_numbers():
    p0 = {"kt": 262300.0, "mass": 786.0, "speed": 16.7, "gd": 64e-6}
    jac = jax.jit(jax.jacrev(_objective))(p0)
    f = jax.jit(_objective)
    # speed: a small step, so that floor(wheelbase / (speed dt)) (the rear delay in whole steps)
    # stays the same; the road is continuous in speed but has a kink where it changes
    for name, h in [("kt", 500.0), ("mass", 2.0), ("speed", 0.005), ("gd", 1e-7)]:
        up, dn = dict(p0), dict(p0)
        up[name] += h
        dn[name] -= h
        (pu, au), (pd, ad) = f(up), f(dn)
        for out, fd in ((0, (pu - pd) / (2 * h)), (1, (au - ad) / (2 * h))):
            ad_value = float(jac[out][name])
            assert abs(ad_value - fd) <= 0.02 * abs(fd) + 1e-12, (name, out, ad_value, fd)
    # the quarter-car law in elasticity form, seen in the full car: d ln P / d ln k_t ~ 1
    p, _ = f(p0)
    assert abs(float(jac[0]["kt"]) * p0["kt"] / float(p) - 1.0) < 0.1
    assert abs(float(jac[0]["gd"]) * p0["gd"] / float(p) - 1.0) < 0.05  # P proportional to Gd


def test_derivative_routes_agree():
    """Three routes to the same derivative of the full table-damper run (float64): tangents
    through the checkpointed scan (``CheckpointedScan``, its values checked against diffeqsolve's), through diffeqsolve
    with ``diffrax.ForwardMode``, and the reverse pass (the dot-product test <u, J v> = <J^T u, v>)."""
    import dataclasses

    wk = wk_discrete("iso2631", CFG.dt, jnp.float64, "rk4")
    road = Road(speed=jnp.full((N,), 16.7), gd=jnp.full((N,), 64e-6), cutoff=jnp.asarray(0.01),
                delay=CAR.wheelbase / 16.7 * jnp.ones(N), contact_length=jnp.zeros(N), keys=seed_keys(np.arange(N)))
    names = ("power_mean_W", "xi_rms", "awz_m_s2", "stroke_max_m")

    def run(theta, cfg):  # theta: log-factors on (tyre rate front, body mass, front table, gd)
        car = eqx.tree_at(lambda c: (c.tyre_rate_front, c.body_mass, c.damper_front.force_values), CAR,
                          (CAR.tyre_rate_front * jnp.exp(theta[0]), CAR.body_mass * jnp.exp(theta[1]),
                           CAR.damper_front.force_values * jnp.exp(theta[2])))
        r = dataclasses.replace(road, gd=road.gd * jnp.exp(theta[3]))
        m, _, _ = SIM.run_columns(SIM.corner_model(car, jnp.float64), wk, r, cfg)
        return jnp.concatenate([m[k].reshape(-1) for k in names])

    scan = dataclasses.replace(CFG, integration=CheckpointedScan())
    fwd = dataclasses.replace(CFG, integration=ForwardMode())
    plain = dataclasses.replace(CFG, integration=Diffeqsolve())
    theta, v = jnp.zeros(4), jnp.array([0.3, -0.7, 0.5, 0.2])
    y_s, t_s = jax.jit(lambda: jax.jvp(lambda th: run(th, scan), (theta,), (v,)))()
    y_f, t_f = jax.jit(lambda: jax.jvp(lambda th: run(th, fwd), (theta,), (v,)))()
    # three programs: equal to rounding (1e-10 when XLA contracts multiply-adds differently, conftest.py)
    np.testing.assert_allclose(y_s, y_f, rtol=1e-9)
    np.testing.assert_allclose(y_s, jax.jit(lambda: run(theta, plain))(), rtol=1e-9)
    scale = np.max(np.abs(np.asarray(t_f)))
    np.testing.assert_allclose(t_s, t_f, rtol=1e-9, atol=1e-12 * scale)
    assert np.max(np.abs(np.asarray(t_s))) > 0
    u = jax.random.normal(jax.random.PRNGKey(0), y_s.shape, jnp.float64)
    (g,) = jax.jit(lambda: jax.vjp(lambda th: run(th, scan), theta)[1](u))()
    np.testing.assert_allclose(float(jnp.dot(g, v)), float(jnp.dot(u, t_s)), rtol=1e-9)
