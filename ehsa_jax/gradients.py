"""Deprecated: the module of sensitivities, one-at-a-time sweeps and calibration before the redesign; use ``ehsa_jax.analysis``
(or the top-level ``ehsa_jax`` names). Every old name resolves, with a DeprecationWarning."""

from ._deprecated import moved

__getattr__ = moved("ehsa_jax.gradients")
