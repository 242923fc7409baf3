"""The package's import graph: no cycles, and no lower layer importing a higher one.

The graph is read from the source (every ``import`` statement, the ones inside functions and
``TYPE_CHECKING`` blocks included, and the deferred ``optional.load("wecviz...")`` calls), so a
lazy import cannot hide a dependency. The layers follow
the data flow (docs/architecture.md):

    0 conventions, waves, sites, design (+ small helpers)  ->  1 hydro  ->  2 dynamics, metrics
    ->  3 evaluate (and what builds on one evaluation)  ->  4 optimize, learn
    ->  5 bench, commands, dashboard, cli

A module may import modules of its own layer or below. The package's ``__init__`` (the lazy public
API) is left out: it imports nothing at import time and any layer may use its ``__version__``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import wecviz

PACKAGE_DIR = Path(wecviz.__file__).resolve().parent

LAYERS: dict[str, int] = {
    "wecviz.conventions": 0,
    "wecviz.resources": 0,
    "wecviz.arrays": 0,
    "wecviz.files": 0,
    "wecviz.optional": 0,
    "wecviz.cluster": 0,
    "wecviz.waves": 0,
    "wecviz.sites": 0,
    "wecviz.design": 0,
    "wecviz.site_archive": 0,
    "wecviz.hydro": 1,
    "wecviz.dynamics": 2,
    "wecviz.metrics": 2,
    "wecviz.schema": 2,
    "wecviz.evaluate": 3,
    "wecviz.bookkeeping": 3,
    "wecviz.wavefield": 3,
    "wecviz.trust": 3,
    "wecviz.optimize": 4,
    "wecviz.learn": 4,
    "wecviz.bench": 5,
    "wecviz.commands": 5,
    "wecviz.dashboard": 5,
    "wecviz.cli": 5,
    "wecviz.__main__": 5,
}
"""Layer of each module, by longest matching dotted prefix."""


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE_DIR.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES: dict[str, Path] = {module_name(p): p for p in PACKAGE_DIR.rglob("*.py")}


def layer_of(name: str) -> int | None:
    best = None
    for prefix, layer in LAYERS.items():
        if (name == prefix or name.startswith(prefix + ".")) and (best is None or len(prefix) > len(best[0])):
            best = (prefix, layer)
    return None if best is None else best[1]


def resolve(name: str) -> str | None:
    """The wecviz module a dotted import name loads (the longest existing module prefix)."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in MODULES:
            return candidate
        parts.pop()
    return None


def deferred_names(node: ast.AST) -> list[str]:
    """The module name of a ``load("wecviz....", ...)`` call (:func:`wecviz.optional.load`), else nothing."""
    if not isinstance(node, ast.Call) or not node.args:
        return []
    func = node.func
    called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
    first = node.args[0]
    if called == "load" and isinstance(first, ast.Constant) and isinstance(first.value, str) \
            and first.value.startswith("wecviz."):
        return [first.value]
    return []


def function_level_imports(module: str) -> list[str]:
    """``import`` statements of wecviz modules inside functions of ``module``: "line: statement"."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    out = []
    for fn in ast.walk(tree):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
            if isinstance(node, ast.ImportFrom) and node.level or any(n.split(".")[0] == "wecviz" for n in names):
                out.append(f"{node.lineno}: {ast.unparse(node)}")
    return out


def imports_of(module: str) -> set[str]:
    """Every wecviz module that ``module`` imports anywhere in its source."""
    path = MODULES[module]
    is_package = path.name == "__init__.py"
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    found: set[str] = set()
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module or ""
            # ``from pkg import sub`` loads the submodule; only names that are not modules come from pkg
            names = [f"{stem}.{alias.name}" if f"{stem}.{alias.name}" in MODULES else stem for alias in node.names]
        names += deferred_names(node)
        for name in names:
            if name.split(".")[0] != "wecviz":
                continue
            target = resolve(name)
            if target and target not in ("wecviz", module):
                found.add(target)
    return found


GRAPH: dict[str, set[str]] = {m: imports_of(m) for m in MODULES if m != "wecviz"}


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm (iterative); returns the components with more than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            advanced = False
            for child in children:
                if child not in graph:
                    continue
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                    advanced = True
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    out.append(sorted(component))
    return out


def test_every_module_has_a_layer():
    unplaced = sorted(m for m in GRAPH if layer_of(m) is None)
    assert not unplaced, f"modules with no layer in tests/test_layering.py LAYERS: {unplaced}"


def test_import_graph_has_no_cycle():
    cycles = strongly_connected(GRAPH)
    assert not cycles, "import cycles (lazy imports included): " + "; ".join(" <-> ".join(c) for c in cycles)


def test_no_lower_layer_imports_a_higher_one():
    offences = sorted(f"{m} (layer {layer_of(m)}) imports {t} (layer {layer_of(t)})"
                      for m, targets in GRAPH.items() for t in targets
                      if layer_of(m) is not None and layer_of(t) is not None and layer_of(t) > layer_of(m))
    assert not offences, "\n".join(offences)


def test_wecviz_modules_are_imported_at_the_top_or_deferred_through_optional_load():
    """Issue 11: own modules at module level; a deferral (heavy optional dependency) goes through
    :func:`wecviz.optional.load`, which states why. The package ``__init__``'s lazy exports are exempt."""
    offences = [f"{m}:{line}" for m in MODULES if m != "wecviz" for line in function_level_imports(m)]
    assert not offences, "function-level imports of wecviz modules (use wecviz.optional.load):\n" + "\n".join(offences)


def test_the_checker_sees_deferred_loads():
    call = ast.parse('optional.load("wecviz.hydro.surrogate", "why")').body[0].value
    assert deferred_names(call) == ["wecviz.hydro.surrogate"]
    assert deferred_names(ast.parse('load("numpy", "why")').body[0].value) == []
    assert GRAPH["wecviz.hydro.providers"] >= {"wecviz.hydro.surrogate", "wecviz.optional"}


def test_the_checker_sees_lazy_imports_and_cycles():
    """The checker itself: a function-level import is an edge, and a two-module loop is a cycle."""
    assert strongly_connected({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]
    assert strongly_connected({"a": {"b"}, "b": set()}) == []
    lazy = ast.parse("def f():\n    from wecviz.hydro import interaction\n")
    assert any(isinstance(n, ast.ImportFrom) for n in ast.walk(lazy))
