"""ISO 8608 road roughness: the classes, the displacement PSD, IRI conversions, the shape filter.

``gd`` is the ISO 8608 one-sided displacement PSD at the reference spatial frequency
``N0 = 0.1`` cycles/m, in m^3; Gd(n) = gd (n / N0)^-2. The profile is the output of the
first-order shape filter dz/dt = -w0 z + b w(t) driven by unit-intensity white noise, with
``w0 = 2 pi n_c u`` and ``b = 2 pi N0 sqrt(gd u / 2)``: its one-sided PSD is
gd N0^2 u / f^2 above the cut-off, exactly ISO 8608 (the report's eq. (13) has twice that,
``REPORT_PSD_FACTOR``). See ``docs/conventions.md``.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike

from .._constants import DEFAULT_CUTOFF, ISO_CLASSES, N0

REPORT_PSD_FACTOR = 2.0
"""PSD of the report's eq. (13) filter (unit-intensity noise) divided by the ISO 8608 PSD."""


def iso_class_gd(letter: str) -> float:
    """Geometric-mean Gd(n0) of an ISO 8608 class letter A-H, m^3."""
    key = str(letter).strip().upper()
    if key not in ISO_CLASSES:
        raise ValueError(f"iso_class must be one of {', '.join(ISO_CLASSES)}; got {letter!r}")
    return ISO_CLASSES[key][1]


def classify(gd_m3: float) -> str:
    """ISO 8608 class letter of a roughness Gd(n0) in m^3 ('A'..'H'; class bounds in ``ISO_CLASSES``)."""
    gd_m3 = float(gd_m3)
    if not gd_m3 >= 0.0:
        raise ValueError(f"roughness gd must be >= 0 m^3; got {gd_m3!r}")
    for letter, (lo, _, hi) in ISO_CLASSES.items():
        if lo <= gd_m3 < hi:
            return letter
    return "H"


def gd_from_iri(iri_m_per_km: float) -> float:
    """Gd(n0) in m^3 from the International Roughness Index (m/km), report section 4.3.

    IRI = 2.21 sqrt(Gd(Omega0)) with Gd(Omega0) in cm^3 (1e-6 m^3) at Omega0 = 1 rad/m, and
    Gd(n0) = Gd(Omega0) / (2 pi n0^2) (= 15.9 Gd(Omega0); the report rounds it to 16).
    """
    gd_omega0 = (float(iri_m_per_km) / 2.21) ** 2 * 1e-6
    return gd_omega0 / (2.0 * math.pi * N0**2)


def iri_from_gd(gd_m3: float) -> float:
    """International Roughness Index (m/km) of a roughness Gd(n0) in m^3 (inverse of gd_from_iri)."""
    gd_omega0 = float(gd_m3) * 2.0 * math.pi * N0**2
    return 2.21 * math.sqrt(gd_omega0 * 1e6)


def iso_psd(n: ArrayLike, gd: ArrayLike) -> Array:
    """ISO 8608 one-sided spatial displacement PSD Gd(n) = gd (n/N0)^-2, m^3 (n in cycles/m)."""
    n = jnp.asarray(n)
    return jnp.asarray(gd) * (n / N0) ** -2


def filter_psd(n: ArrayLike, gd: ArrayLike, cutoff: ArrayLike = DEFAULT_CUTOFF) -> Array:
    """One-sided spatial PSD of the shape-filter profile, m^3: gd N0^2 / (n^2 + n_c^2)."""
    n = jnp.asarray(n)
    return jnp.asarray(gd) * N0**2 / (n**2 + jnp.asarray(cutoff) ** 2)


def shape_filter(speed: ArrayLike, gd: ArrayLike, cutoff: ArrayLike = DEFAULT_CUTOFF):
    """Shape-filter constants (w0 in rad/s, b in m s^-1/2, stationary std sigma in m).

    ``speed`` in m/s, ``gd`` in m^3, ``cutoff`` in cycles/m.
    """
    speed = jnp.asarray(speed)
    w0 = 2.0 * jnp.pi * cutoff * speed
    b = 2.0 * jnp.pi * N0 * jnp.sqrt(gd * speed / 2.0)
    sigma = b / jnp.sqrt(2.0 * w0)
    return w0, b, sigma


def road_velocity_intensity(speed: ArrayLike, gd: ArrayLike) -> Array:
    """Two-sided intensity q of the road velocity (white above the cut-off), m^2/s.

    q = 2 pi^2 N0^2 gd u; the quarter-car mean damper power is q k_t / 2.
    """
    return 2.0 * jnp.pi**2 * N0**2 * jnp.asarray(gd) * jnp.asarray(speed)
