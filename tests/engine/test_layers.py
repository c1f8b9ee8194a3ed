"""The engine's layers (docs/architecture.md): each subpackage imports only itself and the
layers below it, and no module imports another that (directly or through others) imports it.

The order follows the pipeline a diagram goes through:

    base -> model -> format -> plan -> output -> backends -> app

``blockrun.engine`` itself (the block author's and embedder's names) and
``blockrun.engine.testing`` (helpers for a block author's tests) are the public face over
all layers and are exempt. Imports inside functions count: a lazy import is still a
dependency.
"""
from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx
import pytest

import blockrun.engine

ENGINE = Path(blockrun.engine.__file__).parent
LAYERS = ["base", "model", "format", "plan", "output", "backends", "app"]
FACADE = {"blockrun.engine", "blockrun.engine.testing"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ENGINE).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(["blockrun", "engine", *parts])


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(ENGINE.rglob("*.py"))}


def _imports(name: str, path: Path, known: set[str]) -> list[tuple[str, int]]:
    """The engine modules that module `name` imports (any depth in its code), with line numbers."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                target = ".".join(base + (node.module.split(".") if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:  # `from pkg import module` names a module
                sub = f"{target}.{alias.name}"
                found.append((sub if sub in known else target, node.lineno))
        elif isinstance(node, ast.Import):
            found.extend((alias.name, node.lineno) for alias in node.names)
    return [(t, line) for t, line in found if t in known and t != name]


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[2] if len(parts) > 2 and parts[2] in LAYERS else None


MODULES = _modules()
GRAPH = nx.DiGraph()
for _name, _path in MODULES.items():
    GRAPH.add_node(_name)
    for _target, _line in _imports(_name, _path, set(MODULES)):
        GRAPH.add_edge(_name, _target, line=_line)


def test_every_engine_module_is_in_a_layer():
    loose = sorted(m for m in MODULES if _layer(m) is None and m not in FACADE)
    assert not loose, f"modules outside the layers {LAYERS}: {loose}"


@pytest.mark.parametrize("layer", LAYERS)
def test_a_layer_imports_only_itself_and_lower_layers(layer):
    allowed = set(LAYERS[:LAYERS.index(layer) + 1])
    wrong = [f"{src}:{GRAPH.edges[src, dst]['line']} imports {dst}"
             for src, dst in GRAPH.edges if _layer(src) == layer and _layer(dst) not in allowed
             and dst not in FACADE]
    assert not wrong, "\n".join(wrong)


def test_layer_modules_do_not_import_the_public_face():
    # blockrun.engine imports the layers; a layer importing it back would be a circle
    wrong = [f"{src}:{GRAPH.edges[src, dst]['line']} imports {dst}"
             for src, dst in GRAPH.edges if _layer(src) and dst in FACADE]
    assert not wrong, "\n".join(wrong)


def test_no_import_circle():
    layered = GRAPH.subgraph([m for m in MODULES if _layer(m)])
    circles = [" -> ".join(edge[0] for edge in nx.find_cycle(layered.subgraph(group))) + " -> (back)"
               for group in nx.strongly_connected_components(layered) if len(group) > 1]
    assert not circles, "import circles:\n" + "\n".join(circles)


def test_the_scan_sees_imports():
    # the checks above are only as good as the scan: it must see lazy and relative imports
    assert GRAPH.has_edge("blockrun.engine.model.structural", "blockrun.engine.model.block")
    assert GRAPH.has_edge("blockrun.engine.format.diagram", "blockrun.engine.format.metrics")  # lazy, in a function
    assert GRAPH.has_edge("blockrun.engine.app.cli", "blockrun.engine.plan.compiler")


#: "no module over about 400 lines" (issue #11): a module that grows past this is split by job
MAX_LINES = 420


def test_no_engine_module_is_over_about_400_lines():
    sizes = {name: len(path.read_text(encoding="utf-8").splitlines()) for name, path in MODULES.items()}
    assert len(sizes) > 100
    large = {name: n for name, n in sizes.items() if n > MAX_LINES}
    assert not large, f"split these by job (docs/architecture.md): {large}"
