"""A study folder: ``study.json`` (the study's arguments and their hash) and one
``chunks/chunk_NNNNN.npz`` file per finished chunk of seeds, each written atomically.

A re-run with the same arguments loads the finished chunks and computes the others; a folder
of another study, a chunk file of another study, a chunk file copied under another chunk's
name, a corrupt or incomplete chunk file raise ``StudyError`` naming the file (nothing is ever
mixed or silently recomputed over).
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path

import numpy as np

from .._io import atomic_write_bytes, json_safe, write_json
from .._validate import InputError
from ._scheduler import chunk_plan, progress_bar

STUDY_VERSION = 1


class StudyError(InputError):
    """A study folder that cannot be used with these arguments (never silently mixed)."""


def canonical(x):
    """JSON-ready canonical form (``json_safe``), floats to 7 significant digits (float32 and
    float64 arguments agree)."""
    return json.loads(json.dumps(json_safe(x)), parse_float=lambda s: float(f"{float(s):.7g}"))


def vehicle_signature(vehicle) -> dict:
    """Type and every parameter of a vehicle (SI units, as the vehicle holds them), JSON-ready
    (the study's record of it)."""
    import jax

    leaves = jax.tree_util.tree_flatten_with_path(vehicle)[0]
    return {
        "type": type(vehicle).__name__,
        "structure": str(jax.tree.structure(vehicle)).replace("PyTreeDef", "")[:2000],
        "parameters": {jax.tree_util.keystr(p): canonical(np.asarray(v, dtype=float)) for p, v in leaves},
    }


def run_args(spec) -> dict:
    """The run settings of a ``RunSpec`` as a study records them (the keys of study folders
    written before ``RunSpec``, so that those folders still resume)."""
    return dict(duration=spec.duration, dt=spec.dt, warmup=spec.warmup, wk=spec.wk, cutoff=spec.road_cutoff,
                contact_loss=spec.contact_loss, envelope=spec.envelope, awz_limit=spec.awz_limit, dtype=spec.dtype)


def _differences(old: dict, new: dict) -> str:
    keys = sorted(set(old) | set(new))
    diff = [k for k in keys if old.get(k) != new.get(k)]
    parts = []
    for k in diff[:4]:
        a, b = old.get(k), new.get(k)
        if isinstance(a, dict) or isinstance(b, dict):
            parts.append(f"{k} differs")
        else:
            sa, sb = json.dumps(a), json.dumps(b)
            parts.append(f"{k}: {sa[:40]} in the folder, {sb[:40]} now")
    return "; ".join(parts) + (f"; and {len(diff) - 4} more" if len(diff) > 4 else "")


class StudyFolder:
    """A study's output folder: ``study.json`` (arguments) and ``chunks/chunk_NNNNN.npz``.

    ``template``: the arrays of a finished chunk of ``n`` seeds, ``template(n)`` -> {key:
    array}, whose keys, trailing shapes and dtype kinds every loaded chunk must have;
    ``finite``: the keys whose values must be finite (where ``failed``, if the chunk has it,
    is False).
    """

    def __init__(self, out, args: dict, label=None, template=None, finite=()):
        self.root = Path(out).expanduser()
        self.label = label
        self.args = canonical(args)
        self.hash = hashlib.sha256(json.dumps(self.args, sort_keys=True).encode()).hexdigest()[:16]
        self.chunks = self.root / "chunks"
        self.template, self.finite = template, tuple(finite)

    def open(self) -> None:
        """Create the folder or check that it holds this study (StudyError otherwise)."""
        if self.root.exists() and not self.root.is_dir():
            raise StudyError(f"out {str(self.root)!r} exists and is not a folder")
        self.root.mkdir(parents=True, exist_ok=True)
        self.chunks.mkdir(exist_ok=True)
        meta = self.root / "study.json"
        if meta.exists():
            try:
                old = json.loads(meta.read_text())
            except (OSError, ValueError) as e:
                raise StudyError(f"{meta}: unreadable study file ({e}); use another --out folder") from None
            if old.get("args") != self.args:
                diff = _differences(old.get("args", {}), self.args)
                raise StudyError(
                    f"{str(self.root)!r} holds a study with other arguments ({diff}); "
                    "use another --out folder or the same arguments to resume"
                )
        else:
            stray = sorted(self.chunks.glob("chunk_*.npz"))
            if stray:
                raise StudyError(f"{str(self.chunks)!r} has chunk files but no study.json; use another --out folder")
            write_json(meta, {"study_version": STUDY_VERSION, "label": self.label, "args_hash": self.hash,
                              "args": self.args})

    def path(self, c: int) -> Path:
        """The file of chunk ``c``."""
        return self.chunks / f"chunk_{c:05d}.npz"

    def load(self, c: int, seeds) -> dict | None:
        """The arrays of finished chunk ``c`` (None when it is not there), checked: this study's
        hash, the chunk's own ``seeds`` (ids), the template's keys and shapes, finite values."""
        p = self.path(c)
        if not p.exists():
            return None
        try:
            with np.load(p, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
            raise StudyError(f"{p}: unreadable (corrupt) chunk file ({e}); delete it to recompute that chunk") from None
        if "args_hash" not in data:
            raise StudyError(f"{p}: not a chunk file of this package (no arguments hash); delete it")
        if str(data.pop("args_hash")) != self.hash:
            raise StudyError(f"{p} belongs to another study (arguments hash differs); use another --out folder")
        seeds = np.asarray(seeds)
        got = data.get("seeds")
        if got is None or got.shape != seeds.shape or not np.array_equal(got, seeds):
            shown = "none" if got is None else f"{got.tolist()[:4]}"
            raise StudyError(f"{p}: holds the seeds {shown}, not those of chunk {c} ({seeds.tolist()[:4]}); "
                             "a chunk file copied or renamed? delete it to recompute that chunk")
        if self.template is not None:
            self._check(p, data, self.template(seeds.size))
        return data

    def _check(self, p: Path, data: dict, template: dict) -> None:
        missing = sorted(set(template) - set(data))
        if missing:
            raise StudyError(f"{p}: incomplete chunk file (no {', '.join(missing)}); delete it to recompute that chunk")
        for k, t in template.items():
            v = data[k]
            if v.shape != t.shape or (v.dtype.kind in "US") != (t.dtype.kind in "US"):
                raise StudyError(f"{p}: {k} has shape {v.shape} ({v.dtype}), not {t.shape} ({t.dtype}); "
                                 "delete it to recompute that chunk")
        ok = ~data["failed"].astype(bool) if "failed" in data else True
        for k in self.finite:
            v = data[k]
            bad = ~np.isfinite(v) & np.reshape(ok, np.shape(ok) + (1,) * (v.ndim - np.ndim(ok)))
            if np.any(bad):
                raise StudyError(f"{p}: {k} has {int(np.sum(bad))} non-finite value(s) where finite ones are "
                                 "required; delete it to recompute that chunk")

    def save(self, c: int, data: dict) -> None:
        """Write chunk ``c`` atomically, tagged with the arguments hash."""
        buf = io.BytesIO()
        np.savez(buf, args_hash=np.asarray(self.hash), **data)
        atomic_write_bytes(self.path(c), buf.getvalue())


def resume(out, args, label, ids, chunk_seeds, process_index, process_count, kind, progress,
           template=None, finite=()):
    """Open the study folder (checking its stored arguments), load the finished chunks and
    pick this process's remaining ones. Returns (plan, folder or None, done, mine, progress bar)."""
    plan = chunk_plan(len(ids), chunk_seeds)
    folder = StudyFolder(out, args, label, template, finite) if out is not None else None
    done: dict[int, dict] = {}
    if folder is not None:
        folder.open()
        for c, a, b in plan:
            data = folder.load(c, ids[a:b])
            if data is not None:
                done[c] = data
    mine = [p for p in plan if p[0] % process_count == process_index and p[0] not in done]
    return plan, folder, done, mine, progress_bar(len(plan), len(done), label=kind, enabled=progress)


def merge_chunks(plan, done: dict, data: dict, seed_axis: int) -> list[int]:
    """Fill ``data`` (arrays of every seed: ``seeds`` (n,), the others with the seeds on axis
    ``seed_axis``) from the finished chunks ``done`` ({chunk: arrays}); returns the chunks of
    ``plan`` that are missing."""
    missing = []
    for c, a, b in plan:
        if c not in done:
            missing.append(c)
            continue
        for k, v in done[c].items():
            data[k][(slice(None),) * (0 if k == "seeds" else seed_axis) + (slice(a, b),)] = v
    return missing
