"""The ride state of the corner model: body DOFs and wheel heights, their rates, and the
electrical state of the dampers' loads when one has a state (a supercapacitor's voltage)."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float


class RideState(eqx.Module):
    """Mechanical state: body DOFs then wheel heights (m, rad) and their rates, (nb+nc, n);
    or, split (as the simulator's derivative passes step it), each a pair (body (nb, n),
    wheels (nc, n)): no slicing in the vector field.

    ``e``: the electrical state, one value per corner (nc, n) (a ``dampers.SupercapBridge``'s
    voltage V_c, V; a ``dampers.ControlledResistance``'s lagged R, ohm, or its wheel
    accelerometer's filtered a_f, m/s^2; 0 at a corner whose load has no state), integrated with
    q and v; None when
    no damper's load has a state (``CornerModel.has_state``): the state is then q, v alone and
    everything is computed exactly as without it."""

    q: Float[Array, "nq n"] | tuple[Float[Array, "nb n"], Float[Array, "nc n"]]
    v: Float[Array, "nq n"] | tuple[Float[Array, "nb n"], Float[Array, "nc n"]]
    e: Float[Array, "nc n"] | None = None

    def split(self, nb: int) -> "RideState":
        """The state as (body, wheels) pairs."""
        return RideState(body_wheel(self.q, nb), body_wheel(self.v, nb), self.e)

    def joined(self) -> "RideState":
        """The state as (nb+nc, n) arrays."""
        join = lambda x: jnp.concatenate(x, axis=0) if isinstance(x, tuple) else x  # noqa: E731
        return RideState(join(self.q), join(self.v), self.e)


def body_wheel(x, nb: int):
    """(body DOFs, wheels) of a stacked (nb+nc, n) state array, or of a pair as is."""
    return x if isinstance(x, tuple) else (x[:nb], x[nb:])
