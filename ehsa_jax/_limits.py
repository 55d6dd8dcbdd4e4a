"""Memory and time guards: what a request needs, estimated before anything is allocated.

Every entry point that sizes arrays from its inputs (``simulate``, the analysis entry points,
``road.profile``, ``analysis.analyse``) estimates the bytes it needs here and refuses with the
estimate and the limit in the message, instead of growing until the kernel's OOM killer ends
the process. Step counts are bounded by ``MAX_RUN_STEPS`` (32-bit counters in the compiled
program); counts of seeds by ``MAX_SEEDS``.

The limit is ``MEMORY_FRACTION`` of the physical memory (``os.sysconf``), or of the cgroup's
``memory.max`` when that is lower, unless the environment variable ``EHSA_JAX_MEMORY_LIMIT``
gives it in bytes (``"8e9"``, ``"12GiB"``, ``"512M"``). No JAX here: the command line uses it too.

**The model** (bytes; ``f`` the float size, 4 or 8; ``n`` columns = seeds x parameter sets;
``w`` the compiled batch width; ``b`` batches in flight at once, at most the workers; the
constants below were measured on full-car runs, see ``tests/test_api_bad_input.py``):

- seed ids and columns: ``COLUMN_BYTES`` per column and ``BATCH_BYTES`` per batch;
- per-seed results: ``RESULT_VALUES`` values per column and corner as the batches return them
  (f each), plus the float64 metrics, failure flags and first violations of the result;
- the compiled batch's buffers: ``b w f`` times (``CHUNK_VALUES`` per step of a chunk +
  ``HISTORY_VALUES`` per step of road history, wheelbase / speed / dt);
- recorded histories (``record=True``): ``RECORD_VALUES`` values per column, corner and step,
  ``RECORD_COPIES`` times;
- gradients: every batch buffer once per forward tangent, or (reverse mode) each chunk's carry
  with its road history kept for the backward pass.
"""

from __future__ import annotations

import math
import os
import re

import numpy as np

from ._constants import MAX_RUN_STEPS, MAX_SEED, MAX_SEEDS, MEMORY_FRACTION, MEMORY_LIMIT_ENV
from ._validate import InputError, check_int

COLUMN_BYTES = 96
"""Host bytes per column besides its results: the seed id (8), six float64 column arrays of
``_simulate._Columns`` (48) and the road inputs of its batch (keys and four floats, <= 40)."""

BATCH_BYTES = 64 * 1024
"""Bytes per compiled batch of a run besides its columns' (its corner model, Wk filters and road
as device arrays and Python objects; measured ~50 KiB)."""

RESULT_VALUES = 24
"""Values per column and vehicle corner kept for the results: 11 metrics and ~12 running
statistics (sums, extrema, first crossings) per corner as the batches return them (the float
size each), then the float64 metrics and times of the result, counted in ``result_bytes``."""

CHUNK_VALUES = 8
"""Floats per column and time step of a compiled chunk (the wheel inputs of four corners and the
fused road noise, profile and bridge samples; XLA's temporary buffers measured 6.5 per column
and step for 4000-step chunks of the full car)."""

HISTORY_VALUES = 10
"""Floats per column and step of road history (front and bridge samples of two tracks, carried
in and out of each chunk; XLA's temporary buffers measured 8.0 per column and history step)."""

RECORD_VALUES = 13
"""Recorded values per column, corner and step (``record=True``: stroke, xi, damper velocity,
force, power, road, tyre force, wheel acceleration per corner and the 12 body/Wk/state values
of a full car, ~52 for four corners)."""

RECORD_COPIES = 2.5
"""Copies of the recorded histories at the peak (the device output, its concatenation and the
reshaped result on the host; measured 2.2)."""

_SUFFIX = {"": 1, "k": 1e3, "m": 1e6, "g": 1e9, "t": 1e12, "kb": 1e3, "mb": 1e6, "gb": 1e9, "tb": 1e12,
           "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40, "b": 1}


def format_bytes(n: float) -> str:
    """``21.3 GiB``: bytes in binary units with one decimal (B below 1 KiB)."""
    n = float(n)
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n:.0f} B"


def physical_memory() -> int | None:
    """Bytes of physical memory (``os.sysconf``), lowered to the cgroup's ``memory.max`` when it
    is set and lower; None when unknown."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        total = None
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            with open(path) as f:
                text = f.read().strip()
        except OSError:
            continue
        if text.isdigit() and int(text) > 0:
            total = int(text) if total is None else min(total, int(text))
        break
    return total if total and total > 0 else None


def parse_bytes(text: str) -> int:
    """Bytes from ``"8e9"``, ``"12GiB"``, ``"512 M"`` (k/M/G/T decimal, KiB/MiB/GiB/TiB binary)."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([a-zA-Z]*)\s*", str(text))
    if not m or m.group(2).lower() not in _SUFFIX:
        raise InputError(f"{MEMORY_LIMIT_ENV} must be a number of bytes (e.g. 8e9, 12GiB, 512M); got {text!r}")
    value = float(m.group(1)) * _SUFFIX[m.group(2).lower()]
    if not (math.isfinite(value) and value >= 1):
        raise InputError(f"{MEMORY_LIMIT_ENV} must be a positive number of bytes; got {text!r}")
    return int(value)


def memory_limit() -> int:
    """The most bytes one request may need: ``EHSA_JAX_MEMORY_LIMIT`` when set, else
    ``MEMORY_FRACTION`` of ``physical_memory()`` (8 GiB when that is unknown)."""
    env = os.environ.get(MEMORY_LIMIT_ENV, "").strip()
    if env:
        return parse_bytes(env)
    total = physical_memory()
    return int(MEMORY_FRACTION * total) if total else 8 * 2**30


def _source() -> str:
    if os.environ.get(MEMORY_LIMIT_ENV, "").strip():
        return f"set by {MEMORY_LIMIT_ENV}"
    return f"{MEMORY_FRACTION:.0%} of physical memory; set {MEMORY_LIMIT_ENV} (bytes) to change it"


def check_memory(what: str, parts: dict[str, tuple[float, str]], hint: str = "") -> float:
    """The total of ``parts`` ({label: (bytes, argument)}) if within ``memory_limit()``, else
    InputError led by the argument of the largest part (e.g. "seeds = 1000000000", so the
    command line can name its option), the estimate and the limit:
    "seeds = 1000000000: simulate of ... needs about 21.3 GiB of memory, limit 12.0 GiB (...): ..."
    (``what`` the request; ``hint`` what to reduce)."""
    total = float(sum(b for b, _ in parts.values()))
    limit = memory_limit()
    if total <= limit:
        return total
    big = sorted(parts.items(), key=lambda kv: -kv[1][0])
    arg = big[0][1][1]
    detail = ", ".join(f"{label} {format_bytes(b)}" for label, (b, _) in big if b >= 0.01 * total)
    raise InputError(
        f"{arg}: {what} needs about {format_bytes(total)} of memory, limit {format_bytes(limit)} ({_source()}): "
        f"{detail}" + (f"; {hint}" if hint else "")
    )


def check_steps(lead: str, steps: float, what: str, hint: str = "") -> int:
    """``steps`` as an int if at most ``MAX_RUN_STEPS``, else InputError starting with ``lead``
    (the argument and its value, "duration = 1e+09 s"), then ``what`` the steps are."""
    if not (math.isfinite(steps) and steps <= MAX_RUN_STEPS):
        shown = f"{steps:.3g}" if math.isfinite(steps) else "too many"
        raise InputError(f"{lead}: {what} is {shown} time steps; at most 2^30 = {MAX_RUN_STEPS} are allowed"
                         + (f" ({hint})" if hint else ""))
    return int(steps)


def seed_count(seeds, seed=0) -> int:
    """The number of road seeds a ``seeds`` argument asks for (a count or explicit ids, (N,)
    or (P, N)), checked against ``MAX_SEEDS`` and the id range 0 .. 2^32 - 1 without allocating
    the ids."""
    if isinstance(seeds, (bool, str, bytes)) or seeds is None:
        got = f"{type(seeds).__name__} {seeds!r}" if seeds is not None else "None"
        raise InputError(f"seeds must be a count >= 1 or a list of integer ids; got {got[:100]}")
    if isinstance(seeds, (list, tuple)):
        nested = bool(seeds) and isinstance(seeds[0], (list, tuple)) or (bool(seeds) and np.ndim(seeds[0]) > 0)
        shape = (len(seeds), len(seeds[0])) if nested else (len(seeds),)
    else:
        try:
            shape = np.shape(seeds)
        except (TypeError, ValueError):
            raise InputError(f"seeds must be a count >= 1 or a list of integer ids; got {seeds!r}"[:200]) from None
    if shape == ():
        n = check_int("seeds", seeds, lo=1, hi=MAX_SEEDS)
        first = check_int("seed", seed, lo=0)
        if first + n > MAX_SEED:
            raise InputError(f"seed = {first} with seeds = {n}: seed ids must stay below 2^32 = {MAX_SEED}; "
                             f"the last would be {first + n - 1}")
        return n
    n = int(shape[-1])
    if n > MAX_SEEDS:
        raise InputError(f"seeds has {n} ids; at most {MAX_SEEDS} (2^24) per call")
    return n


def result_bytes(n_columns: int, n_points: int, itemsize: int) -> float:
    """Host bytes of the per-column results: the batches' metrics and statistics (``itemsize``)
    and the result's float64 metrics, flags and first violations."""
    return float(n_columns) * n_points * (RESULT_VALUES * itemsize + 3 * 11 * 8) + n_columns * 64.0


def batch_bytes(width: int, chunk: int, history: int, itemsize: int, in_flight: int) -> float:
    """Device bytes of the compiled batches in flight: ``CHUNK_VALUES`` floats per column and
    chunk step plus ``HISTORY_VALUES`` per column and history step."""
    return float(in_flight) * width * itemsize * (CHUNK_VALUES * chunk + HISTORY_VALUES * history)


def record_bytes(n_columns: int, n_points: int, steps: int, itemsize: int) -> float:
    """Bytes of recorded time histories: ``RECORD_COPIES`` copies (device output, host
    concatenation and result) of ``itemsize`` each."""
    return float(n_columns) * n_points * steps * RECORD_VALUES * itemsize * RECORD_COPIES


def run_parts(*, n_columns: int, n_points: int, width: int, chunk: int, history: int, steps: int,
              itemsize: int, in_flight: int, record: bool = False, record_steps: int = 0) -> dict:
    """The parts of a Monte-Carlo run's memory: {label: (bytes, argument)} for ``check_memory``.
    ``steps``: warm-up + measured steps; ``record_steps``: the measured steps kept with ``record``."""
    parts = {
        "seed ids and columns": (float(n_columns) * COLUMN_BYTES + -(-n_columns // width) * BATCH_BYTES, "seeds"),
        "per-seed results": (result_bytes(n_columns, n_points, itemsize), "seeds"),
        "compiled batch buffers": (batch_bytes(width, min(chunk, steps), 0, itemsize, in_flight), "chunk_steps"),
        "road history": (batch_bytes(width, 0, history, itemsize, in_flight), "speed"),
    }
    if record:
        parts["recorded histories"] = (record_bytes(n_columns, n_points, record_steps, itemsize), "duration")
    return parts


def history_steps(delay_max_s: float, dt: float, envelope_steps: int = 0) -> float:
    """Road history a run keeps (as ``road.history_length``, unrounded): the longest rear-wheel
    delay ``delay_max_s`` (s) in steps of ``dt`` (s) plus the contact window."""
    return math.floor(delay_max_s / dt) + envelope_steps + 3 if math.isfinite(delay_max_s / dt) else math.inf


def check_run(what: str, spec, *, n_seeds: int, n_sets: int, n_points: int, delay_max_s: float,
              envelope_steps: float = 0, record: bool = False, in_flight: int | None = None,
              checkpoints: bool = False, tangents: int = 0, speed_min: float | None = None) -> float:
    """Refuse a Monte-Carlo request (``spec`` a ``solve.RunSpec``) whose road history has more
    than ``MAX_RUN_STEPS`` steps or whose estimated memory exceeds ``memory_limit()``; returns
    the estimate (bytes). ``n_points`` the corners of the car; ``delay_max_s`` the longest
    rear-wheel delay wheelbase / speed (s); ``in_flight`` the batches run at once (default: the
    CPU count); ``checkpoints``/``tangents``: a differentiated run (the chunk checkpoints of the
    reverse pass, the forward tangents)."""
    hist = history_steps(delay_max_s, spec.dt, 0) + envelope_steps
    lead = f"speed = {speed_min:.3g} m/s" if speed_min is not None else "speed"
    check_steps(lead, hist, f"the rear-wheel road history wheelbase / speed / dt = {delay_max_s:.4g} s / {spec.dt:g} s"
                + (" plus the contact window" if envelope_steps else ""),
                "raise the speed or shorten the wheelbase")
    hist = -(-int(hist) // 256) * 256
    n_cols = int(n_seeds) * max(1, int(n_sets))
    width = min(spec.batch_size, n_cols)
    n_batches = -(-n_cols // width)
    in_flight = min(n_batches, max(1, in_flight or spec.workers or os.cpu_count() or 1))
    itemsize = 8 if spec.dtype == "float64" else 4
    steps = spec.n_steps + spec.warm_steps
    parts = run_parts(n_columns=n_cols, n_points=n_points, width=width, chunk=spec.chunk_steps, history=hist,
                      steps=steps, itemsize=itemsize, in_flight=in_flight, record=record, record_steps=spec.n_steps)
    leads = {"seeds": f"seeds = {n_seeds}", "chunk_steps": f"chunk_steps = {spec.chunk_steps}",
             "speed": lead, "duration": f"duration = {spec.duration:g} s"}
    parts = {k: (b, leads.get(a, a)) for k, (b, a) in parts.items()}
    if tangents:  # forward mode: every buffer has a tangent per parameter (vmapped)
        for label in ("compiled batch buffers", "road history"):
            b, arg = parts[label]
            parts[label] = (b * (1 + tangents), arg)
    if checkpoints:  # reverse mode keeps each chunk's carry (ride and Wk states, the road history)
        chunk = min(spec.chunk_steps, steps)
        n_chunks = -(-steps // chunk)
        carry = HISTORY_VALUES * hist + 64
        arg = lead if HISTORY_VALUES * hist > CHUNK_VALUES * chunk else leads["duration"]
        parts["gradient checkpoints"] = (float(in_flight) * width * itemsize * (n_chunks * carry + CHUNK_VALUES * chunk),
                                         arg)
    what = f"{what} of {n_seeds} seed{'s' if n_seeds != 1 else ''}" + (f" x {n_sets} parameter sets" if n_sets > 1 else "")
    hint = ("use fewer seeds (or several calls), a shorter duration or chunk_steps, a smaller batch_size, "
            "or fewer workers")
    return check_memory(what, parts, hint)
