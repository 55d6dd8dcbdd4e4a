"""The generator damper's electrical loads (resistor, diode bridge into a battery, resistance-
emulating converter), their smooth forms, the loss breakdown and the energy balance
(docs/harvester.md)."""

import dataclasses
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ehsa_jax as ej
from ehsa_jax.cli import main
from ehsa_jax.dampers import BatteryBridge, EmulatedResistance, GeneratorDamper, ResistorLoad, SupercapBridge
from ehsa_jax.dampers import sunswift_generator
from ehsa_jax.dampers._loads import bridge_share, dead_band_excess
from ehsa_jax._metrics import POWER_FLOWS
from ehsa_jax.vehicle import RideState, corner_model, electrical_energy, ride_accelerations, ride_forces, stored_energy
from ehsa_jax.vehicle import vehicle_from_dict

U, GD = 60 / 3.6, 256e-6
G = sunswift_generator("front")
KE_R = float(G.emf_constant * G.transmission_ratio)  # V of back-EMF per m/s of damper velocity


def _generator(load=None, rotor_inertia=None, external_resistance=None, inductance=None):
    re = G.external_resistance if external_resistance is None else external_resistance
    return GeneratorDamper(G.torque_constant, G.emf_constant, G.internal_resistance, re,
                           G.inductance if inductance is None else inductance, G.pole_pairs, G.transmission_ratio,
                           G.efficiency, rotor_inertia=rotor_inertia, load=load)


V = jnp.linspace(-0.6, 0.6, 241, dtype=jnp.float64)


def test_bridge_without_voltage_is_the_resistor():
    """V = V_d = 0: the bridge is the resistor R_e (the wiring) for forces and for where the power
    goes (R_e's power is the wiring loss, nothing is stored); V -> 0 converges to it."""
    with jax.enable_x64(True):
        v = V
        resistor, bridge = _generator(), _generator(BatteryBridge(0.0, 0.0))
        np.testing.assert_allclose(bridge.force(v), resistor.force(v), rtol=1e-13, atol=1e-12)
        fr, fb = resistor.power_flows(v), bridge.power_flows(v)
        np.testing.assert_allclose(fb["loss_wiring_W"], fr["power_electrical_W"], rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(fb["power_electrical_W"], 0.0)
        np.testing.assert_array_equal(fb["loss_diode_W"], 0.0)
        errors = []
        for volts in (1e-1, 1e-2, 1e-3):
            near = _generator(BatteryBridge(volts, 0.0, voltage_scale=0.0))
            errors.append(float(jnp.max(jnp.abs(near.force(v) - resistor.force(v)))))
        assert errors[0] > 0 and errors[1] < 0.2 * errors[0] and errors[2] < 0.2 * errors[1], errors


def test_no_current_below_the_dead_band():
    """|EMF| < V + 2 V_d - s: no current, no electrical power; the damper force is the mechanical
    part alone (zero, or the rotor's inertia through the transmission)."""
    with jax.enable_x64(True):
        load = BatteryBridge(12.0, 0.7)
        below = jnp.abs(V) * KE_R < float(load.threshold) - load.voltage_scale
        assert int(below.sum()) > 50 and int((~below).sum()) > 50
        g = _generator(load)
        f = g.force(V)
        assert np.all(np.asarray(f)[np.asarray(below)] == 0.0)
        assert np.all(np.asarray(f * V)[np.asarray(~below)] > 0.0)
        flows = g.power_flows(V)
        for k in POWER_FLOWS:
            assert np.all(np.asarray(flows[k])[np.asarray(below)] == 0.0), k
        j = 1e-4
        a = jnp.linspace(30.0, -30.0, V.size)
        inert = _generator(load, rotor_inertia=j)
        mechanical = _generator(BatteryBridge(1e6, 0.0), rotor_inertia=j)  # never conducts: the rotor's inertia alone
        fi, _ = inert.inertial_force(V, a)
        fm, _ = mechanical.inertial_force(V, a)
        np.testing.assert_array_equal(np.asarray(fi)[np.asarray(below)], np.asarray(fm)[np.asarray(below)])
        b, eta = j * float(G.transmission_ratio) ** 2, float(G.efficiency)
        exact = _generator(BatteryBridge(1e6, 0.0), rotor_inertia=j)
        exact = dataclasses.replace(exact, power_scale=0.0)
        fe, _ = exact.inertial_force(V, a)
        want = np.where(np.asarray(b * a * V) >= 0, b * np.asarray(a) / eta, eta * b * np.asarray(a))
        np.testing.assert_allclose(fe, want, rtol=1e-13)


def test_dead_band_smooth_form_converges_to_the_exact_law():
    """The smooth excess EMF is exact outside the bands |E -+ V0| < s, within s / 4 inside them
    (so O(s) as it sharpens), odd and nondecreasing; its AD slope lies in [0, 1]."""
    with jax.enable_x64(True):
        e = jnp.linspace(-30.0, 30.0, 6001)
        v0 = 13.4
        exact = np.sign(e) * np.maximum(np.abs(e) - v0, 0.0)
        np.testing.assert_array_equal(dead_band_excess(e, v0, 0.0), exact)
        errs = []
        for s in (1.0, 0.1, 0.01):
            x = np.asarray(dead_band_excess(e, v0, s))
            err = np.abs(x - exact)
            band = np.abs(np.abs(np.asarray(e)) - v0) < s
            assert np.all(err[~band] <= 1e-12) and err.max() <= s / 4 * (1 + 1e-12), (s, err.max())
            assert np.all(np.diff(x) >= -1e-12)
            np.testing.assert_allclose(x, -x[::-1], atol=1e-12)
            errs.append(err.max())
        np.testing.assert_allclose(errs, [0.25, 0.025, 0.0025], rtol=0.05)
        slope = jax.vmap(jax.grad(lambda y: dead_band_excess(y, v0, 0.1)))(e)
        assert np.all(np.asarray(slope) >= 0) and np.all(np.asarray(slope) <= 1 + 1e-12)
        # the force of the damper converges too
        g0, g1 = _generator(BatteryBridge(12.0, 0.7, voltage_scale=0.0)), _generator(BatteryBridge(12.0, 0.7, 0.01))
        assert float(jnp.max(jnp.abs(g1.force(V) - g0.force(V)))) < 0.01 / 4 / KE_R * float(G.low_speed_coefficient)


def test_inductance_reduces_every_load_as_in_eq_1():
    """Eq. (1) with a load: T = Kt (E - u(E)) / (R (1 + x^2)), x = p Omega L / R (p Omega / w_p, w_p = R / L),
    F = r T / eta, u the load's back-voltage (0 for the converter, clip(E, -V0, V0) for a bridge, exact law
    s = 0): a formula written out here, independent of the package's, for L = 1 mH and 5 mH; a winding
    without inductance drives the full E - u; the supercapacitor at its initial voltage is the battery."""
    with jax.enable_x64(True):
        kt, ke, r, eta, p = (float(x) for x in (G.torque_constant, G.emf_constant, G.transmission_ratio, G.efficiency,
                                               G.pole_pairs))
        res = float(G.internal_resistance + G.external_resistance)
        v = np.asarray(V)
        e = ke * r * v
        v0 = 12.0 + 2 * 0.7
        for load, u in ((EmulatedResistance(0.8), 0.0 * e), (BatteryBridge(12.0, 0.7, voltage_scale=0.0), np.clip(e, -v0, v0)),
                        (SupercapBridge(5.0, 12.0, 0.7, voltage_scale=0.0), np.clip(e, -v0, v0))):
            for ind in (0.0, 1e-3, 5e-3):
                x = p * r * v * ind / res
                want = r * kt * (e - u) / (res * (1 + x**2)) / eta
                got = np.asarray(_generator(load, inductance=ind).force(V))
                np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12, err_msg=f"{type(load).__name__} L={ind}")
            assert np.any(np.abs(x) > 0.5) and np.any(np.abs(want) > 0)  # the reactance matters where current flows


def test_converter_of_efficiency_one_is_its_emulated_resistor():
    with jax.enable_x64(True):
        resistor = _generator()
        for load in (EmulatedResistance(1.0), EmulatedResistance([1.0, 1.0, 1.0], power=[0.0, 50.0, 200.0])):
            conv = _generator(load)
            np.testing.assert_array_equal(conv.force(V), resistor.force(V))
            fr, fc = resistor.power_flows(V), conv.power_flows(V)
            for k in POWER_FLOWS:
                np.testing.assert_allclose(fc[k], fr[k], rtol=1e-14, atol=1e-14, err_msg=k)
        # a constant efficiency scales the stored power; a curve is linear between its points
        conv = _generator(EmulatedResistance(0.8)).power_flows(V)
        np.testing.assert_allclose(conv["power_electrical_W"], 0.8 * fr["power_electrical_W"], rtol=1e-14)
        np.testing.assert_allclose(conv["loss_converter_W"], 0.2 * fr["power_electrical_W"], rtol=1e-12, atol=1e-14)
        curve = EmulatedResistance([0.5, 0.9, 0.95], power=[0.0, 20.0, 100.0])
        np.testing.assert_allclose(curve.converter_efficiency(jnp.array([-1.0, 10.0, 60.0, 500.0])),
                                   [0.5, 0.7, 0.925, 0.95], rtol=1e-14)


def _rk4_energy(car, dt, n):
    """Integrate ``car`` (a quarter car) by RK4 on the road z = A sin(2 pi f t) (float64) and
    return (tyre work, change of stored energy, integral of the power flows), each by the
    trapezoidal rule on the step ends."""
    model = corner_model(car, jnp.float64)

    def road(t):
        return jnp.full((1, 1), 0.03 * jnp.sin(2 * jnp.pi * 3.0 * t))

    def field(t, q, v):
        f = ride_forces(model, RideState(q, v), road(t))
        ab, au = ride_accelerations(model, f)
        return jnp.concatenate([ab, au]), f

    def powers(t, q, v):
        _, f = field(t, q, v)
        flows = model.power_flows(f["vd"], f.get("ad"))
        return jnp.stack([f["ft"][0, 0] * v[1, 0], sum(x[0, 0] for x in flows.values())])

    def step(i, c):
        q, v, acc, prev = c
        t = i * dt
        k1v, _ = field(t, q, v)
        k1q = v
        k2v, _ = field(t + dt / 2, q + dt / 2 * k1q, v + dt / 2 * k1v)
        k2q = v + dt / 2 * k1v
        k3v, _ = field(t + dt / 2, q + dt / 2 * k2q, v + dt / 2 * k2v)
        k3q = v + dt / 2 * k2v
        k4v, _ = field(t + dt, q + dt * k3q, v + dt * k3v)
        k4q = v + dt * k3v
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        p = powers(t + dt, q, v)
        return q, v, acc + 0.5 * dt * (prev + p), p

    @jax.jit
    def run(dt, n):
        z = jnp.zeros((2, 1), jnp.float64)
        q, v, acc, _ = jax.lax.fori_loop(0, n, step, (z, z, jnp.zeros(2, jnp.float64), powers(0.0, z, z)))
        return acc, stored_energy(model, RideState(q, v))[0] - stored_energy(model, RideState(z, z))[0]

    acc, de = run(dt, n)
    return float(acc[0]), float(de), float(acc[1])


def test_energy_balance_closes_to_second_order():
    """Road work through the tyre = change of stored energy + the sum of the power flows (storage
    and every loss), to the integration error, which shrinks as dt^2 (trapezoidal rule on the
    RK4 step ends; measured orders 2.09, 2.14, 1.89 for dt 2, 1, 0.5, 0.25 ms) once the dead band's
    transition is resolved in time (s = 3 V: about 5 ms here; the default 0.1 V needs dt
    below ~0.1 ms for the asymptotic order, above it the error is as small but irregular). With a
    rotor inertia (the direction switch, the rotor's kinetic energy) the balance closes to
    1e-5 of the work at dt = 0.5 ms."""
    with jax.enable_x64(True):
        quarter = ej.QuarterCar.from_full(ej.sunswift_vii("ehsa"))
        gen = lambda j: GeneratorDamper(0.1, 0.1, 0.3, 1.0, 1e-3, 4.0, 300.0, 0.9, rotor_inertia=j,  # noqa: E731
                                        load=BatteryBridge(6.0, 0.7, voltage_scale=3.0))
        car = dataclasses.replace(quarter, damper=gen(None))
        duration, errs = 0.6, []
        for dt in (2e-3, 1e-3, 5e-4, 2.5e-4):
            work, de, flows = _rk4_energy(car, dt, int(round(duration / dt)))
            errs.append(abs(work - de - flows))
        assert flows > 0.3 * work and work > 100.0, (work, de, flows)
        order = np.log2(np.array(errs[1:-1]) / np.array(errs[2:]))
        assert errs[-1] < 1e-6 * work and np.all((order > 1.7) & (order < 2.5)), (errs, order)
        work, de, flows = _rk4_energy(dataclasses.replace(quarter, damper=gen(2e-4)), 5e-4, 1200)
        assert abs(work - de - flows) < 2e-5 * work and flows > 0.3 * work, (work, de, flows)


FRONT_CAP = dict(capacitance=0.5, initial_voltage=6.0, diode_drop=0.7, load_resistance=20.0, load_current=0.1)


@pytest.fixture(scope="module")
def loaded_run():
    """One full car: a bridge into a supercapacitor at the front (its voltage a state of the run), a
    converter curve at the rear (every flow accumulated at each step), float32, 2 seeds."""
    car = dataclasses.replace(ej.sunswift_vii("ehsa"), damper_front=_generator(SupercapBridge(**FRONT_CAP)),
                              damper_rear=dataclasses.replace(sunswift_generator("rear"), load=EmulatedResistance(
                                  [0.6, 0.9, 0.93], power=[0.0, 20.0, 100.0])))
    return ej.simulate(car, U, GD, seeds=2, duration=2.0)


def test_loss_breakdown_sums_to_the_damper_power(loaded_run):
    r = loaded_run
    total = sum(r.metrics[k] for k in POWER_FLOWS)
    np.testing.assert_allclose(total, r.metrics["power_mean_W"], rtol=2e-5)
    for k in POWER_FLOWS:
        assert np.all(r.metrics[k] >= 0), k
    front, rear = (slice(0, 2), slice(2, 4))
    assert np.all(r.metrics["loss_diode_W"][:, front] > 0) and np.all(r.metrics["loss_converter_W"][:, front] == 0)
    assert np.all(r.metrics["loss_converter_W"][:, rear] > 0) and np.all(r.metrics["loss_diode_W"][:, rear] == 0)
    assert np.all(r.metrics["power_electrical_W"] > 0)


def test_supercap_metrics_close_its_balance(loaded_run):
    """The capacitor's balance in the simulator: power in - power drawn = its energy's change (from the
    voltages at the window's ends) / duration, to the quadrature error on a rough road (measured 1e-4
    to 7e-4 of the energy in at dt 1 ms); its voltage moved; nothing stored at the converter's corners;
    the voltage's RK4 rate bound is in the step check."""
    r, m = loaded_run, loaded_run.metrics
    front, rear = (slice(0, 2), slice(2, 4))
    t = r.inputs["duration_s"]
    into, drawn, de = (m[k][:, front] * (t if k != "storage_energy_J" else 1.0)
                       for k in ("power_electrical_W", "power_drawn_W", "storage_energy_J"))
    np.testing.assert_array_less(np.abs(into - drawn - de), 2e-3 * into)
    v1 = m["storage_voltage_V"][:, front]
    assert np.all(drawn > 0.05 * into) and np.all(np.abs(v1 - 6.0) > 0.05), (v1, drawn, into)
    for k in ("power_drawn_W", "storage_voltage_V", "storage_energy_J"):
        assert np.all(m[k][:, rear] == 0), k
    with pytest.raises(ej.InputError, match="too large for the stiffest mode"):
        ej.simulate(dataclasses.replace(ej.sunswift_vii("ehsa"), damper_front=_generator(SupercapBridge(
            1e-4, 6.0, 0.7, load_resistance=0.01))), U, GD, seeds=1, duration=0.1)


def test_bad_load_input_names_the_field(tmp_path, capsys):
    for build, name in ((lambda: BatteryBridge(-1.0), "voltage"), (lambda: BatteryBridge(12.0, -0.1), "diode_drop"),
                        (lambda: EmulatedResistance(0.0), "efficiency"), (lambda: EmulatedResistance(1.2), "efficiency"),
                        (lambda: EmulatedResistance([0.5, 0.0], power=[0.0, 10.0]), "efficiency"),
                        (lambda: EmulatedResistance([0.5, 0.9], power=[10.0, 0.0]), "power"),
                        (lambda: GeneratorDamper(load="battery"), "load"),
                        (lambda: SupercapBridge(-1.0), "supercap capacitance must be > 0"),
                        (lambda: SupercapBridge(float("nan")), "capacitance"),
                        (lambda: SupercapBridge(1.0, -6.0), "supercap initial_voltage"),
                        (lambda: SupercapBridge(1.0, 6.0, -0.7), "supercap diode_drop"),
                        (lambda: SupercapBridge(1.0, 6.0, load_resistance=0.0), "supercap load_resistance"),
                        (lambda: SupercapBridge(1.0, 6.0, load_current=-1.0), "supercap load_current")):
        with pytest.raises(ej.InputError, match=name):
            build()
    doc = tomllib.loads(ej.preset_text("sunswift-vii"))
    ehsa = doc["front"]["damper"]["ehsa"]
    cases = (({"battery": {"voltage": -1.0}}, "(vehicle.damper_front.load.voltage)"),
             ({"battery": {"volts": 12.0}}, "unknown key 'volts'"),
             ({"converter": {"efficiency": 1.5}}, "(vehicle.damper_front.load.efficiency)"),
             ({"converter_curve": {"power_w": [0.0, 10.0], "efficiency": [0.5, 0.0]}}, "load.efficiency): expected a list of >= 2 finite numbers, as many as power_w, each in (0, 1]"),
             ({"battery": {}, "converter": {}}, "needs 1 to 1 definition"),
             ({"flywheel": {}}, "unknown definition 'flywheel'"),
             ({"supercap": {"capacitance": -1.0}}, "(vehicle.damper_front.load.capacitance)"),
             ({"supercap": {"initial_voltage": -1.0}}, "(vehicle.damper_front.load.initial_voltage)"),
             ({"supercap": {"load_resistance": 0.0}}, "(vehicle.damper_front.load.load_resistance)"))
    for load, text in cases:
        bad = {**doc, "front": {**doc["front"], "damper": {"ehsa": {**ehsa, "load": load}}}}
        with pytest.raises(ej.InputError, match=None) as e:
            vehicle_from_dict(bad, damper="ehsa")
        assert text in str(e.value), (text, str(e.value))
    # the command line: one line naming the field, exit 2 (negative voltage or capacitance, efficiency > 1)
    preset = ej.preset_text("sunswift-vii")
    for extra, field in (("[front.damper.ehsa.load.battery]\nvoltage = -12.0\n", "vehicle.damper_front.load.voltage"),
                         ("[front.damper.ehsa.load.supercap]\ncapacitance = -10.0\n", "vehicle.damper_front.load.capacitance"),
                         ("[rear.damper.ehsa.load.supercap]\ninitial_voltage = -6.0\n",
                          "vehicle.damper_rear.load.initial_voltage"),
                         ("[front.damper.ehsa.load.converter]\nefficiency = 1.2\n", "vehicle.damper_front.load.efficiency"),
                         ("", "vehicle.damper_front.efficiency")):  # the transmission's
        path = tmp_path / "bad.toml"
        text = preset + "\n" + extra if extra else preset.replace("efficiency = 0.9 ", "efficiency = 1.5 ", 1)
        assert text != preset
        path.write_text(text)
        rc = main(["simulate", "--vehicle", str(path), "--damper", "ehsa", "--speed-kmh", "60", "--iso-class", "C",
                   "--seeds", "2", "--duration", "1", "--check"])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and field in err[0] and "Traceback" not in err[0], (field, err)


def test_toml_loads_build_the_load():
    doc = tomllib.loads(ej.preset_text("sunswift-vii"))
    ehsa = doc["front"]["damper"]["ehsa"]
    car = vehicle_from_dict(doc, damper="ehsa")
    assert isinstance(car.damper_front.load, ResistorLoad)
    for load, kind in (({"battery": {"voltage": 48.0, "diode_drop": 0.3}}, BatteryBridge),
                       ({"mppt": {"kind": "converter", "efficiency": 0.85}}, EmulatedResistance),
                       ({"store": {"kind": "supercap", "capacitance": 58.0, "load_resistance": 30.0}}, SupercapBridge),
                       ({"converter_curve": {"power_w": [0.0, 50.0], "efficiency": [0.7, 0.9]}}, EmulatedResistance)):
        d = {**doc, "front": {**doc["front"], "damper": {"ehsa": {**ehsa, "load": load}}}}
        got = vehicle_from_dict(d, damper="ehsa").damper_front.load
        assert isinstance(got, kind)
        if kind is SupercapBridge:
            assert (float(got.capacitance), float(got.initial_voltage), float(got.load_resistance),
                    float(got.load_current), got.voltage) == (58.0, 12.0, 30.0, 0.0, None)
    assert float(got.efficiency[1]) == 0.9 and float(got.power[1]) == 50.0


# --- the supercapacitor behind a bridge: a load with a state of its own -------------------------

def _supercap(**kw):
    base = dict(capacitance=2.0, initial_voltage=6.0, diode_drop=0.7, load_resistance=4.0, load_current=0.5,
                voltage_scale=3.0)
    return SupercapBridge(**{**base, **kw})


@jax.jit
def _bound_laws(dampers, state):
    """Forces, flows and state rates of generator ``dampers`` at V with their loads at ``state`` (V)."""
    out = []
    for g in dampers:
        g = g.with_state(jnp.full(V.shape, state)) if g.has_state else g
        out.append(dict(force=g.force(V), flows=g.power_flows(V), rate=g.state_rate(V) if g.has_state else None))
    return out


def test_supercap_of_huge_capacitance_is_the_battery():
    """Bound at its voltage V, a supercap's force and flows are the battery's at V bit for bit (the same
    dead band); its charge rate scales as 1 / C, so C -> inf freezes it (inf: exactly), and with V0 = V_d
    = 0 it is the resistor R_e (the wiring), storing nothing."""
    with jax.enable_x64(True):
        battery, cap = _generator(BatteryBridge(6.0, 0.7)), _generator(SupercapBridge(1e9, 6.0, 0.7))
        np.testing.assert_array_equal(cap.force(V), battery.force(V))  # unbound: at the initial voltage
        b, c9, c3, inf = _bound_laws((battery, cap, _generator(SupercapBridge(1e3, 6.0, 0.7)),
                                      _generator(SupercapBridge(jnp.inf, 6.0, 0.7))), 6.0)
        np.testing.assert_array_equal(c9["force"], b["force"])
        for k in POWER_FLOWS:
            np.testing.assert_allclose(c9["flows"][k], b["flows"][k], rtol=1e-14, atol=1e-12, err_msg=k)
        np.testing.assert_allclose(c9["rate"] * 1e6, c3["rate"], rtol=1e-12, atol=1e-15)
        assert float(jnp.max(jnp.abs(c3["rate"]))) > 1e-3
        np.testing.assert_array_equal(inf["rate"], 0.0)
        # V0 = V_d = 0: the resistor (the state of a huge C stays at 0: nothing stored)
        resistor, empty = _bound_laws((_generator(), _generator(SupercapBridge(1e9, 0.0, 0.0))), 0.0)
        np.testing.assert_allclose(empty["force"], resistor["force"], rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(empty["flows"]["loss_wiring_W"], resistor["flows"]["power_electrical_W"], rtol=1e-12)
        np.testing.assert_array_equal(empty["flows"]["power_electrical_W"], 0.0)
        assert float(jnp.max(jnp.abs(empty["rate"]))) < 1e-7  # |I| / C with |I| < 100 A


@jax.jit
def _shares(e):
    out = {}
    for v0, s in ((13.4, 0.1), (13.4, 3.0), (0.05, 0.1), (2.0, 0.0)):
        out[(v0, s)] = (bridge_share(e, v0, s), e - dead_band_excess(e, v0, s))
    small = bridge_share(e, 1e-12, 0.1), bridge_share(e, 0.0, 0.0)
    slope = jax.vmap(jax.grad(lambda v: bridge_share(0.05, v, 0.1)))(jnp.array([0.0, 1e-12, 1.0]))
    return out, small, slope


def test_bridge_share_is_the_back_voltage_per_volt_of_band():
    """D (the rectified share of the coil current) times V0 is the smooth back-voltage E - excess to
    rounding, |D| <= 1 with the sign of E, exactly sign(E) while the bridge conducts; stable as V0 -> 0
    (D -> h'(E), sign(E) for the exact law), where (E - excess) / V0 would be 0 / 0."""
    with jax.enable_x64(True):
        e = np.linspace(-30.0, 30.0, 6001)
        out, (tiny, zero), slope = _shares(jnp.asarray(e))
        for (v0, s), (d, u) in out.items():
            d = np.asarray(d)
            np.testing.assert_allclose(v0 * d, u, atol=1e-12)
            assert np.all(np.abs(d) <= 1 + 1e-15) and np.all(d * e >= 0)
            on = np.abs(e) >= v0 + s
            np.testing.assert_array_equal(d[on], np.sign(e[on]))
        np.testing.assert_allclose(tiny, np.clip(e / 0.1, -1, 1), atol=1e-9)
        np.testing.assert_array_equal(np.asarray(zero)[e != 0], np.sign(e[e != 0]))
        assert np.all(np.isfinite(slope))


def test_supercap_smooth_laws_converge_to_the_exact_laws():
    """The supercapacitor's two smooth laws converge to their exact ones as the sharpness s falls: the
    charging share D (V0 |D_s - D_0| <= s / 4, the dead band's bound, and 10x smaller per decade of s) and
    the constant-current draw's cut-off at 0 V, I_load tanh(V / s) -> I_load [V > 0] (its L1 error is
    I_load s ln 2, the error at V >= 10 s below 2 e^-20 I_load; exactly 0 at 0 V)."""
    with jax.enable_x64(True):
        e = jnp.linspace(-30.0, 30.0, 6001)
        v0 = 13.4
        exact = np.asarray(bridge_share(e, v0, 0.0))
        np.testing.assert_allclose(exact, np.clip(np.asarray(e) / v0, -1, 1), atol=1e-15)
        volts = jnp.linspace(0.0, 20.0, 20001)
        step = np.asarray(SupercapBridge(1.0, 6.0, load_current=2.0, voltage_scale=0.0).load_current_at(volts))
        np.testing.assert_array_equal(step, np.where(np.asarray(volts) > 0, 2.0, 0.0))
        errs, draw = [], []
        for sharp in (1.0, 0.1, 0.01):
            err = np.abs(np.asarray(bridge_share(e, v0, sharp)) - exact) * v0
            assert err.max() <= sharp / 4 * (1 + 1e-12), (sharp, err.max())
            errs.append(err.max())
            i = np.asarray(SupercapBridge(1.0, 6.0, load_current=2.0, voltage_scale=sharp).load_current_at(volts))
            assert i[0] == 0.0 and np.all(np.diff(i) >= -1e-12)
            far = np.asarray(volts) >= 10 * sharp
            assert np.all(np.abs(i[far] - 2.0) <= 4.0 * np.exp(-20.0)), sharp
            draw.append(np.trapezoid(2.0 - i, np.asarray(volts)))  # against the step's right limit at 0 V
        np.testing.assert_allclose(errs, [0.25, 0.025, 0.0025], rtol=0.05)
        np.testing.assert_allclose(draw, 2.0 * np.log(2.0) * np.array([1.0, 0.1, 0.01]), rtol=2e-3)


def _road_sine(t):
    return jnp.full((1, 1), 0.03 * jnp.sin(2 * jnp.pi * 3.0 * t))


def _storage_field(model, t, y):
    f = ride_forces(model, RideState(*y), _road_sine(t))
    ab, au = ride_accelerations(model, f)
    return (y[1], jnp.concatenate([ab, au]), f["de"]), f


def _storage_outputs(model, t, y):
    """Step-end (tyre power, losses, power into the capacitor, power its load draws, net current from
    the power split: (P_el + P_diode) / (V_c + 2 V_d) - i_load)."""
    _, f = _storage_field(model, t, y)
    bound = model.with_electrical(y[2])
    flows = bound.power_flows(f["vd"], f.get("ad"))
    load = bound.dampers[0].load
    losses = sum(flows[k] for k in POWER_FLOWS if k != "power_electrical_W")
    current = (flows["power_electrical_W"] + flows["loss_diode_W"]) / (y[2] + 2 * load.diode_drop)
    net = current - load.load_current_at(y[2])
    return jnp.stack([f["ft"][0, 0] * y[1][1, 0], losses[0, 0], flows["power_electrical_W"][0, 0], f["pdraw"][0, 0],
                      net[0, 0]])


@jax.jit
def _rk4_storage_run(model, dt, n):
    """RK4 of a quarter-car ``model`` with a stateful load on the sine road of ``_rk4_energy`` (float64,
    one compiled program for every step and capacitance): the trapezoidal integrals of
    ``_storage_outputs`` and the exact changes of the mechanical energy, the capacitor's energy and its
    voltage."""
    def step(i, c):
        y, acc, prev = c
        t = i * dt
        add = lambda a, k, h: jax.tree.map(lambda u, w: u + h * w, a, k)  # noqa: E731
        k1, _ = _storage_field(model, t, y)
        k2, _ = _storage_field(model, t + dt / 2, add(y, k1, dt / 2))
        k3, _ = _storage_field(model, t + dt / 2, add(y, k2, dt / 2))
        k4, _ = _storage_field(model, t + dt, add(y, k3, dt))
        y = jax.tree.map(lambda u, a, b, c_, d: u + dt / 6 * (a + 2 * b + 2 * c_ + d), y, k1, k2, k3, k4)
        p = _storage_outputs(model, t + dt, y)
        return y, acc + 0.5 * dt * (prev + p), p

    z = jnp.zeros((2, 1), jnp.float64)
    y0 = (z, z, model.initial_electrical(1, jnp.float64))
    y, acc, _ = jax.lax.fori_loop(0, n, step, (y0, jnp.zeros(5, jnp.float64), _storage_outputs(model, 0.0, y0)))
    de_mech = stored_energy(model, RideState(*y))[0] - stored_energy(model, RideState(*y0))[0]
    de_cap = electrical_energy(model, RideState(*y))[0, 0] - electrical_energy(model, RideState(*y0))[0, 0]
    return acc, de_mech, de_cap, y[2][0, 0] - y0[2][0, 0]


def _rk4_storage(car, dt, n):
    acc, de_mech, de_cap, dv = _rk4_storage_run(corner_model(car, jnp.float64), dt, n)
    return dict(zip(("work", "losses", "stored", "drawn", "net_current"), np.asarray(acc).tolist()),
                de_mech=float(de_mech), de_cap=float(de_cap), dv=float(dv))


@pytest.fixture(scope="module")
def storage_runs():
    """``_rk4_storage`` at dt 2, 1, 0.5, 0.25 ms over 0.6 s, and at 0.5 ms with C = 1e9 F and C = inf
    (no draw)."""
    with jax.enable_x64(True):
        quarter = ej.QuarterCar.from_full(ej.sunswift_vii("ehsa"))
        gen = lambda load: GeneratorDamper(0.1, 0.1, 0.3, 1.0, 1e-3, 4.0, 300.0, 0.9, load=load)  # noqa: E731
        car = lambda **kw: dataclasses.replace(quarter, damper=gen(_supercap(**kw)))  # noqa: E731
        runs = {dt: _rk4_storage(car(), dt, int(round(0.6 / dt))) for dt in (2e-3, 1e-3, 5e-4, 2.5e-4)}
        huge = {c: _rk4_storage(car(capacitance=c, load_resistance=None, load_current=0.0), 5e-4, 1200)
                for c in (1e9, jnp.inf)}
        return runs, huge


def test_supercap_energy_balance_closes_to_second_order(storage_runs):
    """Road work = change of the mechanical energy + losses + the energy the capacitor's load drew +
    the change of the capacitor's energy, to the integration error shrinking as dt^2; the charge
    balance C dV = integral of the net current (from the power split) likewise."""
    runs, _ = storage_runs
    c = 2.0
    errs = [abs(r["work"] - r["de_mech"] - r["losses"] - r["drawn"] - r["de_cap"]) for r in runs.values()]
    charge = [abs(c * r["dv"] - r["net_current"]) for r in runs.values()]
    r = runs[2.5e-4]
    assert r["de_cap"] > 0.02 * r["work"] and r["drawn"] > 0.02 * r["work"] and r["work"] > 100.0, r
    assert abs(r["stored"] - r["drawn"] - r["de_cap"]) < 1e-5 * r["work"], r  # the capacitor's own balance
    for e in (errs, charge):
        order = np.log2(np.array(e[:-1]) / np.array(e[1:]))
        assert e[-1] < 1e-6 * r["work"] and np.all((order > 1.7) & (order < 2.5)), (e, order)


def test_supercap_own_load_discharges_it(storage_runs):
    """The capacitor's own load, integrated with the car (the fixture's compiled program) while the bridge
    never conducts (diode drops of 1 kV): a resistive load discharges it as V0 exp(-t / (R_load C)), a
    constant-current draw with its cut-off as sinh(V / s) = sinh(V0 / s) exp(-I_load t / (C s)) (the
    closed form of C dV/dt = -I_load tanh(V / s)); nothing is stored and the energy drawn is the
    capacitor's loss 1/2 C (V0^2 - V1^2)."""
    with jax.enable_x64(True):
        quarter = ej.QuarterCar.from_full(ej.sunswift_vii("ehsa"))
        gen = lambda load: GeneratorDamper(0.1, 0.1, 0.3, 1.0, 1e-3, 4.0, 300.0, 0.9, load=load)  # noqa: E731
        t, c, v0, s = 0.6, 2.0, 6.0, 3.0
        for kw, want in ((dict(load_resistance=0.25, load_current=0.0), v0 * np.exp(-t / (0.25 * c))),
                         (dict(load_resistance=None, load_current=5.0), s * np.arcsinh(np.sinh(v0 / s) * np.exp(-5.0 * t / (c * s))))):
            r = _rk4_storage(dataclasses.replace(quarter, damper=gen(_supercap(diode_drop=1e3, **kw))), 5e-4, 1200)
            assert r["stored"] == 0.0 and r["losses"] == 0.0, r  # no current through the bridge
            assert abs(v0 + r["dv"] - want) < 1e-9 * v0 and abs(r["dv"]) > 0.5, (r, want)
            assert r["drawn"] == pytest.approx(-r["de_cap"], rel=1e-6), r


def test_supercap_of_huge_capacitance_integrates_as_the_battery(storage_runs):
    """Integrated with the car, C = 1e9 F stays at its voltage (to 1e-8 V) and gives the work and the
    flows of C = inf, a battery at V0 (the bound force is the battery's, the test above)."""
    _, huge = storage_runs
    a, b = huge[1e9], huge[jnp.inf]
    assert abs(a["dv"]) < 1e-8 and b["dv"] == 0.0 and b["de_cap"] == 0.0 and b["drawn"] == 0.0
    for k in ("work", "losses", "stored"):
        assert abs(a[k] - b[k]) < 1e-7 * abs(b["work"]), (k, a[k], b[k])
