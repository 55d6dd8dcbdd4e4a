"""Deprecated: the module of the EHSA design optimiser before the redesign; use ``ehsa_jax.analysis``
(or the top-level ``ehsa_jax`` names). Every old name resolves, with a DeprecationWarning."""

from ._deprecated import moved

__getattr__ = moved("ehsa_jax.design")
