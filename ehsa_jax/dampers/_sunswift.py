"""The dampers of the Sunswift VII: the report's Table 6 dynamometer maps, their linear fits
(section 7.2) and a generator damper with the same low-speed coefficient."""

from __future__ import annotations

import numpy as np

from .._constants import DAMPER_KINDS
from .._validate import check_choice
from ._base import AbstractDamper
from ._generator import GeneratorDamper
from ._linear import LinearDamper
from ._table import TableDamper

# The report's Table 6 (Bilstein dynamometer, multilinear fit), velocity cm/s -> force N.
SUNSWIFT_FRONT_TABLE = (
    (-54.6, -32.0, -16.2, -6.3, 0.0, 5.0, 16.1, 55.2),
    (-3902.0, -3100.0, -1019.0, -110.0, 0.0, 271.0, 902.0, 1408.0),
)
SUNSWIFT_REAR_TABLE = (
    (-54.8, -16.2, 0.0, 7.7, 16.1, 54.7),
    (-3253.0, -1195.0, 0.0, 814.0, 1078.0, 1885.0),
)
# The report's linear approximations about the origin (section 7.2), N s/m at the damper.
SUNSWIFT_FRONT_LINEAR = 4550.0
SUNSWIFT_REAR_LINEAR = 6960.0


def sunswift_table(axle: str) -> TableDamper:
    """The report's Table 6 damper of the Sunswift VII, ``axle`` 'front' or 'rear'."""
    table = {"front": SUNSWIFT_FRONT_TABLE, "rear": SUNSWIFT_REAR_TABLE}[axle]
    return TableDamper.from_cm_s(*table)


def sunswift_linear(axle: str) -> LinearDamper:
    """The report's linear approximation (4550 / 6960 N s/m) of the Sunswift VII damper."""
    return LinearDamper({"front": SUNSWIFT_FRONT_LINEAR, "rear": SUNSWIFT_REAR_LINEAR}[axle])


def sunswift_generator(axle: str) -> GeneratorDamper:
    """A generator damper whose low-speed coefficient matches the linear Sunswift damper.

    Kt = Ke = 0.1 N m/A, Ri = 0.3 ohm, a 10 mm-lead ball screw and eta = 0.9; the external
    resistance is set so that ratio^2 Kt Ke / (R eta) equals 4550 (front) or 6960 (rear) N s/m.
    """
    c = {"front": SUNSWIFT_FRONT_LINEAR, "rear": SUNSWIFT_REAR_LINEAR}[axle]
    ratio, kt, eta, ri = 2 * np.pi / 0.01, 0.1, 0.9, 0.3
    r_total = ratio**2 * kt * kt / (c * eta)
    return GeneratorDamper(
        torque_constant=kt,
        emf_constant=kt,
        internal_resistance=ri,
        external_resistance=r_total - ri,
        transmission_ratio=ratio,
        efficiency=eta,
    )


def sunswift_damper(kind: str, axle: str) -> AbstractDamper:
    """Sunswift VII damper of a kind in DAMPER_KINDS for 'front' or 'rear' (force in N at the
    damper against damper velocity in m/s): ``table`` (Table 6), ``linear`` (4550 / 6960 N s/m)
    or ``ehsa`` (``sunswift_generator``)."""
    check_choice("damper", kind, DAMPER_KINDS)
    return {"table": sunswift_table, "linear": sunswift_linear, "ehsa": sunswift_generator}[kind](axle)
