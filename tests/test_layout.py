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
     "insbench.paper", "insbench.atomic", "insbench.errors", "insbench.plugins"},
    {"insbench.scenario"},
    {"insbench.truth"},
    {"insbench.sensors"},
    {"insbench.ins"},
    {"insbench.estimation"},
    {"insbench.analysis"},
    {"insbench.runs"},  # the engine: one batch, the Monte-Carlo, the results folder
    {"insbench.outputs"},
    {"insbench.studies"},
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
}
#: imports that never happen, even where the layers would allow them: the engine computes
#: and stores, a study judges and hands to the outputs; the outputs draw what they are
#: handed (foundations and the result objects only)
NEVER = {
    ("insbench.runs", "insbench.studies"), ("insbench.runs", "insbench.outputs"),
    ("insbench.outputs", "insbench.runs"), ("insbench.outputs", "insbench.estimation"),
    ("insbench.outputs", "insbench.truth"), ("insbench.outputs", "insbench.sensors"),
    ("insbench.outputs", "insbench.ins"),
}


def _module(path):
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _sources():
    """{module: (is a package's __init__, its source)} of every module of the package."""
    return {_module(p): (p.name == "__init__.py", p.read_text()) for p in PKG.rglob("*.py")}


def _from_name(mod, is_pkg, node):
    """The absolute module named by an ``ImportFrom`` node of ``mod``."""
    if node.level:
        base = mod.split(".")[:len(mod.split(".")) - node.level + (1 if is_pkg else 0)]
        return ".".join(base + ([node.module] if node.module else []))
    return node.module or ""


def _imports(sources=None):
    sources = _sources() if sources is None else sources
    graph = {}
    for mod, (is_pkg, text) in sources.items():
        deps = set()
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name.startswith("insbench")}
            elif isinstance(node, ast.ImportFrom):
                name = _from_name(mod, is_pkg, node)
                if name.startswith("insbench"):
                    deps.add(name)
                    deps |= {f"{name}.{a.name}" for a in node.names}
        graph[mod] = deps
    known = set(graph)
    return {m: {d for d in deps if d in known and d != m} for m, deps in graph.items()}


def _within(mod, pkg):
    return mod == pkg or mod.startswith(pkg + ".")


def _nevers_broken(graph):
    """'a imports b' for each import of ``graph`` that ``NEVER`` forbids."""
    return sorted(f"{m} imports {d}" for m, deps in graph.items() for d in deps
                  for a, b in NEVER if _within(m, a) and _within(d, b))


def _private(name):
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _private_crossings(sources=None):
    """'a uses b._x' for each private name (one underscore) of a module ``b`` used in another
    module ``a``: imported by name, or read as an attribute of the imported module."""
    sources = _sources() if sources is None else sources
    known, wrong = set(sources), []
    for mod, (is_pkg, text) in sources.items():
        tree = ast.parse(text)
        alias = {}  # local name -> the insbench module it is bound to
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith("insbench"):
                        alias[a.asname or "insbench"] = a.name if a.asname else "insbench"
            elif isinstance(node, ast.ImportFrom):
                name = _from_name(mod, is_pkg, node)
                if not name.startswith("insbench"):
                    continue
                for a in node.names:
                    if _private(a.name) and name != mod:
                        wrong.append(f"{mod} uses {name}.{a.name}")
                    if f"{name}.{a.name}" in known:
                        alias[a.asname or a.name] = f"{name}.{a.name}"
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Attribute) and _private(node.attr)):
                continue
            chain, v = [], node.value
            while isinstance(v, ast.Attribute):
                chain.insert(0, v.attr)
                v = v.value
            if isinstance(v, ast.Name) and v.id in alias:
                owner = ".".join([alias[v.id]] + chain)
                if owner in known and owner != mod:
                    wrong.append(f"{mod} uses {owner}.{node.attr}")
    return sorted(set(wrong))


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


def test_the_engine_and_the_outputs_keep_to_their_jobs():
    """The imports of ``NEVER``: the engine never imports a study or an output; the outputs
    never import the engine, the estimation, the truth, the sensors or the INS."""
    broken = _nevers_broken(_imports())
    assert not broken, "imports that never happen:\n" + "\n".join(broken)


def test_no_module_uses_another_modules_private_names():
    """A name with one leading underscore is its module's own: another module that needs it
    needs a public name."""
    wrong = _private_crossings()
    assert not wrong, "private names used across modules:\n" + "\n".join(wrong)


def test_the_checks_see_a_violation():
    """The two checks above, on a made-up package with one violation of each kind (and
    the legal forms beside them), find exactly the violations."""
    fake = {
        "insbench.runs.run": (False, "from insbench.studies import study\n"
                                     "from insbench.runs import storage\n"),
        "insbench.runs.storage": (False, "def _own(): pass\nx = _own()\n"),
        "insbench.studies": (True, ""),
        "insbench.studies.study": (False, "from insbench.runs import storage\n"
                                          "import insbench.runs.run as r\n"
                                          "from insbench.runs.storage import _own\n"
                                          "y = storage._own()\nz = r._hidden\n"
                                          "w = storage.__name__\n"),
        "insbench.outputs.recording": (False, "from insbench.runs import storage\n"),
        "insbench.runs": (True, ""),
        "insbench.outputs": (True, ""),
    }
    assert _nevers_broken(_imports(fake)) == [
        "insbench.outputs.recording imports insbench.runs",
        "insbench.outputs.recording imports insbench.runs.storage",
        "insbench.runs.run imports insbench.studies",
        "insbench.runs.run imports insbench.studies.study"]
    assert _private_crossings(fake) == [
        "insbench.studies.study uses insbench.runs.run._hidden",
        "insbench.studies.study uses insbench.runs.storage._own"]


def _architecture_rows():
    """{first cell: second cell} of the tables of docs/architecture.md."""
    doc = (PKG.parent / "docs" / "architecture.md").read_text()
    rows = {}
    for line in doc.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and len(cells) >= 3 and not set(cells[0]) <= {"-"}:
            rows[cells[0]] = cells[1]
    return rows


def test_the_architecture_doc_names_every_module_in_its_row():
    """docs/architecture.md's layer table: each sub-package's row names every module of it,
    and every top-level module is in a row (so a module added or moved shows in the doc)."""
    import re
    cells = list(_architecture_rows().values())
    named = [set(re.findall(r"`([\w/]+)`", c)) for c in cells]
    missing = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG)
        if path.name == "__init__.py":
            continue
        if len(rel.parts) == 1:
            if not any(path.stem in n for n in named):
                missing.append(str(rel))
        elif not any(f"{rel.parts[0]}/" in n and path.stem in n for n in named):
            missing.append(str(rel))
    assert not missing, f"modules docs/architecture.md does not name in their row: {missing}"


def test_the_architecture_doc_counts_the_layouts_as_the_code_does():
    import re
    from insbench.ins import strapdown
    from insbench.truth import trajectory
    rows = _architecture_rows()
    counts = {"strapdown state vector": (strapdown.N_STATE, "slots"),
              "navigation record": (len(strapdown.OUT_COLUMNS), "columns"),
              "truth record": (len(trajectory.TRUTH_COLUMNS), "columns")}
    for name, (n, unit) in counts.items():
        row = [k for k in rows if k.startswith(name)]
        assert row and re.search(rf"\((\d+) {unit}\)", row[0]).group(1) == str(n), (name, row, n)


def test_no_sub_package_holds_more_than_a_fifth_of_the_package():
    """A room that grows past a fifth of the house is two rooms (issue 28: ``runs`` held
    29 % when it was the engine and the studies together)."""
    lines = {}
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG)
        room = rel.parts[0] if len(rel.parts) > 1 else "(top level)"
        lines[room] = lines.get(room, 0) + len(path.read_text().splitlines())
    total = sum(lines.values())
    big = {k: f"{100 * v / total:.1f} %" for k, v in lines.items() if k != "(top level)" and v > total / 5}
    assert not big, f"sub-packages above a fifth of the package's {total} lines: {big}"
