"""Fixed-step solvers for diffrax: classical RK4, and RK4 with online output statistics.

diffrax's built-in Runge-Kutta solvers carry a general Butcher-tableau machinery whose
per-step cost dominates on the small states of a ride model on the CPU. ``RK4`` does the four
stages directly; inside ``diffrax.diffeqsolve`` with ``ConstantStepSize`` it runs as fast as a
hand-written ``lax.scan`` (see ``benchmarks/bench_simulate.py``).

``Monitored`` wraps a solver so that statistics of output functionals are accumulated while
integrating, without storing trajectories: after every step it evaluates
``monitor(t, y, args) -> {"sum": ..., "max": ..., "min": ..., "first": ...}`` at the step end
and folds it into an accumulator carried beside the state: trapezoidal integrals ("sum"),
running extrema ("max", "min") and the first time a boolean condition holds ("first", inf
if never). The ODE state passed to ``diffeqsolve`` is then the pair ``(y, accumulator)``;
start the accumulator with ``Monitored.empty(...)``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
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


class Monitored(diffrax.AbstractSolver):
    """Wrap a fixed-step solver to accumulate statistics of ``monitor`` along the solution.

    The state is ``(y, acc)``; the term's vector field acts on ``y`` alone. ``acc`` holds
    trapezoidal integrals over [t0, t] of the "sum" outputs, running "max"/"min" of the step
    end values and, for each "first" condition, the first step-end time at which it held.
    Build the term with ``Monitored.term(vf)`` (the accumulator has zero time derivative).
    """

    solver: diffrax.AbstractSolver
    monitor: Callable = eqx.field(static=True)

    term_structure: ClassVar = diffrax.ODETerm
    interpolation_cls: ClassVar = diffrax.LocalLinearInterpolation

    def order(self, terms):
        return self.solver.order(terms)

    @staticmethod
    def term(vf: Callable) -> diffrax.ODETerm:
        """ODE term on ``(y, acc)`` from a vector field ``vf(t, y, args)`` on y."""
        return diffrax.ODETerm(lambda t, ya, args: (vf(t, ya[0], args), jax.tree.map(jnp.zeros_like, ya[1])))

    @staticmethod
    def empty(example: dict) -> dict:
        """Initial accumulator for monitor outputs shaped like ``example``."""
        fill = {"sum": 0.0, "max": -jnp.inf, "min": jnp.inf}
        acc = {k: jax.tree.map(lambda x, v=v: jnp.full(jnp.shape(x), v, jnp.result_type(x)), example[k])
               for k, v in fill.items() if k in example}
        if "first" in example:
            acc["first"] = jax.tree.map(lambda x: jnp.full(jnp.shape(x), jnp.inf), example["first"])
        return acc

    def init(self, terms, t0, t1, y0, args):
        y, _ = y0
        inner = diffrax.ODETerm(lambda t, u, a: terms.vf(t, (u, None), a)[0])
        return self.solver.init(inner, t0, t1, y, args), self.monitor(t0, y, args)["sum"]

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        y, acc = y0
        inner_state, g0 = solver_state
        inner = diffrax.ODETerm(lambda t, u, a: terms.vf(t, (u, None), a)[0])
        y1, err, _, inner_state, result = self.solver.step(inner, t0, t1, y, args, inner_state, made_jump)
        out = self.monitor(t1, y1, args)
        h = t1 - t0
        new = dict(acc)
        new["sum"] = jax.tree.map(lambda a, u, v: a + (0.5 * h) * (u + v), acc["sum"], g0, out["sum"])
        if "max" in acc:
            new["max"] = jax.tree.map(jnp.maximum, acc["max"], out["max"])
        if "min" in acc:
            new["min"] = jax.tree.map(jnp.minimum, acc["min"], out["min"])
        if "first" in acc:
            new["first"] = jax.tree.map(
                lambda a, c: jnp.where(c & jnp.isinf(a), jnp.asarray(t1, a.dtype), a), acc["first"], out["first"]
            )
        state = (y1, new)
        dense_info = dict(y0=y0, y1=state)
        return state, None, dense_info, (inner_state, out["sum"]), result

    def func(self, terms, t0, y0, args):
        raise NotImplementedError("Monitored is for fixed-step integration")
