"""The notebooks: every committed .ipynb is built from its jupytext source (notebooks/NN_*.py,
same cells), and every notebook executes without error in quick mode (EHSA_QUICK=1 shrinks
sizes)."""

from pathlib import Path

import jupytext
import nbformat
import pytest
from nbclient import NotebookClient

HERE = Path(__file__).resolve().parents[1] / "notebooks"
SOURCES = sorted(HERE.glob("[0-9][0-9]_*.py"))


def _cells(nb):
    return [(c.cell_type, c.source) for c in nb.cells]


@pytest.mark.parametrize("source", SOURCES, ids=[p.stem for p in SOURCES])
def test_notebook_is_built_from_its_source(source):
    built = source.with_suffix(".ipynb")
    assert built.exists(), f"{built.name} missing: build it (notebooks/README.md)"
    assert _cells(nbformat.read(built, as_version=4)) == _cells(jupytext.read(source)), (
        f"{built.name} is out of date with {source.name}: rebuild it (notebooks/README.md)"
    )


RUNTIME_BOUND = {"02_monte_carlo_and_cutoff"}
"""Notebooks whose kernels run at XLA's default optimisation level, as a user's would: their
quick mode runs longer than it compiles (02: 40 s at the suite's level 0, 32 s at level 2). The
others keep level 0 (``conftest.py``) and share the suite's compiled programs (03: 56 s at level
0, 67 s at level 2; 01, 04 and 05 were 1.1-1.7x slower at level 2)."""


@pytest.mark.parametrize("source", SOURCES, ids=[p.stem for p in SOURCES])
def test_notebook_executes(source, tmp_path, monkeypatch):
    monkeypatch.setenv("EHSA_QUICK", "1")
    if source.stem in RUNTIME_BOUND:
        monkeypatch.setenv("XLA_FLAGS", "")
    nb = jupytext.read(source)
    assert nb.cells[0].cell_type == "markdown" and "Purpose" in nb.cells[0].source
    NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors


def test_every_notebook_has_a_source():
    assert len(SOURCES) >= 2
    assert sorted(p.stem for p in HERE.glob("*.ipynb")) == [p.stem for p in SOURCES]
