"""Trips (issue 18, item 4): a route of stationary segments summed to energy, net of the
harvester's mass (``ehsa_jax/analysis/_trip.py``, ``ehsa_jax/road/_route.py``).

Oracles: the quarter-car law (mean damper power pi^2 n0^2 Gd u k_t for any passive damper), the
generator's exact electrical share (load fraction x mechanical power, per seed), the sum of the
segments run alone, the spectral engine for a linear car, and the closed form of the mass cost."""

from __future__ import annotations

import contextlib
import io
import json

import equinox as eqx
import numpy as np
import pytest
from helpers import quarter, quarter_car_power

import ehsa_jax as ej
from ehsa_jax.cli import main

KT = 262300.0
RUN = dict(duration=2.0, warmup=1.0, dtype="float64")
ROUTE = ej.Route("test", (ej.Segment(2000.0, ej.kmh(60), 64e-6, "B at 60"), ej.Segment(500.0, ej.kmh(30), 16e-6, "A at 30")))
MASS = ej.AddedMass(sprung=2.0, unsprung=1.5)


@pytest.fixture(scope="module")
def generator_quarter():
    return quarter(damper=ej.sunswift_vii("ehsa").damper_front)


@pytest.fixture(scope="module")
def whole(generator_quarter):
    return ej.trip(generator_quarter, ROUTE, seeds=8, added_mass=MASS, **RUN)


def test_the_quarter_car_law_and_the_generator_share(whole, generator_quarter):
    lf = float(generator_quarter.damper.load_fraction())
    for seg, row in zip(ROUTE.segments, whole.segments):
        law = quarter_car_power(seg.speed, seg.gd, KT)  # the added mass does not move it
        assert abs(row["power_mechanical_W"] - law) < 3.5 * row["power_mechanical_sem_W"] + 3e-3 * law, row
        assert row["power_electrical_W"] == pytest.approx(lf * row["power_mechanical_W"], rel=1e-9)
        assert row["energy_electrical_Wh"] == pytest.approx(row["power_electrical_W"] * seg.duration / 3600, rel=1e-12)
        assert 0 < row["power_electrical_sem_W"] < 0.01 * row["power_electrical_W"]  # the control variate
    total = sum(quarter_car_power(s.speed, s.gd, KT) * s.duration for s in ROUTE.segments)
    assert abs(whole.mechanical[0] - total) < 3.5 * whole.mechanical[1] + 3e-3 * total
    assert whole.inputs["estimator"] == "control variate"


def test_the_total_is_the_sum_of_the_segments_run_alone(whole, generator_quarter):
    alone = [ej.trip(generator_quarter, ej.Route("one", (s,)), seeds=8, added_mass=MASS, **RUN) for s in ROUTE.segments]
    for row, one in zip(whole.segments, alone):
        for key in ("energy_electrical_Wh", "energy_mechanical_Wh", "awz_m_s2", "awz_change_m_s2"):
            assert one.segments[0][key] == pytest.approx(row[key], rel=1e-8, abs=1e-12), key
    assert whole.harvested[0] == pytest.approx(sum(a.harvested[0] for a in alone), rel=1e-8)
    # the segments share seeds: the total's sem is not the root sum of squares of the parts', but
    # both are of the same size here (a positively correlated sum: at least the larger part's)
    parts = [a.harvested[1] for a in alone]
    assert max(parts) * 0.9 < whole.harvested[1] < 1.1 * sum(parts)


def test_mass_cost_and_net(whole):
    length = ROUTE.length
    cost = 0.005 * 9.80665 * 4 * (MASS.sprung + MASS.unsprung) * length
    assert whole.mass_cost == pytest.approx(cost, rel=1e-12)
    assert whole.net[0] == pytest.approx(whole.harvested[0] - cost, rel=1e-12) and whole.net[1] == whole.harvested[1]
    assert sum(r["mass_cost_Wh"] for r in whole.segments) == pytest.approx(cost / 3600, rel=1e-12)
    doc = whole.to_json()
    assert doc["route"]["length_km"] == pytest.approx(2.5) and doc["net"]["mean_Wh"] == pytest.approx(whole.net[0] / 3600)
    # Wh/km of the route and of every segment; the table has a line per segment and the totals
    assert doc["harvested"]["Wh_per_km"] == pytest.approx(whole.harvested[0] / 3600 / 2.5, rel=1e-12)
    assert doc["harvested"]["sem_Wh"] == pytest.approx(whole.harvested[1] / 3600, rel=1e-12) and whole.harvested[1] > 0
    table = whole.table().splitlines()
    for seg, row in zip(ROUTE.segments, whole.segments):
        assert row["Wh_per_km"] == pytest.approx(row["energy_electrical_Wh"] / (seg.length / 1000), rel=1e-12)
        assert sum(line.startswith(seg.name) for line in table) == 1
    assert any(line.startswith("net ") for line in table)


def test_added_mass_is_split_sprung_and_unsprung():
    """The car the trip simulates: the body carries 4 x sprung (its pitch and roll inertia the point masses
    at the corners), each wheel the unsprung mass; the static tyre loads rise by the added weight."""
    from ehsa_jax.analysis._trip import with_mass
    from ehsa_jax.vehicle import corner_model

    full = ej.sunswift_vii("ehsa")
    heavy = with_mass(full, MASS)
    assert float(heavy.body_mass - full.body_mass) == pytest.approx(4 * MASS.sprung)
    assert float(heavy.unsprung_mass_front - full.unsprung_mass_front) == pytest.approx(MASS.unsprung)
    assert float(heavy.unsprung_mass_rear - full.unsprung_mass_rear) == pytest.approx(MASS.unsprung)
    x = np.array([full.l_front, full.l_front, -full.l_rear, -full.l_rear], float)
    y = np.array([full.l_left, -full.l_right, full.l_left, -full.l_right], float)
    assert float(heavy.pitch_inertia - full.pitch_inertia) == pytest.approx(MASS.sprung * np.sum(x**2))
    assert float(heavy.roll_inertia - full.roll_inertia) == pytest.approx(MASS.sprung * np.sum(y**2))
    loads = [float(np.sum(corner_model(c, np.float64).static_load)) for c in (full, heavy)]
    assert loads[1] - loads[0] == pytest.approx(4 * MASS.total * 9.80665, rel=1e-9)


def test_the_added_mass_changes_the_ride(whole, generator_quarter):
    base = ej.trip(generator_quarter, ROUTE, seeds=8, **RUN)
    for row, b in zip(whole.segments, base.segments):
        assert row["awz_m_s2"] - b["awz_m_s2"] == pytest.approx(row["awz_change_m_s2"], rel=1e-6, abs=1e-12)
        assert row["xi_rms_Q"] - b["xi_rms_Q"] == pytest.approx(row["xi_rms_Q_change"], rel=1e-6, abs=1e-12)
        assert row["awz_change_m_s2"] != 0.0 and row["xi_rms_Q_change"] != 0.0  # the heavier car was simulated
        assert b["awz_change_m_s2"] == 0.0
    assert base.mass_cost == 0.0 and base.net == base.harvested


def test_a_linear_car_is_exact():
    car = quarter()
    res = ej.trip(car, ROUTE, seeds=4, **RUN)
    assert res.inputs["estimator"] == "exact (linear car)" and res.mechanical[1] == 0.0 and res.harvested == (0.0, 0.0)
    exact = sum(float(ej.spectral(car, s.speed, s.gd).metrics["power_mean_W"][0]) * s.duration for s in ROUTE.segments)
    assert res.mechanical[0] == pytest.approx(exact, rel=1e-12)


def test_trip_energy_gradient_agrees_with_central_differences(generator_quarter):
    """Issue 18: the AD gradient of a trip's electrical energy with respect to the storage
    (battery) voltage and the transmission ratio, through the design's objective (``energy_gradient``:
    the per-seed outputs ``optimise_ehsa`` differentiates, one reverse pass), equals central
    differences of the same function on the same 2 seeds, seed by seed (a quarter car, 1.5 s per
    segment of the module's two-segment route).

    Step: h = 1e-4 x the value (0.6 mV on 6 V, 0.063 rad/m). The energy is C1 in V (the dead band's
    Huber rounding, sharpness s = 0.1 V, has a jump in its second derivative), so the
    truncation error is O(h^2) from the smooth part plus O(h / s) times the share of steps whose
    EMF lies within h of a kink: measured relative errors 1e-3 -> 1e-4 -> 1e-5 fall 1e-6 -> 7e-8 ->
    7e-10 (V) and 4e-4 -> 3e-6 -> 6e-9 (ratio); float64 rounding of ~1e-13 of the energy
    divided by 2h is below 1e-9. The tolerance 1e-4 is 30x above the larger error."""
    car = eqx.tree_at(lambda c: c.damper.load, generator_quarter, ej.dampers.BatteryBridge(6.0, 0.3))
    kw = dict(route=ROUTE, variables=("battery_voltage", "transmission_ratio"), seeds=2, duration=1.5, warmup=0.5)
    g = ej.analysis.energy_gradient(car, **kw)
    assert g.units == {"battery_voltage": "V", "transmission_ratio": "rad/m"} and g.duration_s == pytest.approx(ROUTE.duration)
    leaf = {"battery_voltage": lambda c: c.damper.load.voltage, "transmission_ratio": lambda c: c.damper.transmission_ratio}
    for name, x in g.values.items():
        h = 1e-4 * x
        up, down = (ej.analysis.energy_gradient(eqx.tree_at(leaf[name], car, np.asarray(x + s * h)), **kw) for s in (1, -1))
        cd = (up.per_seed["power_W"] - down.per_seed["power_W"]) / (2 * h)  # W per unit, per seed
        np.testing.assert_allclose(g.per_seed[name], cd, rtol=1e-4)
        assert g.energy_gradient[name][0] == pytest.approx(np.mean(cd) * ROUTE.duration, rel=1e-4)
        assert abs(g.gradient[name][0]) > 3 * g.gradient[name][1]  # a real slope, not noise
    # below the optimum voltage: more volts store more (a lower current, more of its power kept)
    assert g.gradient["battery_voltage"][0] > 0
    # the function differentiated is the trip's energy: ej.trip on the same seeds (plain Monte Carlo, the
    # design's run: no contact loss, no tyre envelope) gives the same Wh and sem
    tr = ej.trip(car, ROUTE, seeds=2, duration=1.5, warmup=0.5, control_variate=False, contact_loss=False,
                 envelope=False, dtype="float64")
    assert tr.harvested[0] == pytest.approx(g.energy_J[0], rel=1e-9) and tr.harvested[1] == pytest.approx(g.energy_J[1], rel=1e-6)


GRADIENT_RUN = {"route": ROUTE, "seeds": 2, "duration": 1.5, "warmup": 0.5}  # the gradient tests' run (float64, as above)


def _with_load(car, load):
    return eqx.tree_at(lambda c: c.damper.load, car, load)


def test_design_with_a_converter_load_is_the_resistor_scaled(generator_quarter):
    """Item 5 with the emulated resistance behind a converter: the design's objective and its AD
    gradient (``energy_gradient``) with respect to R_e and the transmission ratio, for a generator
    feeding an ``EmulatedResistance(0.8)``, are 0.8 x those at efficiency 1, seed by seed on the
    same seeds, to rounding (1e-12). At efficiency 1 the converter is the plain resistor, force and
    flows bit for bit (tests/test_loads.py::test_converter_of_efficiency_one_is_its_emulated_resistor);
    one compiled program serves both efficiencies (a leaf).

    Exact in the model, not within error bars: the converter holds no back-voltage (its driving
    speed is Omega itself, ``dampers.EmulatedResistance.driving_speed``), so the force, the ride and
    the power into R_e do not depend on eta_c; a constant eta_c only scales the power into storage
    (measured: the ratios print as 0.8 in float64). So the optimum R_e and ratio are the resistor's."""
    conv, ideal = (ej.analysis.energy_gradient(_with_load(generator_quarter, ej.dampers.EmulatedResistance(eta)),
                                               variables=("external_resistance", "transmission_ratio"), **GRADIENT_RUN)
                   for eta in (0.8, 1.0))
    assert conv.units == {"external_resistance": "ohm", "transmission_ratio": "rad/m"} and conv.values == ideal.values
    for key in ("power_W", "external_resistance", "transmission_ratio"):
        assert np.all(ideal.per_seed[key] != 0.0), key
        np.testing.assert_allclose(conv.per_seed[key], 0.8 * ideal.per_seed[key], rtol=1e-12, err_msg=key)
    assert conv.energy_J[0] == pytest.approx(0.8 * ideal.energy_J[0], rel=1e-12)
    assert conv.energy_gradient["external_resistance"][0] == pytest.approx(
        0.8 * ideal.energy_gradient["external_resistance"][0], rel=1e-12)
    # a larger R_e keeps a larger share R_e / (R_i + R_e) of the road's power (which the quarter-car law fixes)
    assert conv.gradient["external_resistance"][0] > 3 * conv.gradient["external_resistance"][1] > 0


def test_supercap_voltage_gradient_agrees_with_central_differences(generator_quarter):
    """Item 5's supercapacitor: the AD derivative of the design's objective (``energy_gradient``)
    with respect to a ``SupercapBridge``'s initial voltage (``variables=("supercap_voltage",)``),
    through the capacitor's voltage, a state of the run, equals central differences of the same
    function on the same 2 seeds, seed by seed (C = 5 F from 6 V, diode drop 0.3 V: the voltage
    ends a run at 6.6-6.8 V on the class B segment, 6.1 V on the class A one, ``storage_voltage_V``).

    Step h = 1e-5 x 6 V: measured relative errors 1e-4 (h = 1e-3 x V), 7e-6 (1e-4), 6e-10 (1e-5),
    2e-9 (1e-6: the float64 rounding floor, ~1e-13 of the power over 2h); as in the battery's test the
    dead band's Huber rounding makes the energy only C1 in V, an O(h / s) error on steps within h of
    a kink. The tolerance 1e-6 is 500x above the measured floor.

    The limit C -> inf (the same compiled program, C a leaf) is the battery: power and d P / d V
    equal the ``BatteryBridge``'s at the same voltage on the same seeds (to 1e-12); and the finite
    capacitor's derivative is smaller, seed by seed (the state's own sensitivity dV(t)/dV(0) =
    exp(-int d rate/dV dt) < 1: a higher voltage charges more slowly; and the voltage has risen
    where the power's slope in V is smaller)."""
    car = _with_load(generator_quarter, ej.dampers.SupercapBridge(5.0, 6.0, 0.3))
    kw = {"variables": ("supercap_voltage",), **GRADIENT_RUN}
    g = ej.analysis.energy_gradient(car, **kw)
    assert g.units == {"supercap_voltage": "V"} and g.values == {"supercap_voltage": pytest.approx(6.0)}
    x = g.values["supercap_voltage"]
    h = 1e-5 * x
    up, down = (ej.analysis.energy_gradient(eqx.tree_at(lambda c: c.damper.load.initial_voltage, car, np.asarray(x + s * h)),
                                            **kw) for s in (1, -1))
    cd = (up.per_seed["power_W"] - down.per_seed["power_W"]) / (2 * h)  # W/V per seed
    np.testing.assert_allclose(g.per_seed["supercap_voltage"], cd, rtol=1e-6)
    assert g.energy_gradient["supercap_voltage"][0] == pytest.approx(np.mean(cd) * ROUTE.duration, rel=1e-6)
    assert g.gradient["supercap_voltage"][0] > 3 * g.gradient["supercap_voltage"][1] > 0  # a real slope, not noise
    # C = inf: the battery at the same voltage, on the same seeds
    inf = ej.analysis.energy_gradient(eqx.tree_at(lambda c: c.damper.load.capacitance, car, np.asarray(np.inf)), **kw)
    bat = ej.analysis.energy_gradient(_with_load(generator_quarter, ej.dampers.BatteryBridge(6.0, 0.3)),
                                      variables=("battery_voltage", "transmission_ratio"), **GRADIENT_RUN)
    np.testing.assert_allclose(inf.per_seed["power_W"], bat.per_seed["power_W"], rtol=1e-12)
    np.testing.assert_allclose(inf.per_seed["supercap_voltage"], bat.per_seed["battery_voltage"], rtol=1e-12)
    assert np.all(g.per_seed["supercap_voltage"] < 0.97 * bat.per_seed["battery_voltage"])  # measured 0.85-0.89 x


def test_energy_gradient_needs_a_bridge_for_the_voltage(generator_quarter):
    with pytest.raises(ej.InputError, match="variables battery_voltage needs a battery behind a diode bridge.*ResistorLoad"):
        ej.analysis.energy_gradient(generator_quarter, route=ROUTE, variables=("battery_voltage",), seeds=2)
    at_a_point = ej.analysis.EnergyGradient({}, {}, (1.0, 0.1), {}, {}, None, {})
    with pytest.raises(ej.InputError, match="one operating point"):
        at_a_point.energy_J


def test_the_shipped_route():
    r = ej.read_route("darwin-adelaide")
    assert len(r.segments) == 7 and 2900e3 < r.length < 3100e3
    assert "ASSUMPTION" in r.note
    by_class = {}
    for s in r.segments:
        by_class[ej.classify(s.gd)] = by_class.get(ej.classify(s.gd), 0.0) + s.length
    assert set(by_class) == {"A", "B"} and by_class["A"] > 0.7 * r.length  # mostly class A (report, section 4.3)
    worst = max(s.gd for s in r.segments)
    assert ej.ISO_CLASSES["B"][1] < worst < ej.ISO_CLASSES["B"][2]  # the worst at the top of class B
    assert all(ej.kmh(50) <= s.speed <= ej.kmh(100) for s in r.segments)  # solar-car cruising speeds (assumed)


BAD_ROUTES = [
    ("", "has no segments"),
    ('name = "x"\nlanes = 2\n[[segment]]\nlength_km = 1\nspeed_kmh = 50\niso_class = "A"\n', "unknown key 'lanes'"),
    ("[[segment]]\nlength_km = 0\nspeed_kmh = 50\niso_class = \"A\"\n", "segment 1: length_km must be > 0 km; got 0"),
    ("[[segment]]\nlength_km = 1\nspeed_kmh = 50\n", "give exactly one of iso_class (A-H) and gd_m3"),
    ("[[segment]]\nlength_km = 1\nspeed_kmh = 50\niso_class = \"Z\"\ngd_m3 = 1e-6\n", "give exactly one of"),
    ("[[segment]]\nlength_km = 1\nspeed_kmh = 50\niso_class = \"Z\"\n", "iso_class must be one of A, B"),
    ("[[segment]]\nlength_km = 1\nspeed_kmh = -5\ngd_m3 = 1e-6\n", "speed_kmh must be > 0 km/h"),
    ("[[segment]]\nlength_km = 1\nspeed_kmh = 50\ngd_m3 = 1e-6\nwidth = 3\n", "segment 1: unknown key 'width'"),
    ("[[segment]]\nspeed_kmh = 50\ngd_m3 = 1e-6\n", "segment 1: length_km is missing"),
]


@pytest.mark.parametrize("text, message", BAD_ROUTES)
def test_bad_routes(tmp_path, text, message):
    path = tmp_path / "route.toml"
    path.write_text(text)
    with pytest.raises(ej.InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        ej.read_route(path)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["trip", str(path), "--out", str(tmp_path / "o")])
    assert rc == 2 and message in err.getvalue() and err.getvalue().count("\n") == 1


def test_api_bad_input(generator_quarter):
    with pytest.raises(ej.InputError, match="added_mass.unsprung must be"):
        ej.AddedMass(unsprung=-1.0)
    with pytest.raises(ej.InputError, match="route must be a road.Route"):
        ej.trip(generator_quarter, [ROUTE.segments[0]])
    with pytest.raises(ej.InputError, match="rolling_resistance"):
        ej.trip(generator_quarter, ROUTE, rolling_resistance=0.5)
    with pytest.raises(ej.InputError, match="length must be a number in"):
        ej.Segment(0.0, 10.0, 1e-6)
    with pytest.raises(ej.InputError, match="it has no segments"):
        ej.Route("empty", ())
    # a load's leaf put out of range after it was built: the trip's vehicle check names it, before any run
    for load, leaf, value, field in (
            (ej.dampers.BatteryBridge(6.0, 0.3), lambda c: c.damper.load.voltage, -1.0, "load.voltage must be >= 0"),
            (ej.dampers.SupercapBridge(5.0, 6.0), lambda c: c.damper.load.capacitance, -1.0, "load.capacitance must be > 0"),
            (ej.dampers.SupercapBridge(5.0, 6.0), lambda c: c.damper.load.initial_voltage, -1.0, "load.initial_voltage"),
            (ej.dampers.EmulatedResistance(0.9), lambda c: c.damper.load.efficiency, 1.2,
             r"load.efficiency must be in \(0, 1\]"),
            (ej.dampers.ResistorLoad(), lambda c: c.damper.efficiency, 1.5, r"efficiency must be in \[1e-06, 1\]"),
            (ej.dampers.ResistorLoad(), lambda c: c.damper.torque_constant, -0.1, "torque_constant must be > 0")):
        bad = eqx.tree_at(leaf, eqx.tree_at(lambda c: c.damper.load, generator_quarter, load), np.asarray(value))
        with pytest.raises(ej.InputError, match=f"vehicle.damper.{field}"):
            ej.trip(bad, ROUTE, seeds=3)


@pytest.mark.parametrize("options, message", [
    (["--added-unsprung-kg", "-1"], "--added-unsprung-kg"),
    (["--added-sprung-kg", "2000"], "--added-sprung-kg"),
    (["--rolling-resistance", "0.5"], "--rolling-resistance"),
])
def test_cli_trip_bad_options(tmp_path, options, message):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["trip", "darwin-adelaide", *options, "--out", str(tmp_path / "o")])
    assert rc == 2 and message in err.getvalue() and err.getvalue().count("\n") == 1, err.getvalue()
    assert not (tmp_path / "o").exists()


def test_cli_trip(tmp_path):
    route = tmp_path / "r.toml"
    route.write_text('name = "short"\n[[segment]]\nname = "one"\nlength_km = 1.5\nspeed_kmh = 60\niso_class = "B"\n')
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["trip", str(route), "--seeds", "4", "--duration", "1", "--warmup", "0.5", "--added-unsprung-kg", "2",
                   "--out", str(tmp_path / "o")])
    assert rc == 0, err.getvalue()
    doc = json.loads((tmp_path / "o" / "trip.json").read_text())
    assert doc["route"]["length_km"] == 1.5 and doc["segments"][0]["iso_class"] == "B"
    assert doc["mass_cost_Wh"] == pytest.approx(0.005 * 9.80665 * 8 * 1500 / 3600)
    assert doc["harvested"]["mean_Wh"] > 0 and "net" in out.getvalue()
    assert (tmp_path / "o" / "trip.png").stat().st_size > 10_000
    csv = (tmp_path / "o" / "trip.csv").read_text().splitlines()
    assert csv[0].startswith("name,length_km") and len(csv) == 2 and csv[1].startswith("one,1.5")  # a row per segment


def test_trip_figure_has_a_bar_per_segment(whole, tmp_path, monkeypatch):
    """The trip figure (``plots.plot_trip``, trip.png of ``ehsa-jax trip``): per segment one bar of the
    harvested energy with its error bar (the segment's sem) and one of the added mass's cost, the
    energy per km on the right axis; both axes labelled with their units, a tick per segment."""
    import matplotlib.pyplot as plt
    from matplotlib.container import BarContainer

    from ehsa_jax import plots

    seen = []
    monkeypatch.setattr(plots._trip, "save_figure", lambda fig, path: seen.append(fig) or plots.save_figure(fig, path))
    path = plots.plot_trip(whole, tmp_path / "trip.png")
    assert path == str(tmp_path / "trip.png") and (tmp_path / "trip.png").stat().st_size > 10_000
    ax, right = seen[0].axes
    rows = whole.segments
    harvested, cost = (c for c in ax.containers if isinstance(c, BarContainer))  # in drawing order
    assert len(harvested) == len(cost) == len(ROUTE.segments) and len(ax.patches) == 2 * len(ROUTE.segments)
    assert [p.get_height() for p in harvested] == pytest.approx([r["energy_electrical_Wh"] for r in rows], rel=1e-12)
    assert [p.get_height() for p in cost] == pytest.approx([r["mass_cost_Wh"] for r in rows], rel=1e-12)
    (spans,) = harvested.errorbar.lines[2]  # the harvested bars' error bars: +- the segment's sem
    e, se = (np.array([r[k] for r in rows]) for k in ("energy_electrical_Wh", "energy_electrical_sem_Wh"))
    np.testing.assert_allclose([(a[1], b[1]) for a, b in spans.get_segments()], np.stack([e - se, e + se], 1), rtol=1e-12)
    (points,) = right.get_lines()
    assert list(points.get_ydata()) == pytest.approx([r["Wh_per_km"] for r in rows], rel=1e-12)
    assert [t.get_text().split("\n")[0] for t in ax.get_xticklabels()] == [s.name for s in ROUTE.segments]
    assert ax.get_xlabel().startswith("segment") and ax.get_ylabel().endswith("(Wh)")
    assert right.get_ylabel().endswith("(Wh/km)") and f"{whole.harvested_wh[0]:.4g}" in ax.get_title()
    plt.close("all")

def test_cli_design_takes_a_route(tmp_path, capsys):
    """Item 5 at the command line: ``ehsa-jax design --route`` with the storage voltage and the transmission
    ratio of bridge loads is accepted (checked, not run: the route design itself runs in
    tests/analysis/test_design_optimum.py) and names the route's segments."""
    route = tmp_path / "r.toml"
    route.write_text('name = "two"\n[[segment]]\nlength_km = 2\nspeed_kmh = 60\niso_class = "B"\n'
                     '[[segment]]\nlength_km = 0.5\nspeed_kmh = 30\ngd_m3 = 16e-6\n')
    car = tmp_path / "bridge.toml"
    car.write_text(ej.preset_text("sunswift-vii") + "".join(
        f"\n[{a}.damper.ehsa.load.battery]\nvoltage = 6.0\ndiode_drop = 0.3\n" for a in ("front", "rear")))
    rc = main(["design", "--route", str(route), "--vehicle", str(car), "--variables", "battery_voltage",
               "transmission_ratio", "--voltage-range", "1:40", "--seeds", "4", "--out", str(tmp_path / "d"), "--check"])
    out = capsys.readouterr().out
    assert rc == 0 and "nothing was run" in out and "route two (2 segments" in out, out
    assert not (tmp_path / "d").exists()
