"""Roughness sweeps (the report's Figs. 20-22): every (speed, roughness) of a grid over the
same road seeds, chunked and resumable like the cut-off study; mean power per front and rear
damper (FL/FR averaged = front, RL/RR = rear) with standard errors, break probability and
margins. SI units (speeds m/s, roughness Gd(n0) m^3, power W).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .._io import json_safe
from .._stats import mean_sem, wilson_interval
from .._validate import InputError, check_int, check_positive
from ..road import N0, classify
from ..solve import RunSpec, run_spec
from ..vehicle import check_vehicle
from ._margin import MARGIN_TERMS, axle_means, margins
from .._limits import seed_count
from ._scheduler import check_process, n_devices, seed_ids, simulate_columns, study_speeds
from ._store import merge_chunks, resume, run_args, vehicle_signature


def sweep_study(
    vehicle,
    speeds,
    gds,
    *,
    seeds: int = 64,
    seed: int = 0,
    chunk_seeds: int = 32,
    out=None,
    label: str | None = None,
    progress: bool = True,
    process_index: int = 0,
    process_count: int = 1,
    spec: RunSpec | None = None,
    control_variate=None,
    **run_keywords,
) -> "SweepResult":
    """Simulate every (speed, roughness) of a grid over the same road seeds.

    ``speeds`` (m/s) and ``gds`` (m^3) are lists; the other arguments as ``cutoff_study``
    (``spec`` or its fields as keywords: ``duration=``, ``dt=``, ...).
    Each chunk (``chunk_seeds`` seeds for the whole grid) is one ``simulate`` call with
    P = len(speeds) * len(gds) parameter sets; finished chunks are written to ``out`` and a
    re-run resumes.

    ``control_variate`` (None / False: off; True: ``EquivalentLinear()``; or a strategy, e.g.
    ``FixedLinear(4550, 6960)``): one linear companion for the whole grid (c_eq from a pilot at
    the middle speed and roughness, on the last seed ids) runs on every column's seeds, and
    the mean power per damper (``axle_stats``, ``rows``, the figures) is its control-variate
    estimate against the companion's exact power at each grid point; the plain estimate stays
    in ``rows`` (``*_plain_*``). A linear car is its own companion (exact, sem 0).
    """
    check_vehicle(vehicle)
    spec = run_spec(spec, **run_keywords)
    speeds = study_speeds(speeds)
    gds = np.atleast_1d(np.asarray(check_positive("gd", gds, "m^3"), dtype=float))
    if gds.ndim != 1 or len(set(gds.tolist())) != gds.size:
        raise InputError(f"roughness values must be a list of distinct values (m^3); got {gds.tolist()}")
    seed_count(seeds, seed)  # bounded before the ids are allocated
    ids = seed_ids(seeds, seed)
    chunk_seeds = check_int("chunk_seeds", chunk_seeds)
    process_index, process_count = check_process(process_index, process_count)
    comp, coefficients, exact = _companion(vehicle, speeds, gds, ids, spec, control_variate)
    args = dict(kind="sweep", vehicle=vehicle_signature(vehicle), speeds_m_s=speeds, gd_m3=gds,
                n_seeds=len(ids), seed=int(ids[0]), chunk_seeds=chunk_seeds, **run_args(spec))
    if exact is not None:
        args["control_variate"] = dict(coefficients=coefficients)
    cv = exact is not None
    n_corners = 4 if type(vehicle).__name__ == "FullCar" else 1
    plan, folder, done, mine, bar = resume(
        out, args, label, ids, chunk_seeds, process_index, process_count, "sweep", progress,
        template=lambda n: _chunk_template(speeds.size, gds.size, n, n_corners, cv),
        finite=CHUNK_FINITE + (("companion_power_mean",) if cv else ()))
    S, G = np.meshgrid(speeds, gds, indexing="ij")
    shape = S.shape
    t0 = time.perf_counter()
    try:
        for c, a, b in mine:
            chunk_ids = ids[a:b]
            n = b - a
            sp = np.repeat(S.ravel(), n)
            gg = np.repeat(G.ravel(), n)
            ss = np.tile(chunk_ids, S.size)
            metrics, violation, failed = simulate_columns(vehicle, sp, gg, ss, spec, 1, speed_min=float(np.min(speeds)))
            terms = margins(metrics, vehicle, spec.awz_limit)
            rs = lambda x: x.reshape(shape + (n,) + x.shape[1:])  # noqa: E731
            data = dict(
                seeds=chunk_ids,
                power_mean=rs(metrics["power_mean_W"]), power_rms=rs(metrics["power_rms_W"]),
                xi_max=rs(np.max(metrics["xi_max"], axis=-1)), awz=rs(metrics["awz_m_s2"][:, 0]),
                terms=rs(terms), violation=rs(np.where(failed, "failed", violation).astype("<U8")), failed=rs(failed),
            )
            if cv:  # the companion on the same columns (a linear car: itself)
                xm, xfailed = (metrics, failed) if comp is None else simulate_columns(
                    comp, sp, gg, ss, spec, 1, speed_min=float(np.min(speeds)))[::2]
                data["companion_power_mean"] = rs(np.where(np.asarray(xfailed)[:, None], 0.0, xm["power_mean_W"]))
                data["failed"] = data["failed"] | rs(np.asarray(xfailed))
            if folder is not None:
                folder.save(c, data)
            done[c] = data
            bar.update(1)
    finally:
        bar.close()
    res = SweepResult.from_chunks(dict(args, label=label), plan, done, speeds, gds, n_corners,
                                  run=dict(wall_s=time.perf_counter() - t0, chunks_computed=len(mine),
                                           devices=n_devices(), process_index=process_index,
                                           process_count=process_count))
    return res if exact is None else dataclasses.replace(res, companion_exact_power=exact)


def _companion(vehicle, speeds, gds, ids, spec, control_variate):
    """(companion car to simulate or None, its coefficients, its exact mean power per grid point
    and corner (n_speeds, n_gd, corners)), or (None, None, None) without a control variate."""
    from .._control_variate import as_control_variate, check_companion_possible, companion, exact_metrics
    from .._control_variate import has_linear_dampers, is_linear_car, pilot_ids
    from .._simulate import simulate

    strategy = as_control_variate(control_variate)
    if strategy is None:
        return None, None, None
    check_companion_possible(vehicle)
    if is_linear_car(vehicle):
        comp, coefficients, exact_car = None, None, vehicle
    else:
        u0, g0 = float(speeds[speeds.size // 2]), float(gds[gds.size // 2])
        coefficients = {} if has_linear_dampers(vehicle) else strategy.coefficients(
            vehicle, lambda k: simulate(vehicle, u0, g0, seeds=pilot_ids(ids, k), spec=spec,
                                        control_variate=False))
        comp, exact_car = companion(vehicle, coefficients)
    S, G = np.meshgrid(speeds, gds, indexing="ij")  # every grid point in one vectorised call
    exact = exact_metrics(exact_car, S.ravel(), G.ravel(), spec)["power_mean_W"].reshape(S.shape + (-1,))
    return comp, coefficients, exact


def _chunk_template(n_speeds, n_gd, n, n_corners, cv: bool = False) -> dict:
    """The arrays of a sweep chunk of n seeds (NaN, "missing"), (n_speeds, n_gd, n[, ...])."""
    shp = (n_speeds, n_gd, n)
    out = dict(
        seeds=np.zeros(n, np.int64),
        power_mean=np.full(shp + (n_corners,), np.nan), power_rms=np.full(shp + (n_corners,), np.nan),
        xi_max=np.full(shp, np.nan), awz=np.full(shp, np.nan), terms=np.full(shp + (len(MARGIN_TERMS),), np.nan),
        violation=np.full(shp, "missing", dtype="<U8"), failed=np.zeros(shp, bool),
    )
    if cv:
        out["companion_power_mean"] = np.full(shp + (n_corners,), np.nan)
    return out


CHUNK_FINITE = ("seeds", "power_mean", "power_rms", "xi_max", "awz", "terms")
"""Arrays of a sweep chunk file that must be finite where the run did not fail."""


@dataclasses.dataclass(eq=False)
class SweepResult:
    """Per-seed metrics of a ``sweep_study``: arrays (n_speeds, n_gd, n_seeds[, ...]).

    ``power_mean``/``power_rms`` per corner (W), ``xi_max`` (max over corners), ``awz`` (CoG,
    m/s^2), ``terms`` (the margin terms, ``MARGIN_TERMS``), ``violation`` (simulate's first
    constraint broken; "failed", or "missing" for chunks not finished), ``failed``.
    ``data``: these arrays by name.
    """

    args: dict
    speeds_m_s: np.ndarray
    gd_m3: np.ndarray
    seeds: np.ndarray
    missing_chunks: list
    run: dict
    power_mean: np.ndarray
    power_rms: np.ndarray
    xi_max: np.ndarray
    awz: np.ndarray
    terms: np.ndarray
    violation: np.ndarray
    failed: np.ndarray
    companion_power_mean: np.ndarray | None = None
    """With ``control_variate``: the companion's per-seed mean power per corner (W)."""
    companion_exact_power: np.ndarray | None = None
    """With ``control_variate``: the companion's exact mean power (n_speeds, n_gd, corners), W."""

    @classmethod
    def from_chunks(cls, args, plan, done, speeds, gds, n_corners, run) -> "SweepResult":
        """The result of the finished chunks ``done`` ({chunk: arrays}) of ``plan``."""
        n = plan[-1][2]
        data = _chunk_template(speeds.size, gds.size, n, n_corners, "control_variate" in args)
        data["seeds"] = np.arange(args["seed"], args["seed"] + n)
        missing = merge_chunks(plan, done, data, seed_axis=2)
        return cls(args=args, speeds_m_s=speeds, gd_m3=gds, missing_chunks=missing, run=run, **data)

    @property
    def data(self) -> dict:
        """The per-run arrays (n_speeds, n_gd, n_seeds[, ...]) by name."""
        return {k: getattr(self, k) for k in ("power_mean", "power_rms", "xi_max", "awz", "terms", "violation", "failed")}

    @property
    def complete(self) -> bool:
        """True when every chunk of seeds is finished (``missing_chunks`` is empty)."""
        return not self.missing_chunks

    @property
    def ok(self) -> np.ndarray:
        """Runs that were simulated and stayed finite, (n_speeds, n_gd, n_seeds)."""
        return (self.violation != "missing") & ~self.failed

    @property
    def margin(self) -> np.ndarray:
        """The margin m (dimensionless, broken iff >= 1) per run, (n_speeds, n_gd, n_seeds)."""
        return np.max(self.terms, axis=-1)

    def power_axles(self, rms: bool = False):
        """(front, rear) power per damper, per seed (n_speeds, n_gd, n_seeds), W."""
        return axle_means(self.power_rms if rms else self.power_mean)

    def break_probability(self, z: float = 1.96):
        """P(m >= 1) at each grid point: (p, lo, hi, n), shapes (n_speeds, n_gd)."""
        ok = self.ok
        k = np.sum((self.margin >= 1.0) & ok, axis=-1)
        n = np.sum(ok, axis=-1)
        lo, hi = wilson_interval(k, n, z)
        with np.errstate(invalid="ignore"):
            return k / n, lo, hi, n

    def axle_stats(self, rms: bool = False, plain: bool = False):
        """Mean and standard error over seeds of the front and rear damper power, (n_speeds, n_gd)
        each (W): the control-variate estimate of the mean power with ``control_variate`` (unless
        ``plain``), else plain Monte Carlo."""
        if rms or plain or self.companion_exact_power is None:
            return [mean_sem(x, failed=~self.ok) for x in self.power_axles(rms)]
        from .._control_variate import cv_host

        ys = self.power_axles()
        xs = axle_means(self.companion_power_mean)
        mus = axle_means(self.companion_exact_power[..., None, :])
        return [(e["mean"], e["sem"]) for e in (cv_host(y, x, mu[..., 0], self.ok) for y, x, mu in zip(ys, xs, mus))]

    def speed_fits(self):
        """Least-squares P = k u through the origin of the mean power per damper against speed,
        per roughness: {"front"|"rear": (k (n_gd,), R^2 (n_gd,))}; NaN with fewer than 2 speeds."""
        u = self.speeds_m_s
        res = {}
        for name, (mu, _) in zip(("front", "rear"), self.axle_stats()):
            k = np.full(self.gd_m3.size, np.nan)
            r2 = np.full(self.gd_m3.size, np.nan)
            if u.size >= 2:
                for j in range(self.gd_m3.size):
                    y = mu[:, j]
                    k[j] = float(np.sum(u * y) / np.sum(u * u))
                    ss = np.sum((y - np.mean(y)) ** 2)
                    r2[j] = float(1 - np.sum((y - k[j] * u) ** 2) / ss) if ss > 0 else math.nan
            res[name] = (k, r2)
        return res

    def rows(self) -> list[dict]:
        """One row per (speed, gd): power per damper (mean, sem; the control-variate estimate
        with ``control_variate``, beside the plain one), RMS power, P(broken), margins."""
        (pf, pf_se), (pr, pr_se) = self.axle_stats()
        (ppf, ppf_se), (ppr, ppr_se) = self.axle_stats(plain=True)
        cv = self.companion_exact_power is not None
        (qf, qf_se), (qr, qr_se) = self.axle_stats(rms=True)
        p, lo, hi, n = self.break_probability()
        ok = self.ok
        m = np.where(ok, self.margin, np.nan)
        rows = []
        for i, u in enumerate(self.speeds_m_s):
            for j, g in enumerate(self.gd_m3):
                with np.errstate(invalid="ignore"):
                    mm = float(np.nanmean(m[i, j])) if np.any(ok[i, j]) else math.nan
                rows.append(dict(
                    speed_kmh=float(u * 3.6), gd_m3=float(g), iso_class=classify(g), n_seeds=int(n[i, j]),
                    power_front_W=float(pf[i, j]), power_front_sem_W=float(pf_se[i, j]),
                    power_rear_W=float(pr[i, j]), power_rear_sem_W=float(pr_se[i, j]),
                    power_rms_front_W=float(qf[i, j]), power_rms_front_sem_W=float(qf_se[i, j]),
                    power_rms_rear_W=float(qr[i, j]), power_rms_rear_sem_W=float(qr_se[i, j]),
                    p_broken=float(p[i, j]), p_broken_lo=float(lo[i, j]), p_broken_hi=float(hi[i, j]),
                    margin_mean=mm,
                    **({} if not cv else dict(
                        power_estimate="control variate",
                        power_front_plain_W=float(ppf[i, j]), power_front_plain_sem_W=float(ppf_se[i, j]),
                        power_rear_plain_W=float(ppr[i, j]), power_rear_plain_sem_W=float(ppr_se[i, j]))),
                ))
        return rows

    def to_json(self) -> dict:
        """The ``sweep.json`` document: arguments, ``rows()`` and the speed fits (SI units,
        named in the keys; k in W/(m/s))."""
        fits = self.speed_fits()
        return json_safe(dict(
            study="sweep", args=self.args, complete=self.complete, missing_chunks=self.missing_chunks, run=self.run,
            grid=self.rows(),
            speed_fit={ax: [dict(gd_m3=float(g), k_W_per_m_s=float(k[j]), r2=float(r2[j])) for j, g in enumerate(self.gd_m3)]
                       for ax, (k, r2) in fits.items()},
        ))


def quarter_car_power(speed, gd, tyre_rate):
    """The quarter-car law pi^2 n0^2 Gd u k_t (W), for reference lines: ``speed`` u in m/s,
    ``gd`` Gd(n0) in m^3, ``tyre_rate`` k_t in N/m."""
    return math.pi**2 * N0**2 * np.asarray(gd) * np.asarray(speed) * np.asarray(tyre_rate)

