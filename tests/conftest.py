"""Test session set-up.

- Tests run in float64 unless a test asks for float32 explicitly (``dtype="float32"``).
- XLA compiles at optimisation level 0 (compile time dominates the suite).
- One persistent JAX compilation cache for the whole session (``.jax_test_cache`` in the
  repository, git-ignored), shared by the xdist workers and by the command-line subprocesses
  the tests start (``EHSA_JAX_CACHE_DIR``): a program compiled by one worker is loaded, not
  compiled again, by the other; so do the notebook kernels (``JAX_COMPILATION_CACHE_DIR``).
"""

import os
from pathlib import Path

CACHE = Path(__file__).resolve().parents[1] / ".jax_test_cache"
CACHE.mkdir(exist_ok=True)
os.environ.setdefault("EHSA_JAX_CACHE_DIR", str(CACHE))
# JAX reads these at start-up: the notebook kernels and CLI subprocesses share the cache too
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.environ["EHSA_JAX_CACHE_DIR"])
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.2")
# Compiling dominates the suite (the differentiated programs take 30-90 s each at XLA's default
# LLVM level): tests compile at level 0 (values agree to rounding; every comparison in the
# suite is between runs compiled alike or within a stated tolerance). Benchmarks and users
# keep the default. Subprocesses inherit it.
os.environ.setdefault("XLA_FLAGS", "--xla_backend_optimization_level=0")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_compilation_cache_dir", os.environ["EHSA_JAX_CACHE_DIR"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
