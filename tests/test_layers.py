"""The house rules, checked on the code itself: the folder is the layer, no import circle, function sizes.

A module's layer is read from its path (README, "Layout"), lowest first::

    ground (rss6_pin/*.py) < kinematics < dynamics < sim < {controllers, viz} < analysis < cli (and the face,
    rss6_pin/__init__.py)

A module imports only from its own folder or from the layers below, so that the core never depends on the
controllers or the analyses built on it; a new module takes the layer of the folder it is put in.  Inside
``analysis/`` the same rule holds one level down: its top-level modules (the report form, the figures, the
executor) are below its job folders, and ``model_error`` is below the jobs that use its bounds.
Every import counts, the ones inside functions included.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
from pathlib import Path

import pytest

import rss6_pin

ROOT = Path(rss6_pin.__file__).parent
FOLDERS = {"rss6_pin": ROOT, "rss6_pin.analysis": ROOT.parent / "analysis",
           "rss6_pin.controllers": ROOT.parent / "controllers"}

#: The layers, lowest first; layers in one tuple are side by side (neither may import the other).
LAYERS: tuple[tuple[str, ...], ...] = (
    ("ground",), ("kinematics",), ("dynamics",), ("sim",), ("controllers", "viz"), ("analysis",), ("cli",),
)
#: The order inside analysis/, lowest first (the same side-by-side rule).
ANALYSIS_LAYERS: tuple[tuple[str, ...], ...] = (("ground",), ("model_error",), ("loads", "reproduction", "sweeps"))


def _modules() -> dict[str, Path]:
    """Every module of the package, by its dotted name ("rss6_pin.dynamics.exact", "rss6_pin.analysis")."""
    found = {}
    for package, folder in FOLDERS.items():
        for path in sorted(folder.rglob("*.py")):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([package, *parts])] = path
    return found


def _place(name: str) -> tuple[str, str]:
    """(layer, sub-layer) of a module: its folder under rss6_pin/ (ground for the files at the top), and for
    analysis its folder under analysis/."""
    parts = name.split(".")[1:]
    if not parts:  # the package's face re-exports from every layer
        return "cli", ""
    if len(parts) == 1 and parts[0] not in ("analysis", "controllers", "cli"):
        return "ground", ""
    layer = parts[0]
    if layer == "analysis":
        return layer, parts[1] if len(parts) > 2 or (len(parts) == 2 and _is_package(name)) else "ground"
    return layer, ""


def _is_package(name: str) -> bool:
    return _modules()[name].name == "__init__.py"


def _rank(layers: tuple[tuple[str, ...], ...], layer: str) -> int:
    return next(k for k, members in enumerate(layers) if layer in members)


def _may_import(importer: str, imported: str) -> bool:
    """The layer rule: the same folder, or a layer below."""
    (a, a_sub), (b, b_sub) = _place(importer), _place(imported)
    if a != b:
        return _rank(LAYERS, b) < _rank(LAYERS, a)
    if a == "analysis" and a_sub != b_sub:
        return _rank(ANALYSIS_LAYERS, b_sub) < _rank(ANALYSIS_LAYERS, a_sub)
    return True


def _imports(name: str, path: Path) -> set[str]:
    """The package's modules that ``name`` imports, anywhere in its file, relative or absolute."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    modules = _modules()
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = ".".join(base[: len(base) - (node.level - 1)])
                module = f"{base}.{node.module}" if node.module else base
            elif node.module and node.module.startswith("rss6_pin"):
                module = node.module
            else:
                continue
            for alias in node.names:
                out.add(f"{module}.{alias.name}" if f"{module}.{alias.name}" in modules else module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("rss6_pin"))
        elif _is_lazy_load(node):  # rss6_pin.engines.kernels("rss6_pin...."): an import on first use
            out.add(node.args[0].value)
    return {m for m in out if m in modules and m != name}


def _is_lazy_load(node: ast.AST) -> bool:
    """A call ``kernels("rss6_pin....")`` of the one lazy loader, :func:`rss6_pin.engines.kernels`."""
    return (isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", None)) == "kernels"
            and bool(node.args) and isinstance(node.args[0], ast.Constant)
            and str(node.args[0].value).startswith("rss6_pin."))


@pytest.mark.parametrize("name", sorted(_modules()))
def test_no_module_imports_from_a_higher_layer(name):
    above = sorted(m for m in _imports(name, _modules()[name]) if not _may_import(name, m))
    assert not above, f"{name} ({'/'.join(filter(None, _place(name)))}) imports higher or side layers: " + ", ".join(
        f"{m} ({'/'.join(filter(None, _place(m)))})" for m in above)


def _graph() -> dict[str, set[str]]:
    """Module -> the modules it imports, leaving out a package's ``__init__`` re-exporting its own folder."""
    graph = {}
    for name, path in _modules().items():
        graph[name] = {m for m in _imports(name, path) if not (path.name == "__init__.py" and m.startswith(name))}
    return graph


def _circle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of the graph, or None (depth-first search with colours)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt):], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node] = 2
        stack.pop()
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_no_import_circle_anywhere():
    circle = _circle(_graph())
    assert circle is None, "import circle: " + " -> ".join(circle)


def test_the_checks_catch_an_upward_import_and_a_circle(tmp_path):
    """The checkers themselves: a core module importing a controller, and a two-module circle, are caught."""
    fake = tmp_path / "simulation.py"
    fake.write_text("def f():\n    from rss6_pin.controllers.base import PD\n    kernels('rss6_pin.viz.scene')\n")
    assert _imports("rss6_pin.sim.simulation", fake) == {"rss6_pin.controllers.base", "rss6_pin.viz.scene"}
    assert not _may_import("rss6_pin.sim.simulation", "rss6_pin.controllers.base")
    assert not _may_import("rss6_pin.viz.scene", "rss6_pin.controllers.base")  # side by side
    assert not _may_import("rss6_pin.analysis.model_error.job", "rss6_pin.analysis.sweeps.design")
    assert _may_import("rss6_pin.analysis.sweeps.design", "rss6_pin.analysis.model_error.bounds_search")
    assert _may_import("rss6_pin.dynamics.exact", "rss6_pin.kinematics.jacobian")
    assert _circle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _circle({"a": {"b"}, "b": set()}) is None


def test_no_attribute_of_a_package_shadows_a_submodule():
    """For every package p and submodule m, ``p.m`` is that module or absent (a function named like a module is
    not)."""
    for name, path in _modules().items():
        if path.name != "__init__.py":
            continue
        package = importlib.import_module(name)
        for info in pkgutil.iter_modules(package.__path__):
            module = importlib.import_module(f"{name}.{info.name}")
            assert getattr(package, info.name, module) is module, f"{name}.{info.name} is not the module"


#: Functions made mostly of report prose (paragraphs of text with numbers in them), exempt from the size rule.
PROSE = {"rss6_pin.analysis.model_error.report": {"verdict", "_region_section", "_region_errors_section",
                                                  "_home_section"}}
#: The size rule: no library function longer than this, its docstring aside [lines].
MAX_FUNCTION_LINES = 60


@pytest.mark.parametrize("name", sorted(_modules()))
def test_no_function_is_longer_than_the_rule(name):
    tree = ast.parse(_modules()[name].read_text(encoding="utf-8"))
    long = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) or node.name in PROSE.get(name, ()):
            continue
        body = node.body[1:] if ast.get_docstring(node) is not None else node.body
        if body and body[-1].end_lineno - body[0].lineno + 1 > MAX_FUNCTION_LINES:
            long.append(f"{node.name} ({body[-1].end_lineno - body[0].lineno + 1} lines)")
    assert not long, f"{name}: " + ", ".join(long)
