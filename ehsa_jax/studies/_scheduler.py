"""Scheduling a study: its arguments (speeds, seeds, processes), the chunks of seeds, the
batched ``simulate`` call for many (speed, roughness, seed) columns, and the progress bar."""

from __future__ import annotations

import sys

import numpy as np

from .._validate import InputError, check_int, check_positive


def study_speeds(speeds) -> np.ndarray:
    """Distinct speeds, m/s, as a non-empty 1-D float array (``InputError`` otherwise)."""
    sp = np.atleast_1d(np.asarray(check_positive("speed", speeds, "m/s"), dtype=float))
    if sp.ndim != 1 or sp.size == 0:
        raise InputError(f"speeds must be a non-empty list of speeds (m/s); got {speeds!r}")
    if len(set(sp.tolist())) != sp.size:
        raise InputError(f"speeds must be distinct; got {sp.tolist()}")
    return sp


def seed_ids(seeds, seed) -> np.ndarray:
    """The road seed ids ``seed .. seed + seeds - 1`` (int64)."""
    n = check_int("seeds", seeds)
    seed = check_int("seed", seed, lo=0)
    return np.arange(seed, seed + n, dtype=np.int64)


def chunk_plan(n_seeds: int, chunk_seeds: int) -> list[tuple[int, int, int]]:
    """(chunk index, first seed index, end seed index) of each chunk of ``chunk_seeds`` seeds."""
    return [(c, c * chunk_seeds, min(n_seeds, (c + 1) * chunk_seeds)) for c in range(-(-n_seeds // chunk_seeds))]


def check_process(process_index, process_count) -> tuple[int, int]:
    """This process's index and the process count (chunk c runs where c % count == index)."""
    process_count = check_int("process_count", process_count)
    process_index = check_int("process_index", process_index, lo=0)
    if process_index >= process_count:
        raise InputError(f"process_index must be < process_count = {process_count}; got {process_index}")
    return process_index, process_count


def n_devices() -> int:
    """Local JAX devices (``simulate`` meshes its batches over them)."""
    import jax

    return len(jax.local_devices())


def simulate_columns(vehicle, speed, gd, seeds, spec, width: int, speed_min: float | None = None):
    """One ``simulate`` call for columns (speed_i m/s, gd_i m^3, seed_i) under the run
    specification ``spec`` (a ``RunSpec``), padded to a multiple of ``width`` columns with
    copies of the first (the batch width: nothing recompiles as the number of active columns
    changes). ``speed_min`` (m/s): the study's lowest speed, which sizes the road's history and
    contact window whatever speeds this call holds (``_simulate.speed_floor``). A column's
    result depends on that column alone, bit for bit (``solve.batch_width``: whole lanes).

    Returns per-column numpy metrics (n, ...), violation names (n,) and failed flags (n,).
    """
    from .._simulate import simulate, speed_floor

    speed, gd, seeds = (np.asarray(a) for a in (speed, gd, seeds))
    n = speed.size
    n_pad = -(-n // width) * width
    idx = np.concatenate([np.arange(n), np.zeros(n_pad - n, dtype=int)])
    floor = speed_floor(float(np.min(speed)) if speed_min is None else speed_min)
    with floor:
        r = simulate(vehicle, speed=speed[idx].astype(float), gd=gd[idx].astype(float), seeds=seeds[idx].reshape(-1, 1),
                     spec=spec, control_variate=False)
    metrics = {k: v[:n, 0] for k, v in r.metrics.items()}
    return metrics, r.violation[:n, 0], r.failed[:n, 0]


def progress_bar(total: int, done: int = 0, *, label: str = "study", enabled: bool = True, stream=None):
    """A tqdm bar on stderr: chunks done of ``total`` (``done`` found finished), elapsed time
    and ETA (from the chunks finished in this session). ``update(1)`` per finished chunk."""
    from tqdm import tqdm

    return tqdm(
        total=int(total), initial=int(done), desc=label, unit="chunks", disable=not enabled,
        file=sys.stderr if stream is None else stream, mininterval=0.0, smoothing=0.0, dynamic_ncols=True,
        bar_format="{desc} [{bar:28}] {n_fmt}/{total_fmt} {unit}  {elapsed} elapsed  ETA {remaining}",
    )
