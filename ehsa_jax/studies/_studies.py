"""The report's section 7.1 studies, by Monte Carlo: the cut-off roughness at each speed
(Table 10), the probability that a constraint breaks, and the damper power against roughness
and speed (Figs. 20, 21, 22).

**Cut-off search** (``cutoff_study``). For each speed u and road seed k, the largest roughness
Gd(n0) at which no constraint is broken during the run, with the vehicle's dampers. The margin
of one run is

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
a function of chunk 0) only, so every seed's result is the same whatever the batch size, the
number of devices, the order the columns run in, or an interruption and resume. If m were
not monotone in Gd, the bracket keeps the smallest broken Gd and the largest safe Gd below it
(counted in ``non_monotone``).

**Chunks and resume.** Seeds are processed in chunks (``chunk_seeds`` seeds for all speeds);
each finished chunk is written atomically (temporary file + ``os.replace``) to
``out/chunks/``, with the study arguments in ``out/study.json``. A re-run with the same
arguments skips the finished chunks; different arguments in the folder raise
``StudyError`` (nothing is ever mixed). A progress bar on stderr shows chunks done and the
ETA. ``process_index``/``process_count`` let several processes (hosts) share one study: each
runs the chunks c with c % count == index (see docs/scale_out.md).

**Probability view.** With m monotone in Gd (checked in the tests) a seed is broken at Gd
iff Gd >= its cut-off, so the per-seed cut-offs give P(broken | Gd, u) directly: the empirical
distribution function of the cut-offs (``CutoffResult.break_probability``, with Wilson 95 %
intervals). ``sweep_study`` measures it directly on a grid, from the same seeds.

**Sweep** (``sweep_study``): any grid speed x roughness x seeds, chunked and resumable in the
same way; mean power per front and rear damper (FL/FR averaged = front, RL/RR = rear) with
standard errors, break probability, margins.

SI units throughout (speeds in m/s, roughness in m^3, ISO 8608 convention: the report's
"Gd" of eq. (13) corresponds to ``REPORT_PSD_FACTOR`` x more PSD, see docs/conventions.md).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import io
import json
import math
import os
import zipfile
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

import numpy as np

from ..comfort import COMFORT_LIMIT_M_S2, WK_KINDS
from ..road import DEFAULT_CUTOFF, N0, REPORT_PSD_FACTOR, classify
from .._quotes import report_table10
from .._validate import InputError, check_choice, check_int, check_nonnegative, check_positive

__all__ = [
    "REPORT_SPEEDS_KMH",
    "MARGIN_TERMS",
    "StudyError",
    "margins",
    "next_log_gd",
    "cutoff_study",
    "CutoffResult",
    "sweep_study",
    "SweepResult",
    "report_table10",
    "wilson_interval",
    "write_cutoff_outputs",
    "write_sweep_outputs",
    "Progress",
]

REPORT_SPEEDS_KMH = (10.0, 20.0, 40.0, 60.0, 80.0, 100.0, 120.0, 140.0)
"""The speeds of the report's Table 10, km/h."""

MARGIN_TERMS = ("xi", "awz", "stroke_compression", "stroke_extension")
"""The constraint terms of the margin m, in this order."""

START_GD_M3 = 64e-6
START_SPEED_M_S = 60.0 / 3.6
"""Default first point of the search: Gd0(u) = START_GD_M3 * START_SPEED_M_S / u."""

GD_MIN_M3 = 1e-9
GD_MAX_M3 = 0.5
"""Search range of Gd(n0), m^3 (a seed broken at GD_MIN or unbroken at GD_MAX stops there)."""

SLOPE0 = 0.5
SLOPE_RANGE = (0.05, 5.0)
MAX_STEP = math.log(32.0)
CLOSE = 0.9  # closing steps are placed CLOSE * log(1 + tol) from a bracket end
STUDY_VERSION = 1

STATUS = ("converged", "no_break", "broken_at_min", "max_iter")


class StudyError(InputError):
    """A study folder that cannot be used with these arguments (never silently mixed)."""


# --------------------------------------------------------------------------------------
# margins of one run


def _limits(vehicle):
    return float(np.asarray(vehicle.stroke_compression_limit)), float(np.asarray(vehicle.stroke_extension_limit))


def margins(metrics: dict, vehicle, awz_limit: float = COMFORT_LIMIT_M_S2) -> np.ndarray:
    """The constraint terms of the margin (``MARGIN_TERMS``), shape batch + (4,).

    ``metrics`` are ``SimResult.metrics`` (per corner: (..., corners); ``awz_m_s2``: CoG
    first). m = max over the last axis; a constraint is broken iff m >= 1. NaN for failed runs.
    The terms are dimensionless: xi_max, a_wz(CoG) / ``awz_limit`` (m/s^2), and the largest
    compression / extension stroke (m) over the vehicle's stroke limits (m).
    """
    lim_c, lim_e = _limits(vehicle)
    return np.stack(
        [
            np.max(metrics["xi_max"], axis=-1),
            metrics["awz_m_s2"][..., 0] / float(awz_limit),
            np.max(metrics["stroke_max_m"], axis=-1) / lim_c,
            np.max(-metrics["stroke_min_m"], axis=-1) / lim_e,
        ],
        axis=-1,
    )


def _axle_means(x):
    """(..., 4) corners FL, FR, RL, RR -> front, rear means (..., ); quarter car: both the one corner."""
    x = np.asarray(x, dtype=float)
    if x.shape[-1] == 4:
        return 0.5 * (x[..., 0] + x[..., 1]), 0.5 * (x[..., 2] + x[..., 3])
    return x[..., 0], x[..., 0]


# --------------------------------------------------------------------------------------
# the per-column root search


def _bracket(xs, ys):
    """(lo, hi) indices into the history: hi = smallest broken x, lo = largest safe x below it."""
    lo = hi = None
    for k, y in enumerate(ys):
        if not y < 0.0 and (hi is None or xs[k] < xs[hi]):  # broken (y >= 0, or NaN/inf: failed)
            hi = k
    for k, y in enumerate(ys):
        if y < 0.0 and (hi is None or xs[k] < xs[hi]) and (lo is None or xs[k] > xs[lo]):
            lo = k
    return lo, hi


def next_log_gd(xs, ys, *, tol: float, x_start: float, slope0: float = SLOPE0,
                x_min: float = math.log(GD_MIN_M3), x_max: float = math.log(GD_MAX_M3), max_iter: int = 30):
    """The next log Gd to simulate for one column, or ``(None, status)`` when it is done.

    ``xs``, ``ys``: the column's history of x = log Gd (natural log, Gd in m^3) and y = log m
    (y >= 0, inf or NaN: broken); ``tol``: relative bracket width in Gd; ``x_start``,
    ``x_min``, ``x_max``: log Gd (m^3) of the first point and the search bounds. Returns ``(x, None)`` or ``(None, status)`` with status one of ``STATUS``. A pure
    function of the history: the search of a seed does not depend on any other seed.
    """
    n = len(xs)
    if n == 0:
        return float(min(max(x_start, x_min), x_max)), None
    L = math.log1p(tol)
    lo, hi = _bracket(xs, ys)
    if lo is not None and hi is not None and xs[hi] - xs[lo] <= L:
        return None, "converged"
    if lo is None and xs[hi] <= x_min + 1e-12:
        return None, "broken_at_min"
    if hi is None and xs[lo] >= x_max - 1e-12:
        return None, "no_break"
    if n >= max_iter:
        return None, "max_iter"

    # local slope of log m against log Gd: the two finite points nearest to m = 1
    fin = sorted((k for k in range(n) if math.isfinite(ys[k])), key=lambda k: abs(ys[k]))
    s = slope0
    if len(fin) >= 2:
        k1 = fin[0]
        k2 = next((k for k in fin[1:] if abs(xs[k] - xs[k1]) > 1e-12), None)
        if k2 is not None:
            s = (ys[k1] - ys[k2]) / (xs[k1] - xs[k2])
            s = min(max(s, SLOPE_RANGE[0]), SLOPE_RANGE[1]) if math.isfinite(s) else slope0
    ends = [k for k in (lo, hi) if k is not None and math.isfinite(ys[k])]
    base = min(ends, key=lambda k: abs(ys[k])) if ends else (fin[0] if fin else None)
    if base is None:  # nothing finite yet (every run failed): halve Gd
        return max(min(xs) - math.log(2.0), x_min), None
    x_star = xs[base] - ys[base] / s

    d = CLOSE * L
    if lo is not None and hi is not None:
        x_lo, x_hi = xs[lo], xs[hi]
        width = x_hi - x_lo
        if width <= 2.0 * d:  # the midpoint closes the bracket whatever it gives
            return 0.5 * (x_lo + x_hi), None
        stalled = False
        if n >= 3:  # Brent-style guard: the bracket must halve every two evaluations
            l2, h2 = _bracket(xs[:-2], ys[:-2])
            if l2 is not None and h2 is not None and width > 0.5 * (xs[h2] - xs[l2]):
                stalled = True
        if stalled or not (x_lo - d < x_star < x_hi + d):  # the local model is off: bisect
            x_star = 0.5 * (x_lo + x_hi)
        x_star = min(max(x_star, x_lo), x_hi)
        if x_hi - x_star < d:
            return x_hi - d, None
        if x_star - x_lo < d:
            return x_lo + d, None
        return x_star, None
    if lo is not None:  # every point so far is safe: go up
        x_lo = xs[lo]
        x_star = min(max(x_star, x_lo + d), x_lo + MAX_STEP, x_max)
        return x_star, None
    x_hi = xs[hi]  # every point so far is broken: go down
    x_star = max(min(x_star, x_hi - d), x_hi - MAX_STEP, x_min)
    return x_star, None


def _root_estimate(x_lo, y_lo, x_hi, y_hi):
    """log Gd where the log-log interpolation between the bracket ends crosses m = 1."""
    if not (math.isfinite(x_lo) and math.isfinite(x_hi)):
        return x_lo if math.isfinite(x_lo) else x_hi
    if not (math.isfinite(y_lo) and math.isfinite(y_hi)) or y_hi <= y_lo:
        return 0.5 * (x_lo + x_hi)
    return x_lo - y_lo * (x_hi - x_lo) / (y_hi - y_lo)


# --------------------------------------------------------------------------------------
# simulate() with many parameter sets


def _n_devices() -> int:
    import jax

    return len(jax.local_devices())


def _simulate_columns(vehicle, speed, gd, seeds, sim_kw: dict, width: int):
    """One simulate call for columns (speed_i, gd_i, seed_i), padded to a multiple of
    ``width`` (the batch width: no recompilation as the number of active columns changes).

    Returns per-column numpy metrics (n, points) and violation names (n,).
    """
    import ehsa_jax

    speed, gd, seeds = (np.asarray(a) for a in (speed, gd, seeds))
    n = speed.size
    n_pad = -(-n // width) * width
    idx = np.concatenate([np.arange(n), np.zeros(n_pad - n, dtype=int)])
    r = ehsa_jax.simulate(
        vehicle, speed=speed[idx].astype(float), gd=gd[idx].astype(float), seeds=seeds[idx].reshape(-1, 1), **sim_kw
    )
    metrics = {k: v[:n, 0] for k, v in r.metrics.items()}
    return metrics, r.violation[:n, 0], r.failed[:n, 0]


# --------------------------------------------------------------------------------------
# study folders: arguments, atomic chunk files, resume


def _canon(x):
    """JSON-ready canonical form: floats to 7 significant digits (float32 and float64 agree)."""
    if isinstance(x, dict):
        return {str(k): _canon(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_canon(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return x if not math.isfinite(x) else float(f"{x:.7g}")
    if isinstance(x, np.ndarray):
        return _canon(x.tolist())
    return x


def vehicle_signature(vehicle) -> dict:
    """Type and every parameter of a vehicle (SI units, as the vehicle holds them), JSON-ready
    (the study's record of it)."""
    import jax

    leaves = jax.tree_util.tree_flatten_with_path(vehicle)[0]
    return {
        "type": type(vehicle).__name__,
        "structure": str(jax.tree.structure(vehicle)).replace("PyTreeDef", "")[:2000],
        "parameters": {jax.tree_util.keystr(p): _canon(np.asarray(v, dtype=float)) for p, v in leaves},
    }


def _args_hash(args: dict) -> str:
    return hashlib.sha256(json.dumps(args, sort_keys=True).encode()).hexdigest()[:16]


def _atomic_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary file in the same folder, fsync it, rename it over ``path``."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _atomic_text(path: Path, text: str) -> None:
    _atomic_bytes(Path(path), text.encode())


class _Folder:
    """A study's output folder: ``study.json`` (arguments) and ``chunks/chunk_NNNNN.npz``."""

    def __init__(self, out, args: dict, label=None):
        self.root = Path(out).expanduser()
        self.label = label
        self.args = _canon(args)
        self.hash = _args_hash(self.args)
        self.chunks = self.root / "chunks"

    def open(self) -> None:
        """Create the folder or check that it holds this study (StudyError otherwise)."""
        if self.root.exists() and not self.root.is_dir():
            raise StudyError(f"out {str(self.root)!r} exists and is not a folder")
        self.root.mkdir(parents=True, exist_ok=True)
        self.chunks.mkdir(exist_ok=True)
        meta = self.root / "study.json"
        if meta.exists():
            try:
                old = json.loads(meta.read_text())
            except (OSError, ValueError) as e:
                raise StudyError(f"{meta}: unreadable study file ({e}); use another --out folder") from None
            if old.get("args") != self.args:
                diff = _differences(old.get("args", {}), self.args)
                raise StudyError(
                    f"{str(self.root)!r} holds a study with other arguments ({diff}); "
                    "use another --out folder or the same arguments to resume"
                )
        else:
            stray = sorted(self.chunks.glob("chunk_*.npz"))
            if stray:
                raise StudyError(f"{str(self.chunks)!r} has chunk files but no study.json; use another --out folder")
            doc = {"study_version": STUDY_VERSION, "label": self.label, "args_hash": self.hash, "args": self.args}
            _atomic_text(meta, json.dumps(doc, indent=2) + "\n")

    def path(self, c: int) -> Path:
        return self.chunks / f"chunk_{c:05d}.npz"

    def load(self, c: int):
        p = self.path(c)
        if not p.exists():
            return None
        try:
            with np.load(p, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
            raise StudyError(f"{p}: unreadable (corrupt) chunk file ({e}); delete it to recompute that chunk") from None
        if "args_hash" not in data:
            raise StudyError(f"{p}: not a chunk file of this package (no arguments hash); delete it")
        if str(data.pop("args_hash")) != self.hash:
            raise StudyError(f"{p} belongs to another study (arguments hash differs); use another --out folder")
        return data

    def save(self, c: int, data: dict) -> None:
        buf = io.BytesIO()
        np.savez(buf, args_hash=np.asarray(self.hash), **data)
        _atomic_bytes(self.path(c), buf.getvalue())


def _resume(out, args, label, n_seeds, chunk_seeds, process_index, process_count, kind, progress):
    """Open the study folder (checking its stored arguments), load the finished chunks and
    pick this process's remaining ones. Returns (plan, folder, done, mine, progress bar)."""
    plan = _chunk_plan(n_seeds, chunk_seeds)
    folder = _Folder(out, args, label) if out is not None else None
    done: dict[int, dict] = {}
    if folder is not None:
        folder.open()
        for c, _, _ in plan:
            data = folder.load(c)
            if data is not None:
                done[c] = data
    mine = [p for p in plan if p[0] % process_count == process_index and p[0] not in done]
    return plan, folder, done, mine, Progress(len(plan), len(done), label=kind, enabled=progress)


def _differences(old: dict, new: dict) -> str:
    keys = sorted(set(old) | set(new))
    diff = [k for k in keys if old.get(k) != new.get(k)]
    parts = []
    for k in diff[:4]:
        a, b = old.get(k), new.get(k)
        if isinstance(a, dict) or isinstance(b, dict):
            parts.append(f"{k} differs")
        else:
            sa, sb = json.dumps(a), json.dumps(b)
            parts.append(f"{k}: {sa[:40]} in the folder, {sb[:40]} now")
    return "; ".join(parts) + (f"; and {len(diff) - 4} more" if len(diff) > 4 else "")


# --------------------------------------------------------------------------------------
# progress bar (stderr, no dependency)


class Progress:
    """A one-line progress bar: chunks done of total, elapsed time and ETA.

    The ETA uses the chunks finished in this session only (resumed chunks cost nothing).
    Redraws in place on a terminal; elsewhere writes one line per finished chunk.
    """

    def __init__(self, total: int, done: int = 0, *, label: str = "study", unit: str = "chunks",
                 stream=None, enabled: bool = True, width: int = 28):
        self.total, self.done0, self.done = int(total), int(done), int(done)
        self.label, self.unit, self.width = label, unit, width
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._draw()

    @staticmethod
    def _fmt(s: float) -> str:
        if not math.isfinite(s):
            return "--"
        s = int(round(s))
        return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else (f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s")

    def text(self) -> str:
        frac = self.done / self.total if self.total else 1.0
        fill = int(round(frac * self.width))
        elapsed = time.perf_counter() - self.t0
        new = self.done - self.done0
        eta = elapsed / new * (self.total - self.done) if new > 0 else math.inf
        eta_s = "0s" if self.done >= self.total else self._fmt(eta)
        return (f"{self.label} [{'#' * fill}{'.' * (self.width - fill)}] {self.done}/{self.total} {self.unit}"
                f"  {self._fmt(elapsed)} elapsed  ETA {eta_s}")

    def _draw(self, end: bool = False):
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r" + self.text() + ("\n" if end else ""))
        else:
            self.stream.write(self.text() + "\n")
        self.stream.flush()

    def update(self, done: int):
        self.done = int(done)
        self._draw(end=self.tty and self.done >= self.total)

    def close(self):
        if self.enabled and self.tty and self.done < self.total:
            self.stream.write("\n")
            self.stream.flush()


# --------------------------------------------------------------------------------------
# shared argument handling


def _sim_kwargs(duration, dt, warmup, wk, road_cutoff, contact_loss, envelope, awz_limit, dtype):
    check_positive("duration", duration, "s")
    check_positive("dt", dt, "s")
    check_nonnegative("warmup", warmup, "s")
    check_choice("wk", wk, WK_KINDS)
    check_positive("road_cutoff", road_cutoff, "cycles/m")
    check_positive("awz_limit", awz_limit, "m/s^2")
    check_choice("dtype", dtype, ("float32", "float64"))
    return dict(duration=float(duration), dt=float(dt), warmup=float(warmup), wk=wk, cutoff=float(road_cutoff),
                contact_loss=bool(contact_loss), envelope=bool(envelope), awz_limit=float(awz_limit), dtype=dtype)


def _chunk_plan(n_seeds: int, chunk_seeds: int):
    return [(c, c * chunk_seeds, min(n_seeds, (c + 1) * chunk_seeds)) for c in range(-(-n_seeds // chunk_seeds))]


def _check_process(process_index, process_count):
    process_count = check_int("process_count", process_count)
    process_index = check_int("process_index", process_index, lo=0)
    if process_index >= process_count:
        raise InputError(f"process_index must be < process_count = {process_count}; got {process_index}")
    return process_index, process_count


def _speeds(speeds):
    sp = np.atleast_1d(np.asarray(check_positive("speed", speeds, "m/s"), dtype=float))
    if sp.ndim != 1 or sp.size == 0:
        raise InputError(f"speeds must be a non-empty list of speeds (m/s); got {speeds!r}")
    if len(set(sp.tolist())) != sp.size:
        raise InputError(f"speeds must be distinct; got {sp.tolist()}")
    return sp


def _seed_ids(seeds, seed):
    n = check_int("seeds", seeds)
    seed = check_int("seed", seed, lo=0)
    return np.arange(seed, seed + n, dtype=np.int64)


# --------------------------------------------------------------------------------------
# cut-off study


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


def _finish_chunk(cols, n_speeds, n, n_corners, max_iter):
    """Per-column arrays (n_speeds, n, ...) of a finished chunk."""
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
        lo, hi = _bracket(col.xs, col.ys)
        xl = col.xs[lo] if lo is not None else -math.inf
        yl = col.ys[lo] if lo is not None else math.nan
        xh = col.xs[hi] if hi is not None else math.inf
        yh = col.ys[hi] if hi is not None else math.nan
        out["gd_cutoff"][i, j] = math.exp(xl) if lo is not None else 0.0
        out["gd_broken"][i, j] = math.exp(xh) if hi is not None else math.inf
        out["gd_root"][i, j] = math.exp(_root_estimate(xl, yl, xh, yh)) if (lo is not None or hi is not None) else math.nan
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
    duration: float = 100.0,
    dt: float = 1e-3,
    warmup: float = 2.0,
    wk: str = "iso2631",
    road_cutoff: float = DEFAULT_CUTOFF,
    contact_loss: bool = False,
    envelope: bool = False,
    awz_limit: float = COMFORT_LIMIT_M_S2,
    dtype: str = "float32",
    max_iter: int = 30,
    chunk_seeds: int = 32,
    calibrate: bool = True,
    out=None,
    label: str | None = None,
    batch_size: int = 128,
    workers: int | None = None,
    progress: bool = True,
    process_index: int = 0,
    process_count: int = 1,
) -> "CutoffResult":
    """Cut-off roughness per speed and road seed (the report's Table 10, by Monte Carlo).

    **Arguments** (SI): ``vehicle`` a FullCar or QuarterCar; ``speeds`` (m/s; default the
    report's 10-140 km/h); ``seeds`` N road seeds from ``seed``; ``tol``: relative width of
    the final bracket in Gd (0.01 = 1 %); ``gd_start``: first Gd (m^3), scalar or one per
    speed (default ``START_GD_M3 * START_SPEED_M_S / u``); ``duration``, ``dt``, ``warmup``
    (s), ``wk``, ``road_cutoff`` (shape-filter cut-off, cycles/m), ``contact_loss``,
    ``envelope``, ``awz_limit`` (m/s^2), ``dtype``: as ``simulate``; ``max_iter``: simulations per
    column at most; ``chunk_seeds``: seeds per chunk; ``out``: folder for the chunk files
    and the arguments (resume); ``label``: name of the vehicle recorded with the arguments;
    ``batch_size``, ``workers``: passed to ``simulate`` (they do not change results);
    ``progress``: progress bar on stderr; ``process_index``/``process_count``: run only the
    chunks c with c % process_count == process_index (several hosts, shared folder).

    Returns a ``CutoffResult`` (for a partial process, only its chunks plus the finished
    chunks found in ``out``; ``complete`` tells whether every chunk is there).
    """
    from ..vehicle import check_vehicle

    check_vehicle(vehicle)
    speeds = _speeds(np.asarray(REPORT_SPEEDS_KMH) / 3.6 if speeds is None else speeds)
    seed_ids = _seed_ids(seeds, seed)
    tol = float(tol)
    if not (math.isfinite(tol) and 1e-6 <= tol <= 1.0):
        raise InputError(f"tol must be a number in [1e-06, 1] (relative, in Gd); got {tol!r}")
    max_iter = check_int("max_iter", max_iter, lo=2)
    chunk_seeds = check_int("chunk_seeds", chunk_seeds)
    batch_size = check_int("batch_size", batch_size)
    process_index, process_count = _check_process(process_index, process_count)
    sim_kw = _sim_kwargs(duration, dt, warmup, wk, road_cutoff, contact_loss, envelope, awz_limit, dtype)
    if gd_start is None:
        g0 = START_GD_M3 * START_SPEED_M_S / speeds
    else:
        g0 = np.broadcast_to(np.asarray(check_positive("gd_start", gd_start, "m^3"), dtype=float), speeds.shape)
    g0 = np.clip(g0, GD_MIN_M3, GD_MAX_M3)

    args = dict(
        kind="cutoff", vehicle=vehicle_signature(vehicle), speeds_m_s=speeds, n_seeds=len(seed_ids),
        seed=int(seed_ids[0]), tol=tol, gd_start_m3=g0, max_iter=max_iter, chunk_seeds=chunk_seeds,
        calibrate=bool(calibrate),
        search=dict(slope0=SLOPE0, slope_range=SLOPE_RANGE, max_step=MAX_STEP, close=CLOSE,
                    gd_min=GD_MIN_M3, gd_max=GD_MAX_M3),
        **sim_kw,
    )
    plan, folder, done, mine, bar = _resume(out, args, label, len(seed_ids), chunk_seeds,
                                            process_index, process_count, "cutoff", progress)

    n_speeds = speeds.size
    n_corners = 4 if type(vehicle).__name__ == "FullCar" else 1
    n_dev = _n_devices()
    chunk_cols = n_speeds * chunk_seeds
    width = min(batch_size * n_dev, -(-chunk_cols // n_dev) * n_dev)  # columns per compiled batch
    sim_kw_run = dict(sim_kw, batch_size=width // n_dev, workers=workers)
    n_workers = max(1, workers or max(1, (os.cpu_count() or 1) // n_dev))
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
                        data = _finish_chunk(entry[0], n_speeds, entry[2], n_corners, max_iter)
                        if folder is not None:
                            folder.save(col.chunk, data)
                        done[col.chunk] = data
                        n_computed += 1
                        del pending[col.chunk]
                        if col.chunk == 0 and calibrate:
                            calib = _calibration(data, np.log(g0))
                        bar.update(len(done))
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
                cols = [_Column(c, i, j, speeds[i], int(seed_ids[a + j]), float(x0[i]), float(s0[i]))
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
            metrics, violation, failed = _simulate_columns(
                vehicle, [c.speed for c in active], np.exp(xs), [c.seed for c in active], sim_kw_run, width
            )
            n_calls += 1
            n_batches = -(-len(active) // width)
            n_cols_total += n_batches * width
            n_rounds += -(-n_batches // n_workers)
            terms = margins(metrics, vehicle, awz_limit)
            m = np.max(terms, axis=-1)
            m = np.where(failed | ~np.isfinite(m), np.inf, m)
            for k, col in enumerate(active):
                col.xs.append(float(xs[k]))
                col.ys.append(float(np.log(m[k])) if m[k] > 0 else -math.inf)
                col.recs.append(_column_record(metrics, violation, failed, terms, k))
    finally:
        bar.close()
    wall = time.perf_counter() - t_start
    return CutoffResult._from_chunks(
        dict(args, label=label), plan, done, speeds, vehicle,
        run=dict(wall_s=wall, simulate_calls=n_calls, columns_simulated=n_cols_total, batch_width=width,
                 batch_rounds=n_rounds, workers=n_workers,
                 devices=n_dev, process_index=process_index, process_count=process_count,
                 chunks_computed=n_computed),
        calibration=None if calib is None else dict(gd_start_m3=np.exp(calib[0]), slope0=calib[1]),
    )


def wilson_interval(k, n, z: float = 1.96):
    """Wilson score interval of a binomial proportion k / n (arrays), (lo, hi), probabilities
    in [0, 1]; ``z`` the normal quantile (1.96: 95 %). NaN where n = 0."""
    k, n = np.asarray(k, dtype=float), np.asarray(n, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / n
        den = 1 + z**2 / n
        centre = (p + z**2 / (2 * n)) / den
        half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / den
    return np.where(n > 0, np.clip(centre - half, 0, 1), np.nan), np.where(n > 0, np.clip(centre + half, 0, 1), np.nan)


def _mean_sem(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan
    return float(np.mean(x)), (float(np.std(x, ddof=1) / math.sqrt(x.size)) if x.size > 1 else 0.0)


@dataclasses.dataclass
class CutoffResult:
    """Per-seed cut-offs of a ``cutoff_study``: arrays (n_speeds, n_seeds[, ...]).

    ``gd_cutoff``: largest simulated Gd with no constraint broken (m < 1), m^3;
    ``gd_broken``: the smallest simulated Gd that broke one (<= gd_cutoff (1 + tol) when
    converged); ``gd_root``: log-log interpolation of m = 1 between them; ``n_sims``:
    simulations of that column; ``status``: index into ``STATUS``; ``binding``: index into
    ``MARGIN_TERMS`` of the largest term at ``gd_broken``; ``violation_hi``: simulate's first
    constraint broken there; ``terms_lo``/``terms_hi``: the margin terms at both ends;
    ``power_mean_lo``/``power_rms_lo``: per-corner damper power at ``gd_cutoff`` (W);
    ``history_gd``/``history_margin``: every point of the search (NaN-padded).
    Columns of chunks that are not finished (another process, or interrupted) are NaN and
    listed in ``missing_chunks``.
    """

    args: dict
    speeds_m_s: np.ndarray
    seeds: np.ndarray
    data: dict
    missing_chunks: list
    corners: tuple
    run: dict
    calibration: dict | None = None

    @classmethod
    def _from_chunks(cls, args, plan, done, speeds, vehicle, run, calibration=None):
        n_seeds = plan[-1][2]
        n_corners = 4 if type(vehicle).__name__ == "FullCar" else 1
        template = _finish_chunk([], speeds.size, n_seeds, n_corners, args["max_iter"])
        template["seeds"] = np.arange(args["seed"], args["seed"] + n_seeds)
        template["status"][:] = -1
        missing = []
        for c, a, b in plan:
            if c not in done:
                missing.append(c)
                continue
            for k, v in done[c].items():
                if k == "seeds":
                    template[k][a:b] = v
                else:
                    template[k][:, a:b] = v
        seeds = template.pop("seeds")
        corners = ("FL", "FR", "RL", "RR") if n_corners == 4 else ("Q",)
        return cls(args=args, speeds_m_s=np.asarray(speeds), seeds=seeds, data=template, missing_chunks=missing,
                   corners=corners, run=run, calibration=calibration)

    def __getattr__(self, name):
        data = self.__dict__.get("data")
        if data is not None and name in data:
            return data[name]
        raise AttributeError(name)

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
        return self.data["status"] == STATUS.index("converged")

    def power_axles(self, rms: bool = False):
        """(front, rear) damper power per seed at the cut-off, (n_speeds, n_seeds) each (W)."""
        return _axle_means(self.data["power_rms_lo" if rms else "power_mean_lo"])

    def break_probability(self, gd, z: float = 1.96):
        """P(a constraint is broken within the run | Gd, u) from the per-seed cut-offs.

        A seed is counted broken at Gd iff Gd >= its ``gd_root`` (exact, for m monotone in Gd,
        wherever Gd is outside that seed's final bracket [gd_cutoff, gd_broken]). Seeds broken
        at the lower search bound count as always broken, unbroken at the upper as never.
        Returns ``(p, lo, hi, n)``: shape (n_speeds, len(gd)), Wilson ``z`` intervals, seeds used.
        """
        gd = np.atleast_1d(np.asarray(gd, dtype=float))
        st = self.data["status"]
        use = np.isin(st, [STATUS.index(s) for s in ("converged", "no_break", "broken_at_min")])
        root = np.where(st == STATUS.index("no_break"), np.inf, self.data["gd_root"])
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
            g = self.data["gd_cutoff"][i][ok]
            gr = self.data["gd_root"][i][ok]
            counts = {t: int(np.sum(self.data["binding"][i][ok] == k)) for k, t in enumerate(MARGIN_TERMS)}
            n_ok = int(np.sum(ok))
            pf, pf_se = _mean_sem(front[i][ok])
            pr, pr_se = _mean_sem(rear[i][ok])
            prf, prf_se = _mean_sem(front_rms[i][ok])
            prr, prr_se = _mean_sem(rear_rms[i][ok])
            mean = float(np.mean(g)) if n_ok else math.nan
            pct = np.percentile(g, [5, 50, 95]) if n_ok else [math.nan] * 3
            binding = max(counts, key=counts.get) if n_ok else None
            st = self.data["status"][i]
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
                sims_per_seed_mean=float(np.mean(self.data["n_sims"][i][st >= 0])) if np.any(st >= 0) else math.nan,
                sims_per_seed_max=int(np.max(self.data["n_sims"][i][st >= 0])) if np.any(st >= 0) else 0,
                non_monotone_seeds=int(np.sum(self.data["non_monotone"][i] > 0)),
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
        st = self.data["status"]
        return float(np.mean(self.data["n_sims"][st >= 0])) if np.any(st >= 0) else math.nan

    def sims_per_seed(self) -> float:
        """Simulations per road seed, all speeds together (the study's cost per seed)."""
        st = self.data["status"]
        n_seeds = np.sum(np.any(st >= 0, axis=0))
        return float(np.sum(self.data["n_sims"]) / max(n_seeds, 1))

    def to_json(self) -> dict:
        """The ``cutoff.json`` document: arguments, cost, calibration and ``summary()`` (SI units,
        named in the keys)."""
        return _json_safe(dict(
            study="cutoff", args=self.args, complete=self.complete, missing_chunks=self.missing_chunks,
            sims_per_seed=self.sims_per_seed(), sims_per_column=self.sims_per_column(), run=self.run,
            calibration=self.calibration, speeds=self.summary(),
        ))


# --------------------------------------------------------------------------------------
# sweep study


def sweep_study(
    vehicle,
    speeds,
    gds,
    *,
    seeds: int = 64,
    seed: int = 0,
    duration: float = 100.0,
    dt: float = 1e-3,
    warmup: float = 2.0,
    wk: str = "iso2631",
    road_cutoff: float = DEFAULT_CUTOFF,
    contact_loss: bool = False,
    envelope: bool = False,
    awz_limit: float = COMFORT_LIMIT_M_S2,
    dtype: str = "float32",
    chunk_seeds: int = 32,
    out=None,
    label: str | None = None,
    batch_size: int = 128,
    workers: int | None = None,
    progress: bool = True,
    process_index: int = 0,
    process_count: int = 1,
) -> "SweepResult":
    """Simulate every (speed, roughness) of a grid over the same road seeds.

    ``speeds`` (m/s) and ``gds`` (m^3) are lists; the other arguments as ``cutoff_study``.
    Each chunk (``chunk_seeds`` seeds for the whole grid) is one ``simulate`` call with
    P = len(speeds) * len(gds) parameter sets; finished chunks are written to ``out`` and a
    re-run resumes.
    """
    from ..vehicle import check_vehicle

    check_vehicle(vehicle)
    speeds = _speeds(speeds)
    gds = np.atleast_1d(np.asarray(check_positive("gd", gds, "m^3"), dtype=float))
    if gds.ndim != 1 or len(set(gds.tolist())) != gds.size:
        raise InputError(f"roughness values must be a list of distinct values (m^3); got {gds.tolist()}")
    seed_ids = _seed_ids(seeds, seed)
    chunk_seeds = check_int("chunk_seeds", chunk_seeds)
    batch_size = check_int("batch_size", batch_size)
    process_index, process_count = _check_process(process_index, process_count)
    sim_kw = _sim_kwargs(duration, dt, warmup, wk, road_cutoff, contact_loss, envelope, awz_limit, dtype)
    args = dict(kind="sweep", vehicle=vehicle_signature(vehicle), speeds_m_s=speeds, gd_m3=gds,
                n_seeds=len(seed_ids), seed=int(seed_ids[0]), chunk_seeds=chunk_seeds, **sim_kw)
    plan, folder, done, mine, bar = _resume(out, args, label, len(seed_ids), chunk_seeds,
                                            process_index, process_count, "sweep", progress)
    S, G = np.meshgrid(speeds, gds, indexing="ij")
    shape = S.shape
    t0 = time.perf_counter()
    try:
        for c, a, b in mine:
            ids = seed_ids[a:b]
            n = b - a
            sp = np.repeat(S.ravel(), n)
            gg = np.repeat(G.ravel(), n)
            ss = np.tile(ids, S.size)
            metrics, violation, failed = _simulate_columns(
                vehicle, sp, gg, ss, dict(sim_kw, batch_size=batch_size, workers=workers), 1
            )
            terms = margins(metrics, vehicle, awz_limit)
            rs = lambda x: x.reshape(shape + (n,) + x.shape[1:])  # noqa: E731
            data = dict(
                seeds=ids,
                power_mean=rs(metrics["power_mean_W"]), power_rms=rs(metrics["power_rms_W"]),
                xi_max=rs(np.max(metrics["xi_max"], axis=-1)), awz=rs(metrics["awz_m_s2"][:, 0]),
                terms=rs(terms), violation=rs(np.where(failed, "failed", violation).astype("<U8")), failed=rs(failed),
            )
            if folder is not None:
                folder.save(c, data)
            done[c] = data
            bar.update(len(done))
    finally:
        bar.close()
    n_corners = 4 if type(vehicle).__name__ == "FullCar" else 1
    return SweepResult._from_chunks(dict(args, label=label), plan, done, speeds, gds, n_corners,
                                    run=dict(wall_s=time.perf_counter() - t0, chunks_computed=len(mine),
                                             devices=_n_devices(), process_index=process_index,
                                             process_count=process_count))


@dataclasses.dataclass
class SweepResult:
    """Per-seed metrics of a ``sweep_study``: arrays (n_speeds, n_gd, n_seeds[, ...]).

    ``power_mean``/``power_rms`` per corner (W), ``xi_max`` (max over corners), ``awz`` (CoG,
    m/s^2), ``terms`` (the margin terms, ``MARGIN_TERMS``), ``violation``, ``failed``.
    """

    args: dict
    speeds_m_s: np.ndarray
    gd_m3: np.ndarray
    seeds: np.ndarray
    data: dict
    missing_chunks: list
    run: dict

    @classmethod
    def _from_chunks(cls, args, plan, done, speeds, gds, n_corners, run):
        n = plan[-1][2]
        shp = (speeds.size, gds.size, n)
        data = dict(
            power_mean=np.full(shp + (n_corners,), np.nan), power_rms=np.full(shp + (n_corners,), np.nan),
            xi_max=np.full(shp, np.nan), awz=np.full(shp, np.nan), terms=np.full(shp + (4,), np.nan),
            violation=np.full(shp, "missing", dtype="<U8"), failed=np.zeros(shp, bool),
        )
        seeds = np.arange(args["seed"], args["seed"] + n)
        missing = []
        for c, a, b in plan:
            if c not in done:
                missing.append(c)
                continue
            for k, v in done[c].items():
                if k == "seeds":
                    seeds[a:b] = v
                else:
                    data[k][:, :, a:b] = v
        return cls(args=args, speeds_m_s=speeds, gd_m3=gds, seeds=seeds, data=data, missing_chunks=missing, run=run)

    def __getattr__(self, name):
        data = self.__dict__.get("data")
        if data is not None and name in data:
            return data[name]
        raise AttributeError(name)

    @property
    def complete(self) -> bool:
        """True when every chunk of seeds is finished (``missing_chunks`` is empty)."""
        return not self.missing_chunks

    @property
    def ok(self) -> np.ndarray:
        """Runs that were simulated and stayed finite, (n_speeds, n_gd, n_seeds)."""
        return (self.data["violation"] != "missing") & ~self.data["failed"]

    @property
    def margin(self) -> np.ndarray:
        """The margin m (dimensionless, broken iff >= 1) per run, (n_speeds, n_gd, n_seeds)."""
        return np.max(self.data["terms"], axis=-1)

    def power_axles(self, rms: bool = False):
        """(front, rear) power per damper, per seed (n_speeds, n_gd, n_seeds), W."""
        return _axle_means(self.data["power_rms" if rms else "power_mean"])

    def break_probability(self, z: float = 1.96):
        """P(m >= 1) at each grid point: (p, lo, hi, n), shapes (n_speeds, n_gd)."""
        ok = self.ok
        k = np.sum((self.margin >= 1.0) & ok, axis=-1)
        n = np.sum(ok, axis=-1)
        lo, hi = wilson_interval(k, n, z)
        with np.errstate(invalid="ignore"):
            return k / n, lo, hi, n

    def axle_stats(self, rms: bool = False):
        """Mean and standard error over seeds of the front and rear damper power, (n_speeds, n_gd) each."""
        ok = self.ok
        out = []
        for x in self.power_axles(rms):
            x = np.where(ok, x, np.nan)
            n = np.sum(np.isfinite(x), axis=-1)
            with np.errstate(invalid="ignore", divide="ignore"):
                mu = np.nanmean(x, axis=-1) if np.any(n) else np.full(n.shape, np.nan)
                sd = np.nanstd(x, axis=-1, ddof=1) if np.all(n > 1) else np.full(n.shape, np.nan)
            out.append((mu, sd / np.sqrt(np.maximum(n, 1))))
        return out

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
        """One row per (speed, gd): power per damper (mean, sem), RMS power, P(broken), margins."""
        (pf, pf_se), (pr, pr_se) = self.axle_stats()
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
                ))
        return rows

    def to_json(self) -> dict:
        """The ``sweep.json`` document: arguments, ``rows()`` and the speed fits (SI units,
        named in the keys; k in W/(m/s))."""
        fits = self.speed_fits()
        return _json_safe(dict(
            study="sweep", args=self.args, complete=self.complete, missing_chunks=self.missing_chunks, run=self.run,
            grid=self.rows(),
            speed_fit={ax: [dict(gd_m3=float(g), k_W_per_m_s=float(k[j]), r2=float(r2[j])) for j, g in enumerate(self.gd_m3)]
                       for ax, (k, r2) in fits.items()},
        ))


# --------------------------------------------------------------------------------------
# output files (CSV + JSON + figures)


def _json_safe(obj):
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _json_safe(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(float(obj)) else None
    return obj


def _csv_text(header, rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow(["" if (isinstance(v, float) and not math.isfinite(v)) else (f"{v:.6g}" if isinstance(v, float) else v)
                    for v in r])
    return buf.getvalue()


CUTOFF_CSV_COLUMNS = (
    "speed_kmh", "n_converged", "gd_cutoff_mean_m3", "gd_cutoff_std_m3", "gd_cutoff_p5_m3", "gd_cutoff_p50_m3",
    "gd_cutoff_p95_m3", "iso_class", "binding", "binding_xi", "binding_awz", "binding_stroke_compression",
    "binding_stroke_extension", "power_front_W", "power_front_sem_W", "power_rear_W", "power_rear_sem_W",
    "power_rms_front_W", "power_rms_rear_W", "sims_per_seed_mean", "report_gd_max_m3", "report_gd_max_iso_m3",
    "report_iso_class", "report_power_front_W", "report_power_rear_W",
)


def default_probability_grid(result: CutoffResult, n: int = 60) -> np.ndarray:
    """n log-spaced roughness values Gd(n0), m^3, spanning the per-seed cut-offs (x1/1.5 to
    x1.5; 1e-6 to 1e-3 m^3 when none converged): the grid of ``break_probability.csv``."""
    g = result.data["gd_root"][np.isfinite(result.data["gd_root"]) & (result.data["gd_root"] > 0)]
    if g.size == 0:
        return np.geomspace(1e-6, 1e-3, n)
    return np.geomspace(g.min() / 1.5, g.max() * 1.5, n)


def write_cutoff_outputs(result: CutoffResult, out, figures: bool = True) -> list[Path]:
    """``cutoff.json``, ``cutoff.csv`` (Table 10 and the report's values), ``cutoff_seeds.csv``,
    ``break_probability.csv`` and the figures, in folder ``out`` (each written atomically)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    rows = result.summary()
    doc = result.to_json()
    _atomic_text(out / "cutoff.json", json.dumps(doc, indent=2, allow_nan=False) + "\n")
    written.append(out / "cutoff.json")
    table = []
    for r in rows:
        rep = r.get("report", {})
        bc = r["binding_counts"]
        table.append([r["speed_kmh"], r["n_converged"], r["gd_cutoff_mean_m3"], r["gd_cutoff_std_m3"], r["gd_cutoff_p5_m3"],
                      r["gd_cutoff_p50_m3"], r["gd_cutoff_p95_m3"], r["iso_class"] or "", r["binding"] or "",
                      bc["xi"], bc["awz"], bc["stroke_compression"], bc["stroke_extension"], r["power_front_W"],
                      r["power_front_sem_W"], r["power_rear_W"], r["power_rear_sem_W"], r["power_rms_front_W"],
                      r["power_rms_rear_W"], r["sims_per_seed_mean"], rep.get("gd_max_m3", math.nan),
                      rep.get("gd_max_iso_m3", math.nan), rep.get("iso_class", ""), rep.get("power_front_W", math.nan),
                      rep.get("power_rear_W", math.nan)])
    _atomic_text(out / "cutoff.csv", _csv_text(CUTOFF_CSV_COLUMNS, table))
    written.append(out / "cutoff.csv")
    front, rear = result.power_axles()
    seed_rows = []
    for i, u in enumerate(result.speeds_m_s):
        for j, s in enumerate(result.seeds):
            st = int(result.data["status"][i, j])
            b = int(result.data["binding"][i, j])
            seed_rows.append([float(u * 3.6), int(s), STATUS[st] if st >= 0 else "missing",
                              float(result.data["gd_cutoff"][i, j]), float(result.data["gd_broken"][i, j]),
                              float(result.data["gd_root"][i, j]), float(result.data["margin_lo"][i, j]),
                              float(result.data["margin_hi"][i, j]), MARGIN_TERMS[b] if b >= 0 else "",
                              str(result.data["violation_hi"][i, j]), int(result.data["n_sims"][i, j]),
                              float(front[i, j]), float(rear[i, j])])
    _atomic_text(out / "cutoff_seeds.csv", _csv_text(
        ("speed_kmh", "seed", "status", "gd_cutoff_m3", "gd_broken_m3", "gd_root_m3", "margin_at_cutoff",
         "margin_at_broken", "binding", "first_violation_at_broken", "n_sims", "power_front_W", "power_rear_W"),
        seed_rows))
    written.append(out / "cutoff_seeds.csv")
    grid = default_probability_grid(result)
    p, lo, hi, n = result.break_probability(grid)
    prob_rows = [[float(u * 3.6), float(g), float(p[i, k]), float(lo[i, k]), float(hi[i, k]), int(n[i, k])]
                 for i, u in enumerate(result.speeds_m_s) for k, g in enumerate(grid)]
    _atomic_text(out / "break_probability.csv", _csv_text(
        ("speed_kmh", "gd_m3", "p_broken", "p_broken_lo95", "p_broken_hi95", "n_seeds"), prob_rows))
    written.append(out / "break_probability.csv")
    if figures:
        from ..plots import _plots as plots

        written.append(Path(plots.plot_cutoff(result.speeds_m_s, rows, out / "cutoff.png")))
        written.append(Path(plots.plot_break_probability(result.speeds_m_s, grid, p, lo, hi, out / "break_probability.png")))
    return written


def write_sweep_outputs(result: SweepResult, out, figures: bool = True, cutoff_gd=None) -> list[Path]:
    """``sweep.json``, ``sweep.csv`` and the figures (Figs. 20-22 when the grid allows) in ``out``.

    ``cutoff_gd``: roughness per speed (m^3) above which the power curves are drawn faint, as
    the report's curves end at the cut-off; default: the largest grid Gd with P(broken) < 0.5.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    doc = result.to_json()
    _atomic_text(out / "sweep.json", json.dumps(doc, indent=2, allow_nan=False) + "\n")
    written.append(out / "sweep.json")
    rows = result.rows()
    header = list(rows[0]) if rows else []
    _atomic_text(out / "sweep.csv", _csv_text(header, [[r[k] for k in header] for r in rows]))
    written.append(out / "sweep.csv")
    if figures:
        from ..plots import _plots as plots

        (pf, pf_se), (pr, pr_se) = result.axle_stats()
        p, lo, hi, _ = result.break_probability()
        if cutoff_gd is None:  # end each curve where most seeds break, as the report's figures end at the cut-off
            below = np.where(p < 0.5, result.gd_m3[None, :], -np.inf)
            cutoff_gd = np.max(below, axis=1)
        if result.gd_m3.size >= 2:
            written.append(Path(plots.plot_power_vs_roughness(result.speeds_m_s, result.gd_m3, pf, pf_se,
                                                              out / "power_front_vs_roughness.png", axle="front",
                                                              cutoff_gd=cutoff_gd)))
            written.append(Path(plots.plot_power_vs_roughness(result.speeds_m_s, result.gd_m3, pr, pr_se,
                                                              out / "power_rear_vs_roughness.png", axle="rear",
                                                              cutoff_gd=cutoff_gd)))
            written.append(Path(plots.plot_break_probability(result.speeds_m_s, result.gd_m3, p, lo, hi,
                                                             out / "break_probability.png", markers=True)))
        if result.speeds_m_s.size >= 2:
            fits = result.speed_fits()
            written.append(Path(plots.plot_power_vs_speed(result.speeds_m_s, result.gd_m3, (pf, pf_se), (pr, pr_se),
                                                          (fits["front"][0], fits["rear"][0]), out / "power_vs_speed.png")))
    return written


def quarter_car_power(speed, gd, tyre_rate):
    """The quarter-car law pi^2 n0^2 Gd u k_t (W), for reference lines: ``speed`` u in m/s,
    ``gd`` Gd(n0) in m^3, ``tyre_rate`` k_t in N/m."""
    return math.pi**2 * N0**2 * np.asarray(gd) * np.asarray(speed) * np.asarray(tyre_rate)

