"""Input validation: every public entry point checks its inputs here, so bad input gives a
``ValueError`` that names the parameter, its value and the allowed range."""

from __future__ import annotations

import math
import warnings

import numpy as np

from ._constants import ISO_CLASSES

_GD_MAX = 2.0 * ISO_CLASSES["H"][1]
"""Largest roughness without a warning: twice the class-H geometric mean, m^3 (5.2e-1)."""


class InputError(ValueError):
    """A user input is outside its allowed range (the CLI turns it into exit code 2)."""


def is_traced(value) -> bool:
    """True for JAX tracers and pytrees of them: values only known at run time are not checked."""
    import jax

    return any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(value))


def _values(value):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None
    return arr


def _fmt(value) -> str:
    arr = np.asarray(value)
    return repr(arr.item()) if arr.size == 1 else np.array2string(arr, threshold=8)


def check_finite(name: str, value):
    """``value`` (any shape) if every element is a finite number, else InputError."""
    if is_traced(value):
        return value
    arr = _values(value)
    if arr is None:
        raise InputError(f"{name} must be a number; got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite; got {_fmt(value)}")
    return value


def _check_bound(name: str, value, unit: str, ok, bound: str):
    """InputError unless ``ok(values)`` holds everywhere (``bound`` as in the message: "> 0")."""
    if is_traced(value):
        return value
    check_finite(name, value)
    if not np.all(ok(np.asarray(value, dtype=float))):
        raise InputError(f"{name} must be {bound}{(' ' + unit) if unit else ''}; got {_fmt(value)}")
    return value


def check_positive(name: str, value, unit: str = ""):
    """``value`` (any shape) if every element is finite and > 0, else InputError."""
    return _check_bound(name, value, unit, lambda x: x > 0, "> 0")


def check_nonnegative(name: str, value, unit: str = ""):
    """``value`` (any shape) if every element is finite and >= 0, else InputError."""
    return _check_bound(name, value, unit, lambda x: x >= 0, ">= 0")


def check_range(name: str, value, lo: float, hi: float, unit: str = ""):
    """``value`` (any shape) if every element is in [lo, hi], else InputError."""
    return _check_bound(name, value, unit, lambda x: (x >= lo) & (x <= hi), f"in [{lo:g}, {hi:g}]")


def check_choice(name: str, value, choices):
    """``value`` if it is one of ``choices``, else InputError."""
    if value not in choices:
        raise InputError(f"{name} must be one of {', '.join(map(str, choices))}; got {value!r}")
    return value


def check_int(name: str, value, lo: int = 1):
    """``value`` as an int if it is a whole number >= lo, else InputError."""
    if isinstance(value, bool) or not float(value).is_integer() or int(value) < lo:
        raise InputError(f"{name} must be an integer >= {lo}; got {value!r}")
    return int(value)


def check_roughness(gd):
    """gd (m^3): error when negative or not finite, warning outside ISO 8608 classes A-H."""
    check_nonnegative("roughness gd", gd, "m^3")
    arr = np.asarray(gd, dtype=float)
    if np.any(arr > _GD_MAX) or np.any(arr == 0):
        warnings.warn(
            f"roughness gd = {_fmt(gd)} m^3 is outside the ISO 8608 classes A-H (0, 5.2e-1]",
            stacklevel=3,
        )
    return gd


def rk4_stable_dt(max_abs_eig: float) -> float:
    """Largest step (s) for which classical RK4 is stable for a mode at |lambda| (rad/s).

    RK4's stability region reaches 2.78 on the negative real axis and 2.83 on the imaginary
    axis; we keep a margin and require |lambda| dt <= 2.5.
    """
    return 2.5 / max_abs_eig if max_abs_eig > 0 else math.inf
