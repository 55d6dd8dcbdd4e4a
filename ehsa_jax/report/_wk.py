"""Stage ``wk`` (the report's Fig. 18): the Wk weighting filters against the ISO 2631-1 table."""

from __future__ import annotations

from .._quotes import ISO2631_WK_TABLE
from ._stages import Context, Entry, write_table


def wk_args(ctx: Context) -> dict:
    return dict(table=[list(r) for r in ISO2631_WK_TABLE])


def wk_run(ctx: Context) -> list[Entry]:
    import numpy as np

    from ..comfort import WK_KINDS, wk_response
    from ..plots import dress, plot_wk, save_figure, subplots

    f = np.array([r[0] for r in ISO2631_WK_TABLE])
    ref = np.array([r[1] for r in ISO2631_WK_TABLE])
    mags = {k: np.abs(np.asarray(wk_response(k, f))) for k in WK_KINDS}
    err = {k: mags[k] / ref - 1.0 for k in WK_KINDS}
    out = ctx.folder
    header = ["f_hz", "iso_table"] + [f"wk_{k}" for k in WK_KINDS] + [f"rel_dev_{k}" for k in WK_KINDS]
    rows = [[float(f[i]), float(ref[i])] + [float(mags[k][i]) for k in WK_KINDS] + [float(err[k][i]) for k in WK_KINDS]
            for i in range(f.size)]
    tab = write_table(out, "wk_table", header, rows, dict(source="ISO 2631-1:1997 Table 3 (nominal frequencies)"))
    fig1 = plot_wk(out / "wk.png")
    fig, ax = subplots(figsize=(7.5, 4.2))
    for k, style in zip(WK_KINDS, ("o-", "s--", "^:")):
        ax.loglog(f, mags[k] / ref, style, ms=3, label=k)
    ax.axhline(1.0, color="k", lw=0.6)
    dress(ax, "frequency f (Hz)", "|Wk| / ISO 2631-1 table value (-)", "Wk filters relative to the ISO 2631-1 table (1 = exact)")
    files = ctx.files(fig1, save_figure(fig, out / "wk_deviation.png"), *tab)

    def worst(k, a, b):
        sel = (f >= a) & (f <= b)
        return 100 * float(np.max(np.abs(err[k][sel])))

    return [
        Entry("ISO 2631-1 analogue filter (iso2631): max |Wk/table - 1|, 0.1-400 Hz", None, worst("iso2631", 0.1, 400),
              "the report fits eq. (17) instead of using the standard's filter; residual: nominal vs exact band centres",
              "%", files=files),
        Entry("report eq. (17), 5th order: max |Wk/table - 1|, 0.2-31.5 Hz", "much better approximation (Fig. 18)",
              worst("eq17", 0.2, 31.5), "iirlpnorm fit of the report; a_wz changes by < 1 % (docs/reproduction.md)", "%",
              files=files),
        Entry("report eq. (17): max |Wk/table - 1|, 40-80 Hz", None, worst("eq17", 40, 80),
              f"high above the ride band, no 100 Hz band limit (x{mags['eq17'][-1] / ref[-1]:.0f} at 400 Hz); "
              "the body barely moves there", "%", files=files),
        Entry("report eq. (16), 2nd order: max |Wk/table - 1|, 0.5-80 Hz", "not a good approximation (Fig. 18)",
              worst("eq16", 0.5, 80), "", "%", files=files),
    ]
