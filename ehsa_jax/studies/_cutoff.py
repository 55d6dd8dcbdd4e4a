"""The cut-off roughness study of the report's section 7.1 (Table 10), by Monte Carlo, and the
probability that a constraint breaks.

**Cut-off search** (``cutoff_study``). For each speed u and road seed k, the largest roughness
Gd(n0) at which no constraint is broken during the run, with the vehicle's dampers. The margin
of one run (``margins``) is

    m(Gd) = max( max_corner xi_max,  a_wz(CoG) / awz_limit,
                 max_corner stroke_max / compression limit,  max_corner -stroke_min / extension limit )

and a constraint is broken iff m >= 1 (xi >= 1 is wheel lift-off; these are the checks of
``simulate``). For a linear vehicle every response scales with the road amplitude, so
m = m(Gd0) sqrt(Gd / Gd0) exactly; with the table dampers log m is close to linear in log Gd
with a slope near 0.5. The search is a safeguarded secant/Newton iteration on
y = log m against x = log Gd, per (speed, seed) column:

* first point Gd0 (``gd_start``; default ``START_GD_M3 * START_SPEED_M_S / u``: the xi
  cut-off of a car scales roughly like 1/u, since the tyre deflection variance goes as Gd u);
  with ``calibrate=True`` (default) the chunks after the first start instead from the first
  chunk's median cut-off at that speed, with its median slope of log m at the cut-off
  (about 3.05 instead of 3.8 simulations per seed and speed for the table dampers);
* Newton step with slope 0.5 (or the calibrated one) from one point; afterwards the slope of
  the two points nearest to m = 1 (clipped to [0.05, 5]), from the point nearest to m = 1;
  steps of at most 32x;
* a bracket lo < root <= hi (m(lo) < 1 <= m(hi)) is kept; a prediction outside it, or a
  bracket that did not halve in two evaluations, falls back to bisection (in log Gd);
* closing: when the predicted root is within 0.9 log(1 + tol) of a bracket end, the next point
  is placed 0.9 log(1 + tol) from that end, and a bracket narrower than 2 log(1 + tol) is
  bisected, so that a good prediction closes the bracket in one more evaluation;
* converged when hi / lo <= 1 + tol. The reported cut-off ``gd_cutoff`` is ``lo``: a roughness
  that was simulated and broke nothing, while lo (1 + tol) >= hi broke a constraint.
  ``gd_root`` is the log-log interpolation of m = 1 between lo and hi (for a linear vehicle:
  Gd0 / m(Gd0)^2 exactly, found in 3 simulations).

All active columns of all speeds and seeds are simulated in ONE ``simulate`` call per
iteration (P parameter sets, one seed row each), padded to whole batches so that nothing
recompiles; columns of the next chunks join the call as others converge, so the calls stay
full. The next point of a column depends on that column's own history (and the calibration,
a function of chunk 0) only, and a column's numbers do not depend on the other columns of its
batch (whole lanes, ``solve.LANES``; the road window sized by the study's lowest speed), so
every seed's result is the same, bit for bit, whatever the batch size, the workers, the number
of devices, the order the columns run in, or an interruption and resume. If m were
not monotone in Gd, the bracket keeps the smallest broken Gd and the largest safe Gd below it
(counted in ``non_monotone``).

**Chunks and resume.** Seeds are processed in chunks (``chunk_seeds`` seeds for all speeds);
each finished chunk is written atomically to ``out/chunks/``, with the study arguments in
``out/study.json`` (see ``_store``). A re-run with the same arguments skips the finished
chunks; different arguments in the folder, or a chunk file that is not this chunk's, raise
``StudyError`` (nothing is ever mixed). A progress bar (tqdm, stderr) shows chunks done and
the ETA. ``process_index``/``process_count`` let several processes (hosts) share one study: each
runs the chunks c with c % count == index (see docs/scale_out.md).

**Probability view.** With m monotone in Gd (checked in the tests) a seed is broken at Gd
iff Gd >= its cut-off, so the per-seed cut-offs give P(broken | Gd, u) directly: the empirical
distribution function of the cut-offs (``CutoffResult.break_probability``, with Wilson 95 %
intervals). ``sweep_study`` measures it directly on a grid, from the same seeds.

SI units throughout (speeds in m/s, roughness in m^3, ISO 8608 convention: the report's
"Gd" of eq. (13) corresponds to ``REPORT_PSD_FACTOR`` x more PSD, see docs/conventions.md).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time

import numpy as np

from .._constants import FULL_CORNERS, REPORT_SPEEDS_KMH
from .._io import json_safe
from .._quotes import report_table10
from .._stats import mean_sem, wilson_interval
from .._validate import InputError, check_int, check_positive
from ..road import REPORT_PSD_FACTOR, classify
from ..solve import RunSpec, batch_width, run_spec
from ..vehicle import check_vehicle
from ._margin import MARGIN_TERMS, axle_means, margins
from .._limits import seed_count
from ._scheduler import check_process, n_devices, seed_ids, simulate_columns, study_speeds
from ._search import CLOSE, GD_MAX_M3, GD_MIN_M3, MAX_STEP, SLOPE0, SLOPE_RANGE, START_GD_M3, START_SPEED_M_S
from ._search import STATUS, bracket, next_log_gd, root_estimate
from ._store import merge_chunks, resume, run_args, vehicle_signature


class _Column:
    """Search state of one (speed, seed) column."""

    __slots__ = ("chunk", "i", "j", "speed", "seed", "x_start", "slope0", "xs", "ys", "recs", "status")

    def __init__(self, chunk, i, j, speed, seed, x_start, slope0):
        self.chunk, self.i, self.j, self.speed, self.seed = chunk, i, j, speed, seed
        self.x_start, self.slope0 = x_start, slope0
        self.xs, self.ys, self.recs, self.status = [], [], [], None


def _column_record(metrics, violation, failed, terms, k):
    return dict(
        terms=terms[k],
        power_mean=metrics["power_mean_W"][k],
        power_rms=metrics["power_rms_W"][k],
        awz=metrics["awz_m_s2"][k, 0],
        violation=str(violation[k]),
        failed=bool(failed[k]),
    )


def finish_chunk(cols, n_speeds, n, n_corners, max_iter):
    """Per-column arrays (n_speeds, n, ...) of a finished chunk (with no columns: the template,
    NaN and zeros)."""
    out = {
        "gd_cutoff": np.full((n_speeds, n), np.nan), "gd_broken": np.full((n_speeds, n), np.nan),
        "gd_root": np.full((n_speeds, n), np.nan), "margin_lo": np.full((n_speeds, n), np.nan),
        "margin_hi": np.full((n_speeds, n), np.nan), "n_sims": np.zeros((n_speeds, n), np.int64),
        "status": np.zeros((n_speeds, n), np.int64), "binding": np.full((n_speeds, n), -1, np.int64),
        "violation_hi": np.full((n_speeds, n), "", dtype="<U8"), "non_monotone": np.zeros((n_speeds, n), np.int64),
        "terms_lo": np.full((n_speeds, n, 4), np.nan), "terms_hi": np.full((n_speeds, n, 4), np.nan),
        "power_mean_lo": np.full((n_speeds, n, n_corners), np.nan), "power_rms_lo": np.full((n_speeds, n, n_corners), np.nan),
        "awz_lo": np.full((n_speeds, n), np.nan),
        "history_gd": np.full((n_speeds, n, max_iter), np.nan), "history_margin": np.full((n_speeds, n, max_iter), np.nan),
        "seeds": np.zeros(n, np.int64),
    }
    for col in cols:
        i, j = col.i, col.j
        out["seeds"][j] = col.seed
        lo, hi = bracket(col.xs, col.ys)
        xl = col.xs[lo] if lo is not None else -math.inf
        yl = col.ys[lo] if lo is not None else math.nan
        xh = col.xs[hi] if hi is not None else math.inf
        yh = col.ys[hi] if hi is not None else math.nan
        out["gd_cutoff"][i, j] = math.exp(xl) if lo is not None else 0.0
        out["gd_broken"][i, j] = math.exp(xh) if hi is not None else math.inf
        out["gd_root"][i, j] = math.exp(root_estimate(xl, yl, xh, yh)) if (lo is not None or hi is not None) else math.nan
        out["margin_lo"][i, j] = math.exp(yl) if lo is not None else math.nan
        out["margin_hi"][i, j] = math.exp(yh) if hi is not None and math.isfinite(yh) else (math.inf if hi is not None else math.nan)
        out["n_sims"][i, j] = len(col.xs)
        out["status"][i, j] = STATUS.index(col.status)
        if hi is not None:
            rec = col.recs[hi]
            out["terms_hi"][i, j] = rec["terms"]
            out["violation_hi"][i, j] = "failed" if rec["failed"] else rec["violation"]
            if np.all(np.isfinite(rec["terms"])):
                out["binding"][i, j] = int(np.argmax(rec["terms"]))
        if lo is not None:
            rec = col.recs[lo]
            out["terms_lo"][i, j] = rec["terms"]
            out["power_mean_lo"][i, j] = rec["power_mean"]
            out["power_rms_lo"][i, j] = rec["power_rms"]
            out["awz_lo"][i, j] = rec["awz"]
        # safe points above the smallest broken one: m was not monotone along this search
        out["non_monotone"][i, j] = sum(1 for x, y in zip(col.xs, col.ys) if y < 0 and hi is not None and x > xh)
        k = len(col.xs)
        out["history_gd"][i, j, :k] = np.exp(col.xs)
        out["history_margin"][i, j, :k] = np.exp(col.ys)
    return out


def _calibration(chunk0: dict, x_default: np.ndarray):
    """Start (log Gd0) and slope of the searches of chunks > 0, per speed, from chunk 0:
    the median log cut-off and the median slope of log m at the cut-off (the final bracket's
    chord), where at least 4 of chunk 0's seeds converged (else the defaults)."""
    conv = chunk0["status"] == STATUS.index("converged")
    with np.errstate(divide="ignore", invalid="ignore"):
        chord = np.log(chunk0["margin_hi"] / chunk0["margin_lo"]) / np.log(chunk0["gd_broken"] / chunk0["gd_cutoff"])
        root = np.log(chunk0["gd_root"])
    x0 = np.array(x_default, dtype=float)
    s0 = np.full(x0.shape, SLOPE0)
    for i in range(x0.size):
        ok = conv[i] & np.isfinite(root[i])
        if np.sum(ok) >= 4:
            x0[i] = float(np.median(root[i][ok]))
        ok = ok & np.isfinite(chord[i])
        if np.sum(ok) >= 4:
            s0[i] = float(np.clip(np.median(chord[i][ok]), *SLOPE_RANGE))
    return x0, s0


def cutoff_study(
    vehicle,
    speeds=None,
    *,
    seeds: int = 256,
    seed: int = 0,
    tol: float = 0.01,
    gd_start=None,
    max_iter: int = 30,
    chunk_seeds: int = 32,
    calibrate: bool = True,
    out=None,
    label: str | None = None,
    progress: bool = True,
    process_index: int = 0,
    process_count: int = 1,
    spec: RunSpec | None = None,
    **run_keywords,
) -> "CutoffResult":
    """Cut-off roughness per speed and road seed (the report's Table 10, by Monte Carlo).

    **Arguments** (SI): ``vehicle`` a FullCar or QuarterCar; ``speeds`` (m/s; default the
    report's 10-140 km/h); ``seeds`` N road seeds from ``seed``; ``tol``: relative width of
    the final bracket in Gd (0.01 = 1 %); ``gd_start``: first Gd (m^3), scalar or one per
    speed (default ``START_GD_M3 * START_SPEED_M_S / u``); ``max_iter``: simulations per
    column at most; ``chunk_seeds``: seeds per chunk (a chunk is ``chunk_seeds`` seeds at every
    speed); ``out``: folder for the chunk files and the arguments (resume); ``label``: name of
    the vehicle recorded with the arguments; ``progress``: progress bar on stderr; ``process_index``/``process_count``: run only the
    chunks c with c % process_count == process_index (several hosts, shared folder);
    ``spec``: the run (``solve.RunSpec``: duration, dt, warmup (s), wk, road_cutoff (the shape
    filter's cut-off, cycles/m), contact_loss, envelope, awz_limit (m/s^2), dtype, batch_size,
    workers), with any of its fields also accepted as keywords (``duration=5.0``, ...);
    batch_size and workers do not change results, bit for bit (``solve.LANES``); nor does
    chunk_seeds, unless the calibration uses chunk 0 (at least 4 of its seeds converged).

    Returns a ``CutoffResult`` (for a partial process, only its chunks plus the finished
    chunks found in ``out``; ``complete`` tells whether every chunk is there).
    """
    check_vehicle(vehicle)
    spec = run_spec(spec, **run_keywords)
    speeds = study_speeds(np.asarray(REPORT_SPEEDS_KMH) / 3.6 if speeds is None else speeds)
    seed_count(seeds, seed)  # bounded before the ids are allocated
    ids = seed_ids(seeds, seed)
    tol = float(tol)
    if not (math.isfinite(tol) and 1e-6 <= tol <= 1.0):
        raise InputError(f"tol must be a number in [1e-06, 1] (relative, in Gd); got {tol!r}")
    max_iter = check_int("max_iter", max_iter, lo=2)
    chunk_seeds = check_int("chunk_seeds", chunk_seeds)
    process_index, process_count = check_process(process_index, process_count)
    if gd_start is None:
        g0 = START_GD_M3 * START_SPEED_M_S / speeds
    else:
        g0 = np.broadcast_to(np.asarray(check_positive("gd_start", gd_start, "m^3"), dtype=float), speeds.shape)
    g0 = np.clip(g0, GD_MIN_M3, GD_MAX_M3)

    args = dict(
        kind="cutoff", vehicle=vehicle_signature(vehicle), speeds_m_s=speeds, n_seeds=len(ids),
        seed=int(ids[0]), tol=tol, gd_start_m3=g0, max_iter=max_iter, chunk_seeds=chunk_seeds,
        calibrate=bool(calibrate),
        search=dict(slope0=SLOPE0, slope_range=SLOPE_RANGE, max_step=MAX_STEP, close=CLOSE,
                    gd_min=GD_MIN_M3, gd_max=GD_MAX_M3),
        **run_args(spec),
    )
    n_speeds = speeds.size
    n_corners = 4 if type(vehicle).__name__ == "FullCar" else 1
    plan, folder, done, mine, bar = resume(
        out, args, label, ids, chunk_seeds, process_index, process_count, "cutoff", progress,
        template=lambda n: finish_chunk([], n_speeds, n, n_corners, max_iter), finite=CHUNK_FINITE)

    n_dev = n_devices()
    chunk_cols = n_speeds * chunk_seeds
    width = batch_width(chunk_cols, spec.batch_size)  # columns per compiled batch, whole lanes per device
    batched = spec.replace(batch_size=width // n_dev)
    n_workers = max(1, spec.workers or max(1, (os.cpu_count() or 1) // n_dev))
    unit = n_workers * width  # one batch per worker: calls are filled to a multiple of this
    calib = None
    if calibrate and 0 in done:
        calib = _calibration(done[0], np.log(g0))

    def start_of(c):  # (log Gd0, slope0) per speed for chunk c
        if c == 0 or not calibrate:
            return np.log(g0), np.full(n_speeds, SLOPE0)
        return calib

    # every process needs chunk 0 (it calibrates the others): compute it when it is missing
    queue = ([p for p in plan if p[0] == 0 and p[0] not in done] if calibrate and process_index != 0 else []) + mine
    queue = sorted(set(queue))
    active: list[_Column] = []
    fresh: list[_Column] = []  # columns of started chunks that have not been simulated yet
    pending: dict[int, list] = {}  # chunk -> [columns, n_unfinished, n_seeds]
    n_calls = n_cols_total = n_computed = n_rounds = 0
    t_start = time.perf_counter()
    try:
        while True:
            # propose the next point of every active column; finish columns and chunks
            proposals = []
            still = []
            for col in active:
                x, status = next_log_gd(col.xs, col.ys, tol=tol, x_start=col.x_start, slope0=col.slope0,
                                        max_iter=max_iter)
                if x is None:
                    col.status = status
                    entry = pending[col.chunk]
                    entry[1] -= 1
                    if entry[1] == 0:
                        data = finish_chunk(entry[0], n_speeds, entry[2], n_corners, max_iter)
                        if folder is not None:
                            folder.save(col.chunk, data)
                        done[col.chunk] = data
                        n_computed += 1
                        del pending[col.chunk]
                        if col.chunk == 0 and calibrate:
                            calib = _calibration(data, np.log(g0))
                        bar.update(1)
                else:
                    proposals.append(x)
                    still.append(col)
            active = still
            # fill the call to a multiple of `unit` columns, taking columns of the next chunks in
            # order (a column's search does not depend on when it starts); chunks > 0 wait for
            # the calibration from chunk 0
            while queue and len(fresh) < unit and (queue[0][0] == 0 or calib is not None or not calibrate):
                c, a, b = queue.pop(0)
                x0, s0 = start_of(c)
                cols = [_Column(c, i, j, speeds[i], int(ids[a + j]), float(x0[i]), float(s0[i]))
                        for i in range(n_speeds) for j in range(b - a)]
                pending[c] = [cols, len(cols), b - a]
                fresh.extend(cols)
            target = max(unit, -(-len(active) // unit) * unit)
            while fresh and len(active) < target:
                col = fresh.pop(0)
                proposals.append(next_log_gd([], [], tol=tol, x_start=col.x_start)[0])
                active.append(col)
            if not active:
                break
            xs = np.asarray(proposals)
            metrics, violation, failed = simulate_columns(
                vehicle, [c.speed for c in active], np.exp(xs), [c.seed for c in active], batched, width,
                speed_min=float(np.min(speeds)),
            )
            n_calls += 1
            n_batches = -(-len(active) // width)
            n_cols_total += n_batches * width
            n_rounds += -(-n_batches // n_workers)
            terms = margins(metrics, vehicle, spec.awz_limit)
            m = np.max(terms, axis=-1)
            m = np.where(failed | ~np.isfinite(m), np.inf, m)
            for k, col in enumerate(active):
                col.xs.append(float(xs[k]))
                col.ys.append(float(np.log(m[k])) if m[k] > 0 else -math.inf)
                col.recs.append(_column_record(metrics, violation, failed, terms, k))
    finally:
        bar.close()
    wall = time.perf_counter() - t_start
    return CutoffResult.from_chunks(
        dict(args, label=label), plan, done, speeds, n_corners,
        run=dict(wall_s=wall, simulate_calls=n_calls, columns_simulated=n_cols_total, batch_width=width,
                 batch_rounds=n_rounds, workers=n_workers,
                 devices=n_dev, process_index=process_index, process_count=process_count,
                 chunks_computed=n_computed),
        calibration=None if calib is None else dict(gd_start_m3=np.exp(calib[0]), slope0=calib[1]),
    )


CHUNK_FINITE = ("seeds", "gd_cutoff", "gd_root", "n_sims", "status", "binding", "non_monotone")
"""Arrays of a cut-off chunk file that must be finite (a chunk with NaN there is refused)."""


@dataclasses.dataclass(eq=False)
class CutoffResult:
    """Per-seed cut-offs of a ``cutoff_study``: arrays (n_speeds, n_seeds[, ...]).

    ``gd_cutoff``: largest simulated Gd with no constraint broken (m < 1), m^3;
    ``gd_broken``: the smallest simulated Gd that broke one (<= gd_cutoff (1 + tol) when
    converged); ``gd_root``: log-log interpolation of m = 1 between them (m^3);
    ``margin_lo``/``margin_hi``: m at both ends; ``n_sims``: simulations of that column;
    ``status``: index into ``STATUS`` (-1: not run); ``binding``: index into ``MARGIN_TERMS``
    of the largest term at ``gd_broken``; ``violation_hi``: simulate's first constraint broken
    there; ``non_monotone``: safe points above the smallest broken one; ``terms_lo``/
    ``terms_hi``: the margin terms at both ends; ``power_mean_lo``/``power_rms_lo``:
    per-corner damper power at ``gd_cutoff`` (W); ``awz_lo``: a_wz(CoG) there (m/s^2);
    ``history_gd``/``history_margin``: every point of the search (NaN-padded, (..., max_iter)).
    Columns of chunks that are not finished (another process, or interrupted) are NaN and
    listed in ``missing_chunks``. ``data``: the per-column arrays by name.
    """

    args: dict
    speeds_m_s: np.ndarray
    seeds: np.ndarray
    missing_chunks: list
    corners: tuple
    run: dict
    gd_cutoff: np.ndarray
    gd_broken: np.ndarray
    gd_root: np.ndarray
    margin_lo: np.ndarray
    margin_hi: np.ndarray
    n_sims: np.ndarray
    status: np.ndarray
    binding: np.ndarray
    violation_hi: np.ndarray
    non_monotone: np.ndarray
    terms_lo: np.ndarray
    terms_hi: np.ndarray
    power_mean_lo: np.ndarray
    power_rms_lo: np.ndarray
    awz_lo: np.ndarray
    history_gd: np.ndarray
    history_margin: np.ndarray
    calibration: dict | None = None

    @classmethod
    def from_chunks(cls, args, plan, done, speeds, n_corners, run, calibration=None) -> "CutoffResult":
        """The result of the finished chunks ``done`` ({chunk: arrays}) of ``plan``."""
        n_seeds = plan[-1][2]
        data = finish_chunk([], speeds.size, n_seeds, n_corners, args["max_iter"])
        data["seeds"] = np.arange(args["seed"], args["seed"] + n_seeds)
        data["status"][:] = -1
        missing = merge_chunks(plan, done, data, seed_axis=1)
        corners = FULL_CORNERS if n_corners == 4 else ("Q",)
        return cls(args=args, speeds_m_s=np.asarray(speeds), missing_chunks=missing, corners=corners, run=run,
                   calibration=calibration, **data)

    @property
    def data(self) -> dict:
        """The per-column arrays (n_speeds, n_seeds[, ...]) by name."""
        return {k: getattr(self, k) for k in _ARRAYS}

    @property
    def complete(self) -> bool:
        """True when every chunk of seeds is finished (``missing_chunks`` is empty)."""
        return not self.missing_chunks

    @property
    def tol(self) -> float:
        """The study's relative bracket width in Gd (dimensionless)."""
        return float(self.args["tol"])

    @property
    def valid(self) -> np.ndarray:
        """Columns with a converged bracket (n_speeds, n_seeds)."""
        return self.status == STATUS.index("converged")

    def power_axles(self, rms: bool = False):
        """(front, rear) damper power per seed at the cut-off, (n_speeds, n_seeds) each (W)."""
        return axle_means(getattr(self, "power_rms_lo" if rms else "power_mean_lo"))

    def break_probability(self, gd, z: float = 1.96):
        """P(a constraint is broken within the run | Gd, u) from the per-seed cut-offs.

        A seed is counted broken at Gd iff Gd >= its ``gd_root`` (exact, for m monotone in Gd,
        wherever Gd is outside that seed's final bracket [gd_cutoff, gd_broken]). Seeds broken
        at the lower search bound count as always broken, unbroken at the upper as never.
        Returns ``(p, lo, hi, n)``: shape (n_speeds, len(gd)), Wilson ``z`` intervals, seeds used.
        """
        gd = np.atleast_1d(np.asarray(gd, dtype=float))
        st = self.status
        use = np.isin(st, [STATUS.index(s) for s in ("converged", "no_break", "broken_at_min")])
        root = np.where(st == STATUS.index("no_break"), np.inf, self.gd_root)
        root = np.where(st == STATUS.index("broken_at_min"), 0.0, root)
        broken = (gd[None, None, :] >= root[..., None]) & use[..., None]
        k = np.sum(broken, axis=1)
        n = np.sum(use, axis=1)[:, None] * np.ones_like(gd)[None]
        lo, hi = wilson_interval(k, n, z)
        with np.errstate(invalid="ignore"):
            return k / n, lo, hi, n.astype(int)

    def summary(self) -> list[dict]:
        """One row per speed: the report's Table 10 by Monte Carlo, with the report's values."""
        table = {round(r["speed_kmh"], 6): r for r in report_table10()}
        front, rear = self.power_axles()
        front_rms, rear_rms = self.power_axles(rms=True)
        rows = []
        for i, u in enumerate(self.speeds_m_s):
            ok = self.valid[i]
            g = self.gd_cutoff[i][ok]
            gr = self.gd_root[i][ok]
            counts = {t: int(np.sum(self.binding[i][ok] == k)) for k, t in enumerate(MARGIN_TERMS)}
            n_ok = int(np.sum(ok))
            pf, pf_se = mean_sem(front[i][ok])
            pr, pr_se = mean_sem(rear[i][ok])
            prf, prf_se = mean_sem(front_rms[i][ok])
            prr, prr_se = mean_sem(rear_rms[i][ok])
            mean = float(np.mean(g)) if n_ok else math.nan
            pct = np.percentile(g, [5, 50, 95]) if n_ok else [math.nan] * 3
            binding = max(counts, key=counts.get) if n_ok else None
            st = self.status[i]
            row = dict(
                speed_kmh=float(u * 3.6), speed_m_s=float(u), n_seeds=int(st.size), n_converged=n_ok,
                n_no_break=int(np.sum(st == STATUS.index("no_break"))),
                n_broken_at_min=int(np.sum(st == STATUS.index("broken_at_min"))),
                n_max_iter=int(np.sum(st == STATUS.index("max_iter"))),
                n_missing=int(np.sum(st < 0)),
                gd_cutoff_mean_m3=mean,
                gd_cutoff_std_m3=float(np.std(g, ddof=1)) if n_ok > 1 else math.nan,
                gd_cutoff_sem_m3=float(np.std(g, ddof=1) / math.sqrt(n_ok)) if n_ok > 1 else math.nan,
                gd_cutoff_p5_m3=float(pct[0]), gd_cutoff_p50_m3=float(pct[1]), gd_cutoff_p95_m3=float(pct[2]),
                gd_root_mean_m3=float(np.mean(gr)) if n_ok else math.nan,
                iso_class=classify(mean) if math.isfinite(mean) else None,
                iso_class_p50=classify(pct[1]) if n_ok else None,
                binding=binding, binding_counts=counts,
                binding_fraction={t: (c / n_ok if n_ok else math.nan) for t, c in counts.items()},
                power_front_W=pf, power_front_sem_W=pf_se, power_rear_W=pr, power_rear_sem_W=pr_se,
                power_rms_front_W=prf, power_rms_front_sem_W=prf_se, power_rms_rear_W=prr, power_rms_rear_sem_W=prr_se,
                sims_per_seed_mean=float(np.mean(self.n_sims[i][st >= 0])) if np.any(st >= 0) else math.nan,
                sims_per_seed_max=int(np.max(self.n_sims[i][st >= 0])) if np.any(st >= 0) else 0,
                non_monotone_seeds=int(np.sum(self.non_monotone[i] > 0)),
            )
            ref = table.get(round(float(u * 3.6), 6))
            if ref is not None:
                row["report"] = dict(
                    gd_max_m3=ref["gd_max_m3"], gd_max_iso_m3=ref["gd_max_m3"] * REPORT_PSD_FACTOR,
                    iso_class=ref["iso_class"], power_front_W=ref["power_front_W"], power_rear_W=ref["power_rear_W"],
                )
            rows.append(row)
        return rows

    def sims_per_column(self) -> float:
        """Simulations per (speed, seed) search."""
        st = self.status
        return float(np.mean(self.n_sims[st >= 0])) if np.any(st >= 0) else math.nan

    def sims_per_seed(self) -> float:
        """Simulations per road seed, all speeds together (the study's cost per seed)."""
        st = self.status
        n_seeds = np.sum(np.any(st >= 0, axis=0))
        return float(np.sum(self.n_sims) / max(n_seeds, 1))

    def to_json(self) -> dict:
        """The ``cutoff.json`` document: arguments, cost, calibration and ``summary()`` (SI units,
        named in the keys)."""
        return json_safe(dict(
            study="cutoff", args=self.args, complete=self.complete, missing_chunks=self.missing_chunks,
            sims_per_seed=self.sims_per_seed(), sims_per_column=self.sims_per_column(), run=self.run,
            calibration=self.calibration, speeds=self.summary(),
        ))


_ARRAYS = tuple(k for k in finish_chunk([], 1, 1, 1, 2) if k != "seeds")
