"""Shared test helpers: small vehicles and statistics."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

import ehsa_jax as ej
from ehsa_jax.dampers import LinearDamper

import ehsa_jax._simulate as SIM  # noqa: E402  (the module; ehsa_jax.simulate is the function)


def quarter(ms=170.0, mu=9.0, k=31600.0, kt=262300.0, c=4550.0, mr=1.0, damper=None) -> ej.QuarterCar:
    """A quarter car with a linear damper (or the given damper)."""
    f = lambda x: jnp.asarray(float(x))  # noqa: E731
    return ej.QuarterCar(
        sprung_mass=f(ms), unsprung_mass=f(mu), spring_rate=f(k), motion_ratio=f(mr), tyre_rate=f(kt),
        stroke_compression_limit=f(0.1), stroke_extension_limit=f(0.1), contact_length=f(0.1),
        damper=damper if damper is not None else LinearDamper(c),
    )


def quarter_car_power(speed, gd, kt):
    """Zuo & Zhang's law: mean damper power of a quarter car on a white road velocity, W."""
    return np.pi**2 * ej.N0**2 * gd * speed * kt


def within(x, target, rel, sem=None, n_sem=3.0):
    """|x - target| <= rel |target| and (when given) <= n_sem * sem."""
    x, target = np.asarray(x), np.asarray(target)
    ok = np.all(np.abs(x - target) <= rel * np.abs(target))
    if sem is not None:
        ok = ok and np.all(np.abs(x - target) <= n_sem * np.asarray(sem) + 1e-300)
    return bool(ok)


def optimised():
    """A context in which the package compiles its programs at XLA's default optimisation level
    (the suite compiles at level 0, ``conftest.py``): for the long Monte-Carlo runs, whose run
    time it cuts 7-10x."""
    return ej.solve.xla_options({"xla_backend_optimization_level": 2})


FAST_CODEGEN = "--xla_cpu_use_fusion_emitters=false"  # the suite's XLA flag (conftest.py)


def default_codegen():
    """A context in which the package compiles its programs with XLA:CPU's default code
    generator (the fusion emitters), as users get it: the suite compiles without it
    (``conftest.py``), where a column's results depend on the batch width at 1e-10 (FMA
    contraction differs between vector and remainder loops). For the tests of bitwise layout
    invariance."""
    return ej.solve.xla_options({"xla_cpu_use_fusion_emitters": True})


def default_codegen_env(env: dict) -> dict:
    """``env`` with the suite's code-generator flag taken out of XLA_FLAGS (for subprocesses
    that test layout invariance)."""
    return dict(env, XLA_FLAGS=env.get("XLA_FLAGS", "").replace(FAST_CODEGEN, ""))
