"""The layer rules of heavecomp's architecture, held by an import scan (issue 18).

base -> physics -> predict -> control -> simulation -> studies / operability / live /
bench -> CLI: a module imports only from its own layer or a lower one. The scan reads
every module of ``src/heavecomp`` with :mod:`ast` and takes every ``import`` and
``from ... import`` it finds, at module level or inside a function (a lazy import is an
import all the same). On top of the layers:

* ``live`` imports neither ``simulation`` nor ``scenarios`` (the real-time controller
  runs a winch without the simulation; its CLI module, ``live.cli``, is CLI);
* ``scenarios`` imports nothing from ``simulation``;
* ``bench`` imports nothing from ``experiments``;
* no module but a CLI module imports a CLI module;
* no import circle (a strongly connected component of more than one module).

:func:`test_the_scan_finds_a_bad_import` shows that each rule fails on a deliberate bad
import (scanned from a source string, not from the tree).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "heavecomp"

BASE, PHYSICS, PREDICT, CONTROL, SIMULATION, STUDIES, CLI = range(7)
LAYER_NAMES = ("base", "physics", "predict", "control", "simulation", "studies", "CLI")

#: the CLI modules (the top layer)
CLI_MODULES = {"heavecomp.cli", "heavecomp.__main__", "heavecomp._entry", "heavecomp.live.cli",
               "heavecomp.live.__main__", "heavecomp.operability.cli"}
#: the layer of each top-level module or package below the CLI
LAYERS = {
    "heavecomp": BASE, "_validation": BASE, "_budget": BASE, "_cache": BASE,
    "_console": BASE, "_diskcache": BASE, "_files": BASE, "_interrupt": BASE,
    "_staging": BASE, "_threads": BASE, "_toml": BASE, "_units": BASE, "caches": BASE, "io": BASE,
    "sea": PHYSICS, "vessel": PHYSICS, "hydraulics": PHYSICS, "valve": PHYSICS,
    "plant": PHYSICS, "delay": PHYSICS, "hydro": PHYSICS, "metrics": PHYSICS,
    "motion": PHYSICS, "system": PHYSICS, "mru": PHYSICS,
    "predict": PREDICT,
    "control": CONTROL, "controllers": CONTROL,
    "simulation": SIMULATION, "scenarios": SIMULATION, "rig": SIMULATION,
    "experiments": STUDIES, "reporting": STUDIES, "readme": STUDIES, "outputs": STUDIES,
    "operability": STUDIES, "live": STUDIES, "bench": STUDIES,
}


def _modules() -> dict[str, Path]:
    out = {}
    for p in SRC.rglob("*.py"):
        parts = p.relative_to(SRC.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = p
    return out


MODULES = _modules()


def imports_of(name: str, source: str, is_package: bool = False) -> set[str]:
    """The heavecomp modules that module ``name`` (its ``source``) imports, anywhere in it.

    ``from heavecomp.x import y`` imports ``heavecomp.x.y`` where that is a module, else
    ``heavecomp.x``.
    """
    package = name if is_package else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for a in node.names:
                sub = f"{mod}.{a.name}"
                found.add(sub if sub in MODULES else mod)
    return {m for m in found if m == "heavecomp" or m.startswith("heavecomp.")}


def layer(name: str) -> int:
    """The layer of module ``name``."""
    if name in CLI_MODULES:
        return CLI
    top = name.split(".")[1] if "." in name else "heavecomp"
    return LAYERS[top]


def _in(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def violations(graph: dict[str, set[str]]) -> list[str]:
    """Every broken rule of the import ``graph`` (module -> the modules it imports)."""
    bad = []
    for mod, deps in sorted(graph.items()):
        for dep in sorted(deps):
            if dep == mod:
                continue
            if layer(dep) > layer(mod):
                bad.append(f"{mod} ({LAYER_NAMES[layer(mod)]}) imports {dep}"
                           f" ({LAYER_NAMES[layer(dep)]})")
            if (_in(mod, "heavecomp.live") and mod not in CLI_MODULES
                    and (_in(dep, "heavecomp.simulation") or dep == "heavecomp.scenarios")):
                bad.append(f"{mod} imports {dep}: live must not need the simulation")
            if mod == "heavecomp.scenarios" and _in(dep, "heavecomp.simulation"):
                bad.append(f"{mod} imports {dep}")
            if _in(mod, "heavecomp.bench") and dep == "heavecomp.experiments":
                bad.append(f"{mod} imports {dep}")
            if dep in CLI_MODULES and mod not in CLI_MODULES:
                bad.append(f"{mod} imports the CLI module {dep}")
    bad += [f"import circle: {' -> '.join(c)}" for c in circles(graph)]
    return bad


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w == v or w not in graph:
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
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _graph() -> dict[str, set[str]]:
    return {name: imports_of(name, p.read_text(), p.name == "__init__.py")
            for name, p in MODULES.items()}


def test_every_module_has_a_layer() -> None:
    for name in MODULES:
        layer(name)  # a KeyError names a module without one


def test_the_layer_rules_hold() -> None:
    bad = violations(_graph())
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("module, source, expect", [
    ("heavecomp.live.runtime", "from heavecomp.simulation.setup import prepare",
     "live must not need the simulation"),
    ("heavecomp.live.simulator", "def f():\n    from heavecomp.scenarios import Scenario",
     "live must not need the simulation"),
    ("heavecomp.scenarios", "from heavecomp.simulation.faults import SensorFault",
     "heavecomp.scenarios imports heavecomp.simulation.faults"),
    ("heavecomp.bench.engine", "from heavecomp.experiments import run_bench",
     "heavecomp.bench.engine imports heavecomp.experiments"),
    ("heavecomp.plant", "import heavecomp.control.law", "(physics) imports heavecomp.control"),
    ("heavecomp.sea", "from heavecomp.predict import ar", "(physics) imports heavecomp.predict"),
    ("heavecomp.motion", "from heavecomp.simulation import simulate", "(physics) imports"),
    ("heavecomp.operability.study", "from heavecomp.cli import main", "the CLI module"),
    ("heavecomp.plant", "from heavecomp.scenarios import AHC_BENCH", "import circle"),
])
def test_the_scan_finds_a_bad_import(module: str, source: str, expect: str) -> None:
    # each rule fails on one deliberate bad import, added to the real graph
    graph = _graph()
    graph[module] = graph[module] | imports_of(module, source)
    bad = violations(graph)
    assert any(expect in b for b in bad), bad
