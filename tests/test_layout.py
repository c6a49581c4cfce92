"""The package's shape: imports go one way down the data flow, with no circles.

Every ``import`` and ``from ... import`` of every module is read (those inside functions
too), so a lazy import that closes a circle or reaches up a layer fails here.
"""

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "insbench"

#: the layers of docs/architecture.md, in its order; a module may import its own layer or
#: one listed before it
LAYERS = [
    {"insbench", "insbench.units", "insbench.earth", "insbench.attitude", "insbench.timing",
     "insbench.paper"},
    {"insbench.scenario"},
    {"insbench.truth"},
    {"insbench.sensors"},
    {"insbench.ins"},
    {"insbench.estimation"},
    {"insbench.analysis"},
    {"insbench.runs"},
    {"insbench.outputs"},
    {"insbench.cli", "insbench.testing"},  # the entry points: the command line, the pytest helper
]
#: the exceptions, each with its reason
ALLOWED_UP = {
    # the scenario's conversion methods build the library's objects (lazily: validating a
    # file needs none of them)
    ("insbench.scenario", "insbench.truth"), ("insbench.scenario", "insbench.sensors"),
    ("insbench.scenario", "insbench.ins"), ("insbench.scenario", "insbench.estimation"),
    # the covariance result carries its own TRMS (a metric of the paper, eq 32)
    ("insbench.estimation", "insbench.analysis"),
    # a study and Table 4 hand what they computed to the outputs that draw it
    ("insbench.runs", "insbench.outputs"),
}


def _module(path):
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports():
    graph = {}
    for path in PKG.rglob("*.py"):
        mod = _module(path)
        is_pkg = path.name == "__init__.py"
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name.startswith("insbench")}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = mod.split(".")[:len(mod.split(".")) - node.level + (1 if is_pkg else 0)]
                    name = ".".join(base + ([node.module] if node.module else []))
                else:
                    name = node.module or ""
                if name.startswith("insbench"):
                    deps.add(name)
                    deps |= {f"{name}.{a.name}" for a in node.names}
        graph[mod] = deps
    known = set(graph)
    return {m: {d for d in deps if d in known and d != m} for m, deps in graph.items()}


def _layer(mod):
    for i, layer in enumerate(LAYERS):
        if mod in layer or any(mod.startswith(p + ".") for p in layer if p != "insbench"):
            return i
    raise AssertionError(f"{mod} is in no layer of LAYERS")


def test_no_import_circles():
    graph = _imports()
    # a package's __init__ may re-export its own modules; count module -> module edges only
    edges = {m: {d for d in deps if not (m.startswith(d + ".") or d == m.rsplit(".", 1)[0])}
             for m, deps in graph.items()}
    state = {}

    def visit(m, stack):
        state[m] = "open"
        for d in edges[m]:
            if state.get(d) == "open":
                raise AssertionError("import circle: " + " -> ".join(stack[stack.index(d):] + [d]))
            if d not in state:
                visit(d, stack + [d])
        state[m] = "done"
    for m in sorted(edges):
        if m not in state:
            visit(m, [m])


def test_imports_go_down_the_data_flow():
    """A module imports its own layer or a lower one, or one of ``ALLOWED_UP`` (each of which
    is still used: no stale allowance)."""
    wrong, used = [], set()
    for mod, deps in _imports().items():
        for d in deps:
            if _layer(d) <= _layer(mod):
                continue
            why = [(a, b) for a, b in ALLOWED_UP
                   if (mod == a or mod.startswith(a + ".")) and (d == b or d.startswith(b + "."))]
            used |= set(why)
            if not why:
                wrong.append(f"{mod} imports {d}")
    assert not wrong, "imports against the data flow:\n" + "\n".join(sorted(wrong))
    assert used == ALLOWED_UP, f"allowances no longer used: {ALLOWED_UP - used}"


def test_every_module_says_what_it_is():
    missing = [str(p.relative_to(PKG)) for p in PKG.rglob("*.py")
               if not ast.get_docstring(ast.parse(p.read_text()))]
    assert not missing, f"modules without a docstring: {missing}"
