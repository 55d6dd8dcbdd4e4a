"""A study folder: ``study.json`` (the study's arguments and their hash) and one
``chunks/chunk_NNNNN.npz`` file per finished chunk of seeds, each written atomically.

A re-run with the same arguments loads the finished chunks and computes the others; a folder
of another study, a ``study.json`` that is not a study file (not UTF-8, not JSON, not an object
with an ``args`` object), a chunk file written under other arguments (each chunk file holds the
arguments it was computed with; the message names the differing setting), a chunk file copied
under another chunk's name, a corrupt or incomplete chunk file raise ``StudyError`` naming the
file (nothing is ever mixed or silently recomputed over).

The batch size, the number of workers and of devices are not arguments: a column's numbers do
not depend on them, bit for bit (``solve.batch_width``), so a folder may be resumed or shared
with any of them.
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


CHUNK_STEPS_DEFAULT = 1000
"""``RunSpec.chunk_steps``'s default: recorded in the arguments only when another is used."""


def run_args(spec) -> dict:
    """The run settings of a ``RunSpec`` as a study records them (the keys of study folders
    written before ``RunSpec``, so that those folders still resume). ``chunk_steps`` (time
    steps per compiled chunk: the metric integrals are summed per chunk, so it changes results
    at rounding level) is recorded when it is not the default; ``batch_size`` and ``workers``
    change nothing and are not recorded."""
    out = dict(duration=spec.duration, dt=spec.dt, warmup=spec.warmup, wk=spec.wk, cutoff=spec.road_cutoff,
               contact_loss=spec.contact_loss, envelope=spec.envelope, awz_limit=spec.awz_limit, dtype=spec.dtype)
    if spec.chunk_steps != CHUNK_STEPS_DEFAULT:
        out["chunk_steps"] = spec.chunk_steps
    return out


_MISSING = object()


def _changed(a, b, key: str = "") -> list:
    """Dotted keys where the JSON values a and b differ (into nested objects), with the values."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b), key=str):
            out += _changed(a.get(k, _MISSING), b.get(k, _MISSING), f"{key}.{k}" if key else str(k))
        return out
    return [] if a == b else [(key, a, b)]


def _differences(old: dict, new: dict, where=("in the folder", "now")) -> str:
    """The settings that differ between two argument dicts, for a message: ``key: old <where[0]>,
    new <where[1]>`` (the first four, into nested objects)."""
    diff = _changed(old, new)
    parts = []
    for k, a, b in diff[:4]:
        sa, sb = ("absent" if x is _MISSING else json.dumps(x)[:40] for x in (a, b))
        parts.append(f"{k}: {sa} {where[0]}, {sb} {where[1]}")
    return "; ".join(parts) + (f"; and {len(diff) - 4} more" if len(diff) > 4 else "")


_JSON_TYPES = {dict: "an object", list: "an array", str: "a string", int: "a number", float: "a number",
               bool: "a boolean", type(None): "null"}


def _read_study_file(meta: Path) -> dict:
    """The arguments stored in ``study.json`` (StudyError naming the file unless it is UTF-8
    JSON: an object with an ``args`` object)."""
    hint = "use another --out folder (or delete the folder to start again)"
    try:
        text = meta.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise StudyError(f"{meta}: not a study file (not UTF-8 text: byte {e.start}); {hint}") from None
    except OSError as e:
        raise StudyError(f"{meta}: unreadable study file ({e}); {hint}") from None
    try:
        doc = json.loads(text)
    except ValueError as e:
        raise StudyError(f"{meta}: unreadable study file (not JSON: {e}); {hint}") from None
    if not isinstance(doc, dict):
        raise StudyError(f"{meta}: not a study file (the document is {_JSON_TYPES.get(type(doc), type(doc).__name__)}, "
                         f"not an object with 'args'); {hint}")
    if "args" not in doc:
        raise StudyError(f"{meta}: not a study file (no 'args' key; keys {sorted(doc)[:6]}); {hint}")
    if not isinstance(doc["args"], dict):
        raise StudyError(f"{meta}: not a study file ('args' is {_JSON_TYPES.get(type(doc['args']), 'not an object')}, "
                         f"not an object); {hint}")
    return doc["args"]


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
        if meta.exists() or meta.is_symlink():
            old = _read_study_file(meta)
            if old != self.args:
                diff = _differences(old, self.args)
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
        """The arrays of finished chunk ``c`` (None when it is not there), checked: the arguments
        it was computed with (those of ``study.json``; the differing settings named otherwise)
        and their hash, the chunk's own ``seeds`` (ids), the template's keys and shapes, finite
        values."""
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
        if "args_json" in data:  # the arguments it was computed with (older chunk files: the hash only)
            stored = data.pop("args_json")
            try:
                args = json.loads(stored.tobytes().decode("utf-8")) if stored.ndim == 1 and stored.dtype == np.uint8 else None
            except ValueError:  # UnicodeDecodeError included
                args = None
            if not isinstance(args, dict):
                raise StudyError(f"{p}: unreadable stored arguments (not a JSON object); delete it to recompute "
                                 "that chunk")
            if args != self.args:
                diff = _differences(args, self.args, ("in the chunk", "in study.json"))
                raise StudyError(f"{p}: computed under other arguments than the study's ({diff}); "
                                 "delete it to recompute that chunk")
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
        """Write chunk ``c`` atomically, with the arguments it was computed with and their hash."""
        buf = io.BytesIO()
        np.savez(buf, args_hash=np.asarray(self.hash), args_json=np.frombuffer(json.dumps(self.args, sort_keys=True).encode(), np.uint8),
                 **data)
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
