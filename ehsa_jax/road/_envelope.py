"""The tyre's enveloping (contact-patch) filter on the road profile: the wheel sees the profile
averaged over the contact patch, a window of l_c / u seconds before each step."""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float


def contact_patch_mean(
    seq: Float[Array, "2 m n"], window_steps: Float[Array, "*n"], pad: int
) -> Float[Array, "2 m-pad n"]:
    """Average of the piecewise-linear profile ``seq`` (m, step along axis 1) over the
    ``window_steps`` (= l_c / (u dt), fractional) steps before each of its last m - pad
    samples; ``pad`` (static) leading samples provide the history. ``pad == 0``: ``seq``."""
    if pad == 0:
        return seq
    m_f = jnp.broadcast_to(window_steps, seq.shape[2:])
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
