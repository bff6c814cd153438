"""The package's layering (README, "Architecture"): every module imports only from its own layer
or the layers below it, and no two modules import each other (directly or through others).

Imports inside functions count too: a lazy import is still a dependency."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "firesight"

LAYERS: list[set[str]] = [
    {"__init__", "_malloc", "errors", "validate", "tomlfile", "types"},  # core
    {"config"},  # typed settings: data only
    {"io", "warp", "synth"},  # sources, sinks, drawing; synthetic clips
    {"color", "flow", "segment", "register", "ir", "smoke", "learned"},  # algorithms
    {"pipeline"},  # Detector interface, tail (opening, blobs, tracking, alarm), run loop
    {"methods"},  # every --method and the registry
    {"eval", "train", "benchmarks", "uav", "gcs"},  # applications
    {"cli"},  # command line
]
ALGORITHMS = LAYERS[3]


def layer_of(package: str) -> int:
    for k, names in enumerate(LAYERS):
        if package in names:
            return k
    raise AssertionError(f"firesight.{package} is in no layer: add it to LAYERS")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """Every firesight module ``path`` imports (absolute names; ``from X import name`` gives
    ``X.name`` when that is a module, else ``X``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    me = module_name(path)
    package = me.split(".") if path.name == "__init__.py" else me.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "firesight"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "firesight":
                continue
            for a in node.names:
                sub = f"{mod}.{a.name}"
                out.add(sub if MODULES.get(sub) else mod)
    return {m for m in out if m != me}


MODULES = {module_name(p): p for p in SRC.rglob("*.py")}
GRAPH = {m: imports_of(p) for m, p in MODULES.items()}


def top(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "__init__"
    name = parts[1]
    return name


def test_every_package_has_a_layer():
    for m in MODULES:
        layer_of(top(m))


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_upward_import(module):
    mine = layer_of(top(module))
    upward = sorted(t for t in GRAPH[module] if layer_of(top(t)) > mine)
    assert not upward, f"{module} (layer {mine}) imports from higher layers: {upward}"


def test_algorithms_import_no_pipeline_methods_eval_cli_or_gcs():
    banned = {"pipeline", "methods", "eval", "cli", "gcs", "uav", "benchmarks"}
    bad = {m: sorted(t for t in GRAPH[m] if top(t) in banned)
           for m in MODULES if top(m) in ALGORITHMS}
    assert not {m: v for m, v in bad.items() if v}


def test_no_import_cycles():
    """Tarjan's strongly connected components of the module graph: all of size 1."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in GRAPH.get(v, ()):
            if w not in MODULES:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for m in sorted(MODULES):
        if m not in index:
            visit(m)
    assert not cycles, f"import cycles: {cycles}"


def test_the_walker_sees_relative_and_lazy_imports():
    """The checker itself: a known upward import would be caught."""
    g = GRAPH["firesight.methods.registry"]
    assert "firesight.pipeline.detector" in g  # relative, top level
    assert "firesight.methods.colour" in g  # lazy, inside make_detector
    assert layer_of("cli") > layer_of("methods") > layer_of("pipeline") > layer_of("flow")
