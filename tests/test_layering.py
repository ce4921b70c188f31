"""The import graph, read from the source: layers point one way, no circles, no private names.

controller/ (pure computation) imports nothing of robots/ or server/, nor any I/O library;
robots/ (the NAO and the wire layer) imports nothing of server/; no first-party module takes
part in an import circle (lazy imports inside functions included); no module imports another
package's private (``_``) names.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("controller", "robots", "server")
IO_LIBS = {"zenoh", "viser", "mujoco", "mcap", "socket", "subprocess", "threading", "qi"}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for p in (ROOT / pkg).rglob("*.py"):
            parts = p.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = p
    return out


MODULES = _modules()


def _imports(name: str) -> list[tuple[str, tuple[str, ...], int]]:
    """(module, names imported from it, line) for every import in ``name``'s source."""
    path = MODULES[name]
    tree = ast.parse(path.read_text(), str(path))
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, (), node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            out.append((base, tuple(a.name for a in node.names), node.lineno))
    return out


def _targets(name: str) -> set[str]:
    """The first-party modules ``name`` imports (``from pkg import mod`` counts as ``pkg.mod``)."""
    out = set()
    for mod, names, _ in _imports(name):
        if mod.split(".")[0] not in PACKAGES:
            continue
        subs = [f"{mod}.{n}" for n in names if f"{mod}.{n}" in MODULES]
        out.update(subs or ([mod] if mod in MODULES else []))
    out.discard(name)
    return out


@pytest.mark.parametrize(("layer", "forbidden"), [
    ("controller", {"robots", "server"} | IO_LIBS),
    ("robots", {"server"}),
])
def test_layers_point_one_way(layer: str, forbidden: set[str]) -> None:
    bad = [f"{name}:{line} imports {mod}"
           for name in MODULES if name.split(".")[0] == layer
           for mod, _, line in _imports(name) if mod.split(".")[0] in forbidden]
    assert not bad, "\n".join(bad)


def test_no_import_circles() -> None:
    graph = {name: _targets(name) for name in MODULES}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []

    def visit(v: str) -> None:             # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    # a package's __init__ re-exporting its own modules is not a circle worth forbidding
    circles = [c for c in circles if not all(m.startswith(min(c, key=len)) for m in c)]
    assert not circles, f"import circles: {circles}"


def test_no_private_names_across_packages() -> None:
    bad = []
    for name, path in MODULES.items():
        own = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for mod, names, line in _imports(name):
            if mod.split(".")[0] not in PACKAGES:
                continue
            target_pkg = mod if (ROOT / mod.replace(".", "/")).is_dir() else mod.rpartition(".")[0]
            if target_pkg == own:
                continue
            priv = [n for n in names if n.startswith("_") and not n.startswith("__")]
            priv += [p for p in mod.split(".") if p.startswith("_") and not p.startswith("__")]
            if priv:
                bad.append(f"{name}:{line} imports {priv} from {mod}")
    assert not bad, "\n".join(bad)


def test_every_package_names_its_public_surface() -> None:
    missing = [name for name, path in MODULES.items() if path.name == "__init__.py"
               and ast.get_docstring(ast.parse(path.read_text())) is None]
    assert not missing, f"packages without a docstring naming their public surface: {missing}"
