"""The one results writer of the benchmarks: each ``bench_*.py`` script owns one section of
``benchmarks/RESULTS.md``, between two ``<!-- bench_name -->`` marker lines, and replaces it
(or appends it) with ``write_results``."""

from __future__ import annotations

import datetime
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the checkout's ehsa_jax first

from _machine import machine_info  # noqa: E402  (benchmarks/_machine.py)

from ehsa_jax._io import atomic_write_text  # noqa: E402

RESULTS = Path(__file__).with_name("RESULTS.md")


def bench_parser(doc: str, quick_help: str):
    """The argument parser every benchmark starts from: ``--quick`` (``quick_help``: what it
    shortens) and ``--no-write`` (leave RESULTS.md alone); ``doc``: the script's docstring."""
    import argparse

    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help=quick_help)
    ap.add_argument("--no-write", action="store_true", help="do not update benchmarks/RESULTS.md")
    return ap


def write_results(name: str, title: str, body: list[str], *, info: dict | None = None, quick: bool = False,
                  path: str | Path = RESULTS) -> str:
    """Write the section of benchmark ``name`` (e.g. "bench_simulate"): a heading with ``title``,
    whether it was a --quick or full run and the local time, the ``body`` lines (the command,
    the tables, notes), then the machine (``info``, default ``machine_info()``). Replaces the
    section between the ``<!-- name -->`` markers of ``path`` or appends it; returns its text."""
    mark = f"<!-- {name} -->"
    now = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    info = machine_info() if info is None else info
    lines = [mark, f"## {title} ({'--quick' if quick else 'full run'}, {now})", "", *body, "", "Machine:", "",
             *[f"- {k}: {v}" for k, v in info.items()], mark]
    section = "\n".join(lines)
    path = Path(path)
    text = path.read_text() if path.exists() else "# Benchmark results\n\n"
    pat = re.compile(re.escape(mark) + r".*?" + re.escape(mark), re.S)
    text = pat.sub(lambda _: section, text) if pat.search(text) else text.rstrip("\n") + "\n\n" + section + "\n"
    atomic_write_text(path, text)
    return section
