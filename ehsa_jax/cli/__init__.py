"""The ``ehsa-jax`` command line: a thin layer on the library."""

from ._main import console as console
from ._main import main as main

