"""The stages of ``reproduce``: report entries, the context every stage sees, and running the
stages with reuse of finished ones (``done.json``)."""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any, Callable

from .._io import json_safe, write_csv, write_json


@dataclasses.dataclass(frozen=True)
class Entry:
    """One row of the report: a quantity, the report's value and ours.

    ``report``/``ours``: a number (in ``unit``), a short text, or None (not given);
    ``ours_sem``: the standard error (or the stated spread) of ours, same unit; ``why``: one
    line on why they differ (empty when they agree); ``files``: figures and tables behind
    the row, relative to the report folder.
    """

    title: str
    report: float | str | None
    ours: float | str | None
    why: str = ""
    unit: str = ""
    ours_sem: float | None = None
    files: tuple[str, ...] = ()

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d.update({k: _plain(d[k]) for k in ("report", "ours", "ours_sem")})  # array scalars (numpy, jax) to float
        return json_safe(d)

    @classmethod
    def from_json(cls, d: dict) -> "Entry":
        return cls(**dict(d, files=tuple(d.get("files", ()))))


def _plain(v):
    return v if v is None or isinstance(v, (str, int, float)) else float(v)


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


@dataclasses.dataclass(frozen=True)
class Context:
    """What every stage sees: the report folder ``out``, the ``quick`` flag, the vehicle
    (``vehicle_spec`` as given, ``vehicle`` loaded), ``seeds`` (--seeds, None: each stage's
    default), ``progress`` (progress bars of long stages on stderr), ``log`` (one line to
    stderr) and ``stage`` (the name of the stage being run; set by ``run_stages``)."""

    out: Path
    quick: bool = False
    vehicle_spec: str = "sunswift-vii"
    vehicle: Any = None
    seeds: int | None = None
    progress: bool = True
    log: Callable[[str], None] = _log
    stage: str = ""

    @property
    def folder(self) -> Path:
        """The stage's output folder, ``out/<stage>``."""
        return self.out / self.stage

    def rel(self, path) -> str:
        """``path`` relative to ``out`` (POSIX), as written in report.md."""
        return Path(path).resolve().relative_to(self.out.resolve()).as_posix()

    def files(self, *paths) -> tuple[str, ...]:
        """``rel`` of each path."""
        return tuple(self.rel(p) for p in paths)

    def n_seeds(self, full: int, quick: int) -> int:
        """Road seeds of a stage: --seeds if given, else ``quick`` or ``full``."""
        return int(self.seeds) if self.seeds is not None else (quick if self.quick else full)

    def vehicle_signature(self) -> dict:
        """The vehicle's type and parameters (changing any reruns the stages that use it)."""
        return car_signature(self.vehicle_spec, self.vehicle)


def car_signature(spec: str, car) -> dict:
    """The vehicle's spec (as given) with its type and parameters."""
    from ..studies import vehicle_signature

    return dict(spec=spec, **vehicle_signature(car))


@dataclasses.dataclass(frozen=True)
class Stage:
    """A step of the reproduction: ``run(ctx)`` writes into ``ctx.folder`` and returns its
    entries; ``args(ctx)`` is the JSON-ready dict of everything its results depend on (equal
    args: the finished stage is reused); ``version``: bump it when ``run`` changes."""

    name: str
    title: str
    run: Callable[[Context], list[Entry]]
    args: Callable[[Context], dict]
    version: int = 1


def write_table(folder: Path, stem: str, header, rows, meta: dict | None = None) -> tuple[Path, Path]:
    """``stem.csv`` and ``stem.json`` (``{"columns", "rows", **meta}``) in ``folder``."""
    csv_path = write_csv(folder / f"{stem}.csv", header, rows)
    doc = dict(meta or {}, columns=list(header), rows=[dict(zip(header, r)) for r in rows])
    return csv_path, write_json(folder / f"{stem}.json", doc)


def _canonical(args: dict) -> dict:
    """The args as they read back from JSON (tuples -> lists, floats to 10 digits)."""
    def canon(x):
        if isinstance(x, float):
            return float(f"{x:.10g}")
        if isinstance(x, list):
            return [canon(v) for v in x]
        if isinstance(x, dict):
            return {k: canon(v) for k, v in x.items()}
        return x

    return json.loads(json.dumps(canon(json_safe(args)), sort_keys=True))


def _load_done(folder: Path) -> dict | None:
    try:
        doc = json.loads((folder / "done.json").read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and "args" in doc and "entries" in doc else None


def run_stages(ctx: Context, stages: list[Stage]) -> list[dict]:
    """Run (or reuse) each stage; returns one record per stage: name, title, reused,
    elapsed_s, args and entries (``Entry``). One line per stage goes to ``ctx.log``."""
    records = []
    for k, stage in enumerate(stages, 1):
        sctx = dataclasses.replace(ctx, stage=stage.name)
        args = _canonical(dict(stage.args(sctx), stage_version=stage.version))
        folder = sctx.folder
        done = _load_done(folder)
        head = f"reproduce [{k}/{len(stages)}] {stage.name}"
        if done is not None and done["args"] == args:
            entries = [Entry.from_json(e) for e in done["entries"]]
            if all((ctx.out / f).is_file() for e in entries for f in e.files):
                ctx.log(f"{head}: reused (computed in {done.get('elapsed_s', 0):.1f} s)")
                records.append(dict(name=stage.name, title=stage.title, reused=True,
                                    elapsed_s=done.get("elapsed_s"), args=args, entries=entries))
                continue
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "done.json").unlink(missing_ok=True)  # an interrupted run must not look finished
        t0 = time.perf_counter()
        entries = list(stage.run(sctx))
        elapsed = time.perf_counter() - t0
        write_json(folder / "done.json", dict(stage=stage.name, title=stage.title, elapsed_s=elapsed, args=args,
                                              entries=[e.to_json() for e in entries]))
        ctx.log(f"{head}: {elapsed:.1f} s")
        records.append(dict(name=stage.name, title=stage.title, reused=False, elapsed_s=elapsed, args=args, entries=entries))
    return records
