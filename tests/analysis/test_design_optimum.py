"""EHSA design (issue #5): ``optimise_ehsa`` maximises the generator dampers' electrical power
over the external load resistance subject to ride comfort and road holding.

One small problem (Sunswift VII with generator dampers, 60 km/h, class B, 4 seeds x 10 s) is
solved once (module fixture); xi_rms_max = 0.25 makes the road-holding constraint bind inside
the resistance range (xi_rms grows from ~0.18 at 3.6 ohm to ~0.3 at 20 ohm as the damping
falls).
"""

from __future__ import annotations

import importlib

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import ehsa_jax as ej

SPEED, GD = 60 / 3.6, 64e-6
XI_MAX = 0.25
R_RANGE = (0.05, 20.0)
KW = dict(seeds=4, duration=10.0, n_scan=8)
EHSA = ej.sunswift_vii("ehsa")


def load_fraction(car, r_ext):
    """eta Re / (Ri + Re) of the front generator at external resistance r_ext (ohm)."""
    d = car.damper_front
    return float(d.efficiency) * r_ext / (float(d.internal_resistance) + r_ext)


LEVEL0 = {"xla_backend_optimization_level": 0}  # the suite's level (conftest.py), made explicit


@pytest.fixture(scope="module")
def traced_design():
    """The design, solved under ``solve.xla_options(LEVEL0)``, and the options its BFGS solve
    was compiled with (the design module's ``compiler_options`` calls, recorded)."""
    design_module = importlib.import_module("ehsa_jax.analysis._design")
    seen = []
    real = design_module.compiler_options
    with pytest.MonkeyPatch.context() as mp, ej.solve.xla_options(LEVEL0):
        mp.setattr(design_module, "compiler_options", lambda: seen.append(real()) or seen[-1])
        result = ej.optimise_ehsa(EHSA, SPEED, GD, xi_rms_max=XI_MAX, resistance_range=R_RANGE, **KW)
    return result, seen


@pytest.fixture(scope="module")
def design(traced_design):
    return traced_design[0]


def test_the_solve_compiles_with_the_xla_options_in_force(traced_design):
    assert traced_design[1] == [LEVEL0]  # one compiled solve for every barrier weight, with the options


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
    res = ej.simulate(car, SPEED, GD, seeds=KW["seeds"], duration=KW["duration"], dtype="float64")
    total = np.sum(res.metrics["power_electrical_W"], axis=-1)  # four dampers, per seed
    assert design.power_electrical_W["mean"] == pytest.approx(total.mean(), rel=1e-9)
    xi_front = 0.5 * (res.metrics["xi_rms"][:, 0] + res.metrics["xi_rms"][:, 1]).mean()
    assert design.constraints["xi_rms[front]"]["value"] == pytest.approx(xi_front, rel=1e-9)


@pytest.fixture(scope="module")
def cv_design():
    return ej.optimise_ehsa(EHSA, SPEED, GD, xi_rms_max=XI_MAX, resistance_range=R_RANGE, control_variate=True, **KW)


def test_control_variate_design(design, cv_design):
    """The same problem with the linear companion as control variate (issue 17): the optimum
    still presses against road holding, its error bars are a small fraction of plain Monte
    Carlo's on the same 4 seeds (the generator is nearly linear: measured 250x smaller sems),
    and it agrees with the plain design within the plain one's error."""
    cons, cv = cv_design.constraints, cv_design.inputs["control_variate"]
    assert cv_design.feasible and max(c["value"] / c["limit"] for c in cons.values()) > 0.97, cons
    assert set(cv["coefficients_at_start"]) == {"damper_front", "damper_rear"}
    for key, c in cons.items():
        assert 0 < c["sem"] < cv["plain_sem"][key] / 10, key
    p_cv, p_plain = cv_design.power_electrical_W, design.power_electrical_W
    assert 0 < p_cv["sem"] < p_plain["sem"] / 10
    assert abs(p_cv["mean"] - p_plain["mean"]) < 3 * p_plain["sem"]
    r_cv, r_plain = (d.optimum["external_resistance_ohm"] for d in (cv_design, design))
    assert abs(np.log(r_cv / r_plain)) < 0.15
    # the scan (plain, the figure) is the same in both
    assert cv_design.scan == design.scan


@pytest.mark.parametrize("limits, tightest", [(dict(xi_rms_max=0.05), r"xi_rms\[front\]"),
                                             (dict(awz_limit=0.05), r"awz_m_s2\[CoG\]")])
def test_infeasible_limits_are_an_input_error(limits, tightest):
    with pytest.raises(ej.InputError, match=f"no external resistance.*tightest: {tightest}"):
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
    ],
)
def test_design_input_errors(car, kw, match):
    with pytest.raises(ej.InputError, match=match):
        ej.optimise_ehsa(car(), SPEED, GD, seeds=2, duration=1.0, **kw)
