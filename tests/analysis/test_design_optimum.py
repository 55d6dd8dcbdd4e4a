"""EHSA design (issue #5): ``optimise_ehsa`` maximises the generator dampers' electrical power
over the external load resistance subject to ride comfort and road holding.

One small problem (Sunswift VII with generator dampers, 60 km/h, class B, 4 seeds x 5 s) is
solved once (module fixture); xi_rms_max = 0.25 makes the road-holding constraint bind inside
the resistance range (xi_rms grows from ~0.18 at 3.6 ohm to ~0.3 at 20 ohm as the damping
falls).
"""

from __future__ import annotations

import contextlib
import importlib

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import ehsa_jax as ej

SPEED, GD = 60 / 3.6, 64e-6
XI_MAX = 0.25
R_RANGE = (0.05, 20.0)
KW = dict(seeds=4, duration=5.0, n_scan=8)
EHSA = ej.sunswift_vii("ehsa")


def load_fraction(car, r_ext):
    """eta Re / (Ri + Re) of the front generator at external resistance r_ext (ohm)."""
    d = car.damper_front
    return float(d.efficiency) * r_ext / (float(d.internal_resistance) + r_ext)


LEVEL1 = {"xla_backend_optimization_level": 1}
"""The XLA options of the design runs below (the suite compiles at level 0, conftest.py): level 1
compiles the designs' programs about as fast as level 0 and runs their BFGS solves ~3x faster
(run-bound at level 0). The single-point design, the route design and the runs compared with
them all compile with it, so they share their programs (this module: 42.9 s instead of 47.1 s
cold, mean of 3 interleaved runs each, 2026-12-25; the optimum agrees with level 0's to 5e-9)."""


@pytest.fixture(scope="module")
def traced_design():
    """The design, solved under ``solve.xla_options(LEVEL1)``, and the options its BFGS solve
    was compiled with (the design module's ``compiler_options`` calls, recorded)."""
    design_module = importlib.import_module("ehsa_jax.analysis._design")
    seen = []
    real = design_module.compiler_options
    with pytest.MonkeyPatch.context() as mp, ej.solve.xla_options(LEVEL1):
        mp.setattr(design_module, "compiler_options", lambda: seen.append(real()) or seen[-1])
        result = ej.optimise_ehsa(EHSA, SPEED, GD, xi_rms_max=XI_MAX, resistance_range=R_RANGE, **KW)
    return result, seen


@pytest.fixture(scope="module")
def design(traced_design):
    return traced_design[0]


def test_the_solve_compiles_with_the_xla_options_in_force(traced_design):
    assert traced_design[1] == [LEVEL1]  # one compiled solve for every barrier weight, with the options


def test_the_generators_are_alike_but_for_their_nominal_load():
    """The premise of one common resistance: front and rear generators differ only in Re."""
    f, r = EHSA.damper_front, EHSA.damper_rear
    for name in ("torque_constant", "emf_constant", "internal_resistance", "inductance", "pole_pairs",
                 "transmission_ratio", "efficiency"):
        assert float(getattr(f, name)) == float(getattr(r, name)), name
    assert float(f.external_resistance) != float(r.external_resistance)


def test_optimum_satisfies_its_constraints(design):
    cons = design.constraints
    assert set(cons) == {"awz_m_s2[CoG]", "xi_rms[front]", "xi_rms[rear]"}
    assert all(c["value"] <= c["limit"] for c in cons.values()), cons
    assert design.feasible
    assert cons["xi_rms[front]"]["limit"] == XI_MAX and cons["awz_m_s2[CoG]"]["limit"] == ej.COMFORT_LIMIT_M_S2
    # the optimum presses against a constraint (more resistance = more power, less damping)
    assert max(c["value"] / c["limit"] for c in cons.values()) > 0.97, cons
    assert all(c["sem"] > 0 for c in cons.values())


def test_optimum_is_inside_the_range_and_beats_its_ends(design):
    r_opt = design.optimum["external_resistance_ohm"]
    assert set(design.optimum) == {"external_resistance_ohm"}
    assert R_RANGE[0] < r_opt < R_RANGE[1]
    scan = design.scan
    rs, p_el = np.array(scan["external_resistance_ohm"]), np.array(scan["power_electrical_W"])
    np.testing.assert_allclose(rs, np.geomspace(*R_RANGE, KW["n_scan"]), rtol=1e-12)
    power = design.power_electrical_W["mean"]
    assert power > p_el[0]  # the low end: nearly all the power is lost in the generators' Ri
    high = [scan[k][-1] for k in ("awz_m_s2[CoG]", "xi_rms[front]", "xi_rms[rear]")]
    high_feasible = high[0] <= ej.COMFORT_LIMIT_M_S2 and max(high[1:]) <= XI_MAX
    assert (not high_feasible) or power > p_el[-1], (high, power, p_el[-1])
    assert not high_feasible  # here the high end breaks road holding: the constraint binds inside


def test_optimum_improves_on_the_best_feasible_scan_point(design):
    scan = design.scan
    rs, p_el = np.array(scan["external_resistance_ohm"]), np.array(scan["power_electrical_W"])
    feasible = ((np.array(scan["awz_m_s2[CoG]"]) < ej.COMFORT_LIMIT_M_S2)
                & (np.array(scan["xi_rms[front]"]) < XI_MAX) & (np.array(scan["xi_rms[rear]"]) < XI_MAX))
    assert feasible.any() and not feasible.all()
    best = int(np.argmax(np.where(feasible, p_el, -np.inf)))
    assert design.start["external_resistance_ohm"] == pytest.approx(rs[best], rel=1e-12)
    assert design.start["power_electrical_W"] == pytest.approx(p_el[best], rel=1e-12)
    # the same seeds everywhere: the optimum's power is comparable to the scan's without noise
    assert design.power_electrical_W["mean"] >= design.start["power_electrical_W"] * (1 - 1e-9)
    assert design.iterations and all(it["design"]["external_resistance"] > 0 for it in design.iterations)


def test_scan_physics(design):
    """The mean mechanical power hardly depends on the damping (the quarter-car law), so the
    electrical power follows the load fraction eta Re / (Ri + Re) (exactly, per damper) and
    grows with Re, while the lighter damping raises xi."""
    scan = design.scan
    rs = np.array(scan["external_resistance_ohm"])
    p_el, p_mech = np.array(scan["power_electrical_W"]), np.array(scan["power_mechanical_W"])
    frac = np.array([load_fraction(EHSA, r) for r in rs])
    np.testing.assert_allclose(p_el, frac * p_mech, rtol=1e-9)
    assert np.all(np.diff(p_el[rs < 5.0]) > 0)  # the load fraction climbs from 0.13 to 0.83 up to 3.6 ohm
    assert p_mech.max() / p_mech.min() < 1.15
    assert scan["xi_rms[front]"][-1] > scan["xi_rms[front]"][len(rs) // 2]


def test_optimum_is_one_common_resistance(design):
    """Both axles' dampers run at the reported resistance: the electrical / mechanical power
    ratio is that resistance's load fraction, and simulating the car with both dampers at it
    (same seeds) gives the reported power."""
    r_opt = design.optimum["external_resistance_ohm"]
    ratio = design.power_electrical_W["mean"] / design.power_mechanical_W["mean"]
    assert ratio == pytest.approx(load_fraction(EHSA, r_opt), rel=1e-9)
    car = eqx.tree_at(lambda c: (c.damper_front.external_resistance, c.damper_rear.external_resistance), EHSA,
                      (jnp.asarray(r_opt), jnp.asarray(r_opt)))
    # one parameter set in batches of 8 columns, as the design's own runs, under the options they
    # were compiled with (LEVEL1): their compiled program
    with ej.solve.xla_options(LEVEL1):
        res = ej.simulate([car], np.array([SPEED]), np.array([GD]), seeds=KW["seeds"], duration=KW["duration"],
                          dtype="float64", batch_size=8, control_variate=False)
    m = {k: v[0] for k, v in res.metrics.items()}
    total = np.sum(m["power_electrical_W"], axis=-1)  # four dampers, per seed
    assert design.power_electrical_W["mean"] == pytest.approx(total.mean(), rel=1e-9)
    xi_front = 0.5 * (m["xi_rms"][:, 0] + m["xi_rms"][:, 1]).mean()
    assert design.constraints["xi_rms[front]"]["value"] == pytest.approx(xi_front, rel=1e-9)


BRIDGE = eqx.tree_at(lambda c: (c.damper_front.load, c.damper_rear.load), EHSA,
                     (ej.dampers.BatteryBridge(6.0, 0.3), ej.dampers.BatteryBridge(6.0, 0.3)))
"""The generator dampers behind diode bridges into a 6 V battery (0.3 V diodes; R_e the wiring)."""

ROUTE = ej.Route("two segments", (ej.Segment(20e3, SPEED, GD, "B at 60"), ej.Segment(60e3, 90 / 3.6, 16e-6, "A at 90")))


@pytest.fixture(scope="module")
def cv_route_design():
    """A route (issue 18): the fixture's operating point for 1/3 of the time, class A at 90 km/h
    for 2/3, with the linear companion as control variate (issue 17): 4 seeds x 2 s."""
    # 4 seeds x 2 s, two barrier weights (the last is the single-point design's): the claims below
    # hold with margin (the CV sems are 100-1200x below plain at these sizes)
    with ej.solve.xla_options(LEVEL1):
        return ej.optimise_ehsa(EHSA, route=ROUTE, xi_rms_max=XI_MAX, resistance_range=R_RANGE, control_variate=True,
                                seeds=4, duration=2.0, n_scan=4, barrier=(1e-3, 1e-4), max_steps=40)


def test_route_design_with_the_control_variate(design, cv_route_design):
    """The route's optimum presses against road holding on its rough segment (the class-A one
    at 90 km/h has room: xi_rms 0.14-0.16), so it is the single-point design's resistance
    within the plain one's error; the control variate's error bars are a small fraction of plain
    Monte Carlo's on the same seeds (the generator is nearly linear: measured 100-1200x smaller
    sems); the power is the time-weighted mean and the energy that times the driving time."""
    des, cv = cv_route_design, cv_route_design.inputs["control_variate"]
    cons = des.constraints
    assert set(cons) == {f"{m} @ {s.name}" for m in ("awz_m_s2[CoG]", "xi_rms[front]", "xi_rms[rear]")
                         for s in ROUTE.segments}
    assert des.feasible
    rough = max(cons[f"xi_rms[{a}] @ B at 60"]["value"] for a in ("front", "rear"))
    assert rough > 0.97 * XI_MAX and max(cons[f"xi_rms[{a}] @ A at 90"]["value"] for a in ("front", "rear")) < 0.8 * XI_MAX
    for key, c in cons.items():
        metric, segment = key.split(" @ ")
        plain = cv["plain_sem"][metric][[s.name for s in ROUTE.segments].index(segment)]
        assert 0 < c["sem"] < plain / 10, key
    r_route, r_plain = des.optimum["external_resistance_ohm"], design.optimum["external_resistance_ohm"]
    assert abs(np.log(r_route / r_plain)) < 0.15
    pe = des.power_electrical_W
    assert pe["energy_Wh"] == pytest.approx(pe["mean"] * ROUTE.duration / 3600, rel=1e-12) and 0 < pe["sem"] < 0.01 * pe["mean"]
    assert des.inputs["route"]["time_share"] == pytest.approx([1 / 3, 2 / 3])
    # the scan's power is the time-weighted total over the segments, its constraints the worst
    assert len(des.scan["power_electrical_W"]) == 4


def test_design_needs_one_point_or_a_route():
    with pytest.raises(ej.InputError, match="give speed and gd .* or route, not both"):
        ej.optimise_ehsa(EHSA, SPEED, GD, route=ROUTE)
    with pytest.raises(ej.InputError, match="give speed .* and gd .*, or a route"):
        ej.optimise_ehsa(EHSA)


@pytest.mark.parametrize("limits, tightest", [(dict(xi_rms_max=0.05), r"xi_rms\[front\]"),
                                             (dict(awz_limit=0.05), r"awz_m_s2\[CoG\]")])
def test_infeasible_limits_are_an_input_error(limits, tightest):
    # the fixture's scan under its options (LEVEL1): its compiled program
    with pytest.raises(ej.InputError, match=f"no external resistance.*tightest: {tightest}"), ej.solve.xla_options(LEVEL1):
        ej.optimise_ehsa(EHSA, SPEED, GD, resistance_range=R_RANGE, **dict(dict(xi_rms_max=XI_MAX), **limits), **KW)


@pytest.mark.parametrize(
    "car, kw, match",
    [
        (lambda: ej.sunswift_vii("table"), {}, "generator dampers"),
        (lambda: ej.sunswift_vii("linear"), {}, "generator dampers"),
        (lambda: ej.QuarterCar.from_full(EHSA), {}, "FullCar"),
        (lambda: EHSA, dict(variables=("coil_turns",)), "variables"),
        (lambda: EHSA, dict(variables=()), "variables"),
        (lambda: EHSA, dict(resistance_range=(5.0, 1.0)), "resistance_range"),
        (lambda: EHSA, dict(awz_points=("roof",)), "awz_points"),
        (lambda: EHSA, dict(xi_rms_max=0.0), "xi_rms_max"),
        (lambda: EHSA, dict(n_scan=1), "n_scan"),
        (lambda: EHSA, dict(variables=("battery_voltage",)), "battery_voltage needs a battery behind a diode bridge"),
        (lambda: BRIDGE, dict(variables=("battery_voltage",), voltage_range=(5.0, 1.0)), "voltage_range"),
        (lambda: BRIDGE, dict(variables=("battery_voltage", "battery_voltage")), "must not repeat"),
        (lambda: BRIDGE, dict(variables=("supercap_voltage",)), "supercap_voltage needs a supercapacitor"),
    ],
)
def test_design_input_errors(car, kw, match):
    with pytest.raises(ej.InputError, match=match):
        ej.optimise_ehsa(car(), SPEED, GD, seeds=2, duration=1.0, **kw)


@pytest.mark.parametrize("argv, message", [
    (["--route", "darwin-adelaide", "--speed-kmh", "50"], "--route: give either --route or --speed-kmh with --gd/--iso-class"),
    ([], "--speed-kmh and one of --gd / --iso-class are required (or --route)"),
    (["--speed-kmh", "50"], "--speed-kmh and one of --gd / --iso-class are required (or --route)"),
    (["--route", "nowhere.toml"], "--route: route 'nowhere.toml': no such file"),
])
def test_cli_design_route_bad_input(argv, message, tmp_path, capsys):
    from ehsa_jax.cli import main

    assert main(["design", *argv, "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


BRIDGE_TABLES = "".join(f"\n[{a}.damper.ehsa.load.battery]\nvoltage = 6.0\ndiode_drop = 0.3\n" for a in ("front", "rear"))


def test_battery_voltage_design_over_a_route():
    """Issue 18 item 5: the battery voltage behind the bridges and the transmission ratio
    designed for a route's energy (2 seeds x 1 s, one barrier weight, 4 BFGS steps: a check of
    the whole path, not of convergence). The optimiser starts at the car's own 6 V and
    resistance (the ratio clipped into its box) and ends where the same seeds give more energy
    with every constraint met on both segments: at 6 V the dead band (6.6 V) passes too little
    current (d P / d V > 0, test_trip.py), so the voltage rises."""
    des = ej.optimise_ehsa(BRIDGE, route=ROUTE, variables=("battery_voltage", "transmission_ratio"), voltage_range=(1.0, 40.0),
                           ratio_range=(150.0, 700.0), resistance_range=(0.1, 1.0), xi_rms_max=XI_MAX, seeds=2,
                           duration=1.0, warmup=0.5, n_scan=2, barrier=(1e-3,), max_steps=4)
    opt, start = des.optimum, des.start
    assert set(opt) == {"battery_voltage_V", "transmission_ratio_rad_m"}
    assert 1.0 < opt["battery_voltage_V"] < 40.0 and 150.0 < opt["transmission_ratio_rad_m"] < 700.0
    assert start["design"]["battery_voltage"] == pytest.approx(6.0)  # the car's own voltage and resistance
    assert start["external_resistance_ohm"] == pytest.approx(float(BRIDGE.damper_front.external_resistance))
    assert opt["battery_voltage_V"] > 7.0  # above the start's dead band
    assert des.power_electrical_W["mean"] > 1.05 * start["power_electrical_W"]  # same seeds: no noise between them
    assert des.feasible and len(des.constraints) == 6
    assert all(c["value"] <= c["limit"] for c in des.constraints.values())
    assert des.inputs["voltage_range_V"] == [1.0, 40.0]


def test_cli_design_battery_voltage_checks(tmp_path, capsys):
    """The command line takes --variables battery_voltage with --voltage-range for a vehicle
    file with battery loads, and refuses it (one line, exit 2) for a car without them."""
    from ehsa_jax.cli import main

    car = tmp_path / "bridge.toml"
    car.write_text(ej.preset_text("sunswift-vii") + BRIDGE_TABLES)
    base = ["design", "--speed-kmh", "60", "--iso-class", "B", "--out", str(tmp_path / "d"), "--check"]
    assert main([*base, "--vehicle", str(car), "--variables", "battery_voltage", "--voltage-range", "2:30"]) == 0
    for argv, message in (
        (["--variables", "battery_voltage"], "--variables: variables battery_voltage needs a battery behind a diode bridge"),
        (["--vehicle", str(car), "--voltage-range", "2:30"], "--voltage-range: only with --variables battery_voltage"),
        (["--vehicle", str(car), "--variables", "battery_voltage", "--voltage-range", "30:2"], "--voltage-range: must be LO:HI"),
    ):
        capsys.readouterr()
        with contextlib.suppress(SystemExit):
            assert main([*base, *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err, err


SUPERCAP = eqx.tree_at(lambda c: (c.damper_front.load, c.damper_rear.load), EHSA,
                       (ej.dampers.SupercapBridge(20.0, 12.0, 0.3), ej.dampers.SupercapBridge(20.0, 9.0, 0.3)))
"""The generators behind diode bridges into 20 F supercapacitors starting at 12 V (front) and 9 V."""


def test_supercap_voltage_is_the_capacitors_initial_voltage():
    """The design variable "supercap_voltage" moves each supercapacitor's initial voltage (its
    operating point): one value for all four (the front's, the rear's tied to it in log units)
    or one per axle, boxed by voltage_range; the leaves a design writes are those the simulator
    reads (the same parametrisation as the battery voltage, whose gradient test_trip.py checks)."""
    from ehsa_jax.analysis import _design as D  # the parametrisation (host side, no compilation)

    D.check_design_vehicle(SUPERCAP, ("supercap_voltage", "transmission_ratio"))
    tied = D._design_leaves(SUPERCAP, ("supercap_voltage",), per_axle=False)
    assert tied == [("supercap_voltage", "supercap_voltage",
                     ("damper_front.load.initial_voltage", "damper_rear.load.initial_voltage"))]
    box = D._Box.of(SUPERCAP, tied, {"supercap_voltage": (1.0, 40.0)})
    np.testing.assert_allclose(box.values(np.zeros(1)), [12.0, 12.0], rtol=1e-12)  # the rear tied to the front
    np.testing.assert_allclose(box.values(np.log([2.0])), [24.0, 24.0], rtol=1e-12)
    np.testing.assert_allclose(np.exp([box.lo_d[0], box.hi_d[0]]), [1.0 / 12.0, 40.0 / 12.0], rtol=1e-12)
    per_axle = D._design_leaves(SUPERCAP, ("supercap_voltage",), per_axle=True)
    assert [lab for lab, _, _ in per_axle] == ["supercap_voltage_front", "supercap_voltage_rear"]
    moved = D._with_values(SUPERCAP, per_axle[1][2], [15.0])
    assert float(moved.damper_rear.load.initial_voltage) == 15.0 and float(moved.damper_front.load.initial_voltage) == 12.0
