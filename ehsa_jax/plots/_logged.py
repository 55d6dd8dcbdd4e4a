"""The logged-data figure (the report's Figs. 33-36)."""

from __future__ import annotations

from ._style import save_figure, subplots

def plot_log(analysis, path):
    """Logged-data figure (report Figs. 33-36) of a ``measured.Analysis``: damper velocity
    (m/s) and power (W) against time (s), and histograms of the damper velocity (m/s) and
    force (N) per corner. Saves to ``path`` and returns it."""
    t, s = analysis.t, analysis.series
    corners = list(analysis.summary["corners"])
    fig, axes = subplots(2, 2, figsize=(11, 7))
    for c in corners:
        axes[0, 0].plot(t, s[f"vd_{c}"], lw=0.6, label=c)
        axes[0, 1].plot(t, s[f"power_{c}"], lw=0.6, label=f"{c}: mean {analysis.summary['corners'][c]['power_mean_W']:.3g} W")
        axes[1, 0].hist(s[f"vd_{c}"], bins=60, histtype="step", label=c)
        axes[1, 1].hist(s[f"fd_{c}"], bins=60, histtype="step", label=c)
    axes[0, 0].set(xlabel="time (s)", ylabel="damper velocity (m/s)", title="Damper velocity")
    axes[0, 1].set(xlabel="time (s)", ylabel="damper power F v (W)", title="Instantaneous damper power")
    axes[1, 0].set(xlabel="damper velocity (m/s)", ylabel="samples", title="Velocity histogram")
    axes[1, 1].set(xlabel="damper force (N)", ylabel="samples", title="Force histogram")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        if corners:
            ax.legend(fontsize=8)
    save_figure(fig, path)
    return path
