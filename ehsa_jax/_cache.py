"""JAX's persistent compilation cache for the command line and long studies, and beside it the
exported programs (``jax.export``) that let a later process skip tracing.

``EHSA_JAX_CACHE_DIR`` names the folder ("off", "0", "none", "" switch both off); by default it
is ``$XDG_CACHE_HOME/ehsa-jax/jax`` (``~/.cache/ehsa-jax/jax``), unless JAX was configured already.
The exported programs live in its subfolder ``ehsa-exported/``, one file per key.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

CACHE_ENV = "EHSA_JAX_CACHE_DIR"
CACHE_MIN_COMPILE_S = 0.0
CACHE_OFF = ("", "0", "off", "none", "false", "no")


def enable_compilation_cache() -> str | None:
    """Point JAX's persistent compilation cache at the user cache dir; returns it (or None)."""
    import jax

    env = os.environ.get(CACHE_ENV)
    if env is not None:
        if env.strip().lower() in CACHE_OFF:
            return None
        path = Path(env).expanduser()
    elif jax.config.jax_compilation_cache_dir:  # the user configured JAX already
        return jax.config.jax_compilation_cache_dir
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        path = Path(base) / "ehsa-jax" / "jax"
    try:
        path.mkdir(parents=True, exist_ok=True)
        if not os.access(path, os.W_OK):
            raise PermissionError(f"{path} is not writable")
    except OSError as e:
        if env is not None:
            print(f"ehsa-jax: warning: {CACHE_ENV}={env!r}: cannot use it as a cache ({e}); compilation cache disabled", file=sys.stderr)
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", CACHE_MIN_COMPILE_S)
    return str(path)


# --------------------------------------------------------------------------------------
# Exported programs: a jitted function's StableHLO (``jax.export``) kept beside the compilation
# cache, so a later process skips tracing and lowering (the compilation cache then skips XLA).

EXPORT_FOLDER = "ehsa-exported"
_MAGIC = b"ehsa-jax exported v1\n"


def export_cache_dir() -> Path | None:
    """The folder of exported programs: ``ehsa-exported/`` inside JAX's compilation cache folder,
    or None when that cache is off (not configured, or ``EHSA_JAX_CACHE_DIR`` "off") or the
    ``flatbuffers`` package that ``jax.export`` serialises with is missing."""
    import importlib.util

    import jax

    if importlib.util.find_spec("flatbuffers") is None:
        return None
    env = os.environ.get(CACHE_ENV)
    if env is not None and env.strip().lower() in CACHE_OFF:
        return None
    base = jax.config.jax_compilation_cache_dir
    return Path(base) / EXPORT_FOLDER if base else None


def _source_hash() -> str:
    """sha256 of the package's source files (any edit invalidates every exported program)."""
    import hashlib

    if not _SOURCE_HASH:
        root = Path(__file__).resolve().parent
        h = hashlib.sha256()
        for path in sorted(root.rglob("*.py")):
            h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
        _SOURCE_HASH.append(h.hexdigest())
    return _SOURCE_HASH[0]


_SOURCE_HASH: list = []


def _cpu_flags() -> str:
    """The host CPU's model and feature flags (the program is compiled for the CPU it runs on)."""
    try:
        with open("/proc/cpuinfo") as fh:
            lines = [ln for ln in fh.read(65536).splitlines() if ln.startswith(("flags", "model name"))]
        return "\n".join(sorted(set(lines)))
    except OSError:
        import platform

        return platform.processor() or platform.machine()


def exported_key(*parts) -> str:
    """The file key of an exported program: sha256 of the jax/jaxlib versions, the platform and
    the flags that change tracing, the package source hash and ``repr(parts)`` (which must name
    everything else the traced program depends on: structure, shapes, dtypes, static values)."""
    import hashlib

    import jax
    import jaxlib

    cfg = jax.config
    env = (jax.__version__, jaxlib.__version__, jax.default_backend(), str(jax.devices()[0].device_kind),
           cfg.jax_enable_x64, cfg.jax_default_matmul_precision, cfg.jax_numpy_rank_promotion, _source_hash(),
           os.environ.get("XLA_FLAGS", ""), _cpu_flags())
    return hashlib.sha256(repr((env, parts)).encode()).hexdigest()


def _read(name: str) -> bytes | None:
    """The payload of the cache file ``name`` when it is whole (magic + sha256 + payload)."""
    import hashlib

    folder = export_cache_dir()
    if folder is None:
        return None
    try:
        blob = (folder / name).read_bytes()
    except OSError:
        return None
    head = len(_MAGIC) + 32
    if len(blob) <= head or not blob.startswith(_MAGIC) or hashlib.sha256(blob[head:]).digest() != blob[len(_MAGIC):head]:
        return None
    return blob[head:]


def _write(name: str, data: bytes) -> None:
    """Store ``data`` as the cache file ``name`` (atomically; a failed write is ignored)."""
    import hashlib

    from ._io import atomic_write_bytes

    folder = export_cache_dir()
    if folder is None:
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(folder / name, _MAGIC + hashlib.sha256(data).digest() + data)
    except OSError:  # the cache is an optimisation; the run goes on without it
        pass


def load_exported(key: str):
    """The exported program stored under ``key`` (a ``jax.export.Exported``), or None when there
    is none, or it is unreadable, truncated or corrupt (checked by its sha256 before parsing)."""
    data = _read(f"{key}.jaxexport")
    if data is None:
        return None
    try:
        from jax import export

        return export.deserialize(bytearray(data))
    except Exception:  # noqa: BLE001 - an unreadable program is traced again
        return None


def save_exported(key: str, exported) -> None:
    """Store ``exported`` (a ``jax.export.Exported``) under ``key``."""
    try:
        data = bytes(exported.serialize())
    except Exception:  # noqa: BLE001 - not serialisable: the run goes on without the cache
        return
    _write(f"{key}.jaxexport", data)


def load_value(key: str):
    """A small JSON value stored under ``key`` by ``save_value``, or None."""
    import json

    data = _read(f"{key}.json")
    try:
        return None if data is None else json.loads(data)
    except ValueError:
        return None


def save_value(key: str, value) -> None:
    """Store a small JSON-ready value under ``key``."""
    import json

    _write(f"{key}.json", json.dumps(value).encode())
