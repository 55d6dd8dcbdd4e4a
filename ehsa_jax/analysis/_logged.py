"""Logged vehicle data (the report's section 8): stroke, accelerations, speed -> damper
velocity, force, power, histograms and ISO 2631 a_wz, and the comparison with the simulator.

**Log format** (CSV): one header line, then one row per sample; comma or semicolon separated
(detected from the header); '#' lines are comments. A column is recognised by its name, with
an optional unit in brackets or parentheses, e.g. ``stroke_FL [mm]`` or ``speed (km/h)``:

=================================  ===========================================  ==================
name (case-insensitive)            quantity                                     units accepted
=================================  ===========================================  ==================
``t``, ``time``                    time, possibly irregular or with gaps        s (default), ms
``stroke_FL`` .. ``stroke_RR``     suspension stroke, compression positive      m (default), mm
``wheel_acc_FL`` .. ``_RR``        wheel vertical acceleration                  m/s^2 (default), g
``chassis_acc``                    chassis vertical acceleration                m/s^2 (default), g
``speed``                          vehicle speed                                m/s (default), km/h
=================================  ===========================================  ==================

Other names can be mapped with ``columns={"my name": "stroke_FL", ...}``. Accelerations may
include gravity (a constant offset): the mean over the segment is removed before weighting
(the report's eq16/eq17 fits pass DC, only the ISO filter's band-limiting high pass blocks it). Stroke is taken at the damper unless
``stroke_at="wheel"`` (then divided by the motion ratio).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import re
import warnings
from pathlib import Path

import numpy as np

from scipy.signal import savgol_filter

from .._constants import FULL_CORNERS, GRAVITY, MAX_BINS, WK_KINDS
from .._io import write_csv
from .._limits import check_memory, check_steps
from .._validate import InputError, check_choice, check_finite, check_int, check_positive
from ..comfort import awz_from_signal
from ..vehicle import FullCar, check_vehicle

_UNITS = {
    "t": {"s": 1.0, "ms": 1e-3},
    "stroke": {"m": 1.0, "mm": 1e-3},
    "acc": {"m/s^2": 1.0, "m/s2": 1.0, "ms^-2": 1.0, "g": GRAVITY},  # standard gravity, m/s^2
    "speed": {"m/s": 1.0, "km/h": 1 / 3.6, "kmh": 1 / 3.6},
}
ROLES = ("t", "speed", "chassis_acc") + tuple(f"stroke_{c}" for c in FULL_CORNERS) + tuple(
    f"wheel_acc_{c}" for c in FULL_CORNERS
)


def _kind(role: str) -> str:
    return "stroke" if role.startswith("stroke") else "acc" if "acc" in role else role


@dataclasses.dataclass
class Log:
    """A log on its original (possibly irregular) time base, SI units: ``t`` in s and
    ``data[role]`` arrays of the same length (stroke in m, accelerations in m/s^2, speed in m/s)."""

    t: np.ndarray
    data: dict[str, np.ndarray]
    source: str = ""


def read_log(path: str | Path, columns: dict[str, str] | None = None) -> Log:
    """Read a CSV log (format in the module docstring); bad files raise InputError naming the
    line and column."""
    path = Path(path)
    if path.exists() and not path.is_file():  # a folder, a device (/dev/zero: read forever), a FIFO
        raise InputError(f"log file {str(path)!r} is not a regular file")
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark is not part of the header
    except OSError as e:
        raise InputError(f"log file {str(path)!r} cannot be read: {e.strerror}") from None
    except UnicodeDecodeError as e:
        raise InputError(f"log file {str(path)!r} is not UTF-8 text (byte {e.start}: {e.object[e.start:e.start + 1]!r}); "
                         "save it as UTF-8 CSV") from None
    return parse_log(text, columns, source=str(path))


def parse_log(text: str, columns: dict[str, str] | None = None, source: str = "log") -> Log:
    """Parse the text of a CSV log (format in the module docstring) into a ``Log`` in SI units
    (t in s, stroke in m, accelerations in m/s^2, speed in m/s); ``columns`` maps other column
    names to roles; ``source`` names the log in error messages."""
    if not isinstance(text, str):
        raise InputError(f"{source}: the log text must be a str; got {type(text).__name__}")
    text = text.removeprefix("\ufeff")  # a UTF-8 byte-order mark read as text
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{source}: empty file (no header line)")
    head_no, header = lines[0]
    delim = ";" if header.count(";") > header.count(",") else ","
    names = next(csv.reader(io.StringIO(header), delimiter=delim))
    mapping = {k.strip().lower(): v for k, v in (columns or {}).items()}
    roles, scales = [], []
    for j, raw in enumerate(names):
        m = re.fullmatch(r"\s*([^\[\(]+?)\s*(?:[\[\(]\s*([^\]\)]*)\s*[\]\)])?\s*", raw)
        name, unit = (m.group(1), (m.group(2) or "").strip().lower()) if m else (raw.strip(), "")
        key = name.lower()
        role = mapping.get(key) or mapping.get(raw.strip().lower())
        if role is None:
            role = {"time": "t", "t_s": "t", "speed_m_s": "speed"}.get(key, key)
            role = next((r for r in ROLES if r.lower() == role), None)
        if role is None:
            roles.append(None)
            scales.append(1.0)
            continue
        if role not in ROLES:
            raise InputError(f"{source}: column mapping names unknown quantity {role!r}; allowed {', '.join(ROLES)}")
        units = _UNITS[_kind(role)]
        if unit and unit not in units:
            raise InputError(
                f"{source}: line {head_no}, column {j + 1} ({raw.strip()!r}): unit {unit!r} not one of {', '.join(units)}"
            )
        roles.append(role)
        scales.append(units[unit] if unit else next(iter(units.values())))
    if "t" not in roles:
        raise InputError(f"{source}: missing time column (named 't' or 'time'); header was {header.strip()!r}")
    if len([r for r in roles if r]) < 2:
        raise InputError(f"{source}: no data columns recognised besides time; allowed {', '.join(ROLES[1:])}")
    rows = []
    for line_no, ln in lines[1:]:
        cells = next(csv.reader(io.StringIO(ln), delimiter=delim))
        if len(cells) != len(names):
            raise InputError(f"{source}: line {line_no}: {len(cells)} cells, header has {len(names)}")
        row = []
        for j, (cell, role) in enumerate(zip(cells, roles)):
            if role is None:
                continue
            try:
                value = float(cell)
            except ValueError:
                raise InputError(f"{source}: line {line_no}, column {j + 1} ({names[j].strip()!r}): not a number: {cell!r}") from None
            if not math.isfinite(value):
                raise InputError(f"{source}: line {line_no}, column {j + 1} ({names[j].strip()!r}): not finite: {cell!r}")
            row.append(value)
        rows.append(row)
    if len(rows) < 8:
        raise InputError(f"{source}: only {len(rows)} data rows; need at least 8")
    arr = np.asarray(rows)
    used = [(r, s) for r, s in zip(roles, scales) if r]
    data = {r: arr[:, k] * s for k, (r, s) in enumerate(used)}
    t = data.pop("t")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        line_no = lines[1 + bad[0] + 1][0]
        raise InputError(f"{source}: line {line_no}: time is not strictly increasing ({t[bad[0]]:g} s then {t[bad[0] + 1]:g} s)")
    return Log(t=t, data=data, source=source)


def resample(log: Log, rate_hz: float | None = None, segment: tuple[float, float] | None = None):
    """Uniform grid (linear interpolation) at ``rate_hz`` (default: 1 / median interval) over
    ``segment`` (t0, t1) s. Returns (t, data, dt, gaps) with gaps the intervals longer than 5
    median intervals (s)."""
    _check_log(log)
    dts = np.diff(log.t)
    if rate_hz is not None:
        check_positive("rate_hz", rate_hz, "Hz")
    dt = 1.0 / float(rate_hz) if rate_hz is not None else float(np.median(dts))
    if segment is None:
        t0, t1 = log.t[0], log.t[-1]
    else:
        check_finite("segment", segment)
        if np.shape(segment) != (2,):
            raise InputError(f"segment must be (t0, t1) in s; got {segment!r}")
        t0, t1 = (float(x) for x in segment)
    if not (log.t[0] <= t0 < t1 <= log.t[-1]):
        raise InputError(f"segment must satisfy {log.t[0]:g} <= t0 < t1 <= {log.t[-1]:g} s; got {t0:g}:{t1:g}")
    n = (t1 - t0) / dt + 1
    check_steps(f"rate_hz = {1.0 / dt:g} Hz", n, f"the resampled segment ({t1 - t0:g} s at {1.0 / dt:g} Hz)",
                "lower rate_hz or shorten the segment")
    check_memory(f"resampling {t1 - t0:g} s of log at {1.0 / dt:g} Hz", {
        "resampled series": (n * (len(log.data) + 1) * 8.0 * SERIES_COPIES, f"rate_hz = {1.0 / dt:g} Hz")},
        "lower rate_hz or shorten the segment")
    median = float(np.median(dts))
    if dt > 1.5 * median:
        warnings.warn(
            f"resampling at {1.0 / dt:g} Hz, below the log's {1.0 / median:g} Hz: linear interpolation does not "
            f"filter, so content above {0.5 / dt:g} Hz aliases and derivatives (damper velocity) are smoothed "
            "away; leave rate_hz at the log's rate for the analysis", stacklevel=2)
    t = np.arange(t0, t1 + 0.5 * dt, dt)
    t = t[t <= t1]
    data = {k: np.interp(t, log.t, v) for k, v in log.data.items()}
    gaps = [(float(log.t[i]), float(log.t[i + 1])) for i in np.flatnonzero(dts > 5 * np.median(dts))]
    return t, data, dt, gaps


SERIES_COPIES = 10
"""Float64 arrays per resampled column while a log is analysed: the interpolated column, the
differentiator's output and work arrays, force and power, the Wk filter's (measured 8.1)."""


def _check_log(log) -> None:
    """InputError unless ``log`` is a ``Log`` with strictly increasing finite times and finite
    data columns of the same length (a ``Log`` built by hand is not checked by ``parse_log``)."""
    if not isinstance(log, Log):
        raise InputError(f"log must be a Log (read_log / parse_log); got {type(log).__name__}")
    name = log.source or "log"
    check_finite(f"{name}: time t", log.t)
    t = np.asarray(log.t, dtype=float)
    if t.ndim != 1 or t.size < 8:
        raise InputError(f"{name}: time t must be 1-D with at least 8 samples; got shape {t.shape}")
    if np.any(np.diff(t) <= 0):
        raise InputError(f"{name}: time t must be strictly increasing")
    for role, x in log.data.items():
        if role not in ROLES:
            raise InputError(f"{name}: unknown column role {role!r}; allowed {', '.join(ROLES)}")
        arr = np.asarray(x) if np.ndim(x) else None
        if arr is None or arr.shape != t.shape:
            raise InputError(f"{name}: column {role} must have one value per time sample ({t.size}); "
                             f"got shape {np.shape(x)}")
        if np.issubdtype(arr.dtype, np.number) and not np.all(np.isfinite(arr)):
            bad = int(np.flatnonzero(~np.isfinite(arr))[0])
            raise InputError(f"{name}: column {role} is not finite at t = {t[bad]:g} s (sample {bad}): {arr[bad]!r}")
        check_finite(f"{name}: column {role}", arr)


def savgol_derivative(x: np.ndarray, dt: float, window_s: float = 0.012, order: int = 3) -> np.ndarray:
    """Smoothing differentiator: the derivative of a local least-squares polynomial
    (Savitzky-Golay, ``scipy.signal.savgol_filter``) of ``order`` over a centred window of
    ``window_s`` seconds; ``x`` sampled every ``dt`` s, result in units of x per s.

    Noise is suppressed above roughly 1/window_s Hz while the slope of content well below
    passes unchanged (a cubic over 12 ms keeps 30 Hz wheel hop within 0.5 %); within half a
    window of either end the value of the nearest full window's centre is held.
    """
    half = max(order // 2 + 1, int(round(window_s / dt / 2)))
    if x.size < 2 * half + 1:
        raise InputError(f"record too short for the differentiator: {x.size} samples < {2 * half + 1}")
    with np.errstate(over="ignore", invalid="ignore"):
        try:
            y = savgol_filter(x, 2 * half + 1, order, deriv=1, delta=dt, mode="interp")
        except ValueError:  # the end fits overflowed (numpy's polyfit checks for inf)
            y = np.full_like(np.asarray(x, dtype=float), np.nan)
    y[:half] = y[half]
    y[-half:] = y[-half - 1]
    return y


@dataclasses.dataclass
class Analysis:
    """Results of ``analyse``: ``summary`` (JSON-ready, units in the key names) and the
    processed series on the uniform time grid ``t`` (s): ``vd_<corner>`` (m/s), ``fd_<corner>``
    (N), ``power_<corner>`` (W) and ``chassis_acc`` (m/s^2, mean removed)."""

    summary: dict
    t: np.ndarray
    series: dict[str, np.ndarray]

    def to_json(self) -> dict:
        """The JSON document (``summary``: SI units, named in the keys, e.g. ``power_mean_W``)."""
        return self.summary


def analyse(
    log: Log,
    vehicle: FullCar,
    *,
    segment: tuple[float, float] | None = None,
    rate_hz: float | None = None,
    stroke_at: str = "damper",
    window_s: float = 0.012,
    bins: int = 40,
) -> Analysis:
    """Damper velocity (smoothing differentiator), force and power from the vehicle's damper
    maps (motion ratio applied), mean and RMS power, histograms, a_wz of the chassis
    acceleration with every Wk filter, and the average speed, over ``segment`` (t0, t1) in s.

    ``rate_hz``: resampling rate, Hz (default 1 / the median sample interval); ``stroke_at``:
    "damper" or "wheel" (then divided by the motion ratio); ``window_s``: differentiator
    window, s; ``bins``: histogram bins. Summary units: m/s, N, W, m, m/s^2, km/h for
    ``speed_mean_kmh`` (named in the keys).
    """
    _check_log(log)
    if not isinstance(vehicle, FullCar):
        raise InputError(f"vehicle must be a FullCar (the log has four corners); got {type(vehicle).__name__}")
    check_vehicle(vehicle)
    check_choice("stroke_at", stroke_at, ("damper", "wheel"))
    check_positive("window_s", window_s, "s")
    bins = check_int("bins", bins, hi=MAX_BINS)
    t, data, dt, gaps = resample(log, rate_hz, segment)
    series, out = {}, {"source": log.source, "segment_s": [float(t[0]), float(t[-1])], "dt_s": dt,
                       "rate_hz": 1.0 / dt, "gaps_s": gaps, "corners": {}}
    if "speed" in data:
        out["speed_mean_m_s"] = float(np.mean(data["speed"]))
        out["speed_mean_kmh"] = 3.6 * out["speed_mean_m_s"]
    for i, c in enumerate(FULL_CORNERS):
        key = f"stroke_{c}"
        if key not in data:
            continue
        front = i < 2
        mr = float(vehicle.motion_ratio_front if front else vehicle.motion_ratio_rear)
        damper = vehicle.damper_front if front else vehicle.damper_rear
        stroke = data[key] / (mr if stroke_at == "wheel" else 1.0)
        vd = savgol_derivative(stroke, dt, window_s)
        fd = np.asarray(damper.force(vd))
        p = fd * vd
        series.update({f"vd_{c}": vd, f"fd_{c}": fd, f"power_{c}": p})
        for what, x, unit in (("damper velocity", vd, "m/s"), ("damper force", fd, "N")):
            if not np.all(np.isfinite(x)):
                raise InputError(f"{log.source or 'log'}: the {what} at {c} is not finite ({np.sum(~np.isfinite(x))} of "
                                 f"{x.size} samples, {unit}): check the stroke_{c} column and the vehicle's "
                                 f"{'front' if front else 'rear'} damper")
        hv, ev = np.histogram(vd, bins=bins)
        hf, ef = np.histogram(fd, bins=bins)
        out["corners"][c] = {
            "damper_velocity_rms_m_s": float(np.sqrt(np.mean(vd**2))),
            "power_mean_W": float(np.mean(p)),
            "power_rms_W": float(np.sqrt(np.mean(p**2))),
            "force_rms_N": float(np.sqrt(np.mean(fd**2))),
            "stroke_min_m": float(np.min(stroke)),
            "stroke_max_m": float(np.max(stroke)),
            "velocity_histogram": {"edges_m_s": ev.tolist(), "counts": hv.tolist()},
            "force_histogram": {"edges_N": ef.tolist(), "counts": hf.tolist()},
        }
    if "chassis_acc" in data:
        a = data["chassis_acc"] - np.mean(data["chassis_acc"])  # gravity: eq16/eq17 pass DC
        out["chassis_acc_rms_m_s2"] = float(np.std(a))
        skip = min(3.0, 0.25 * (t[-1] - t[0]))
        out["awz_m_s2"] = {k: float(awz_from_signal(a, dt, k, skip_s=skip)) for k in WK_KINDS}
        series["chassis_acc"] = a
    if not out["corners"] and "chassis_acc" not in data:
        raise InputError(f"{log.source}: nothing to analyse: needs stroke_* or chassis_acc columns")
    return Analysis(summary=out, t=t, series=series)


def write_log(path: str | Path, t, columns: dict[str, np.ndarray], units: dict[str, str] | None = None, digits: int = 6):
    """Write a log CSV in the documented format (used for examples and round-trip tests).

    ``t`` in s; ``columns`` role -> values, in SI units unless ``units`` gives a unit (one the
    reader accepts, e.g. "mm", "g", "km/h") written into the header as ``name [unit]``.
    """
    units = units or {}
    names = ["t [s]"] + [f"{k} [{units[k]}]" if k in units else k for k in columns]
    cols = [np.asarray(t)] + [np.asarray(v) for v in columns.values()]
    return write_csv(path, names, ([f"{x:.{digits}g}" for x in row] for row in zip(*cols)))
