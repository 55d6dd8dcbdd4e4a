"""The suspension beyond the spring and the damper (docs/suspension.md): tyre damping c_t
(linear: both engines), strut friction, bump and rebound stops, the progressive tyre."""

import dataclasses
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ehsa_jax as ej
from ehsa_jax import cli
from ehsa_jax.vehicle import Friction, RideState, Stops, corner_model, elastic_tyre_force, preset_text
from ehsa_jax.vehicle import ride_accelerations, ride_forces, stored_energy, vehicle_from_dict
from helpers import quarter

U = 60 / 3.6
GD = 64e-6
CT = 300.0  # N s/m, the example of ../shared/CONVENTIONS.md
BASE = quarter()  # the Sunswift front corner (170 kg, 9 kg, 31.6 kN/m, 262.3 kN/m, 4550 N s/m)
DAMPED = dataclasses.replace(BASE, tyre_damping=jnp.asarray(CT))
RUN = dict(seeds=8, duration=2.0, warmup=1.0, dtype="float64", envelope=True)


@jax.jit
def _forces(model, ride, zg, vg):
    f = ride_forces(model, ride, zg, False, vg)
    return f, ride_accelerations(model, f)


def _state(model, n, key=0, scale=1.0):
    k1, k2, k3, k4 = jax.random.split(jax.random.PRNGKey(key), 4)
    nq = model.n_body + model.n_corners
    q = scale * 0.02 * jax.random.normal(k1, (nq, n), jnp.float64)
    v = 0.3 * jax.random.normal(k2, (nq, n), jnp.float64)
    zg = scale * 0.02 * jax.random.normal(k3, (model.n_corners, n), jnp.float64)
    vg = 0.3 * jax.random.normal(k4, (model.n_corners, n), jnp.float64)
    return RideState(q, v), zg, vg


@pytest.fixture(scope="module")
def pair():
    """The car without and with tyre damping on common seeds (one call, two parameter sets)."""
    return ej.simulate([dataclasses.replace(BASE, tyre_damping=jnp.asarray(0.0)), DAMPED], U, GD, control_variate=False,
                       **RUN)


# ------------------------------------------------------------------------------------------
# tyre damping


def test_no_tyre_damping_is_the_old_model_bit_for_bit():
    """Without the leaf the model has no new leaf and takes the old path; c_t = 0 gives the same
    forces bit for bit and the same spectral metrics."""
    assert BASE.tyre_damping is None and len(jax.tree.leaves(BASE)) == 9
    assert corner_model(BASE, jnp.float64).tyre_damping is None
    for car in (ej.sunswift_vii("table"), BASE):
        field = "tyre_damping_front" if isinstance(car, ej.FullCar) else "tyre_damping"
        zero = dataclasses.replace(car, **{field: jnp.asarray(0.0)})
        a, b = corner_model(car, jnp.float64), corner_model(zero, jnp.float64)
        ride, zg, vg = _state(a, 8)
        (fa, acc_a), (fb, acc_b) = _forces(a, ride, zg, None), _forces(b, ride, zg, vg)
        for key in ("fd", "fc", "ft", "xi", "pd"):
            np.testing.assert_array_equal(fa[key], fb[key], err_msg=key)
        for x, y in zip(acc_a, acc_b):
            np.testing.assert_array_equal(x, y)
    s0 = ej.spectral(BASE, U, GD, envelope=True).metrics
    s1 = ej.spectral(dataclasses.replace(BASE, tyre_damping=0.0), U, GD, envelope=True).metrics
    for k in s0:
        np.testing.assert_allclose(s0[k], s1[k], rtol=1e-12, err_msg=k)


def test_tyre_damping_monte_carlo_vs_spectral(pair):
    """What c_t changes (common seeds: the paired difference, its own error bar) is the exact
    frequency-domain change, for the damper power, xi, a_wz and the damper velocity; the power the
    tyre feeds into the wheel is still all dissipated in the damper (quarter car; exactly in the
    spectral engine, in Monte Carlo to the step-end quadrature's O(dt) bias of the c_t v_g v_u
    term, +0.4 W here: docs/suspension.md)."""
    exact = [ej.spectral(c, U, GD, envelope=True).metrics for c in (BASE, DAMPED)]
    for name in ("power_mean_W", "xi_rms", "awz_m_s2", "damper_velocity_rms_m_s"):
        x = pair.metrics[name][..., 0]  # (2, seeds)
        d = x[1] - x[0]
        sem = d.std(ddof=1) / np.sqrt(d.size)
        want = exact[1][name][0] - exact[0][name][0]
        assert abs(d.mean() - want) < 4 * sem + 2e-3 * abs(exact[0][name][0]), (name, d.mean(), sem, want)
        assert abs(want) > 2 * sem, name  # the change is resolved
    np.testing.assert_allclose(exact[1]["tyre_power_W"], exact[1]["power_mean_W"], rtol=1e-9)
    p, t = pair.metrics["power_mean_W"][1, :, 0], pair.metrics["tyre_power_W"][1, :, 0]
    assert abs(np.mean(t - p)) < 4 * np.std(t - p, ddof=1) / np.sqrt(t.size) + 0.03 * np.mean(p)


def test_tyre_loss_converges_to_the_exact_one_as_dt_shrinks(pair):
    """The tyre damper's loss is set by the road's high frequencies: Monte Carlo on the step grid
    (road velocity constant over a step) converges to the exact enveloped value at first order
    in dt."""
    exact = float(ej.spectral(DAMPED, U, GD, envelope=True).metrics["loss_tyre_W"][0])
    e1 = pair.mean("loss_tyre_W")[1, 0] / exact - 1
    fine = ej.simulate(DAMPED, U, GD, **dict(RUN, dt=2.5e-4, duration=1.0, seeds=4))
    e2 = fine.mean("loss_tyre_W")[0] / exact - 1
    assert -0.2 < e1 < -0.05 and abs(e2) < 0.45 * abs(e1), (e1, e2)
    assert np.all(pair.metrics["loss_tyre_W"][0] == 0)


def test_damper_share_converges_while_the_tyre_loss_grows_with_the_road_bandwidth():
    """On a w = 2 road the viscous tyre's loss grows as the contact patch (the road's upper
    wavenumber ~ 1/l) shrinks, towards c_t q / T (T = l/u, q = 2 pi^2 n0^2 Gd u: the wheel cannot
    follow: the ratio tends to 1, from above by the wheel's own velocity), and is infinite in point
    contact; the damper's share converges to its point-contact
    value (26.27 W here; 27.61 W without c_t, pi^2 n0^2 Gd u k_t)."""
    point = ej.spectral(DAMPED, U, GD, cutoff=0.0).metrics
    assert np.isinf(point["loss_tyre_W"][0])
    q = 2 * np.pi**2 * ej.N0**2 * GD * U
    gaps, ratios = [], []
    for length in (0.1, 0.03, 0.01, 0.003):
        m = ej.spectral(dataclasses.replace(DAMPED, contact_length=length), U, GD, cutoff=0.0, envelope=True).metrics
        gaps.append(abs(m["power_mean_W"][0] / point["power_mean_W"][0] - 1))
        ratios.append(m["loss_tyre_W"][0] / (CT * q * U / length))
        np.testing.assert_allclose(m["tyre_power_W"], m["power_mean_W"], rtol=1e-8)
    assert gaps[0] > 0.05 and all(b < a / 3 for a, b in zip(gaps, gaps[1:])), gaps  # ~ linear in l
    assert ratios[0] < 0.96 and all(abs(r - 1) < 0.01 for r in ratios[2:]), ratios
    law = np.pi**2 * ej.N0**2 * GD * U * 262300.0
    assert 0.94 < point["power_mean_W"][0] / law < 0.96  # c_t takes about 5 % of the damper's share


def test_point_contact_damper_share_with_tyre_damping_matches_an_open_range_quadrature():
    """The engine's damper share with c_t on the pure ISO road (point contact) against a direct
    quadrature of the 2-DOF response over 1e-4 - 1e8 Hz (scipy, in ln f): the tail above the
    engine's 1e4 Hz grid, where the tyre damper drives the wheel (v_u -> c_t z_g / m_u), is
    2e-4 of the share and is added in closed form (without it the engine is 2.0e-4 low)."""
    from scipy.integrate import quad

    ms, mu, ks, kt = (float(getattr(BASE, k)) for k in ("sprung_mass", "unsprung_mass", "spring_rate", "tyre_rate"))
    c = float(BASE.damper.coefficient)
    assert float(BASE.motion_ratio) == 1.0

    def vd2(log_f):  # |H_vd|^2 G_z f, the road's one-sided temporal PSD gd n0^2 u / f^2
        w = 2 * np.pi * np.exp(log_f)
        s = 1j * w
        a = np.array([[ms * s**2 + c * s + ks, -(c * s + ks)], [-(c * s + ks), mu * s**2 + (c + CT) * s + ks + kt]])
        zs, zu = np.linalg.solve(a, np.array([0.0, kt + CT * s]))
        return abs(s * (zu - zs)) ** 2 * GD * ej.N0**2 * U / np.exp(log_f)

    pieces = np.log(np.geomspace(1e-4, 1e8, 25))
    exact = c * sum(quad(vd2, a, b, limit=200, epsabs=0, epsrel=1e-11)[0] for a, b in zip(pieces, pieces[1:]))
    ours = float(ej.spectral(DAMPED, U, GD, cutoff=0.0).metrics["power_mean_W"][0])
    assert ours == pytest.approx(exact, rel=2e-5), (ours, exact)


# ------------------------------------------------------------------------------------------
# friction


def test_friction_dissipates_4_fc_x_per_cycle_and_converges_to_coulomb():
    """A harmonic stroke X sin(w t) (the body still) dissipates 4 F_c X per cycle in Coulomb
    friction (X at the damper: wheel amplitude / MR); the smooth law's deficit falls as v_s^2."""
    fc, x_wheel, w, mr = 80.0, 0.02, 2 * np.pi * 3.0, 1.2
    t = np.linspace(0.0, 2 * np.pi / w, 20001)
    errs = []
    for vs in (1e-2, 3e-3, 1e-3):
        car = dataclasses.replace(BASE, motion_ratio=jnp.asarray(mr), friction=Friction(fc, vs))
        model = corner_model(car, jnp.float64)
        n = t.size
        q = jnp.stack([jnp.zeros(n), x_wheel * jnp.sin(w * t)])
        v = jnp.stack([jnp.zeros(n), x_wheel * w * jnp.cos(w * t)])
        f = ride_forces(model, RideState(q, v), jnp.zeros((1, n)))
        energy = np.trapezoid(np.asarray(f["pf"][0]), t)
        errs.append(energy / (4 * fc * x_wheel / mr) - 1)
        np.testing.assert_allclose(f["fc"] - f["fd"] / mr - model.wheel_rate * q[1], f["ff"] / mr, atol=1e-9)
    assert -0.1 < errs[0] < 0 and abs(errs[1]) < abs(errs[0]) / 5 and abs(errs[2]) < 2e-3, errs
    v = jnp.linspace(-1.0, 1.0, 2001)
    smooth = ej.vehicle.friction_force(fc, 1e-4, v)
    far = jnp.abs(v) > 2e-3
    assert float(jnp.max(jnp.abs(jnp.where(far, smooth - fc * jnp.sign(v), 0.0)))) < 1e-12


def _balance(car, rec, dt):
    """(max |E(t) - E(0) - work|, damper J, friction J) of a recorded run of one column."""
    model = corner_model(car, np.float64)
    q, v = rec["q"].T, rec["v"].T
    e = np.asarray(stored_energy(model, RideState(q, v)))
    net = rec["ft"][:, 0] * v[1] - rec["power"][:, 0] - rec["pf"][:, 0]
    work = np.concatenate([[0.0], np.cumsum(0.5 * dt * (net[1:] + net[:-1]))])
    return np.max(np.abs(e - e[0] - work)), np.sum(rec["power"]) * dt, np.sum(rec["pf"]) * dt


@pytest.fixture(scope="module")
def harsh():
    """A quarter car with friction and stops at short stroke limits on a class-E road, and the
    same car with stops of zero rate (no force: the free stroke), in one recorded run."""
    car = dataclasses.replace(BASE, stroke_compression_limit=jnp.asarray(0.006), stroke_extension_limit=jnp.asarray(0.006),
                              friction=Friction(60.0), stops=Stops())
    free = dataclasses.replace(car, stops=Stops(0.0, 0.0, 0.0, 0.0))
    r = ej.simulate([free, car], U, 1024e-6, seeds=1, duration=1.0, warmup=0.0, dt=1e-3, chunk=500, dtype="float64",
                    record=True)
    return car, r


def test_energy_balance_closes_with_friction_and_stops(harsh):
    """Tyre work = damper + friction dissipation + change of kinetic, spring and stop energy;
    friction is a loss of its own, not in the damper power."""
    car, r = harsh
    err, damper, friction = _balance(car, {k: v[1, 0] for k, v in r.record.items() if k != "t_s"}, 1e-3)
    # (the residual is RK4's on this rough road, ~3.5e-3 of the dissipation with or without the
    # friction and stops, and falls as dt^2: measured 1.02 J -> 0.25 J at dt / 2)
    assert friction > 5.0 and damper > 100.0 and err < 5e-3 * (damper + friction), (err, damper, friction)
    assert err < friction / 5  # leaving the friction loss out would not close
    m = r.metrics
    assert np.allclose(m["loss_friction_W"][:, 0], r.record["pf"][:, 0].mean(-2), rtol=5e-3)
    assert np.allclose(m["power_mean_W"][:, 0], r.record["power"][:, 0].mean(-2), rtol=5e-3)
    assert np.all(m["power_electrical_W"] == 0) and np.all(m["loss_friction_W"] > 0)


def test_stops_push_back_beyond_the_limits_and_only_there():
    """Inside the limits the stops change nothing (bit for bit); beyond them the force is
    k_1 d + k_3 d^3 on the wheel through MR, and the stop energy is its integral."""
    car = dataclasses.replace(BASE, motion_ratio=jnp.asarray(1.1), stops=Stops(2e5, 3e9, 1e5, 5e8))
    a, b = corner_model(dataclasses.replace(car, stops=None), jnp.float64), corner_model(car, jnp.float64)
    ride, zg, vg = _state(a, 64, key=3, scale=0.5)
    (fa, _), (fb, _) = _forces(a, ride, zg, None), _forces(b, ride, zg, None)
    s = np.asarray(fb["stroke"])
    inside = (s < 0.1) & (s > -0.1)  # the quarter car's limits
    assert inside.all()
    np.testing.assert_array_equal(fa["fc"], fb["fc"])
    for stroke, force in ((0.13, 2e5 * 0.03 + 3e9 * 0.03**3), (-0.12, -(1e5 * 0.02 + 5e8 * 0.02**3))):
        zu = stroke * 1.1
        st = RideState(jnp.array([[0.0], [zu]]), jnp.zeros((2, 1)))
        f = ride_forces(b, st, jnp.zeros((1, 1)))
        np.testing.assert_allclose(f["fs"], force, rtol=1e-12)
        np.testing.assert_allclose(f["fc"] - b.wheel_rate * zu, force / 1.1, rtol=1e-12)
        d = abs(stroke) - 0.1
        k1, k3 = (2e5, 3e9) if stroke > 0 else (1e5, 5e8)
        e = stored_energy(b, st) - stored_energy(a, st)
        np.testing.assert_allclose(e, k1 * d**2 / 2 + k3 * d**4 / 4, rtol=1e-12)


def test_stops_cost_stroke_show_in_the_body_and_report_contact(harsh):
    """On a road that drives the wheel past its limits, the stops shorten the stroke, raise the
    body acceleration, carry a large force, and the stroke constraint reports the contact."""
    _, r = harsh
    f, m = ({k: v[i] for k, v in r.metrics.items()} for i in (0, 1))
    assert f["stroke_max_m"][0, 0] > 0.01 and m["stroke_max_m"][0, 0] < f["stroke_max_m"][0, 0]
    assert m["awz_m_s2"][0, 0] > 1.02 * f["awz_m_s2"][0, 0]
    assert m["stop_force_max_N"][0, 0] > 500 and np.all(f["stop_force_max_N"] == 0)
    assert r.violation[1, 0] == "stroke" and r.violation[0, 0] == "stroke"  # (the free car goes past too)


# ------------------------------------------------------------------------------------------
# the progressive tyre


def test_progressive_tyre_reduces_to_the_linear_one_and_loses_contact():
    x = jnp.linspace(-0.02, 0.02, 41)
    np.testing.assert_array_equal(elastic_tyre_force(2.6e5, x, 0.0, 0.0), 2.6e5 * x)
    base = corner_model(BASE, jnp.float64)
    lin = corner_model(dataclasses.replace(BASE, tyre_quadratic=0.0, tyre_cubic=0.0), jnp.float64)
    ride, zg, _ = _state(base, 16, key=5)
    (fa, _), (fb, _) = _forces(base, ride, zg, None), _forces(lin, ride, zg, None)
    for key in ("ft", "xi", "fc"):
        np.testing.assert_array_equal(fa[key], fb[key], err_msg=key)
    car = dataclasses.replace(BASE, tyre_quadratic=jnp.asarray(5e6), tyre_cubic=jnp.asarray(1e8))
    model = corner_model(car, jnp.float64)
    w = float(model.static_load[0, 0])
    zu = jnp.linspace(-0.03, 0.03, 61)[None]
    st = RideState(jnp.concatenate([jnp.zeros_like(zu), zu]), jnp.zeros((2, 61)))
    f = ride_forces(model, st, jnp.zeros((1, 61)), contact_loss=True)
    el = elastic_tyre_force(262300.0, -zu[0], 5e6, 1e8)
    np.testing.assert_allclose(f["ft"][0], np.maximum(el, -w), rtol=1e-12)
    np.testing.assert_allclose(f["xi"][0], -el / w, rtol=1e-12)
    assert float(f["ft"][0, 0]) > 262300.0 * 0.03  # stiffer in compression (zu = -0.03)
    with pytest.raises(ej.InputError, match="spectral engine needs a linear car"):
        ej.spectral(car, U, GD)


# ------------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize("change, match", [
    (dict(tyre_damping=-1.0), "vehicle.tyre_damping"),
    (dict(friction=Friction(2000.0)), "vehicle.friction.force must be below the static corner load"),
    (dict(friction=Friction(10.0, 0.0)), "vehicle.friction.velocity"),
    (dict(stops=Stops(bump_rate=-1.0)), "vehicle.stops.bump_rate"),
    (dict(tyre_quadratic=1e6), "vehicle.tyre_cubic must be given"),
    (dict(tyre_quadratic=1e8, tyre_cubic=0.0), "vehicle.tyre_quadratic = 1e\\+08"),
])
def test_bad_suspension_input_names_the_field(change, match):
    with pytest.raises(ej.InputError, match=match):
        ej.vehicle.check_vehicle(dataclasses.replace(BASE, **change))


@pytest.mark.parametrize("axle_keys, fragments", [
    ({"tyre_damping": -300.0}, ["[front] tyre_damping", "vehicle.tyre_damping_front", ">= 0"]),
    ({"friction": {"force": 5000.0}}, ["vehicle.friction_front.force", "static corner load"]),
    ({"stops": {"polynomial": {"bump_cubic": -1.0}}}, ["bump_cubic", "vehicle.stops_front.bump_cubic", ">= 0"]),
    ({"stops": {"table": {}}}, ["unknown definition 'table'", "polynomial"]),
])
def test_bad_vehicle_file_is_one_line_exit_2(axle_keys, fragments, tmp_path, capsys):
    doc = tomllib.loads(preset_text("sunswift-vii"))
    doc["front"].update(axle_keys)
    with pytest.raises(ej.InputError) as info:
        vehicle_from_dict(doc, source="car.toml")
    for frag in fragments:
        assert frag in str(info.value), (frag, str(info.value))
    path = tmp_path / "car.toml"
    lines = preset_text("sunswift-vii").splitlines()
    i = lines.index("[front]") + 1
    extra = [f"{k} = {v}" for k, v in axle_keys.items() if not isinstance(v, dict)]
    tables = []
    for k, v in axle_keys.items():
        if isinstance(v, dict):
            for name, body in v.items():
                if isinstance(body, dict):
                    tables += [f"[front.{k}.{name}]"] + [f"{a} = {b}" for a, b in body.items()]
                else:
                    tables += [f"[front.{k}]", f"{name} = {body}"]
    path.write_text("\n".join(lines[:i] + extra + lines[i:] + tables) + "\n")
    rc = cli.main(["simulate", "--speed-kmh", "60", "--iso-class", "C", "--vehicle", str(path), "--check"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err and fragments[-1] in err, err
