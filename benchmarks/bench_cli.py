"""How fast the ``ehsa-jax`` command answers: ``--help`` (top level and every command) and a small
``simulate``, cold and warm, each a fresh subprocess as a user runs it.

- cold: no byte code (``PYTHONPYCACHEPREFIX`` an empty folder, ``PYTHONDONTWRITEBYTECODE``: every
  module compiled from source) and, for ``simulate``, an empty JAX compilation cache
  (``EHSA_JAX_CACHE_DIR``);
- warm: the same command as users run it again: the installed ``__pycache__`` byte code and, for
  ``simulate``, the compilation cache the cold run filled (best of N).

Wall time and CPU time (user + system of the child) are both printed: on a busy machine the
wall time of a run mostly measures the other processes. Targets (issue 15, item 7): every
``--help`` <= 0.3 s, a warm ``simulate --seeds 4 --duration 2`` <= 2 s.

    python benchmarks/bench_cli.py            # N = 5, writes its section of RESULTS.md
    python benchmarks/bench_cli.py --quick    # N = 2, top-level --help and simulate only
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _results import write_results

from ehsa_jax.cli._main import COMMANDS

SIMULATE = ["simulate", "--seeds", "4", "--duration", "2", "--speed-kmh", "60", "--iso-class", "B"]
HELP_TARGET_S, SIMULATE_TARGET_S = 0.3, 2.0


def timed(argv: list[str], env: dict) -> tuple[float, float]:
    """(wall s, child CPU s) of ``python -m ehsa_jax.cli ARGV``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "ehsa_jax.cli", *argv], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"ehsa-jax {' '.join(argv)} failed ({proc.returncode}): {proc.stderr.strip()[-500:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def cold_warm(argv: list[str], n: int, scratch: Path, jax_cache: bool) -> dict:
    """The first run in fresh caches, then the best of ``n`` warm runs."""
    name = "_".join(argv)[:40]
    warm_env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPYCACHEPREFIX", "PYTHONDONTWRITEBYTECODE")}
    warm_env["EHSA_JAX_CACHE_DIR"] = str(scratch / f"jax_{name}") if jax_cache else "off"
    cold_env = dict(warm_env, PYTHONPYCACHEPREFIX=str(scratch / f"pyc_{name}"), PYTHONDONTWRITEBYTECODE="1")
    cold = timed(argv, cold_env)
    timed(argv, warm_env)  # writes any byte code the checkout lacks
    warm = [timed(argv, warm_env) for _ in range(n)]
    best = min(warm)
    return dict(cold_wall=cold[0], cold_cpu=cold[1], warm_wall=best[0], warm_cpu=best[1],
                warm_median=sorted(w for w, _ in warm)[len(warm) // 2])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="N = 2 and only the top-level --help and simulate")
    ap.add_argument("--repeats", type=int, default=None, help="warm runs per command (default 5, --quick 2)")
    ap.add_argument("--no-write", action="store_true", help="print only, do not update RESULTS.md")
    args = ap.parse_args(argv)
    n = args.repeats or (2 if args.quick else 5)
    names = [c.__name__.rsplit("._", 1)[-1] for c in COMMANDS]
    cases = [(["--help"], False)] + ([] if args.quick else [([c, "--help"], False) for c in names]) + [(SIMULATE, True)]
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_cli_") as tmp:
        for cmd, jax_cache in cases:
            r = cold_warm(cmd, n, Path(tmp), jax_cache)
            target = SIMULATE_TARGET_S if jax_cache else HELP_TARGET_S
            rows.append((" ".join(cmd), r, target))
            print(f"ehsa-jax {' '.join(cmd):<58} cold {r['cold_wall']:6.2f} s ({r['cold_cpu']:5.2f} CPU)  "
                  f"warm {r['warm_wall']:6.2f} s ({r['warm_cpu']:5.2f} CPU, median {r['warm_median']:.2f})  "
                  f"target {target:g} s", flush=True)
    load = os.getloadavg()
    body = [f"`python benchmarks/bench_cli.py{' --quick' if args.quick else ''}`: each command a fresh subprocess "
            f"(`python -m ehsa_jax.cli ...`); cold = no byte code (every module compiled from source) and an empty "
            f"JAX compilation cache for simulate; warm = the installed byte code and the filled cache, best of {n}. CPU = user + system time of the child. "
            f"Load average during the run: {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (1/5/15 min).", "",
            "| command | cold wall (s) | cold CPU (s) | warm wall (s) | warm CPU (s) | target (s) |",
            "|---|---|---|---|---|---|"]
    body += [f"| `ehsa-jax {c}` | {r['cold_wall']:.2f} | {r['cold_cpu']:.2f} | {r['warm_wall']:.2f} | "
             f"{r['warm_cpu']:.2f} | {t:g} |" for c, r, t in rows]
    if not args.no_write:
        write_results("bench_cli", "command-line latency (`bench_cli.py`)", body, quick=args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
