"""XLA compiler options for the programs the package compiles itself (the Monte-Carlo run,
the sensitivity Jacobian, the design solve): ``xla_options``, a context.

XLA's optimisation level trades compile time for run time. At the default level (2) a long
Monte-Carlo run is ~10x faster than at level 0 (64 seeds x 2 sets x 20 s of the full car:
0.62 s vs 6.1 s on a 2-core AVX2 CPU) for about the same compile time (8.8 s vs 7.8 s,
``benchmarks/bench_xla_level.py``), so
level 2 suits real studies; a process that sets ``XLA_FLAGS=--xla_backend_optimization_level=0``
(the test suite: mostly small programs compiled once) can raise it for one long run with
``xla_options({"xla_backend_optimization_level": 2})``. The options are jax's
``compiler_options`` (XLA ``DebugOptions`` fields); results may differ at rounding level
between levels, and the compilation cache keeps the programs apart."""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Iterator, Mapping

_OPTIONS: contextvars.ContextVar = contextvars.ContextVar("ehsa_jax_xla_options", default=None)


@contextlib.contextmanager
def xla_options(options: Mapping[str, str | bool | int | float]) -> Iterator[None]:
    """Within this context the package compiles its programs with these XLA options (e.g.
    ``{"xla_backend_optimization_level": 2}``), added to any already in force."""
    if not isinstance(options, Mapping) or not all(isinstance(k, str) and k.startswith("xla_") for k in options):
        raise TypeError(f"options must map XLA option names ('xla_...') to values; got {options!r}")
    bad = {k: v for k, v in options.items() if not isinstance(v, (str, bool, int, float))}
    if bad:
        raise TypeError(f"options values must be str, bool, int or float; got {bad!r}")
    token = _OPTIONS.set({**(_OPTIONS.get() or {}), **options})
    try:
        yield
    finally:
        _OPTIONS.reset(token)


def compiler_options() -> dict | None:
    """The XLA options in force (``xla_options``), or None."""
    opts = _OPTIONS.get()
    return dict(opts) if opts else None
