"""The trip figure: energy per segment of a route, and the net balance."""

from __future__ import annotations

import numpy as np

from ._style import dress, save_figure, subplots


def plot_trip(result, path):
    """The energy of an ``analysis.TripResult`` per segment: harvested electrical energy (Wh, bars
    with their standard errors), the rolling-resistance cost of the harvester's added mass (Wh,
    hatched) and the energy per km (Wh/km, points, right axis); the totals in the title. Saves
    to ``path`` and returns it."""
    segs = result.segments
    k = np.arange(len(segs))
    e = np.array([s["energy_electrical_Wh"] for s in segs])
    se = np.array([s["energy_electrical_sem_Wh"] for s in segs])
    cost = np.array([s["mass_cost_Wh"] for s in segs])
    fig, ax = subplots(figsize=(max(7.5, 1.1 * len(segs) + 3), 4.8))
    ax.bar(k - 0.2, e, 0.4, yerr=se, capsize=3, color="C0", label="harvested (electrical, 4 dampers)")
    ax.bar(k + 0.2, cost, 0.4, color="none", edgecolor="C3", hatch="//", label="rolling resistance of the added mass")
    ax.set_xticks(k, [f"{s['name']}\n{s['length_km']:.0f} km, {s['speed_kmh']:.0f} km/h, {s['iso_class']}" for s in segs],
                  rotation=30, ha="right", fontsize=7)
    ax.set_ylim(bottom=0)
    right = ax.twinx()
    right.plot(k, [s["Wh_per_km"] for s in segs], "o", color="k", ms=5, label="harvested per km")
    right.set_ylabel("harvested energy per km (Wh/km)")
    right.set_ylim(bottom=0)
    h, n = result.harvested_wh, result.net_wh
    dress(ax, "segment (length, speed, ISO 8608 class)", "energy per segment (Wh)",
          f"{result.route.name}: {result.route.length / 1000:.0f} km; harvested {h[0]:.4g} ± {h[1]:.2g} Wh, "
          f"net {n[0]:.4g} ± {n[1]:.2g} Wh", grid=0.3, which="major", legend=None)
    lines = ax.get_legend_handles_labels()
    more = right.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=8, loc="upper left")
    ax.title.set_fontsize(9)
    return save_figure(fig, path)
