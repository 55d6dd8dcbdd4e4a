"""Deprecated: the module of sensitivities, one-at-a-time sweeps and calibration before the redesign; use ``ehsa_jax.analysis``
(or the top-level ``ehsa_jax`` names). Every name it had still resolves here, with a
DeprecationWarning."""

from __future__ import annotations

import importlib
import warnings


def __getattr__(name: str):
    if name.startswith("__"):
        raise AttributeError(name)
    for where in ("ehsa_jax.analysis", "ehsa_jax.report", "ehsa_jax._constants", "ehsa_jax._metrics"):
        module = importlib.import_module(where)
        if hasattr(module, name):
            warnings.warn(f"ehsa_jax.gradients.{name} moved: use {where}.{name}", DeprecationWarning, stacklevel=2)
            return getattr(module, name)
    raise AttributeError(f"module 'ehsa_jax.gradients' has no attribute {name!r}")
