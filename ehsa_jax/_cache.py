"""JAX's persistent compilation cache for the command line and long studies.

``EHSA_JAX_CACHE_DIR`` names the folder ("off", "0", "none", "" switch it off); by default it
is ``$XDG_CACHE_HOME/ehsa-jax/jax`` (``~/.cache/ehsa-jax/jax``), unless JAX was configured already.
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
