"""The package's shape, read from its import graph (hybrid.imports, static: every import,
at module level or inside a function, is an edge): no cycles, sph/ and gravity/ built on the
shared tree and kernels below them and not on each other, REBOUND behind one door."""
import ast

from hybrid.imports import PACKAGE_DIR, dependencies, import_graph, module_files


def cycles(graph) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan 1972)."""
    index, low, on_stack, stack, out = {}, {}, set(), [], []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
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
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    assert cycles(import_graph()) == []


def test_sph_and_gravity_do_not_import_each_other():
    graph = import_graph()
    for m, deps in graph.items():
        if m.startswith("hybrid.sph"):
            assert not any(d.startswith("hybrid.gravity") for d in deps), (m, deps)
        if m.startswith("hybrid.gravity"):
            assert not any(d.startswith("hybrid.sph") for d in deps), (m, deps)


def test_shared_infrastructure_sits_below_the_physics():
    """The tree, the kernels and the work-item sums reach nothing of the physics."""
    for root in ("hybrid.tree", "hybrid.kernels", "hybrid.parallel", "hybrid.stage"):
        reached = set(dependencies([root])) - {root}
        assert reached <= {"hybrid.tree.kdtree", "hybrid.tree.neighbours"}, (root, reached)


def test_only_nbody_imports_rebound():
    for name, path in module_files().items():
        tree = ast.parse(path.read_text())
        names = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
                 for a in n.names}
        names |= {n.module.split(".")[0] for n in ast.walk(tree)
                  if isinstance(n, ast.ImportFrom) and n.module}
        assert ("rebound" in names) == (name == "hybrid.nbody"), name


def test_the_graph_sees_function_level_imports():
    # the star's build imports its relaxation inside a function: still an edge
    assert "hybrid.stars.relax" in import_graph()["hybrid.stars.build"]
    assert PACKAGE_DIR.name == "hybrid"
