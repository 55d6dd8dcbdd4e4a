"""The viscous damper F = c v."""

from __future__ import annotations

import typing
from typing import ClassVar

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .._validate import check_nonnegative
from ._base import AbstractDamper, columns, passive


@typing.final
class LinearDamper(AbstractDamper):
    """Viscous damper F = c v; ``coefficient`` c in N s/m at the damper."""

    is_linear: ClassVar[bool] = True
    coefficient: Float[Array, "*b"]

    def __init__(self, coefficient: ArrayLike):
        check_nonnegative("damping coefficient", coefficient, "N s/m")
        self.coefficient = jnp.asarray(coefficient, dtype=float)

    def force(self, v):
        return self.coefficient * v

    def load_fraction(self):
        return passive()


    def max_slope(self):
        return self.coefficient

    def for_integration(self) -> "LinearDamper":
        return self

    def batch_last(self, dtype) -> "LinearDamper":
        return columns(self, dtype)

    def check(self, name: str) -> None:
        check_nonnegative(f"{name}.coefficient", self.coefficient, "N s/m")
