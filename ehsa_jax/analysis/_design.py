"""EHSA design: choose the generator damper's external load resistance, its transmission ratio
and/or the voltage of the battery behind its diode bridge, to maximise the electrical power
delivered, subject to ride comfort and road holding.

    maximise   P_el = sum over the four dampers of eta Re / (Ri + Re) E[F_d v_d]      (W)
    subject to a_wz <= awz_limit at the CoG (optionally above each axle)             (m/s^2)
               xi_rms <= xi_rms_max at each axle                                     (-)
               lo <= design variables <= hi

The objective and constraints are seed means over a fixed set of road seeds (common random
numbers: a smooth deterministic sample-average problem), differentiated by reverse-mode AD
through the simulator. A log-barrier method keeps every iterate strictly feasible: for a
decreasing barrier weight mu, ``optimistix.BFGS`` minimises

    -ln P_el - mu sum_j ln(1 - g_j / limit_j)

over box-bounded log design variables (a sigmoid maps R onto the box). It starts from the best
feasible point of a resistance scan, which also gives the power-and-comfort-vs-resistance
figure. Physics: the mean mechanical power hardly depends on the damping (the quarter-car
law), so the delivered power grows with the load fraction eta Re / (Ri + Re); a larger Re
lowers the damping coefficient ratio^2 Kt Ke / ((Ri + Re) eta) and the comfort / road-holding
constraint ends the gain.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .._constants import DESIGN_VARIABLES, MAX_ITERATIONS, MAX_SCAN_POINTS
from .._control_variate import AbstractControlVariate, FixedLinear, as_control_variate, companion, pilot_ids
from .._io import JsonRecord
from .._limits import seed_count
from .._metrics import BY_NAME
from .._simulate import simulate
from .._stats import mean_sem
from .._validate import InputError, check_choice, check_finite, check_int, check_positive, check_range
from ..comfort import COMFORT_LIMIT_M_S2, wk_filter
from ..dampers import BatteryBridge, GeneratorDamper, SupercapBridge
from ..road import Route, classify
from ..solve import RunSpec, batch_width, check_dt, compiler_options, run_spec, seed_ids
from ..vehicle import FullCar, QuarterCar, corner_model
from ._cv_gradients import adjusted_values, cv_values, exact_at
from ._parameters import leaf_names, reduce_outputs
from ._problem import check_plain_road, check_point, column_metrics, set_up

VARIABLES = DESIGN_VARIABLES
"""The design variables: external_resistance (ohm), transmission_ratio (rad/m), battery_voltage (V),
supercap_voltage (V: a supercapacitor's initial voltage)."""
XI_RMS_MAX = 1.0 / 3.0
"""Default bound on RMS xi: a Gaussian xi with this RMS reaches lift-off (xi = 1) 3 sigma out."""
VOLTAGE_RANGE = (1.0, 60.0)
"""Default bounds of the battery voltage, V (the Sunswift generator's EMF is 63 V per m/s of
damper velocity: RMS damper velocities of 0.05-0.3 m/s give EMFs of a few to ~20 V)."""

_LEAF = {"external_resistance": "external_resistance", "transmission_ratio": "transmission_ratio",
         "battery_voltage": "load.voltage", "supercap_voltage": "load.initial_voltage"}
"""The generator-damper leaf each design variable moves (path below the damper)."""
_UNIT = {"external_resistance": "ohm", "transmission_ratio": "rad_m", "battery_voltage": "V", "supercap_voltage": "V"}
"""Each design variable's unit, as the suffix of its ``DesignResult.optimum`` key."""

_SCAN = (("awz_m_s2", "CoG"), ("awz_m_s2", "front"), ("awz_m_s2", "rear"), ("xi_rms", "front"), ("xi_rms", "rear"))


def _damper_fields(vehicle) -> tuple[str, ...]:
    return ("damper",) if isinstance(vehicle, QuarterCar) else ("damper_front", "damper_rear")


def _design_leaves(vehicle, variables, per_axle: bool):
    """Vehicle leaf names driven by each design variable: [(label, variable, (leaf, ...)), ...]."""
    fields = _damper_fields(vehicle)
    out = []
    for v in variables:
        if per_axle and len(fields) > 1:
            out += [(f"{v}_{f.split('_')[1]}", v, (f"{f}.{_LEAF[v]}",)) for f in fields]
        else:
            out.append((v, v, tuple(f"{f}.{_LEAF[v]}" for f in fields)))
    return out


def check_design_vehicle(vehicle, variables, quarter: bool = False) -> None:
    """Raise InputError unless ``vehicle`` is a full car (``quarter``: or a quarter car) with
    generator dampers, ``variables`` distinct names of ``VARIABLES``, and every generator's load
    a ``dampers.BatteryBridge`` when "battery_voltage" is one of them (a ``dampers.SupercapBridge``
    for "supercap_voltage")."""
    kinds = (FullCar, QuarterCar) if quarter else (FullCar,)
    fields = _damper_fields(vehicle) if isinstance(vehicle, kinds) else ()
    if not fields or not all(isinstance(getattr(vehicle, f), GeneratorDamper) for f in fields):
        raise InputError(f"vehicle must be a {'FullCar or QuarterCar' if quarter else 'FullCar'} with generator dampers "
                         "(damper 'ehsa')")
    if not variables:
        raise InputError(f"variables must name at least one of {', '.join(VARIABLES)}")
    for v in variables:
        check_choice("variables", v, VARIABLES)
    if len(set(variables)) != len(variables):
        raise InputError(f"variables must not repeat a name; got {list(variables)}")
    needs = {"battery_voltage": (BatteryBridge, "a battery", "BatteryBridge", "battery"),
             "supercap_voltage": (SupercapBridge, "a supercapacitor", "SupercapBridge", "supercap")}
    for name, (kind, what, cls, table) in needs.items():
        if name not in variables:
            continue
        for f in fields:
            load = getattr(vehicle, f).load
            if not isinstance(load, kind):
                raise InputError(f"variables {name} needs {what} behind a diode bridge on every generator "
                                 f"(load=dampers.{cls}(...), or [<axle>.damper.ehsa.load.{table}] in the vehicle "
                                 f"file); the {f.replace('damper_', '').replace('damper', 'quarter car')} damper's load is "
                                 f"{type(load).__name__}")


def _check_ranges(ranges: dict) -> None:
    for name, box in ranges.items():
        check_finite(name, box)
        if np.shape(box) != (2,):
            raise InputError(f"{name} must be (lo, hi); got {box!r}")
        lo, hi = box
        if not (0 < lo < hi and np.isfinite(hi)):
            raise InputError(f"{name} must be (lo, hi) with 0 < lo < hi; got {(lo, hi)}")


@dataclasses.dataclass(frozen=True)
class _Box:
    """The design's parametrisation: the design variables d (one per label) in log units of
    their leaves' values, within their boxes [lo_d, hi_d]; leaf i (``names``) is
    base_i exp(theta_i) with theta = tie d + offset (tied leaves all move with the first)."""

    labels: tuple
    variables: tuple
    names: tuple
    tie: np.ndarray
    offset: np.ndarray
    base: np.ndarray
    lo_d: np.ndarray | None
    hi_d: np.ndarray | None

    @classmethod
    def of(cls, vehicle, design, ranges: dict | None = None) -> "_Box":
        """``design`` from ``_design_leaves``; ``ranges`` {variable: (lo, hi)} in its units (None:
        no box, the design variables at the car's values only)."""
        names = tuple(leaf for _, _, leaves in design for leaf in leaves)
        tie = np.zeros((len(names), len(design)))
        r = 0
        for j, (_, _, leaves) in enumerate(design):
            tie[r : r + len(leaves), j] = 1.0
            r += len(leaves)
        nominal = dict(zip(leaf_names(vehicle), jax.tree.leaves(vehicle)))
        base = np.array([float(nominal[n]) for n in names])
        offset = np.log((tie @ base[np.argmax(tie, 0)]) / base)
        lo_d = hi_d = None
        if ranges is not None:
            of_leaf = [v for _, v, leaves in design for _ in leaves]
            lo, hi = (np.array([ranges[v][k] for v in of_leaf]) for k in (0, 1))
            lo_d, hi_d = ((np.log(b / base) - offset) @ tie / tie.sum(0) for b in (lo, hi))
        return cls(tuple(lab for lab, _, _ in design), tuple(v for _, v, _ in design), names, tie, offset, base, lo_d, hi_d)

    def values(self, d) -> np.ndarray:
        """The leaves' values at design d (log units)."""
        return self.base * np.exp(self.tie @ np.asarray(d, float) + self.offset)

    def variable_values(self, d) -> np.ndarray:
        """Each design variable's value at d (its first leaf's)."""
        return self.values(d)[np.argmax(self.tie, 0)]


def _with_values(vehicle, names, values):
    """``vehicle`` with leaf ``names[i]`` set to ``values[i]``."""
    flat, treedef = jax.tree.flatten(vehicle)
    leaves = leaf_names(vehicle)
    for name, val in zip(names, values):
        flat[leaves.index(name)] = jnp.asarray(val, float)
    return jax.tree.unflatten(treedef, flat)


def _positive_start(vehicle, design, ranges):
    """``vehicle`` with every designed leaf that is not > 0 (a battery at 0 V) at the geometric
    mean of its range (the design works on log values)."""
    nominal = dict(zip(leaf_names(vehicle), jax.tree.leaves(vehicle)))
    moved = [(n, math.sqrt(ranges[v][0] * ranges[v][1])) for _, v, leaves in design for n in leaves
             if not float(nominal[n]) > 0]
    return _with_values(vehicle, [n for n, _ in moved], [x for _, x in moved]) if moved else vehicle


def _design_outputs(problem, names, theta, outs, n_points: int, n_seeds: int, quadratic: bool = False):
    """The design's differentiable map: per-seed ``outs`` ((metric, point), ``reduce_outputs``)
    of the column problem ``problem`` (``Setup.problem`` at ``n_points`` operating points of
    ``n_seeds`` seeds) with leaf ``names[i]`` scaled by exp(theta[i]); theta (names,) or one
    per column (names, columns). Returns (O, P, n), or (O, V, P, n) for V stacked vehicles."""
    cols = problem.keys.shape[-1]
    theta = jnp.broadcast_to(theta if jnp.ndim(theta) == 2 else theta[:, None], (len(names), cols))
    m, _ = column_metrics(problem, names, theta)
    shape = (len(outs), n_points, n_seeds) if cols == n_points * n_seeds else (len(outs), -1, n_points, n_seeds)
    return reduce_outputs(m, outs, isinstance(problem.vehicle, FullCar), quadratic).reshape(shape)


def _operating_points(entry, vehicle, speed, gd, route, seeds, seed):
    """(speeds (P,) m/s, gds (P,) m^3, driving times (P,) s or ones, segment labels or None) of
    one operating point or a route, checked."""
    if route is not None:
        if speed is not None or gd is not None:
            raise InputError("give speed and gd (one operating point) or route, not both")
        if not isinstance(route, Route):
            raise InputError(f"route must be a road.Route (road.read_route reads a file); got {type(route).__name__}")
        speeds, gds = np.array([x.speed for x in route.segments]), np.array([x.gd for x in route.segments])
        times = np.array([x.duration for x in route.segments])
        labels = [x.name or f"segment {i + 1}" for i, x in enumerate(route.segments)]
        if len(set(labels)) != len(labels):
            labels = [f"{i + 1}. {lab}" for i, lab in enumerate(labels)]
    else:
        if speed is None or gd is None:
            raise InputError("give speed (m/s) and gd (m^3), or a route")
        check_point(entry, vehicle, speed, gd, seeds, seed)
        speeds, gds, times, labels = np.array([float(speed)]), np.array([float(gd)]), np.ones(1), None
    for u_i, g_i in zip(speeds, gds):
        check_point(entry, vehicle, float(u_i), float(g_i), seeds, seed)
    return speeds, gds, times, labels


@dataclasses.dataclass
class DesignResult(JsonRecord):
    """Optimum of the EHSA design problem and the resistance scan around it.

    ``optimum`` maps each design variable, its unit in the key (``external_resistance_ohm``,
    ``transmission_ratio_rad_m``, ``battery_voltage_V``), to its value; ``power_electrical_W``
    (total of four dampers, mean +- sem over seeds) and ``constraints`` (value, sem, limit per
    constraint) at the optimum; ``scan``: external resistance (ohm) -> total electrical power,
    a_wz and xi_rms per point, at the optimum's other variables, mean over the same seeds;
    ``start`` where the optimiser started (the best feasible scan resistance when the
    resistance is designed, the other variables at the car's values, clipped into their
    boxes): its ``design`` values, its ``external_resistance_ohm`` and ``power_electrical_W``.
    """

    optimum: dict
    power_electrical_W: dict
    power_mechanical_W: dict
    constraints: dict
    feasible: bool
    scan: dict
    start: dict
    iterations: list
    inputs: dict


def _scan(vehicle, speeds, gds, weights, resistances, seeds, seed, spec: RunSpec):
    """Total electrical / mechanical power (weighted over the operating points ``speeds``,
    ``gds`` (P,) with ``weights``) and the constraint metrics (the largest over the points) vs
    external resistance."""
    n_p = len(speeds)
    cars = [eqx.tree_at(lambda c: (c.damper_front.external_resistance, c.damper_rear.external_resistance), vehicle,
                        (jnp.asarray(r, float), jnp.asarray(r, float))) for r in resistances for _ in range(n_p)]
    res = simulate(cars, np.tile(speeds, len(resistances)), np.tile(gds, len(resistances)), seeds=seeds, seed=seed,
                   spec=_one_set(spec, seeds), control_variate=False)
    total = lambda k: np.sum(res.mean(k), axis=-1).reshape(len(resistances), n_p) @ weights  # noqa: E731
    out = {"external_resistance_ohm": [float(r) for r in resistances],
           "power_electrical_W": total("power_electrical_W").tolist(), "power_mechanical_W": total("power_mean_W").tolist()}
    cols = {k: np.moveaxis(v, -1, 0).reshape(v.shape[-1], -1) for k, v in res.metrics.items()}
    y = np.asarray(reduce_outputs(cols, _SCAN, True)).reshape(len(_SCAN), len(resistances), n_p, -1)
    ok = ~np.any(res.failed, axis=0)
    for (m, p), row in zip(_SCAN, y):
        out[f"{m}[{p}]"] = row[..., ok].mean(axis=-1).max(axis=-1).tolist()
    return out


def _one_set(spec: RunSpec, seeds) -> RunSpec:
    """``spec`` with batches as wide as one parameter set's seeds: the scan (n_scan sets) and the
    optimum's run (one set, ``_optimum_run``) then compile the same program (a column's numbers
    do not depend on its batch, ``solve.LANES``)."""
    n = np.size(seeds) if np.ndim(seeds) else int(seeds)
    return spec.replace(batch_size=batch_width(n, spec.batch_size) // len(jax.local_devices()))


def _optimum_outputs(car, speeds, gds, weights, ids, spec: RunSpec, outs, companion_car=None, names=(), values=()):
    """The optimum's outputs on the design's seeds, one set per operating point (batches like the
    scan's): (means (O, P), sems (O, P), total(a, b) -> (mean, sem) of the four dampers' sum of
    outputs a and b weighted over the points, control-variate inputs or None). With
    ``companion_car`` (the design's, moved to the optimum's ``values`` of ``names``: no new
    pilot) every estimate is the control-variate one (RMS outputs as quadratic axle means)."""
    n_p, n = len(speeds), len(ids)
    strategy, cv_inputs = False, None
    if companion_car is not None:
        flat, treedef = jax.tree.flatten(companion_car)
        leaves = leaf_names(companion_car)
        for name, val in zip(names, values):
            flat[leaves.index(name)] = jnp.asarray(val, float)
        comp = jax.tree.unflatten(treedef, flat)
        c = {k: float(getattr(comp, k).low_speed_coefficient) for k in ("damper_front", "damper_rear")}
        strategy = FixedLinear(c["damper_front"], c["damper_rear"])
    res = simulate([car] * n_p, np.asarray(speeds, float), np.asarray(gds, float), seeds=ids, spec=_one_set(spec, ids),
                   control_variate=strategy)
    quadratic = companion_car is not None
    cols = lambda d: {k: np.moveaxis(np.asarray(v), -1, 0).reshape(np.shape(v)[-1], -1) for k, v in d.items()}  # noqa: E731
    y = np.asarray(reduce_outputs(cols(res.metrics), outs, True, quadratic)).reshape(len(outs), n_p, n)
    ok = ~np.any(res.failed, axis=0)
    if companion_car is None:
        x = mu = None
        mean, sem = mean_sem(y, ~ok)
    else:
        cv = res.control_variate
        ok &= np.all(np.isfinite(cv.companion_metrics["power_mean_W"]), axis=(0, 2))
        x = np.asarray(reduce_outputs(cols(cv.companion_metrics), outs, True, True)).reshape(len(outs), n_p, n)
        mu = np.asarray(reduce_outputs({k: np.moveaxis(np.asarray(v), -1, 0) for k, v in cv.exact.items()}, outs, True, True))
        est = [cv_values(outs, y[:, i], x[:, i], mu[:, i], ~ok) for i in range(n_p)]
        mean, sem = (np.stack([e[k] for e in est], axis=-1) for k in ("mean", "sem"))
        plain = np.stack([e["plain_sem"] for e in est], axis=-1)
        cv_inputs = {"companion": cv.companion, "coefficients_at_optimum": c,
                     "plain_sem": {f"{m}[{p}]": (plain[o, 0] if n_p == 1 else plain[o].tolist())
                                   for o, (m, p) in enumerate(outs)}}

    def total(a, b):  # two dampers per axle, weighted over the points, per seed (common seeds)
        per_seed = np.zeros(n)
        for i, w in enumerate(weights):
            yt = 2.0 * (y[a, i] + y[b, i])
            xt = None if x is None else 2.0 * (x[a, i] + x[b, i])
            adj = adjusted_values(yt, xt, None if mu is None else 2.0 * (mu[a, i] + mu[b, i]), ok)[0]
            per_seed += w * adj
        m, s_ = mean_sem(per_seed, ~ok)
        k = int(ok.sum())
        return m, s_ * (math.sqrt((k - 1) / (k - 2)) if x is not None and k > 2 else 1.0)

    return mean, sem, total, cv_inputs


def _companion_design(strategy, vehicle, r_start, speed, gd, ids, spec: RunSpec):
    """(the linear companion of ``vehicle`` for the design, its c_eq at the start): c_eq from the
    strategy at the starting resistance ``r_start`` (ohm, a pilot on other seeds), as the
    generators without inductance with torque constants scaled so their low-speed coefficient
    is c_eq there; at ``vehicle``'s own resistances, so the design's factors move both alike."""
    fields = lambda c: (c.damper_front.external_resistance, c.damper_rear.external_resistance)  # noqa: E731
    start = eqx.tree_at(fields, vehicle, (jnp.asarray(r_start, float), jnp.asarray(r_start, float)))
    coefficients = strategy.coefficients(start, lambda k: simulate(start, speed, gd, seeds=pilot_ids(ids, k), spec=spec,
                                                                   control_variate=False))
    sim, _ = companion(start, coefficients)
    return eqx.tree_at(fields, sim, fields(vehicle)), dict(coefficients)


def _power(estimate, route) -> dict:
    """{"mean", "sem"} of a total power (W; over a route: time-weighted, with "energy_Wh" and
    "energy_sem_Wh" over its driving time)."""
    out = dict(zip(("mean", "sem"), map(float, estimate)))
    if route is not None:
        out.update(energy_Wh=out["mean"] * route.duration / 3600.0, energy_sem_Wh=out["sem"] * route.duration / 3600.0)
    return out


def _start(vehicle, box: _Box, start_d, r_scan: float, p_scan: float, power) -> dict:
    """Where the optimiser starts: the design's values at ``start_d``, its external resistance
    (ohm, front) and total electrical power (W): the scan's point (``r_scan`` ohm, ``p_scan`` W)
    when the start is that point (the resistance designed, the other variables at the car's
    values), else ``power(car)`` on the same seeds (the car as it starts: its own resistance when
    that is not designed)."""
    car = _with_values(vehicle, box.names, box.values(start_d))
    fields = _damper_fields(vehicle)
    point = eqx.tree_at(lambda c: tuple(getattr(c, f).external_resistance for f in fields), vehicle,
                        tuple(jnp.asarray(r_scan, float) for _ in fields))
    same = all(np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-12, atol=0.0)
               for a, b in zip(jax.tree.leaves(car), jax.tree.leaves(point)))
    r0 = float(getattr(car, fields[0]).external_resistance)
    return {"external_resistance_ohm": r0, "power_electrical_W": float(p_scan) if same else float(power(car)),
            "design": dict(zip(box.labels, box.variable_values(start_d).tolist()))}


def _check_box_dt(vehicle, variables, resistance_range, ratio_range, dt, wk):
    """The stiffest design in the box (least resistance, largest ratio) must be RK4-stable."""
    r = jnp.asarray(resistance_range[0], float)
    stiff = eqx.tree_at(lambda c: (c.damper_front.external_resistance, c.damper_rear.external_resistance), vehicle, (r, r))
    if "transmission_ratio" in variables:
        g = jnp.asarray(ratio_range[1], float)
        stiff = eqx.tree_at(lambda c: (c.damper_front.transmission_ratio, c.damper_rear.transmission_ratio), stiff, (g, g))
    try:
        check_dt(corner_model(stiff), wk_filter(wk), dt)
    except InputError as e:
        raise InputError(f"the stiffest design in the box (Re = {resistance_range[0]:g} ohm"
                         + (f", ratio = {ratio_range[1]:.4g} rad/m" if "transmission_ratio" in variables else "")
                         + f"): {e}; narrow resistance_range / ratio_range or reduce dt") from None


def optimise_ehsa(
    vehicle: FullCar,
    speed: float | None = None,
    gd: float | None = None,
    *,
    route: Route | None = None,
    variables: Sequence[str] = ("external_resistance",),
    per_axle: bool = False,
    resistance_range: tuple[float, float] = (0.05, 20.0),
    ratio_range: tuple[float, float] = (2 * math.pi / 0.04, 2 * math.pi / 0.01),
    voltage_range: tuple[float, float] = VOLTAGE_RANGE,
    awz_limit: float = COMFORT_LIMIT_M_S2,
    awz_points: Sequence[str] = ("CoG",),
    xi_rms_max: float = XI_RMS_MAX,
    seeds: int = 16,
    seed: int = 0,
    duration: float = 30.0,
    n_scan: int = 12,
    barrier: Sequence[float] = (1e-2, 1e-3, 1e-4),
    rtol: float = 1e-6,
    max_steps: int = 60,
    dtype: str = "float64",
    spec: RunSpec | None = None,
    control_variate: bool | AbstractControlVariate | None = None,
    **kw,
) -> DesignResult:
    """Maximise the electrical power of the generator dampers (``damper="ehsa"``) of a full car
    at ``speed`` (m/s) on roughness ``gd`` (m^3) subject to a_wz <= ``awz_limit`` (m/s^2) at
    ``awz_points`` (default the CoG, as in the cut-off study; "front"/"rear": above the axles)
    and RMS xi <= ``xi_rms_max`` at both axles.

    ``route`` (a ``road.Route``, instead of ``speed`` and ``gd``): maximise the electrical
    energy over the route, sum_i t_i P_el,i (t_i the segment's driving time: the power weighted
    by the time shares), with the constraints on every segment; all segments' seeds run as one
    batch (the same seeds on every segment). ``power_electrical_W`` is then the time-weighted
    mean power, with the route's energy (``energy_Wh``), and each constraint is reported per
    segment (``"xi_rms[front] @ <segment name>"``).

    ``variables``: any of "external_resistance" (ohm, within ``resistance_range``; behind a
    bridge the wiring resistance, behind a converter the emulated resistance),
    "transmission_ratio" (rad/m of damper travel, within ``ratio_range``; default ball-screw
    leads of 10-40 mm: a finer lead with the least resistance would need dt < 1 ms; the stiffest
    corner of the box is checked against dt up front) and "battery_voltage" (V, within
    ``voltage_range``: the voltage of the battery behind each generator's diode bridge, which
    must be a ``dampers.BatteryBridge`` load; a battery at 0 V starts at the range's geometric
    mean) or "supercap_voltage" (V, within ``voltage_range``: the initial voltage of a
    ``dampers.SupercapBridge`` load, its operating point over the run); ``per_axle`` designs front and rear separately. ``seeds`` road seeds x
    ``duration`` s are shared by every evaluation; ``n_scan`` resistances are scanned first (at
    the car's own ratio and voltage). ``spec`` (a ``solve.RunSpec``) and/or its fields as
    keywords (dt, warmup, wk, cutoff, chunk, ...) set the simulator's run (``duration`` and
    ``dtype`` as given here).

    ``control_variate``: None / False (default) plain sample averages; True (``EquivalentLinear()``)
    or a strategy: every seed mean of the objective and the constraints is a control-variate
    estimate with the linear companion (the generators without inductance, torque constants
    scaled to c_eq from a pilot of the scan's best feasible point, so the companion follows the
    design variables as the car does) on the same seeds, its exact mean from the spectral engine
    inside the optimisation (differentiated with it), beta fitted once at the starting point; the
    optimum is reported with control-variate standard errors (RMS constraints as RMS over seeds
    and the axle's corners). Fewer seeds reach the same error bars (docs/control_variate.md). A
    bridge's companion is its resistive limit, which stores nothing: the battery's power gets no
    variance reduction (the constraints keep theirs).
    """
    speeds, gds, times, labels = _operating_points("optimise_ehsa", vehicle, speed, gd, route, seeds, seed)
    weights = times / times.sum()
    n_p = speeds.size
    check_choice("dtype", dtype, ("float32", "float64"))
    spec = run_spec(spec, duration=duration, dtype=dtype, **kw)
    check_plain_road("optimise_ehsa", spec)
    if isinstance(variables, str):
        variables = (variables,)
    if isinstance(awz_points, str):
        awz_points = (awz_points,)
    n_scan = check_int("n_scan", n_scan, lo=2, hi=MAX_SCAN_POINTS)
    max_steps = check_int("max_steps", max_steps, hi=MAX_ITERATIONS)
    check_range("rtol", rtol, 1e-15, 0.1)
    barrier = np.atleast_1d(np.asarray(check_positive("barrier", barrier), float)).ravel().tolist()
    if seed_count(seeds, seed) < 2:
        raise InputError(f"seeds must be a count >= 2 or a list of at least 2 integer ids >= 0; got {seeds!r}")
    if not 1 <= len(barrier) <= 100:
        raise InputError(f"barrier must be 1 to 100 positive weights; got {len(barrier)}")
    ranges = {"resistance_range": resistance_range, "ratio_range": ratio_range, "voltage_range": voltage_range}
    _check_ranges(ranges)
    check_design_vehicle(vehicle, variables)
    boxes = {"external_resistance": resistance_range, "transmission_ratio": ratio_range, "battery_voltage": voltage_range,
             "supercap_voltage": voltage_range}
    check_positive("awz_limit", awz_limit, "m/s^2")
    for p in awz_points:
        check_choice("awz_points", p, ("CoG", "front", "rear"))
    constraints = tuple(("awz_m_s2", p) for p in awz_points) + (("xi_rms", "front"), ("xi_rms", "rear"))
    check_positive("xi_rms_max", xi_rms_max)
    _check_box_dt(vehicle, variables, resistance_range, ratio_range, spec.dt, spec.wk)
    strategy = as_control_variate(control_variate)
    if strategy is not None and seed_count(seeds, seed) < 3:
        raise InputError(f"control_variate needs seeds >= 3 (a regression on the seeds); got {seeds!r}")
    design = _design_leaves(vehicle, variables, per_axle)
    vehicle = _positive_start(vehicle, design, boxes)

    # 1. resistance scan (the car's own ratio and voltage): the figure and a feasible start
    rs = np.geomspace(*resistance_range, n_scan)
    scan = _scan(vehicle, speeds, gds, weights, rs, seeds, seed, spec)
    limits = np.array([awz_limit] * len(awz_points) + [xi_rms_max] * 2)
    g = np.array([scan[f"{m}[{p}]"] for m, p in constraints]).T  # (n_scan, n_constraints)
    feasible = np.all(g < limits, axis=1)
    if not feasible.any():
        worst = constraints[int(np.argmax(np.min(g / limits, axis=0)))]
        raise InputError(f"no external resistance in {resistance_range} ohm meets the constraints "
                         f"(a_wz <= {awz_limit} m/s^2, xi_rms <= {xi_rms_max:.3g}); tightest: {worst[0]}[{worst[1]}]")
    i0 = int(np.argmax(np.where(feasible, scan["power_electrical_W"], -np.inf)))

    # 2. log-barrier BFGS on the sample-average problem, every seed in one compiled batch
    outs = (("power_electrical_W", "front"), ("power_electrical_W", "rear"),
            ("power_mean_W", "front"), ("power_mean_W", "rear")) + constraints
    box = _Box.of(vehicle, design, boxes)
    names, tie, offset, base, lo_d, hi_d = box.names, box.tie, box.offset, box.base, box.lo_d, box.hi_d
    start_d = np.array([math.log(rs[i0] / base[np.flatnonzero(tie[:, j])[0]]) if v == "external_resistance" else 0.0
                        for j, v in enumerate(box.variables)])
    start_d = np.clip(start_d, lo_d + 1e-3 * (hi_d - lo_d), hi_d - 1e-3 * (hi_d - lo_d))
    start = _start(vehicle, box, start_d, rs[i0], scan["power_electrical_W"][i0],
                   lambda car: _optimum_outputs(car, speeds, gds, weights, seed_ids(seeds, seed), spec, outs)[2](0, 1)[0])

    run = spec.replace(contact_loss=False, envelope=False)
    setup = set_up(vehicle, float(speeds.min()), float(gds.max()), seeds=seeds, seed=seed, spec=run,
                   n_sets=n_p * (1 if strategy is None else 2))
    ids, jdt = setup.ids, setup.jdt
    n = ids.size
    if strategy is not None:  # the companion's c_eq from a pilot at the point of the largest time share
        k = int(np.argmax(weights))
        companion_car, coefficients = _companion_design(strategy, vehicle, rs[i0], float(speeds[k]), float(gds[k]), ids,
                                                        run)
    sq = np.array([BY_NAME[m].kind == "rms" for m, _ in outs])
    with jax.enable_x64(dtype == "float64"):
        problem = setup.problem(vehicle, speeds, gds)
        tie_j, off_j, lo_j, hi_j, lim_j = (jnp.asarray(x, jdt) for x in (tie, offset, lo_d, hi_d, limits))
        weights_j, speeds_j, gds_j = (jnp.asarray(x, jdt) for x in (weights, speeds, gds))

        def to_d(w):
            return lo_j + (hi_j - lo_j) * jax.nn.sigmoid(w)

        def per_seed(w, problem, quadratic=False):  # (O, P, n), or (O, V, P, n) for V stacked vehicles
            return _design_outputs(problem, names, tie_j @ to_d(w) + off_j, outs, n_p, n, quadratic)

        def pair(w, both):  # the car's and its companion's per-seed outputs, one simulation of both
            yx = per_seed(w, both, True)
            return yx[:, 0], yx[:, 1]

        def exact(w, car):  # the linear companion's exact outputs (O, P) at design w (spectral engine)
            def one(u, g):
                return exact_at(car, u, g, names, jnp.exp(tie_j @ to_d(w) + off_j), outs, wk=run.wk,
                                cutoff=run.road_cutoff, dtype=jdt)

            return jax.vmap(one, out_axes=1)(speeds_j, gds_j)

        sq_j = jnp.asarray(sq)

        def means(w, data):
            if strategy is None:
                return jnp.mean(per_seed(w, data), axis=-1)
            both, companion, beta = data  # seed means of the control-variate estimates
            y, x = pair(w, both)
            mu = exact(w, companion)
            Y, X = (jnp.mean(jnp.where(sq_j[:, None, None], a * a, a), axis=-1) for a in (y, x))
            m = Y - beta * (X - jnp.where(sq_j[:, None], mu * mu, mu))
            return jnp.where(sq_j[:, None], jnp.sqrt(jnp.maximum(m, 0.0)), m)

        data = problem
        if strategy is not None:
            both = setup.problem((vehicle, companion_car), speeds, gds)  # 2 x P x n columns
            companion_j = jax.tree.map(lambda x: jnp.asarray(x, jdt), companion_car)
            w_start = jnp.asarray(np.log((start_d - lo_d) / (hi_d - start_d)), jdt)
            fit = eqx.filter_jit(lambda w, b, c: (*pair(w, b), exact(w, c)))
            y0, x0, mu0 = (np.asarray(v, float) for v in fit(w_start, both, companion_j))
            beta = np.stack([cv_values(outs, y0[:, i], x0[:, i], mu0[:, i], np.zeros(n, bool))["beta"]
                             for i in range(n_p)], axis=-1)
            data = (both, companion_j, jnp.asarray(np.nan_to_num(beta), jdt))

        def objective(w, args):
            problem, mu = args
            y = means(w, problem)  # (O, P)
            p_el = weights_j @ (2.0 * (y[0] + y[1]))  # two dampers per axle, time-weighted over the points
            slack = 1.0 - y[4:] / lim_j[:, None]
            return -jnp.log(p_el) - mu * jnp.sum(jnp.log(jnp.where(slack > 0, slack, jnp.nan)))

        solver = optx.BFGS(rtol=rtol, atol=rtol)

        @eqx.filter_jit
        def solve(w0, problem, mu):  # the solution and its seed-mean outputs, in one program
            sol = optx.minimise(objective, solver, w0, args=(problem, mu), max_steps=max_steps, throw=False)
            return sol.value, sol.stats["num_steps"], sol.result == optx.RESULTS.successful, means(sol.value, problem)

        w = jnp.asarray(np.log((start_d - lo_d) / (hi_d - start_d)), jdt)  # inverse sigmoid
        history = []
        compiled = solve.lower(w, data, jnp.asarray(barrier[0], jdt)).compile(compiler_options())
        for mu in barrier:
            w_new, steps, ok, y = compiled(w, data, jnp.asarray(mu, jdt))
            y = np.asarray(y)
            if np.all(np.isfinite(y)) and np.all(y[4:] < limits[:, None]):
                w = w_new
            history.append({"barrier": float(mu), "steps": int(steps), "converged": bool(ok),
                            "design": dict(zip(box.labels, box.variable_values(np.asarray(to_d(w))).tolist()))})
        d_opt = np.asarray(to_d(w))
    values = box.values(d_opt)
    optimum = {f"{lab}_{_UNIT[v]}": float(x) for lab, v, x in zip(box.labels, box.variables, box.variable_values(d_opt))}

    # 3. the optimum's metrics with standard errors (same seeds) and the scan at its ratio and voltage
    optimum_car = _with_values(vehicle, names, values)
    mu_y, se_y, total, cv_inputs = _optimum_outputs(optimum_car, speeds, gds, weights, ids, spec, outs,
                                                    companion_car if strategy is not None else None, names, values)
    if cv_inputs is not None:
        cv_inputs["coefficients_at_start"] = coefficients
    cons = {}
    for i, (m, p) in enumerate(constraints):
        for j in range(n_p):
            key = f"{m}[{p}]" if labels is None else f"{m}[{p}] @ {labels[j]}"
            cons[key] = {"value": float(mu_y[4 + i, j]), "sem": float(se_y[4 + i, j]), "limit": float(limits[i])}
    if set(variables) - {"external_resistance"}:  # the figure at the optimum's other variables
        scan = _scan(optimum_car, speeds, gds, weights, rs, seeds, seed, spec)
    point = (dict(speed_m_s=float(speeds[0]), gd_m3=float(gds[0]), iso_class=classify(float(gds[0]))) if route is None else
             dict(route={"name": route.name, "length_km": route.length / 1000.0, "duration_h": route.duration / 3600.0,
                         "segments": labels, "speed_m_s": speeds.tolist(), "gd_m3": gds.tolist(),
                         "time_share": weights.tolist()}))
    inputs = dict(**point, seeds=int(n), seed=int(seed),
                  duration_s=float(duration), variables=list(variables), per_axle=bool(per_axle),
                  resistance_range_ohm=list(resistance_range), ratio_range_rad_m=list(ratio_range),
                  voltage_range_V=list(voltage_range),
                  awz_limit_m_s2=float(awz_limit), awz_points=list(awz_points), xi_rms_max=float(xi_rms_max), dtype=dtype,
                  control_variate=cv_inputs)
    return DesignResult(
        optimum=optimum,
        power_electrical_W=_power(total(0, 1), route),
        power_mechanical_W=_power(total(2, 3), route),
        constraints=cons,
        feasible=bool(all(c["value"] <= c["limit"] for c in cons.values())),
        scan=scan,
        start=start,
        iterations=history,
        inputs=inputs,
    )


@dataclasses.dataclass
class EnergyGradient:
    """The generator dampers' electrical power and its gradient with respect to design
    variables, on common road seeds (``energy_gradient``).

    ``values`` {label: value} and ``units`` {label: unit} of the design variables at the car;
    ``power_W`` (mean, sem) of the total electrical power of all dampers (W; over a route
    time-weighted: the route's energy / driving time), ``gradient`` {label: (mean, sem)} its
    derivative d P / d x (W per unit of x), ``per_seed`` the seeds' values of both ({"power_W":
    (n,), label: (n,)}), ``duration_s`` the route's driving time (None at one point),
    ``inputs``."""

    values: dict
    units: dict
    power_W: tuple[float, float]
    gradient: dict
    per_seed: dict
    duration_s: float | None
    inputs: dict

    @property
    def energy_J(self) -> tuple[float, float]:
        """(mean, sem) of the electrical energy over the route, J."""
        return self._route(self.power_W)

    @property
    def energy_gradient(self) -> dict:
        """{label: (mean, sem)} of d E / d x over the route, J per unit of x."""
        return {k: self._route(v) for k, v in self.gradient.items()}

    def _route(self, pair):
        if self.duration_s is None:
            raise InputError("energy over a route: this gradient is at one operating point (give route=...)")
        return pair[0] * self.duration_s, pair[1] * self.duration_s


_UNIT_TEXT = {"ohm": "ohm", "rad_m": "rad/m", "V": "V"}


@eqx.filter_jit
def _power_and_gradient(problem, names, theta, weights, outs, n_points, n_seeds, corners):
    """Per-seed total electrical power (n,) (``weights`` @ the outputs summed over the corners)
    and its derivatives (names, n) w.r.t. per-column log-factors, one reverse pass (the columns
    are independent: column s's outputs depend on its own parameters only)."""

    def f(theta_cols):
        y = _design_outputs(problem, names, theta_cols, outs, n_points, n_seeds)  # (O, P, n)
        per_seed = weights @ jnp.tensordot(corners, y, axes=1)
        return jnp.sum(per_seed), per_seed

    cols = problem.keys.shape[-1]
    g, per_seed = jax.grad(f, has_aux=True)(jnp.broadcast_to(theta[:, None], (len(names), cols)))
    return per_seed, g.reshape(len(names), n_points, n_seeds).sum(axis=1)


def energy_gradient(
    vehicle: FullCar | QuarterCar,
    speed: float | None = None,
    gd: float | None = None,
    *,
    route: Route | None = None,
    variables: Sequence[str] = ("external_resistance",),
    per_axle: bool = False,
    seeds: int = 4,
    seed: int = 0,
    duration: float = 10.0,
    dtype: str = "float64",
    spec: RunSpec | None = None,
    **kw,
) -> EnergyGradient:
    """The electrical power of the generator dampers at ``speed`` (m/s) and ``gd`` (m^3), or its
    time-weighted mean over ``route`` (energy: ``.energy_J``), and its AD gradient with respect
    to the design ``variables`` of ``optimise_ehsa`` at the car's own values (W per ohm, per
    rad/m, per V; over a route ``.energy_gradient`` in J per unit), on ``seeds`` common road
    seeds x ``duration`` s: the design's objective function and its reverse-mode derivative
    through the simulator (contact loss and the tyre envelope off, as in the design), plain seed
    means with their standard errors (every segment on the same seeds).

    ``vehicle``: a full or quarter car with generator dampers (``per_axle``: front and rear
    separately); ``spec`` and/or its fields as keywords set the run.
    """
    speeds, gds, times, _ = _operating_points("energy_gradient", vehicle, speed, gd, route, seeds, seed)
    check_choice("dtype", dtype, ("float32", "float64"))
    if isinstance(variables, str):
        variables = (variables,)
    check_design_vehicle(vehicle, variables, quarter=True)
    run = run_spec(spec, duration=duration, dtype=dtype, **kw).replace(contact_loss=False, envelope=False)
    check_plain_road("energy_gradient", run)
    design = _design_leaves(vehicle, variables, per_axle)
    nominal = dict(zip(leaf_names(vehicle), jax.tree.leaves(vehicle)))
    for _, v, leaves in design:
        for leaf in leaves:
            if not float(nominal[leaf]) > 0:
                raise InputError(f"variables {v}: {leaf} must be > 0 (the gradient is taken in log units); "
                                 f"got {float(nominal[leaf]):g}")
    box = _Box.of(vehicle, design)
    quarter = isinstance(vehicle, QuarterCar)
    outs = (("power_electrical_W", "Q"),) if quarter else (("power_electrical_W", "front"), ("power_electrical_W", "rear"))
    corners = np.array([1.0] if quarter else [2.0, 2.0])
    setup = set_up(vehicle, float(speeds.min()), float(gds.max()), seeds=seeds, seed=seed, spec=run, n_sets=speeds.size,
                   entry="energy_gradient")
    n = setup.ids.size
    with jax.enable_x64(dtype == "float64"):
        problem = setup.problem(vehicle, speeds, gds)
        jdt = setup.jdt
        per_seed, dtheta = _power_and_gradient(problem, box.names, jnp.asarray(box.offset, jdt),
                                               jnp.asarray(times / times.sum(), jdt), outs, speeds.size, n,
                                               jnp.asarray(corners, jdt))
    per_seed, dtheta = np.asarray(per_seed, float), np.asarray(dtheta, float)
    failed = ~np.isfinite(per_seed) | ~np.all(np.isfinite(dtheta), axis=0)
    if int((~failed).sum()) < 2:
        raise InputError(f"too few seeds left to estimate the gradient ({int((~failed).sum())} of {n} did not fail)")
    x = box.variable_values(np.zeros(len(box.labels)))
    d_per_seed = (box.tie.T @ dtheta) / x[:, None]  # d P / d ln x -> d P / d x, per seed
    power = tuple(float(v) for v in mean_sem(per_seed, failed))
    grads = {lab: tuple(float(v) for v in mean_sem(row, failed)) for lab, row in zip(box.labels, d_per_seed)}
    return EnergyGradient(
        values=dict(zip(box.labels, x.tolist())),
        units={lab: _UNIT_TEXT[_UNIT[v]] for lab, v in zip(box.labels, box.variables)},
        power_W=power, gradient=grads,
        per_seed={"power_W": per_seed, **dict(zip(box.labels, d_per_seed))},
        duration_s=None if route is None else float(times.sum()),
        inputs=dict(seeds=int(n), seeds_used=int((~failed).sum()), seed=int(seed), duration_s=float(run.duration),
                    dtype=dtype, variables=list(variables), per_axle=bool(per_axle),
                    route=None if route is None else route.name, speed_m_s=speeds.tolist(), gd_m3=gds.tolist()))
