"""The package's shape: one direction of imports, no circles, the library never imports the
command line, no private name imported across modules, public names re-exported as
``from ._x import y as y``. Read from the source with ``ast`` (nothing is imported)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "ehsa_jax"

# The pipeline, bottom to top: a module may import its own layer and the layers below.
LAYERS = (
    ("_constants", "_metrics", "_validate", "_limits", "_io", "_stats", "_cache", "_format", "_quotes"),
    ("road",),
    ("dampers", "_tyre"),
    ("vehicle",),
    ("comfort",),
    ("solve",),
    ("_simulate", "_spectral", "_control_variate", "_sequential"),
    ("analysis", "gradients", "measured", "design", "_deprecated"),  # deprecated aliases of old paths
    ("plots",),
    ("studies",),
    ("report",),
    ("cli",),
    ("__init__",),
)
LAYER = {name: i for i, names in enumerate(LAYERS) for name in names}


def _modules() -> dict[str, Path]:
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _is_package(mod: str) -> bool:
    return MODULES[mod].name == "__init__.py"


def _resolve(mod: str, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = mod.split(".") if _is_package(mod) else mod.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(mod: str):
    """(imported module, names taken from it, line) for every import of ``mod`` (also the ones
    inside functions)."""
    tree = ast.parse(MODULES[mod].read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("ehsa_jax"):
                    yield a.name, (), node.lineno
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(mod, node)
            if not target.startswith("ehsa_jax"):
                continue
            names = []
            for a in node.names:
                sub = f"{target}.{a.name}"
                if sub in MODULES:  # "from . import _x": the submodule itself
                    yield sub, (), node.lineno
                else:
                    names.append(a.name)
            if names:
                yield target, tuple(names), node.lineno


EDGES = {m: sorted({t for t, _, _ in _imports(m) if t in MODULES and t != m}) for m in MODULES}


def _top(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_every_module_has_a_layer():
    missing = sorted({_top(m) for m in MODULES} - set(LAYER))
    assert not missing, f"modules outside the pipeline's layers: {missing} (add them to LAYERS)"


def test_no_import_circles():
    index, low, stack, on, comps = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in EDGES[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    for v in sorted(MODULES):
        if v not in index:
            visit(v)
    assert not comps, f"import circles: {comps}"


def test_library_never_imports_the_cli():
    bad = [(m, t) for m, ts in EDGES.items() if _top(m) != "cli" for t in ts if _top(t) == "cli"]
    assert not bad, f"library modules importing ehsa_jax.cli: {bad}"


def test_imports_go_down_the_pipeline():
    bad = [(m, t) for m, ts in EDGES.items() for t in ts if LAYER[_top(t)] > LAYER[_top(m)]]
    assert not bad, f"imports against the pipeline's direction: {bad}"


def test_no_private_name_imported_across_modules():
    bad = []
    for m in MODULES:
        for target, names, line in _imports(m):
            for n in names:
                if n.startswith("_") and not (n.startswith("__") and n.endswith("__")):
                    bad.append(f"{MODULES[m].relative_to(ROOT.parent)}:{line} imports {n} from {target}")
    assert not bad, "private names imported across modules:\n" + "\n".join(bad)


@pytest.mark.parametrize("init", sorted(p for p in ROOT.rglob("__init__.py")), ids=lambda p: str(p.parent.name))
def test_public_names_are_reexported_explicitly(init):
    """``__init__`` files re-export as ``from ._x import y as y`` (no star imports, and no
    public module shadowed by a function of the same name)."""
    tree = ast.parse(init.read_text())
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            for a in node.names:
                assert a.name != "*", f"{init}: star import"
                if not a.name.startswith("_"):
                    assert a.asname == a.name, f"{init}:{node.lineno}: write 'from {node.module} import {a.name} as {a.name}'"
    pkg = init.parent
    public_modules = {p.stem for p in pkg.glob("*.py") if not p.stem.startswith("_")}
    public_modules |= {p.name for p in pkg.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    exported = {a.asname or a.name for n in tree.body if isinstance(n, ast.ImportFrom) and n.module for a in n.names}
    defined = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    clash = sorted(public_modules & (exported | defined))
    assert not clash, f"{init}: names that shadow a public module: {clash}"
