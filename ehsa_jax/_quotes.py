"""The report's quoted numbers, in one place: Table 10 (the cut-off study), the ratios of its
one-at-a-time sweeps (section 7.2, Figs. 23-27), the inputs and values of Figs. 12, 14 and 18,
Table 1's masses, the section 8.3 calibration and the harvestable power. No jax: read by the
studies, the analysis, the report stages and the command line."""

from __future__ import annotations

import csv
from importlib import resources

REPORT_SWEEPS = {
    "fig23": dict(parameter="tyre_rate_front", damper="table", factors=(0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6)),
    "fig24": dict(parameter="tyre_rate_rear", damper="table", factors=(0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6)),
    "fig25": dict(parameter="body_mass", damper="table", factors=(0.4, 0.55, 0.67, 0.8, 1.0, 1.2, 1.4, 1.6)),
    "fig26": dict(parameter="unsprung_mass_front", damper="table", factors=(0.4, 0.7, 1.0, 1.3, 1.6, 2.0), dt=5e-4),
    "fig27": dict(parameter="damper_front.coefficient", damper="linear", factors=(0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6)),
}
"""The report's Figs. 23-27: swept parameter, damper model (Fig. 27 uses the linear dampers),
the factors of the nominal value (0.67 body mass is the empty car) and, where the default
1 ms is too coarse for the stiffest swept car (0.4x front wheel mass: wheel hop at 600 Hz
with the table damper's steepest slope), the time step ``dt`` (s)."""

REPORT_QUOTES = (
    ("fig23", 1.4, "power_mean_W", "front", 1.32),
    ("fig23", 1.4, "xi_rms", "front", 1.16),
    ("fig23", 1.4, "awz_m_s2", "CoG", 1.05),
    ("fig24", 0.4, "power_mean_W", "front", 0.96),
    ("fig24", 0.4, "xi_rms", "front", 0.97),
    ("fig26", 2.0, "power_mean_W", "front", 1.042),
    ("fig26", 2.0, "awz_m_s2", "CoG", 1.053),
    ("fig26", 2.0, "xi_rms", "front", 1.001),
    ("fig25", 0.67, "awz_m_s2", "CoG", 1.49),
    ("fig25", 0.67, "xi_rms", "front", 1.45),
    ("fig27", 1.4, "power_mean_W", "front", 0.98),
)
"""The ratios the report quotes in section 7.2 (figure, factor, metric, point, ratio). Its
"weighted RMS chassis acceleration" is read as a_wz at the CoG (the chassis of its model; the
cut-off study's comfort limit applies there too): the 0.67x body-mass quote, +49 %, matches
our CoG value (+50 %), not the value above the front axle (+5 %)."""


def report_table10() -> list[dict]:
    """The report's Table 10 (one road seed, Simulink, the report's eq. (13) PSD convention).

    One dict per speed: ``speed_kmh`` (km/h), ``gd_max_m3`` (the cut-off Gd as printed, m^3;
    x ``REPORT_PSD_FACTOR`` for ISO 8608), ``iso_class``, ``power_front_W``, ``power_rear_W`` (W).
    """
    text = resources.files("ehsa_jax").joinpath("data/report_table10.csv").read_text()
    rows = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    out = []
    for r in csv.DictReader(rows):
        out.append(dict(speed_kmh=float(r["speed_kmh"]), gd_max_m3=float(r["gd_max_m3"]), iso_class=r["iso_class"],
                        power_front_W=float(r["power_front_W"]), power_rear_W=float(r["power_rear_W"])))
    return out


# --------------------------------------------------------------------------------------
# the numbers the report's stages quote (``ehsa_jax.report``)

TABLE1_CAR_MASS_KG = 572.0
"""Table 1: the car's mass, kg."""
TABLE1_PASSENGER_MASS_KG = 70.0
"""Table 1: the mass of one passenger, kg."""
TABLE1_PASSENGERS = 4
"""Table 1: passengers on board."""

FIG12_LIFT_M = 0.5
"""Fig. 12: both left wheels raised by this much, m (the static check)."""
FIG12_HEAVE_M = 0.25
"""Fig. 12: the body heave the report states for that input, m."""

FIG14_GD_M3 = 16e-6
"""Figs. 14 and 19: the road's roughness Gd(n0), m^3 (class A, geometric mean)."""
FIG14_SPEED_KMH = 20.0
"""Figs. 14 and 19: the speed of the profile, km/h."""

CAL_SPEED_KMH = 55.44
"""Section 8.3: the mean speed of the logged drive, km/h."""
CAL_TARGET_M_S = 0.0301
"""Section 8.3: the logged RMS front damper velocity, m/s."""
REPORT_CAL_GD_M3 = 6.4e-6
"""Section 8.3: the report's calibrated roughness, m^3 (its eq. (13) convention: x2 for ISO 8608)."""
REPORT_CAL_POWER_W = 8.3
"""Section 8.3: the logged RMS power per front damper its simulation matched, W."""

REPORT_HARVEST_W = "18-20 (30 % of ~62 W)"
"""The report's harvestable power per damper: 30 % of its largest dissipated power, W."""

ISO2631_WK_TABLE = (
    (0.1, 0.0312), (0.125, 0.0486), (0.16, 0.079), (0.2, 0.121), (0.25, 0.182), (0.315, 0.263),
    (0.4, 0.352), (0.5, 0.418), (0.63, 0.459), (0.8, 0.477), (1.0, 0.482), (1.25, 0.484),
    (1.6, 0.494), (2.0, 0.531), (2.5, 0.631), (3.15, 0.804), (4.0, 0.967), (5.0, 1.039),
    (6.3, 1.054), (8.0, 1.036), (10.0, 0.988), (12.5, 0.902), (16.0, 0.768), (20.0, 0.636),
    (25.0, 0.513), (31.5, 0.405), (40.0, 0.314), (50.0, 0.246), (63.0, 0.186), (80.0, 0.132),
    (100.0, 0.0887), (125.0, 0.054), (160.0, 0.0285), (200.0, 0.0152), (250.0, 0.0079),
    (315.0, 0.00398), (400.0, 0.00195),
)
"""ISO 2631-1:1997 Table 3: (nominal one-third-octave frequency in Hz, Wk), 0.1-400 Hz."""

SWEEP_TITLES = {
    "fig23": "Fig. 23: front tyre stiffness",
    "fig24": "Fig. 24: rear tyre stiffness",
    "fig25": "Fig. 25: chassis (body) mass",
    "fig26": "Fig. 26: front wheel (unsprung) mass",
    "fig27": "Fig. 27: front linear damping coefficient",
}
"""The titles of the report's sweep figures (``REPORT_SWEEPS``)."""
SWEEP_MARKS = {"fig25": (0.67, "empty car")}
"""Factors the report marks in a sweep figure: (factor, label)."""
