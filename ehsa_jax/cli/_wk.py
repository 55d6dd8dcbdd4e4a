"""``ehsa-jax wk``: table (and figure) of the ISO 2631-1 Wk weighting filters."""

from __future__ import annotations

from .._constants import ONE_THIRD_OCTAVE_HZ, WK_KINDS
from ._options import PLOT_SUFFIXES, check_output, save_plot


def add_parser(sub) -> None:
    p = sub.add_parser(
        "wk", help="the ISO 2631-1 Wk weighting filters",
        description="Print |Wk| of the three weighting filters at the one-third-octave band "
        "frequencies 0.1-400 Hz (ISO 2631-1 table, the exact filter, the report's eq. (17) and eq. (16) fits); "
        "optionally plot them.",
    )
    p.add_argument("--plot", metavar="PATH.png", help="figure to write, |Wk| against frequency in Hz, log-log; .png, .pdf or .svg (default: none)")
    p.set_defaults(func=run)


def prepare(args) -> dict:
    """Check --plot before any work: ``plot_path``, ``summary``."""
    plot_path = check_output("--plot", args.plot, PLOT_SUFFIXES)
    return {"plot_path": plot_path, "summary": ["print |Wk| of " + ", ".join(WK_KINDS)
                                              + (f"; figure to {plot_path}" if plot_path else "")]}


def run(args, plan: dict) -> int:
    plot_path = plan["plot_path"]
    import numpy as np

    from ..comfort import wk_response

    f = np.asarray(ONE_THIRD_OCTAVE_HZ)
    mags = {k: np.abs(np.asarray(wk_response(k, f))) for k in WK_KINDS}
    print("|Wk| at the ISO 2631-1 one-third-octave band frequencies (nominal)")
    print(f"{'f (Hz)':>8}" + "".join(f"{k:>10}" for k in WK_KINDS))
    for i, fi in enumerate(f):
        print(f"{fi:>8g}" + "".join(f"{mags[k][i]:>10.4g}" for k in WK_KINDS))
    if plot_path is not None:
        from ..plots import plot_wk

        save_plot("--plot", plot_path, plot_wk)
        print(f"wrote {plot_path}")
    return 0
