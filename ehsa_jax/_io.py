"""Files: atomic writes, strict JSON, CSV text (one implementation for the whole package).

``atomic_write_bytes`` writes a regular file through a temporary file in the same folder, fsyncs
it and renames it over the target, so a run killed mid-write never leaves a half-written file.
A symbolic link is written through (its target is replaced, the link stays); a path that is not
a regular file (a device such as ``/dev/null``, a FIFO) is written in place, never replaced by a
file. A failed write (disk full, no permission) raises ``OSError``.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import math
import os
import stat
import tempfile
from pathlib import Path

import numpy as np


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see the module docstring); returns the path.
    A failed write raises ``OSError`` with ``filename`` set to ``path``."""
    try:
        return _write_bytes(Path(path), data)
    except OSError as e:
        if e.filename is None and e.errno is not None:  # a failed write(): say which file
            raise OSError(e.errno, e.strerror or str(e), str(path)) from e
        raise


def _write_bytes(path: Path, data: bytes) -> Path:
    target = Path(os.path.realpath(path))  # through symbolic links
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        mode = None
    if mode is not None and not stat.S_ISREG(mode):
        if stat.S_ISDIR(mode):
            raise IsADirectoryError(21, "is a directory", str(path))
        with open(target, "wb") as fh:  # a device or FIFO: write in place, never replace it
            fh.write(data)
            fh.flush()
        return path
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, stat.S_IMODE(mode) if mode is not None else 0o666 & ~_umask())  # as open() would
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


def _umask() -> int:
    """The process's file-creation mask (read without changing it where /proc allows)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # (not thread-safe for the instant it is set; restored at once)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | Path, text: str) -> Path:
    """``atomic_write_bytes`` of UTF-8 text."""
    return atomic_write_bytes(path, text.encode())


def json_safe(obj):
    """A JSON-ready copy: numpy scalars and arrays to Python, tuples to lists, keys to str,
    NaN and inf to None (strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    return obj


def json_text(obj, indent: int | None = 2) -> str:
    """Strict JSON text of ``json_safe(obj)`` with a final newline."""
    return json.dumps(json_safe(obj), indent=indent, allow_nan=False) + "\n"


class JsonRecord:
    """Base of a result dataclass whose JSON document is its fields, as they are."""

    def to_json(self) -> dict:
        """The fields as a dict (``dataclasses.asdict``; ``write_json`` makes it strict JSON)."""
        return dataclasses.asdict(self)


def write_json(path: str | Path, obj) -> Path:
    """``obj`` as strict JSON, written atomically."""
    return atomic_write_text(path, json_text(obj))


def csv_text(header, rows) -> str:
    """CSV text: floats to 6 significant digits, NaN/inf/None as empty cells."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(header))
    for r in rows:
        cells = []
        for v in r:
            if isinstance(v, (np.floating, np.integer, np.bool_)):
                v = v.item()
            if v is None or (isinstance(v, float) and not math.isfinite(v)):
                cells.append("")
            elif isinstance(v, float):
                cells.append(f"{v:.6g}")
            else:
                cells.append(v)
        w.writerow(cells)
    return buf.getvalue()


def write_csv(path: str | Path, header, rows) -> Path:
    """``csv_text`` written atomically."""
    return atomic_write_text(path, csv_text(header, rows))
