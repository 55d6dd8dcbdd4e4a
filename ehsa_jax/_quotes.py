"""The report's quoted numbers, in one place: Table 10 (the cut-off study) and the ratios of
its one-at-a-time sweeps (section 7.2, Figs. 23-27). No jax: read by the studies, the
analysis, the report stages and the command line."""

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
