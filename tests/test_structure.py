"""The project's import graph, read with ``ast``: no module imports one that (through others) imports it back.

Imports under ``if TYPE_CHECKING:`` are annotations only and do not count; imports inside functions do
(a lazy import is still a dependency). ``from pkg import sub`` counts as a dependency on ``pkg.sub``.
"""

from __future__ import annotations

import ast
import graphlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sort3d_viz", "tracker", "benchmarks")


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for p in (ROOT / pkg).rglob("*.py"):
            name = ".".join(p.relative_to(ROOT).with_suffix("").parts)
            out[name.removesuffix(".__init__")] = p
    return out


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    class Visitor(ast.NodeVisitor):
        def visit_If(self, node: ast.If) -> None:
            test = node.test
            if getattr(test, "id", None) == "TYPE_CHECKING" or getattr(test, "attr", None) == "TYPE_CHECKING":
                for child in node.orelse:
                    self.visit(child)
                return
            self.generic_visit(node)

        def visit_Import(self, node: ast.Import) -> None:
            found.update(a.name for a in node.names)

        def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            subs = [f"{module}.{a.name}" for a in node.names if f"{module}.{a.name}" in modules]
            found.update(subs)
            if len(subs) < len(node.names):
                found.add(module)

    Visitor().visit(ast.parse(path.read_text(encoding="utf-8")))
    return {m for m in found if m in modules and m != name}


def test_no_import_cycles():
    modules = _modules()
    graph = {name: _imports(name, path, modules) for name, path in modules.items()}
    assert len(graph) > 100 and graph["sort3d_viz.pipeline"]  # it read the project
    try:
        graphlib.TopologicalSorter(graph).prepare()
    except graphlib.CycleError as exc:
        raise AssertionError(f"import cycle: {' -> '.join(exc.args[1])}") from None


#: the most lines a source file may have: past it, a module is doing more than one job
MAX_LINES = 400


def test_no_source_file_is_over_the_line_limit():
    modules = _modules()
    long = {name: n for name, path in modules.items() if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long, f"split these (over {MAX_LINES} lines): {long}"


#: the layers a run goes down, lowest first (a module not named here is the library's middle: the pipeline, the
#: recording, events, scoring); no module imports one of a layer above its own
LAYERS = (
    ("tracker",),
    ("sort3d_viz.errors", "sort3d_viz.camera"),
    ("sort3d_viz.sources",),
    ("sort3d_viz.depth", "sort3d_viz.detectors", "sort3d_viz.descriptors", "sort3d_viz.camera_motion"),
    (),  # the rest of sort3d_viz
    ("sort3d_viz.cli", "sort3d_viz.entry", "sort3d_viz.__main__"),
    ("benchmarks",),
)


def _layer(name: str) -> int:
    for k, prefixes in enumerate(LAYERS):
        if any(name == p or name.startswith(p + ".") for p in prefixes):
            return k
    return LAYERS.index(())


def test_a_run_goes_down_the_layers_and_never_back_up():
    modules = _modules()
    up = [(name, dep) for name, path in modules.items() for dep in _imports(name, path, modules) if _layer(dep) > _layer(name)]
    assert not up, f"imports from a higher layer: {up}"
    assert _layer("sort3d_viz.sources.motchallenge") < _layer("sort3d_viz.runner") < _layer("sort3d_viz.cli.run")


def test_the_tracker_package_knows_nothing_of_the_rest():
    modules = _modules()
    for name, path in modules.items():
        if name.startswith("tracker"):
            outside = {m for m in _imports(name, path, modules) if not m.startswith("tracker")}
            assert not outside, (name, outside)
