"""A classical fourth-order Runge-Kutta solver for diffrax.

diffrax's built-in Runge-Kutta solvers carry a general Butcher-tableau machinery whose
per-step cost dominates on the small states of a ride model on the CPU. This solver does the
four stages directly; inside ``diffrax.diffeqsolve`` with ``ConstantStepSize`` it runs as
fast as a hand-written ``lax.scan`` (see ``benchmarks/bench_simulate.py``).
"""

from __future__ import annotations

from typing import ClassVar

import diffrax
import jax
from equinox.internal import ω


class RK4(diffrax.AbstractSolver):
    """Classical RK4 (order 4, fixed steps, no error estimate) for ODE terms."""

    term_structure: ClassVar = diffrax.ODETerm
    interpolation_cls: ClassVar = diffrax.LocalLinearInterpolation

    def order(self, terms):
        return 4

    def init(self, terms, t0, t1, y0, args):
        return None

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        del solver_state, made_jump
        h = t1 - t0
        half = t0 + 0.5 * h
        f = lambda t, y: terms.vf(t, y, args)  # noqa: E731
        k1 = f(t0, y0)
        k2 = f(half, (y0**ω + 0.5 * h * k1**ω).ω)
        k3 = f(half, (y0**ω + 0.5 * h * k2**ω).ω)
        k4 = f(t1, (y0**ω + h * k3**ω).ω)
        y1 = jax.tree.map(lambda y, a, b, c, d: y + (h / 6.0) * (a + 2.0 * (b + c) + d), y0, k1, k2, k3, k4)
        dense_info = dict(y0=y0, y1=y1)
        return y1, None, dense_info, None, diffrax.RESULTS.successful

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)
