"""ehsa-jax: a JAX-differentiable, vectorised simulator of vehicle ride dynamics for studying
energy-harvesting shock absorbers (EHSA).

The pipeline, one package per stage: ``road`` -> ``dampers`` / tyre -> ``vehicle`` ->
``comfort`` -> ``solve`` / ``simulate`` / ``spectral`` -> ``analysis`` and ``studies`` ->
``report`` -> ``cli`` (see ``docs/architecture.md``).

The top-level names are imported on first use (PEP 562), so ``import ehsa_jax.cli`` (the
``ehsa-jax`` command, ``--help``) does not import JAX; ``ehsa_jax.simulate`` etc. work as before.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "._simulate": ("SimResult", "simulate"),
    "._spectral": ("SpectralResult", "spectral", "spectral_metrics"),
    "._validate": ("InputError",),
    ".analysis": ("CalibrationResult", "DesignResult", "OneAtATimeResult", "SensitivityResult", "calibrate",
                  "one_at_a_time", "optimise_ehsa", "parameter_names", "sensitivity"),
    ".comfort": ("COMFORT_LIMIT_M_S2", "WK_KINDS", "DiscreteWk", "WkFilter", "comfort_rating", "wk_discrete",
                 "wk_filter", "wk_response"),
    ".dampers": ("GeneratorDamper", "LinearDamper", "TableDamper", "sunswift_damper"),
    ".road": ("ISO_CLASSES", "N0", "classify", "gd_from_iri", "iri_from_gd", "iso_class_gd", "iso_psd", "profile"),
    ".solve": ("RK4", "RunSpec"),
    ".vehicle": ("FullCar", "QuarterCar", "load_vehicle", "preset_text", "static_equilibrium", "sunswift_vii"),
}
"""Where each top-level name lives: {module: names}."""

_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_WHERE) + ["kmh"]


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        try:  # a subpackage: ehsa_jax.road, ehsa_jax.studies, ...
            return importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as e:
            if e.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))


def kmh(speed_kmh):
    """Convert km/h to m/s (the API is SI; km/h is for the command line)."""
    return speed_kmh / 3.6
