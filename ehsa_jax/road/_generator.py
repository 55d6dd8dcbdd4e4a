"""ISO 8608 random road profiles.

Conventions (see ``docs/conventions.md``):

* ``gd`` is the ISO 8608 one-sided displacement PSD at the reference spatial frequency
  ``N0 = 0.1`` cycles/m, in m^3; Gd(n) = gd (n / N0)^-2.
* The profile is the output of the first-order shape filter dz/dt = -w0 z + b w(t) driven by
  white noise ``w`` of unit *intensity* (E[w(t) w(s)] = delta(t - s), two-sided PSD 1), with
  ``w0 = 2 pi n_c u`` and ``b = 2 pi N0 sqrt(gd u / 2)``. Its one-sided PSD is then
  2 b^2 / (w0^2 + (2 pi f)^2) = gd N0^2 u / f^2 above the cut-off, exactly ISO 8608. The
  report's eq. (13) writes ``b = 2 pi N0 sqrt(gd u)``: driven by unit-intensity noise that
  profile has twice the ISO PSD (a factor ``REPORT_PSD_FACTOR = 2`` in power, sqrt(2) in
  amplitude).
* The process is sampled *exactly* on the time grid t_k = k dt (Ornstein-Uhlenbeck
  recursion). Left and right tracks are independent. The rear wheels see the front path of
  the same track delayed by tau = wheelbase / u; the rear sample at t_k is drawn from the
  exact Ornstein-Uhlenbeck bridge between the two front samples that bracket t_k - tau, so
  front and rear inputs are exact samples of one continuous profile for any speed.
* Random numbers are a pure function of (seed, track, step) (counter-based Threefry-2x32):
  a seed gives the same road whatever the batch, chunk length or device it runs on.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Int

N0 = 0.1
"""ISO 8608 reference spatial frequency, cycles/m."""

DEFAULT_CUTOFF = 0.01
"""Default lower cut-off spatial frequency of the shape filter, cycles/m (wavelength 100 m)."""

REPORT_PSD_FACTOR = 2.0
"""PSD of the report's eq. (13) filter (unit-intensity noise) divided by the ISO 8608 PSD."""

ISO_CLASSES: dict[str, tuple[float, float, float]] = {
    # class: (lower bound, geometric mean, upper bound) of Gd(n0), m^3 (ISO 8608 Table)
    "A": (0.0, 16e-6, 32e-6),
    "B": (32e-6, 64e-6, 128e-6),
    "C": (128e-6, 256e-6, 512e-6),
    "D": (512e-6, 1024e-6, 2048e-6),
    "E": (2048e-6, 4096e-6, 8192e-6),
    "F": (8192e-6, 16384e-6, 32768e-6),
    "G": (32768e-6, 65536e-6, 131072e-6),
    "H": (131072e-6, 262144e-6, math.inf),
}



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


# --------------------------------------------------------------------------------------
# Step-indexed noise: a counter-based generator (Threefry-2x32, the same function as
# jax.random's default) evaluated directly on (step, stream, track) counters. Written in
# plain uint32 arithmetic it fuses and vectorises on the CPU (5x faster than jax.random.bits
# there) and needs no key splitting: every normal is a pure function of its coordinates.

_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))


def _threefry(k0, k1, c0, c1):
    """Threefry-2x32 with 20 rounds (Salmon et al. 2011) on uint32 arrays (broadcasting)."""
    rotl = lambda x, r: (x << jnp.uint32(r)) | (x >> jnp.uint32(32 - r))  # noqa: E731
    ks = (k0, k1, k0 ^ k1 ^ jnp.uint32(0x1BD11BDA))
    x0, x1 = c0 + k0, c1 + k1
    for i in range(5):
        for r in _ROTATIONS[i % 2]:
            x0 = x0 + x1
            x1 = rotl(x1, r) ^ x0
        x0 = x0 + ks[(i + 1) % 3]
        x1 = x1 + ks[(i + 2) % 3] + jnp.uint32(i + 1)
    return x0, x1


def _to_normal(bits):
    """uint32 -> standard normal (float32) by the inverse CDF; |z| <= 5.4."""
    m = (bits >> jnp.uint32(9)).astype(jnp.int32)
    v = (2 * m + 1 - (1 << 23)).astype(jnp.float32) * jnp.float32(2.0**-23)  # odd/2^23 in (-1, 1)
    return jnp.float32(np.sqrt(2.0)) * jax.lax.erf_inv(v)


def seed_keys(seeds: Int[ArrayLike, " n"]) -> Int[Array, "2 n"]:
    """Per-seed generator keys (two uint32 words each, batch-last) of integer road seeds."""
    seeds = np.asarray(seeds, dtype=np.int64)
    if np.any(seeds < 0) or np.any(seeds >= 2**32):
        raise ValueError(f"seeds must be integers in [0, 2^32); got {seeds}")
    s = jnp.asarray(seeds.astype(np.uint32))
    return jnp.stack(_threefry(s, jnp.uint32(0x5EED5EED), jnp.uint32(0x0E45A), jnp.uint32(0)))


def _noise(keys, stream: int, start, length: int):
    """Two standard normals (grid, bridge) per track for steps start .. start+length-1.

    Returns (grid, bridge), each (length, 2, n) float32, whatever the working precision, so
    float32 and float64 runs see the same road. ``start`` may be traced.
    """
    step = (jnp.asarray(start, jnp.uint32) + jnp.arange(length, dtype=jnp.uint32))[:, None, None]
    lane = (jnp.uint32(stream) << jnp.uint32(8)) + jnp.arange(2, dtype=jnp.uint32)[None, :, None]
    x0, x1 = _threefry(keys[0][None, None], keys[1][None, None], step, lane)
    return _to_normal(x0), _to_normal(x1)


_STREAM_FORWARD, _STREAM_BACKWARD, _STREAM_INIT = range(3)


def _ou_run(z0, a, s, e):
    """z[k+1] = a z[k] + s e[k] along the leading axis of e; returns z[1..len]."""

    def step(z, ek):
        z = a * z + s * ek
        return z, z

    _, zs = jax.lax.scan(step, z0, e)
    return zs


class RoadState(eqx.Module):
    """Generator state: the last ``history`` front samples and bridge samples per track.

    ``front[tr, j]`` is the profile at step ``k - history + 1 + j`` (k the last generated
    step); ``bridge[tr, j]`` the exact bridge sample of the path a fraction frac(tau/dt) of a
    step before it, so the rear wheels see ``bridge[tr, j]`` floor(tau/dt) steps later.
    Shapes (2, history, n).
    """

    front: Float[Array, "2 h n"]
    bridge: Float[Array, "2 h n"]


class Road(eqx.Module):
    """ISO 8608 road for a batch of columns (seeds x parameter sets), batch-last.

    All leaves have shape () or (n,): ``speed`` (m/s), ``gd`` (m^3), ``cutoff``
    (cycles/m), ``delay`` tau = wheelbase / speed (s), ``contact_length`` (m, 0 = point
    contact). ``keys`` are the per-column PRNG keys.
    """

    speed: Float[Array, "*n"]
    gd: Float[Array, "*n"]
    cutoff: Float[Array, "*n"]
    delay: Float[Array, "*n"]
    contact_length: Float[Array, "*n"]
    keys: Array
    envelope_steps_max: int = eqx.field(static=True, default=0)

    def constants(self, dt: float):
        """(a, s, sigma, D, a1, a2) for the exact OU recursion and the rear bridge, step ``dt`` s.

        a = exp(-w0 dt) (-), s the innovation std (m), sigma the stationary std (m), D the
        whole steps of the rear delay (int), a1, a2 the bridge decay factors (-).
        """
        w0, _, sigma = shape_filter(self.speed, self.gd, self.cutoff)
        a = jnp.exp(-w0 * dt)
        s = sigma * jnp.sqrt(-jnp.expm1(-2.0 * w0 * dt))
        d = self.delay / dt
        d_int = jnp.floor(d)
        frac = d - d_int  # bridge point lies frac*dt before the grid point
        a1 = jnp.exp(-w0 * (1.0 - frac) * dt)
        a2 = jnp.exp(-w0 * frac * dt)
        return a, s, sigma, d_int.astype(jnp.int32), a1, a2

    def _bridges(self, z_prev, z_next, e, a1, a2, sigma):
        """Exact OU bridge sample between consecutive grid samples (rows)."""
        den = -jnp.expm1(jnp.log(a1 * a2) * 2.0)  # 1 - a1^2 a2^2
        c1 = -jnp.expm1(2.0 * jnp.log(a1))  # 1 - a1^2
        c2 = -jnp.expm1(2.0 * jnp.log(a2))  # 1 - a2^2
        safe = jnp.where(den > 0, den, 1.0)
        mean = jnp.where(den > 0, (a1 * c2 * z_prev + a2 * c1 * z_next) / safe, z_next)
        std = jnp.where(den > 0, sigma * jnp.sqrt(jnp.clip(c1 * c2 / safe, 0.0)), 0.0)
        return mean + std * e

    def init(self, history: int, dt: float, dtype) -> RoadState:
        """Stationary start: the profile (m) for steps 1-history .. 0 of ``dt`` s, generated
        backwards in time.

        The stationary OU process is time-reversible, so the past is generated from the
        value at step 0 with its own noise stream; it does not depend on ``history``.
        """
        a, s, sigma, _, a1, a2 = self.constants(dt)
        z0 = sigma * _noise(self.keys, _STREAM_INIT, 0, 1)[0][0].astype(dtype)  # (2, n)
        e, eb = _noise(self.keys, _STREAM_BACKWARD, 0, history)
        past = _ou_run(z0, a, s, e.astype(dtype))  # steps -1, -2, ..., -history
        z = jnp.concatenate([past[::-1], z0[None]], axis=0)  # steps -history .. 0
        bridge = self._bridges(z[:-1], z[1:], eb[::-1].astype(dtype), a1, a2, sigma)
        return RoadState(jnp.moveaxis(z[1:], 0, 1), jnp.moveaxis(bridge, 0, 1))

    def advance(self, state: RoadState, k0, length: int, dt: float):
        """Generate steps k0+1 .. k0+length of ``dt`` s (k0 = index of the last generated step).

        Returns the new state and the profiles (road heights, m) seen by a front and a rear
        wheel on each track at steps k0 .. k0+length: ``(front, rear)`` each of shape
        (2, length+1, n).
        With a contact length > 0 the profile is first averaged over the contact patch.
        """
        a, s, sigma, d_int, a1, a2 = self.constants(dt)
        dtype = state.front.dtype
        h = state.front.shape[1]
        e, eb = _noise(self.keys, _STREAM_FORWARD, k0, length)
        z = _ou_run(state.front[:, -1], a, s, e.astype(dtype))  # (L, 2, n)
        prev = jnp.concatenate([state.front[:, -1][None], z[:-1]], axis=0)
        br = self._bridges(prev, z, eb.astype(dtype), a1, a2, sigma)
        front_all = jnp.concatenate([state.front, jnp.moveaxis(z, 0, 1)], axis=1)  # (2, h+L, n)
        bridge_all = jnp.concatenate([state.bridge, jnp.moveaxis(br, 0, 1)], axis=1)
        # positions (in front_all) of steps k0 .. k0+length are h-1 .. h-1+length
        pad = 0 if self.envelope_steps_max == 0 else self.envelope_steps_max + 1
        idx = jnp.arange(h - 1 - pad, h + length)
        front_seq = front_all[:, idx]
        d_int = jnp.broadcast_to(d_int, state.front.shape[2:])
        ridx = idx[:, None] - d_int[None, :]  # rear sample at step k is bridge at step k - D
        rear_seq = jnp.take_along_axis(bridge_all, ridx[None], axis=1)
        front_seq = self._envelope(front_seq, pad, dt)
        rear_seq = self._envelope(rear_seq, pad, dt)
        new_state = RoadState(front_all[:, length:], bridge_all[:, length:])
        return new_state, front_seq, rear_seq

    # -- contact-patch (enveloping) filter --------------------------------------------
    def _envelope(self, seq, pad: int, dt: float):
        """Average the piecewise-linear profile over the window l_c / u before each step."""
        if pad == 0:
            return seq
        window = self.contact_length / self.speed  # s
        m_f = jnp.broadcast_to(window / dt, seq.shape[2:])
        m = jnp.floor(m_f).astype(jnp.int32)
        g = m_f - m
        # cumulative trapezoid integral (units m*steps) from the first sample
        cum = jnp.concatenate(
            [jnp.zeros_like(seq[:, :1]), jnp.cumsum(0.5 * (seq[:, 1:] + seq[:, :-1]), axis=1)],
            axis=1,
        )
        n = seq.shape[1] - pad
        k = jnp.arange(pad, pad + n)
        j = k[:, None] - m[None, :]  # grid point at or after the window start
        take = lambda arr, ii: jnp.take_along_axis(arr, ii[None], axis=1)  # noqa: E731
        s_j, s_jm1, cum_j = take(seq, j), take(seq, j - 1), take(cum, j)
        cum_start = cum_j - (g * s_j - 0.5 * g**2 * (s_j - s_jm1))
        avg = (cum[:, pad:] - cum_start) / jnp.where(m_f > 0, m_f, 1.0)
        return jnp.where(m_f > 0, avg, seq[:, pad:])


def history_length(delay_max_s: float, dt: float, envelope_steps: int) -> int:
    """Number of past front samples the generator must keep (static): the longest rear
    delay ``delay_max_s`` (s) in steps of ``dt`` (s), plus ``envelope_steps`` and a margin.

    Rounded up to a multiple of 256 so that nearby speeds share one compiled program (the
    road does not depend on it).
    """
    need = int(math.floor(delay_max_s / dt)) + envelope_steps + 3
    return -(-need // 256) * 256


def envelope_steps(contact_length_m, speed_min_m_s, dt) -> int:
    """Largest contact-window length in steps (static), 0 when the patch filter is off.

    ``contact_length_m`` (m, scalar or array), ``speed_min_m_s`` the lowest speed (m/s),
    ``dt`` the step (s): ceil(l / (u dt)) + 1.
    """
    cl = float(np.max(np.asarray(contact_length_m)))
    if cl <= 0.0:
        return 0
    return int(math.ceil(cl / (float(speed_min_m_s) * dt))) + 1


def profile(
    seeds: Int[ArrayLike, " n"],
    speed: float,
    gd: float,
    duration: float,
    dt: float = 1e-3,
    wheelbase: float = 0.0,
    cutoff: float = DEFAULT_CUTOFF,
    contact_length: float = 0.0,
    dtype=jnp.float64,
):
    """Road profiles as seen by the wheels, for plots, CSV export and tests.

    Returns ``(t, front, rear)``: t (m,) in s, and the front and rear wheel inputs of each
    track, arrays (2, m, n) in m (track 0 left, 1 right), m = round(duration/dt) + 1 samples.
    ``seeds``: integer road seeds (n,); ``speed`` in m/s, ``gd`` = Gd(n0) in m^3,
    ``duration`` and ``dt`` in s, ``wheelbase`` in m (rear delay wheelbase/speed, s),
    ``cutoff`` the shape-filter cut-off in cycles/m, ``contact_length`` in m (0: point contact;
    > 0: the profile is averaged over the contact patch).
    """
    from .._validate import check_positive, check_nonnegative  # local import: no cycle

    check_positive("speed", speed)
    check_nonnegative("gd", gd)
    check_positive("duration", duration)
    check_positive("dt", dt)
    check_nonnegative("wheelbase", wheelbase, "m")
    check_nonnegative("contact_length", contact_length, "m")
    seeds = np.atleast_1d(np.asarray(seeds))
    n_steps = int(round(duration / dt))
    env = envelope_steps(contact_length, speed, dt)
    hist = history_length(wheelbase / speed, dt, env)
    keys = seed_keys(seeds)
    with jax.enable_x64(jnp.dtype(dtype) == jnp.float64):

        @jax.jit
        def gen(keys):
            road = Road(
                speed=jnp.asarray(speed, dtype),
                gd=jnp.asarray(gd, dtype),
                cutoff=jnp.asarray(cutoff, dtype),
                delay=jnp.asarray(wheelbase / speed, dtype),
                contact_length=jnp.asarray(contact_length, dtype),
                keys=keys,
                envelope_steps_max=env,
            )
            return road.advance(road.init(hist, dt, dtype), 0, n_steps, dt)[1:]

        front, rear = gen(keys)
    t = np.arange(n_steps + 1) * dt
    return t, np.asarray(front), np.asarray(rear)
