"""``python -m ehsa_jax.cli``: the ``ehsa-jax`` command."""

from . import console

console()
