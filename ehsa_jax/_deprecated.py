"""Module paths of before the redesign (``ehsa_jax.gradients``, ``ehsa_jax.design``,
``ehsa_jax.measured``): each old name resolves to its new home with a DeprecationWarning."""

from __future__ import annotations

import importlib
import warnings

HOMES = ("ehsa_jax.analysis", "ehsa_jax.report", "ehsa_jax._constants", "ehsa_jax._metrics")


def moved(old: str):
    """A module ``__getattr__`` for the old module ``old`` that looks each name up in ``HOMES``."""

    def __getattr__(name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        for where in HOMES:
            module = importlib.import_module(where)
            if hasattr(module, name):
                warnings.warn(f"{old}.{name} moved: use {where}.{name}", DeprecationWarning, stacklevel=2)
                return getattr(module, name)
        raise AttributeError(f"module {old!r} has no attribute {name!r}")

    return __getattr__
