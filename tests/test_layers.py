"""The house rules, checked on the code itself: layers, names, function sizes.

The package is layered (README, "Layout"): a module imports only modules of its own layer or of the layers
below it, so that the core never depends on the controllers or the analyses built on it.  Every module must be
given a layer here; a new module without one fails the test, which is where its place is decided.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
from pathlib import Path

import pytest

import rss6_pin

ROOT = Path(rss6_pin.__file__).parent
PACKAGES = {"rss6_pin": ROOT, "rss6_pin.analysis": ROOT.parent / "analysis",
            "rss6_pin.controllers": ROOT.parent / "controllers"}

#: Lowest first.  "analysis.*" and "controllers.*" stand for every module of those sub-packages.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("ground", ("errors", "files", "checks", "paper", "tables")),
    ("parameters", ("design",)),
    ("geometry and kinematics", ("rotations", "kinematics", "jacobian", "kernels", "step_kernels", "workspace",
                                 "trajectory", "urdf")),
    ("models", ("model", "assembly", "plant_dynamics", "exact", "decoupled", "single_link", "motor", "loads", "mjcf")),
    ("simulation", ("assumptions", "control", "loop_kernels", "simulation")),
    ("scenes", ("scene", "meshcat_page", "viewer", "replay", "live", "browser", "pixels", "export", "views")),
    ("controllers", ("controllers.*",)),
    ("analysis", ("analysis.*",)),
    ("command line", ("cli", "__init__")),
)


def _modules() -> dict[str, Path]:
    """Every module of the package, by its name relative to rss6_pin ("exact", "analysis.reproduce")."""
    found = {}
    for package, folder in PACKAGES.items():
        prefix = package.removeprefix("rss6_pin").lstrip(".")
        for path in sorted(folder.glob("*.py")):
            stem = path.stem
            if prefix and stem == "__init__":
                name = prefix
            else:
                name = f"{prefix}.{stem}" if prefix else stem
            found[name] = path
    return found


def _layer(name: str) -> int:
    for k, (_, members) in enumerate(LAYERS):
        if name in members or f"{name.split('.')[0]}.*" in members:
            return k
    raise AssertionError(f"module rss6_pin.{name} has no layer: give it one in tests/test_layers.py LAYERS")


def _imports(name: str, path: Path, top_level_only: bool) -> set[str]:
    """The rss6_pin modules that ``name`` imports (relative or absolute), as names relative to rss6_pin."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name.rsplit(".", 1)[0] if "." in name else ""
    if path.stem == "__init__":
        package = name if "." in name or name in ("analysis", "controllers") else ""
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    out = set()
    for node in nodes:
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".") if package else []
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                module = ".".join([*base, *(node.module.split(".") if node.module else [])])
                targets = [module] if node.module else [".".join([*base, a.name]) for a in node.names]
            elif node.module and node.module.startswith("rss6_pin"):
                module = node.module.removeprefix("rss6_pin").lstrip(".")
                targets = [module] if module else [a.name for a in node.names]
            else:
                continue
            out.update(t for t in targets if t)
        elif isinstance(node, ast.Import):
            out.update(a.name.removeprefix("rss6_pin.") for a in node.names if a.name.startswith("rss6_pin."))
    modules = _modules()
    return {t if t in modules else t.rsplit(".", 1)[0] for t in out}


@pytest.mark.parametrize("name", sorted(_modules()))
def test_no_module_imports_from_a_higher_layer(name):
    path = _modules()[name]
    # The CLI imports the analyses lazily, inside its command functions: only its top level is layered.
    imported = _imports(name, path, top_level_only=name == "cli")
    mine = _layer(name)
    above = sorted(m for m in imported if m in _modules() and _layer(m) > mine)
    assert not above, (f"rss6_pin.{name} ({LAYERS[mine][0]}) imports higher layers: "
                       + ", ".join(f"rss6_pin.{m} ({LAYERS[_layer(m)][0]})" for m in above))


def test_the_layer_rule_catches_an_upward_import(tmp_path):
    """The checker itself: a core module importing a controller is caught."""
    fake = tmp_path / "simulation.py"
    fake.write_text("from .controllers.base import PD\n")
    assert _imports("simulation", fake, top_level_only=False) == {"controllers.base"}
    assert _layer("controllers.base") > _layer("simulation")


def test_no_attribute_of_the_package_shadows_a_submodule():
    """For every submodule m, ``rss6_pin.m`` is that module or absent (a function named like a module is not)."""
    for info in pkgutil.iter_modules(rss6_pin.__path__):
        module = importlib.import_module(f"rss6_pin.{info.name}")
        assert getattr(rss6_pin, info.name, module) is module, f"rss6_pin.{info.name} is not the module"


#: Functions made mostly of report prose (paragraphs of text with numbers in them), exempt from the size rule.
PROSE = {"analysis.model_error_report": {"verdict", "_region_section", "_region_errors_section", "_home_section"}}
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
    assert not long, f"rss6_pin.{name}: " + ", ".join(long)
