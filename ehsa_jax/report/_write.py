"""``report.md`` and ``report.json``: every stage's entries beside the report's values."""

from __future__ import annotations

from pathlib import Path

from .._format import format_pm
from .._io import atomic_write_text, write_json
from ._stages import Context


def _cell(value, sem=None) -> str:
    if value is None:
        text = "-"
    elif isinstance(value, str):
        text = value
    elif sem is not None:
        text = format_pm(float(value), float(sem))
    else:
        text = f"{float(value):.4g}"
    return text.replace("|", "\\|").replace("\n", " ")


def write_report(ctx: Context, records: list[dict], command: str = "") -> tuple[Path, Path]:
    """``report.md`` and ``report.json`` in ``ctx.out`` from the stage records."""
    lines = ["# ehsa-jax reproduction of the report's simulation study", ""]
    lines.append(f"Command: `{command or 'ehsa-jax reproduce'}`; vehicle `{ctx.vehicle_spec}`; "
                 f"{'quick mode (few seeds, short runs: a check of the pipeline, not the numbers)' if ctx.quick else 'full study'}. "
                 "Report = M. Keller's thesis (UNSW, 2023); its Gd is in its eq. (13) convention (x2 = ISO 8608), "
                 "ours is ISO 8608. Power: mean F_d v_d per damper unless stated.")
    lines.append("")
    doc = dict(command=command, quick=ctx.quick, vehicle=ctx.vehicle_spec, seeds=ctx.seeds, stages=[])
    for k, r in enumerate(records, 1):
        entries = r["entries"]
        files = list(dict.fromkeys(f for e in entries for f in e.files))
        figures = [f for f in files if f.lower().endswith((".png", ".svg"))]
        tables = [f for f in files if f not in figures]
        how = "reused" if r["reused"] else "computed"
        elapsed = r.get("elapsed_s")
        lines += [f"## {k}. {r['title']} (`{r['name']}`)", "",
                  f"_{how}{'' if elapsed is None else f', {elapsed:.1f} s'}; files in `{r['name']}/`_", ""]
        for f in figures:
            lines += [f"![{Path(f).stem}]({f})", ""]
        if tables:
            lines += ["Tables: " + ", ".join(f"[{Path(f).name}]({f})" for f in tables), ""]
        lines += ["| quantity | report | ehsa-jax | why they differ |", "|---|---|---|---|"]
        for e in entries:
            q = e.title + (f" ({e.unit})" if e.unit else "")
            lines.append(f"| {_cell(q)} | {_cell(e.report)} | {_cell(e.ours, e.ours_sem)} | {_cell(e.why or '')} |")
        lines.append("")
        doc["stages"].append(dict(name=r["name"], title=r["title"], reused=r["reused"], elapsed_s=elapsed,
                                  args=r["args"], figures=figures, tables=tables,
                                  entries=[e.to_json() for e in entries]))
    md = atomic_write_text(ctx.out / "report.md", "\n".join(lines))
    return md, write_json(ctx.out / "report.json", doc)
