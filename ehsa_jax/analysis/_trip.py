"""Energy over a trip (issue 18): a route of stationary segments, each simulated with error bars,
summed to the energy the dampers deliver, net of the harvester's added mass.

Per segment i (length L_i, speed u_i, roughness Gd_i, driving time t_i = L_i / u_i), the seed
means of the four dampers' total electrical power P_el and mechanical power P_mech (W) are
estimated on common road seeds, by default with the control variate (the exact linear car as
companion, ``docs/control_variate.md``; a linear car: exact). The segment's energy is t_i P_i,
the trip's E = sum_i t_i P_i. With the control variate each segment's estimate is the mean of
its per-seed adjusted values y~_s = y_s - beta_i (x_s - mu_i) (beta_i fitted per segment), so
the trip's total is exactly the sum of its segments (each run alone gives the same numbers),
and its standard error is that of the per-seed totals sum_i t_i y~_{i,s} (the segments share
seeds, so their errors are correlated; the per-seed totals carry that), times
sqrt((n - 1) / (n - 2)) for the fitted betas.

**The harvester's mass** (``AddedMass``: kg per corner, on the body and on the wheel) is added
to the car for the simulation (the body's as point masses at the corners, for its pitch and
roll inertia; the CoG is not moved). Its cost over the route is the rolling resistance of the
extra weight, C_rr g m_added L (J), subtracted from the harvested energy for the **net
balance**; the change of the ride metrics the extra mass causes (a_wz at the CoG, RMS xi per
axle) is simulated too, as the difference to the car without it on the same seeds.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._constants import GRAVITY
from .._control_variate import AbstractControlVariate, as_control_variate
from .._simulate import simulate
from .._stats import mean_sem
from .._validate import InputError, check_range
from ..road import Route, classify
from ..solve import RunSpec
from ..vehicle import FullCar, QuarterCar, check_vehicle
from ._cv_gradients import adjusted_values
from ._problem import analysis_spec

ROLLING_RESISTANCE = 0.005
"""Default rolling-resistance coefficient C_rr (-): a low-rolling-resistance solar-car tyre
(an assumption; passenger-car tyres are about 0.008-0.012)."""


@dataclasses.dataclass(frozen=True)
class AddedMass:
    """The harvester's mass added at each corner, kg: ``sprung`` (carried by the body) and
    ``unsprung`` (moving with the wheel)."""

    sprung: float = 0.0
    unsprung: float = 0.0

    def __post_init__(self):
        for name in ("sprung", "unsprung"):
            check_range(f"added_mass.{name}", getattr(self, name), 0.0, 1000.0, "kg")

    @property
    def total(self) -> float:
        """Per corner, kg."""
        return float(self.sprung) + float(self.unsprung)


def with_mass(vehicle, added: AddedMass):
    """``vehicle`` with ``added`` at each corner (body: point masses at the corners about the
    CoG, which is not moved)."""
    ms, mu = float(added.sprung), float(added.unsprung)
    if isinstance(vehicle, QuarterCar):
        return dataclasses.replace(vehicle, sprung_mass=vehicle.sprung_mass + ms, unsprung_mass=vehicle.unsprung_mass + mu)
    lf, lr, ll, lrt = vehicle.l_front, vehicle.l_rear, vehicle.l_left, vehicle.l_right
    return dataclasses.replace(
        vehicle, body_mass=vehicle.body_mass + 4 * ms,
        pitch_inertia=vehicle.pitch_inertia + 2 * ms * (lf**2 + lr**2),
        roll_inertia=vehicle.roll_inertia + 2 * ms * (ll**2 + lrt**2),
        unsprung_mass_front=vehicle.unsprung_mass_front + mu, unsprung_mass_rear=vehicle.unsprung_mass_rear + mu)


@dataclasses.dataclass
class TripResult:
    """A route's energy: ``segments`` (one dict per segment: inputs, mean power and energy with
    their sems, ride metrics and their change with the added mass), totals in J with standard
    errors (``harvested``: electrical, into the generators' loads; ``mechanical``: dissipated in
    the dampers, the harvestable bound; ``mass_cost``: rolling resistance of the added mass;
    ``net`` = harvested - mass_cost), and the ``inputs``."""

    route: Route
    segments: list[dict]
    harvested: tuple[float, float]
    mechanical: tuple[float, float]
    mass_cost: float
    net: tuple[float, float]
    inputs: dict

    @property
    def harvested_wh(self) -> tuple[float, float]:
        return self.harvested[0] / 3600.0, self.harvested[1] / 3600.0

    @property
    def net_wh(self) -> tuple[float, float]:
        return self.net[0] / 3600.0, self.net[1] / 3600.0

    def to_json(self) -> dict:
        wh = lambda e: {"mean_Wh": e[0] / 3600.0, "sem_Wh": e[1] / 3600.0}  # noqa: E731
        km = self.route.length / 1000.0
        return {"route": {"name": self.route.name, "note": self.route.note, "length_km": km,
                          "duration_h": self.route.duration / 3600.0},
                "harvested": dict(wh(self.harvested), Wh_per_km=self.harvested[0] / 3600.0 / km),
                "mechanical": dict(wh(self.mechanical), Wh_per_km=self.mechanical[0] / 3600.0 / km),
                "mass_cost_Wh": self.mass_cost / 3600.0, "net": wh(self.net),
                "segments": self.segments, "inputs": self.inputs}

    def table(self) -> str:
        """One line per segment and the totals (Wh, Wh/km, W, ride metrics)."""
        head = (f"{'segment':<34} {'km':>6} {'km/h':>5} {'Gd 1e-6':>8} {'cls':>3} {'P_el W':>14} {'E_el Wh':>16} "
                f"{'Wh/km':>6} {'P_mech W':>14} {'awz CoG':>8} {'d awz':>7}")
        lines = [head]
        for s in self.segments:
            lines.append(f"{s['name'][:34]:<34} {s['length_km']:>6.0f} {s['speed_kmh']:>5.0f} {s['gd_m3'] * 1e6:>8.3g} "
                         f"{s['iso_class']:>3} {_pm(s['power_electrical_W'], s['power_electrical_sem_W']):>14} "
                         f"{_pm(s['energy_electrical_Wh'], s['energy_electrical_sem_Wh']):>16} {s['Wh_per_km']:>6.3f} "
                         f"{_pm(s['power_mechanical_W'], s['power_mechanical_sem_W']):>14} {s['awz_m_s2']:>8.3f} "
                         f"{s['awz_change_m_s2']:>+7.3f}")
        h, m, n = self.harvested_wh, self.mechanical[0] / 3600.0, self.net_wh
        km = self.route.length / 1000.0
        lines += ["", f"route {self.route.name}: {km:.0f} km, {self.route.duration / 3600.0:.1f} h driving",
                  f"harvested (electrical, 4 dampers) {_pm(*h)} Wh = {h[0] / km:.4g} Wh/km; dissipated in the dampers "
                  f"(mechanical) {m:.4g} Wh",
                  f"rolling resistance of the added mass ({4 * self.inputs['added_mass_kg_per_corner']:.3g} kg, C_rr "
                  f"{self.inputs['rolling_resistance']:g}) {self.mass_cost / 3600.0:.4g} Wh",
                  f"net {_pm(*n)} Wh"]
        return "\n".join(lines)


def _pm(m, s) -> str:
    from .._format import format_pm

    return format_pm(m, s)


def trip(
    vehicle: FullCar | QuarterCar,
    route: Route,
    *,
    seeds: int = 16,
    seed: int = 0,
    duration: float | None = None,
    control_variate: bool | AbstractControlVariate | None = True,
    added_mass: AddedMass | None = None,
    rolling_resistance: float = ROLLING_RESISTANCE,
    spec: RunSpec | None = None,
    **kw,
) -> TripResult:
    """The energy the dampers deliver over ``route`` (a ``road.Route``), net of the harvester's
    mass (see the module docstring).

    ``vehicle`` is the car without the harvester's extra mass; ``added_mass`` (``AddedMass``,
    kg per corner; default none) is added for the simulation; ``rolling_resistance`` C_rr (-);
    ``seeds`` common road seeds of ``duration`` s (default 20 s) per segment, every segment in
    one batched call; ``control_variate``: True (default: the exact linear car as companion),
    False / None (plain Monte Carlo) or a strategy; ``spec`` and/or its fields as keywords.
    """
    if not isinstance(route, Route):
        raise InputError(f"route must be a road.Route (road.read_route reads a file); got {type(route).__name__}")
    check_vehicle(vehicle)
    check_range("rolling_resistance", rolling_resistance, 0.0, 0.1)
    added = AddedMass() if added_mass is None else added_mass
    if not isinstance(added, AddedMass):
        raise InputError(f"added_mass must be an AddedMass(sprung, unsprung) in kg per corner; got {added_mass!r}")
    run = analysis_spec(spec, duration, 20.0, **kw)
    strategy = as_control_variate(control_variate)
    if strategy is not None and (isinstance(seeds, int) and seeds < 3):
        raise InputError(f"control_variate needs seeds >= 3 (a regression on the seeds); got {seeds!r}")
    segs = route.segments
    p = len(segs)
    u, g = np.array([s.speed for s in segs]), np.array([s.gd for s in segs])
    car = with_mass(vehicle, added)
    heavier = added.total > 0
    cars = [car] * p + ([vehicle] * p if heavier else [])
    uu, gg = (np.concatenate([u, u]), np.concatenate([g, g])) if heavier else (u, g)
    res = simulate(cars, uu, gg, seeds=seeds, seed=seed, spec=run, control_variate=False if strategy is None else strategy)
    cv = res.control_variate
    ok = ~np.any(np.asarray(res.failed, bool), axis=0)
    if cv is not None and cv.companion_metrics is not None:
        ok &= np.all(np.isfinite(cv.companion_metrics["power_mean_W"]), axis=(0, 2))
    n = int(ok.sum())
    if n < (3 if strategy is not None else 2):
        raise InputError(f"too few seeds left to estimate the trip ({n} of {ok.size} did not fail)")
    t = np.array([s.duration for s in segs])
    totals = {}
    rows = []
    per_seed = {"power_electrical_W": np.zeros(ok.size), "power_mean_W": np.zeros(ok.size)}
    for i, s in enumerate(segs):
        row = {"name": s.name, "length_km": s.length / 1000.0, "speed_kmh": s.speed * 3.6, "gd_m3": s.gd,
               "iso_class": classify(s.gd), "duration_h": s.duration / 3600.0}
        for name, label in (("power_electrical_W", "electrical"), ("power_mean_W", "mechanical")):
            y = np.sum(res.metrics[name][i], axis=-1)
            if cv is not None and cv.companion_metrics is None:  # a linear car: exact
                mean = float(np.sum(cv.exact[name][i]))
                adj, sem = np.full_like(y, mean), 0.0
            else:
                x = None if cv is None else np.sum(cv.companion_metrics[name][i], axis=-1)
                adj, mean, sem = adjusted_values(y, x, None if cv is None else float(np.sum(cv.exact[name][i])), ok)
            per_seed[name] = per_seed[name] + t[i] * np.where(ok, adj, 0.0)
            row[f"power_{label}_W"], row[f"power_{label}_sem_W"] = mean, sem
            row[f"energy_{label}_Wh"], row[f"energy_{label}_sem_Wh"] = mean * t[i] / 3600.0, sem * t[i] / 3600.0
        row["Wh_per_km"] = row["energy_electrical_Wh"] / row["length_km"]
        awz = np.asarray(res.metrics["awz_m_s2"][i])[:, 0]
        row["awz_m_s2"], row["awz_sem_m_s2"] = mean_sem(awz, ~ok)
        xi = np.asarray(res.metrics["xi_rms"][i])
        axles = {"front": [0, 1], "rear": [2, 3]} if xi.shape[-1] == 4 else {"Q": [0]}
        for axle, c in axles.items():
            row[f"xi_rms_{axle}"], row[f"xi_rms_{axle}_sem"] = mean_sem(xi[:, c].mean(-1), ~ok)
        if heavier:  # the change the added mass makes, on the same seeds
            base_awz = np.asarray(res.metrics["awz_m_s2"][p + i])[:, 0]
            row["awz_change_m_s2"], row["awz_change_sem_m_s2"] = mean_sem(awz - base_awz, ~ok)
            base_xi = np.asarray(res.metrics["xi_rms"][p + i])
            for axle, c in axles.items():
                row[f"xi_rms_{axle}_change"], row[f"xi_rms_{axle}_change_sem"] = mean_sem(
                    xi[:, c].mean(-1) - base_xi[:, c].mean(-1), ~ok)
        else:
            row["awz_change_m_s2"] = row["awz_change_sem_m_s2"] = 0.0
        row["mass_cost_Wh"] = rolling_resistance * GRAVITY * 4 * added.total * s.length / 3600.0
        rows.append(row)
    fit = math.sqrt((n - 1) / (n - 2)) if cv is not None and cv.companion_metrics is not None else 1.0
    for name in per_seed:
        m, s_ = mean_sem(per_seed[name], ~ok)
        totals[name] = (float(m), float(s_) * fit)
    linear = cv is not None and cv.companion_metrics is None
    if linear:
        totals = {k: (v[0], 0.0) for k, v in totals.items()}
    mass_cost = rolling_resistance * GRAVITY * 4 * added.total * route.length
    harvested = totals["power_electrical_W"]
    inputs = dict(seeds=int(ok.size), seeds_used=n, seed=int(seed), duration_s=run.duration, dtype=run.dtype,
                  model="full" if isinstance(vehicle, FullCar) else "quarter",
                  added_mass_kg_per_corner=added.total, added_sprung_kg=float(added.sprung),
                  added_unsprung_kg=float(added.unsprung), rolling_resistance=float(rolling_resistance),
                  estimator=("exact (linear car)" if linear else "control variate" if cv is not None else "plain"))
    return TripResult(route=route, segments=rows, harvested=harvested, mechanical=totals["power_mean_W"],
                      mass_cost=float(mass_cost), net=(harvested[0] - mass_cost, harvested[1]), inputs=inputs)
