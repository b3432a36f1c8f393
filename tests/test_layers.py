"""The package's layers (docs/architecture.md): every import of a flexflight module by another — at module level or
inside a function — points to the same layer or one below, the import graph has no cycle, and no module imports
another's ``_private`` name."""

import ast
from pathlib import Path

import flexflight

SRC = Path(flexflight.__file__).parent

#: lowest first: modules, and packages (ending in ".": the package and everything in it); a module is in the first
#: layer that names it
LAYERS = (
    ("flexflight.errors", "flexflight.fingerprint", "flexflight.rotations", "flexflight.packed", "flexflight.tables",
     "flexflight.numerics", "flexflight.interrupts", "flexflight.outputs", "flexflight.scratch", "flexflight.progress"),
    ("flexflight.aero.atmosphere", "flexflight.aero.gusts", "flexflight.aero.gust_io"),
    ("flexflight.model", "flexflight.model_io", "flexflight.fe_io", "flexflight.polar_io", "flexflight.paths"),
    ("flexflight.beams.",),
    ("flexflight.formulations",),
    ("flexflight.aero.",),
    ("flexflight.analysis.",),
    ("flexflight.structure.",),
    ("flexflight.flight.",),
    ("flexflight.telemetry.",),
    ("flexflight.sweep", "flexflight.validation", "flexflight.bench", "flexflight.plot", "flexflight.warmup",
     "flexflight.cli", "flexflight.__main__", "flexflight"),
)


def _name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_name(p): p for p in SRC.rglob("*.py")}


def _layer(module: str) -> int:
    for k, prefixes in enumerate(LAYERS):
        for p in prefixes:
            if module == p.rstrip(".") or (p.endswith(".") and module.startswith(p)):
                return k
    raise AssertionError(f"{module} is in no layer of tests/test_layers.py")


def _imports(module: str):
    """(imported module, imported name or None) for every flexflight import in ``module``."""
    for node in ast.walk(ast.parse(MODULES[module].read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "flexflight":
            for a in node.names:
                full = f"{node.module}.{a.name}"
                yield (full, None) if full in MODULES else (node.module, a.name)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "flexflight":
                    yield a.name, None


GRAPH = {m: {t for t, _ in _imports(m)} - {m} for m in MODULES}


def test_every_module_is_in_a_layer():
    for m in MODULES:
        _layer(m)


def test_no_import_points_up_a_layer():
    up = sorted(f"{m} (layer {_layer(m)}) imports {t} (layer {_layer(t)})" for m, targets in GRAPH.items()
                for t in targets if _layer(t) > _layer(m))
    assert not up, "\n".join(up)


def test_no_import_cycle():
    # Tarjan's strongly connected components: any with two or more modules is a cycle
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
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

    for v in MODULES:
        if v not in index:
            visit(v)
    assert not cycles, cycles


def test_no_private_name_is_imported_from_another_module():
    private = sorted(f"{m} imports {name} from {t}" for m in MODULES for t, name in _imports(m)
                     if name is not None and name.startswith("_") and not name.startswith("__"))
    assert not private, "\n".join(private)


def test_the_check_sees_an_upward_import():
    """The layer test reads function-level imports too: beams/coupled.py's imports inside functions are in the
    graph, and a flight module is above every beam module."""
    assert "flexflight.beams.substructure" in GRAPH["flexflight.beams.coupled"]
    assert _layer("flexflight.flight.simulation") > _layer("flexflight.beams.coupled")
