"""Input validation: every public entry point checks its inputs here, so bad input gives a
``ValueError`` that names the parameter, its value and the allowed range."""

from __future__ import annotations

import math
import numbers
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


def _is_real(x) -> bool:
    """A real number that is not a bool (``True`` is an int to Python, not a number here)."""
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def _values(value):
    """``value`` as a float array, or None unless every element is a real number: strings,
    bytes, bools, None and complex numbers are not (``np.asarray("0.03", float)`` would be)."""
    if isinstance(value, (str, bytes, bool, np.bool_)) or value is None:
        return None
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):  # ragged nested lists
        return None
    if arr.dtype.kind == "O":
        if not all(_is_real(x) for x in arr.flat):
            return None
    elif arr.dtype.kind not in "iuf":  # b (bool), c (complex), U/S (text), M/m (dates), V
        return None
    try:
        return arr.astype(float)
    except (TypeError, ValueError, OverflowError):
        return None


def _fmt(value) -> str:
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        return repr(value)
    if arr.dtype.kind == "O" or arr.size == 0:
        return repr(value)
    return repr(arr.item()) if arr.size == 1 else np.array2string(arr, threshold=8, max_line_width=10**6)  # one line


def check_finite(name: str, value):
    """``value`` (any shape) if every element is a finite number, else InputError."""
    if is_traced(value):
        return value
    arr = _values(value)
    if arr is None:
        got = f"{type(value).__name__} {value!r}" if isinstance(value, (str, bytes, bool, np.bool_)) else repr(value)
        raise InputError(f"{name} must be a number; got {got[:200]}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite; got {_fmt(value)}")
    return value


def _check_bound(name: str, value, unit: str, ok, bound: str):
    """InputError unless ``ok(values)`` holds everywhere (``bound`` as in the message: "> 0")."""
    if is_traced(value):
        return value
    check_finite(name, value)
    if not np.all(ok(_values(value))):
        raise InputError(f"{name} must be {bound}{(' ' + unit) if unit else ''}; got {_fmt(value)}")
    return value


def check_positive(name: str, value, unit: str = ""):
    """``value`` (any shape) if every element is finite and > 0, else InputError."""
    return _check_bound(name, value, unit, lambda x: x > 0, "> 0")


def check_nonnegative(name: str, value, unit: str = ""):
    """``value`` (any shape) if every element is finite and >= 0, else InputError."""
    return _check_bound(name, value, unit, lambda x: x >= 0, ">= 0")


def check_fraction(name: str, value):
    """``value`` (any shape) if every element is in (0, 1] (an efficiency), else InputError."""
    return _check_bound(name, value, "", lambda x: (x > 0) & (x <= 1), "in (0, 1] (dimensionless)")


def check_range(name: str, value, lo: float, hi: float, unit: str = ""):
    """``value`` (any shape) if every element is in [lo, hi], else InputError."""
    return _check_bound(name, value, unit, lambda x: (x >= lo) & (x <= hi), f"in [{lo:g}, {hi:g}]")


def check_choice(name: str, value, choices):
    """``value`` if it is one of ``choices``, else InputError."""
    try:
        ok = not isinstance(value, np.ndarray) and bool(value in choices)
    except (TypeError, ValueError):  # array-likes compare elementwise
        ok = False
    if not ok:
        raise InputError(f"{name} must be one of {', '.join(map(str, choices))}; got {value!r}")
    return value


def _whole(value) -> int | None:
    """``value`` as an int if it is one whole number (an int, an integral float, a 0-d integer
    or integral float array), else None (bools, strings, arrays, NaN, inf)."""
    if isinstance(value, (bool, np.bool_, str, bytes)) or value is None:
        return None
    if isinstance(value, numbers.Integral):
        return int(value)
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        return None
    if arr.ndim != 0:
        return None
    if arr.dtype.kind in "iu":
        return int(arr)
    if arr.dtype.kind == "f" and math.isfinite(float(arr)) and float(arr).is_integer():
        return int(float(arr))
    return None


def check_int(name: str, value, lo: int = 1, hi: int | None = None):
    """``value`` as an int if it is a whole number in [lo, hi] (hi None: no upper bound), else
    InputError. Strings, bools and arrays are not whole numbers."""
    bound = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
    n = _whole(value)
    if n is None:
        raise InputError(f"{name} must be an integer {bound}; got {value!r}"[:300])
    if n < lo:
        raise InputError(f"{name} must be an integer >= {lo}; got {value!r}")
    if hi is not None and n > hi:
        raise InputError(f"{name} must be an integer <= {hi}; got {value!r}")
    return n


def check_host_level(entry: str, *values, instead: str = "") -> None:
    """InputError when any of ``values`` is a JAX tracer: ``entry`` is a host-level entry point
    (it checks its inputs, sizes buffers, compiles and runs programs), which ``jax.jit``,
    ``jax.grad`` and ``jax.vmap`` cannot trace. ``instead`` names what to transform."""
    if is_traced(values):
        raise InputError(
            f"{entry} is a host-level entry point (it validates its inputs, compiles and runs its own "
            f"programs on concrete values) and cannot be traced by jax.jit, jax.grad or jax.vmap"
            + (f"; {instead}" if instead else "")
        )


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


def check_speed(name: str, value, unit: str = "m/s"):
    """A vehicle speed (any shape): finite, > 0 and at most ``SPEED_MAX_M_S`` (m/s), else InputError."""
    from ._constants import SPEED_MAX_M_S

    check_positive(name, value, unit)
    return _check_bound(name, value, unit, lambda x: x <= SPEED_MAX_M_S, f"<= {SPEED_MAX_M_S:g}")
