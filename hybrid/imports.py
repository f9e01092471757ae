"""The static import graph of the hybrid package, read from its source (nothing imported).

Two users: the relaxed-star cache keys a star by the source of every module the relaxation
reaches (``source_digest``), so a change to the hydro, gravity or relaxation code is never
answered from a stale cache; and the architecture test (tests/unit/test_architecture.py)
checks that the graph has no cycle and that sph/ and gravity/ do not import each other.

Every ``import hybrid.x`` and ``from hybrid.x import y`` counts, at module level or inside a
function (a function-level import is still a dependency; it only delays it), and
``from hybrid.x import y`` names the module hybrid.x.y when that is a module.
"""
from __future__ import annotations

import ast
from functools import lru_cache
import hashlib
from pathlib import Path

__all__ = ["PACKAGE_DIR", "module_files", "import_graph", "dependencies", "source_digest"]

PACKAGE_DIR = Path(__file__).resolve().parent


def module_files(package_dir: Path = PACKAGE_DIR) -> dict[str, Path]:
    """{dotted module name: file} of every module of the package in ``package_dir``."""
    out = {}
    for path in sorted(Path(package_dir).rglob("*.py")):
        rel = path.relative_to(Path(package_dir).parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


@lru_cache(maxsize=4)
def import_graph(package_dir: Path = PACKAGE_DIR) -> dict[str, frozenset[str]]:
    """{module: the hybrid modules it imports} (package __init__ files are modules too)."""
    files = module_files(package_dir)
    graph = {}
    for name, path in files.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            else:
                continue
            deps.update(t for t in targets if t in files and t != name)
        graph[name] = frozenset(deps)
    return graph


def dependencies(roots, package_dir: Path = PACKAGE_DIR) -> list[str]:
    """The modules ``roots`` reach through imports (themselves included), sorted."""
    graph = import_graph(Path(package_dir))
    seen, todo = set(), list(roots)
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo.extend(graph[m])
    return sorted(seen)


def source_digest(roots, package_dir: Path = PACKAGE_DIR) -> str:
    """sha256 over the names and source bytes of every module ``roots`` reach."""
    files = module_files(package_dir)
    h = hashlib.sha256()
    for m in dependencies(roots, package_dir):
        h.update(m.encode() + b"\0" + files[m].read_bytes() + b"\0")
    return h.hexdigest()
