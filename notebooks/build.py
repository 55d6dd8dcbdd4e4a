"""Build the notebooks: execute each jupytext source notebooks/NN_*.py and write NN_*.ipynb.

    python notebooks/build.py            # every notebook, full size
    python notebooks/build.py 02 05      # those whose names start so

EHSA_QUICK=1 in the environment runs them small (what the tests do; do not commit those).
"""

import sys
from pathlib import Path

import jupytext
from nbclient import NotebookClient

HERE = Path(__file__).resolve().parent


def build(only=()) -> None:
    sources = sorted(HERE.glob("[0-9][0-9]_*.py"))
    chosen = [p for p in sources if not only or any(p.name.startswith(o) for o in only)]
    if not chosen:
        raise SystemExit(f"no notebook source matches {' '.join(only)}; have {', '.join(p.stem for p in sources)}")
    for src in chosen:
        nb = jupytext.read(src)
        NotebookClient(nb, timeout=3600, kernel_name="python3", resources={"metadata": {"path": str(HERE)}}).execute()
        jupytext.write(nb, src.with_suffix(".ipynb"))
        print("wrote", src.with_suffix(".ipynb"), flush=True)


if __name__ == "__main__":
    build(sys.argv[1:])
