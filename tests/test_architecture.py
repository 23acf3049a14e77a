"""The layers of app/ (docs/architecture.md): imports point one way, top to bottom, and no
module imports one above its layer, not even inside a function; no import cycle either."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from app import ROOT

APP = ROOT / "app"
# Bottom to top. A module may import its own layer and those below it.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    (
        "core",
        (
            "app",
            "app.derived",
            "app.params",
            "app.fileio",
            "app.interrupts",
            "app.camera",
            "app.camera_path",
            "app.gltf_data",
            "app.scene",
            "app.synthetic",
            "app.presets",
            "app.preset_schema",
            "app.workspace",
        ),
    ),
    ("gl", ("app.gl",)),
    ("passes", ("app.passes",)),
    ("algorithms", ("app.algorithms",)),
    ("pipeline", ("app.pipeline",)),
    ("views", ("app.views",)),
    ("analysis", ("app.analysis",)),
    ("frontend", ("app.frontend",)),
    ("batch", ("app.batch",)),
    ("gui", ("app.gui",)),
    # The GUI self-test (python -m app.commands.gui_selftest) parses the gui command's options,
    # so it sits in the commands layer; nothing imports it.
    ("commands", ("app.commands",)),
    ("cli", ("app.cli", "app.__main__")),
]


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer_of(module: str) -> int:
    best, depth = None, -1
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            hit = module == p or (p != "app" and module.startswith(p + "."))
            if hit and len(p) > depth:
                best, depth = i, len(p)
    if best is None:
        raise AssertionError(f"{module} is in no layer of tests/test_architecture.py")
    return best


def app_imports(path: Path) -> set[str]:
    """Every app module ``path`` imports, at any depth of the file (functions included)."""
    me = module_name(path)
    return imports_in(path.read_text(encoding="utf-8"), me, path.name == "__init__.py")


def imports_in(source: str, me: str, is_package: bool = False) -> set[str]:
    tree = ast.parse(source)
    package = me if is_package else me.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "app"}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            if base.split(".")[0] != "app":
                continue
            for a in node.names:  # `from app import params` imports the module app.params
                sub = f"{base}.{a.name}"
                out.add(sub if (APP.parent / (sub.replace(".", "/") + ".py")).exists() else base)
    out.discard(me)
    return out


MODULES = {module_name(p): p for p in sorted(APP.rglob("*.py"))}
GRAPH = {m: {i for i in app_imports(p) if i in MODULES} for m, p in MODULES.items()}


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down(module):
    mine = layer_of(module)
    up = sorted(i for i in GRAPH[module] if layer_of(i) > mine)
    assert not up, (
        f"{module} ({LAYERS[mine][0]}) imports {', '.join(up)} from a layer above it "
        f"({', '.join(LAYERS[layer_of(i)][0] for i in up)})"
    )


def test_no_import_cycles():
    """Depth-first search over every import, those inside functions included."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for n in sorted(GRAPH[m]):
            if state.get(n) == 1:
                cycle = stack[stack.index(n) :] + [n]
                raise AssertionError("import cycle: " + " → ".join(cycle))
            if n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)


def test_only_the_entry_point_imports_the_cli():
    users = sorted(m for m, deps in GRAPH.items() if "app.cli" in deps)
    assert set(users) <= {"app.__main__"}, users


def test_the_checker_sees_function_level_and_relative_imports():
    """The walk finds imports inside function bodies and resolves relative ones, so the
    layer test above can fail."""
    src = "def f():\n    from app.cli import main\n    from . import store\n    import app.views\n"
    assert imports_in(src, "app.gui.panels") == {"app.cli", "app.gui.store", "app.views"}
    assert layer_of("app.cli") > layer_of("app.gui.panels") > layer_of("app.params")
