"""The EHSA design figure: power, a_wz and xi against the generator's load resistance."""

from __future__ import annotations

import math

import numpy as np

from ._style import POINT_COLOURS, save_figure, subplots

def plot_design(result, path):
    """The EHSA design of a ``design.DesignResult``: against the external load resistance (ohm,
    log axis) of its scan, the total electrical power of the four generator dampers (W; dashed:
    mechanical power), a_wz (m/s^2) and RMS xi (-), with the constraint limits as horizontal
    lines and the optimum marked (star: its value ± sem). Saves to ``path`` and returns it."""
    sc, inp = result.scan, result.inputs
    rs = np.asarray(sc["external_resistance_ohm"], dtype=float)
    opt_r = [v for k, v in result.optimum.items() if k.startswith("external_resistance")]
    fig, (a1, a2, a3) = subplots(3, 1, figsize=(7.5, 9.0), sharex=True)
    a1.semilogx(rs, sc["power_electrical_W"], "o-", color="C0", label="electrical power (to the load)")
    a1.semilogx(rs, sc["power_mechanical_W"], "s--", ms=3, color="0.5", label="mechanical power (damper F v)")
    pe = result.power_electrical_W
    a1.set_ylabel("total power, 4 dampers (W)")
    a1.set_ylim(bottom=0)
    lims = {"awz_m_s2": inp.get("awz_limit_m_s2"), "xi_rms": inp.get("xi_rms_max")}
    for ax, m, unit in ((a2, "awz_m_s2", "a_wz (m/s$^2$)"), (a3, "xi_rms", "RMS xi (-)")):
        for k, pt in enumerate(("CoG", "front", "rear")):
            key = f"{m}[{pt}]"
            # over a route the constraints are per segment ("key @ segment"): the worst one is drawn
            per = [c for k2, c in result.constraints.items() if k2 == key or k2.startswith(key + " @ ")]
            if key in sc:
                bound = bool(per)
                ax.semilogx(rs, sc[key], "o-" if bound else ".:", ms=4 if bound else 3, color=POINT_COLOURS[pt],
                            lw=1.5 if bound else 0.8, label=f"{pt}" + (" (constrained)" if bound else ""))
            c = max(per, key=lambda c: c["value"]) if per else None
            if c is not None and opt_r:
                ax.errorbar([opt_r[0]], [c["value"]], yerr=[c["sem"]], fmt="*", ms=11, color=POINT_COLOURS[pt], mec="k")
        if lims[m] is not None:
            ax.axhline(lims[m], color="C3", lw=1.2, ls="--", label=f"limit {lims[m]:.3g}")
        ax.set_ylabel(unit)
        ax.set_ylim(bottom=0)
    for ax in (a1, a2, a3):
        for v in opt_r:
            ax.axvline(v, color="k", lw=0.8, ls="-.")
        ax.grid(True, which="both", alpha=0.25)
    if opt_r:
        a1.errorbar([opt_r[0]], [pe["mean"]], yerr=[pe["sem"]], fmt="*", ms=13, color="C3", mec="k",
                    label=f"optimum: {pe['mean']:.4g} W")
    a1.legend(fontsize=8)
    a2.legend(fontsize=8)
    a3.legend(fontsize=8)
    a3.set_xlabel("external load resistance R_e (ohm)")
    opt = ", ".join(f"{k} = {v:.4g}" for k, v in result.optimum.items())
    route = inp.get("route")
    where = (f"over route {route['name']} ({route['length_km']:.0f} km; time-weighted power, worst segment's a_wz and xi)"
             if route else f"at {inp.get('speed_m_s', math.nan) * 3.6:.4g} km/h, Gd(n0) = {inp.get('gd_m3', math.nan):.3g} m$^3$ "
             f"(class {inp.get('iso_class', '?')})")
    a1.set_title(f"EHSA design {where}, {inp.get('seeds', '?')} seeds x {inp.get('duration_s', math.nan):g} s\n"
                 f"optimum {opt}", fontsize=9)
    return save_figure(fig, path)
