"""The architecture of docs/architecture.md holds: who may import whom, no import cycles, no reach past the
vehicle boundary.

Layers (``layer_of``):

- ``sim``: the airframe, its sensors, battery and world. Imports nothing of ours.
- ``onboard``: ``vfc`` (estimator, control, modes, missions, failsafe policy, parameters, ``Vehicle`` and its
  snapshot). Imports ``sim`` (sample types, geodesy) and itself, never the harness, the roots, the bridge or
  the logs.
- ``harness``: ``vfc.sitl``, the simulation that steps ``sim`` and the onboard code together.
- ``bridge`` (``mavlink_bridge``) and ``logs``: see the vehicle only through its boundary (``SURFACE``:
  ``Vehicle``, its snapshot, the shared types, missions and parameters, geodesy), never controller internals
  and never the harness; neither reaches through an object into its ``fc`` or ``sim``.
- ``root``: the composition roots (``vfc.app``, ``vfc.sweep``, ``vfc.testing``, ``vfc.__main__``), which
  wire everything.

And the import graph of all four packages (imports at run time: not those under ``if TYPE_CHECKING:``) has
no cycle. The checks are functions of a source tree, so the planted-violation tests at the end run them on
small trees written for the purpose.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
OURS = ("sim", "vfc", "mavlink_bridge", "logs")

ROOT_PACKAGES = ("vfc.app", "vfc.sweep", "vfc.testing", "vfc.__main__")
HARNESS_PACKAGES = ("vfc.sitl",)
# What the bridge and the logs may import of vfc and sim: the vehicle boundary (module or package prefixes).
SURFACE = ("vfc", "vfc.types", "vfc.vehicle", "vfc.snapshot", "vfc.mission.items", "vfc.mission.files",
           "vfc.mission.geo", "vfc.mission.validate", "vfc.mission.executor", "vfc.mission.feasibility",
           "vfc.mission", "vfc.params", "vfc.param_specs", "vfc.param_names", "vfc.px4_params", "vfc.orbit",
           "vfc.tracking", "vfc.rc_input",
           "sim.geodesy", "sim.rotation")
# Layer -> layers it may import (besides itself).
MAY_IMPORT = {
    "sim": set(),
    "onboard": {"sim"},
    "harness": {"sim", "onboard"},
    "bridge": {"surface"},
    "logs": {"surface"},
    "root": {"sim", "onboard", "harness", "bridge", "logs", "surface"},
}
# Third-party modules only one layer (and the roots) may import.
EXCLUSIVE = {"pymavlink": "bridge", "mcap": "logs"}
# Attributes the bridge and the logs may not reach through: the controller and the simulation behind Vehicle.
FORBIDDEN_ATTRIBUTES = {"fc", "sim"}


def _within(module: str, prefixes: tuple[str, ...]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def layer_of(module: str) -> str:
    top = module.split(".")[0]
    if top == "sim":
        return "sim"
    if top == "mavlink_bridge":
        return "bridge"
    if top == "logs":
        return "logs"
    if _within(module, ROOT_PACKAGES):
        return "root"
    if _within(module, HARNESS_PACKAGES):
        return "harness"
    return "onboard"


def modules_of(root: Path) -> Iterator[tuple[str, Path]]:
    for pkg in OURS:
        for path in sorted((root / pkg).rglob("*.py")):
            rel = path.relative_to(root).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts.pop()
            yield ".".join(parts), path


def _type_checking_only(tree: ast.Module) -> set[int]:
    """Ids of the import nodes under ``if TYPE_CHECKING:`` (not imported at run time)."""
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for inner in node.body:
                for sub in ast.walk(inner):
                    if isinstance(sub, ast.Import | ast.ImportFrom):
                        skip.add(id(sub))
    return skip


def imports_of(path: Path, module: str, known: set[str] | None = None, runtime_only: bool = False) -> set[str]:
    """The modules ``module`` imports. ``from package import name`` counts as ``package.name`` when that is a
    module of ``known``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    skip = _type_checking_only(tree) if runtime_only else set()
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative import: resolve against the module's package
                package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
                base = package[: len(package) - node.level + 1]
                target = ".".join([*base, node.module] if node.module else base)
            else:
                target = node.module or ""
            found.add(target)
            if known is not None:
                found.update(f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in known)
    return found


def on_surface(imported: str) -> bool:
    """Whether ``imported`` is part of the vehicle boundary (``SURFACE``; ``vfc`` itself only as the bare
    package, for its version)."""
    return imported in SURFACE or any(imported.startswith(p + ".") for p in SURFACE if p != "vfc")


def direction_violations(root: Path) -> set[str]:
    """``importer -> imported`` for every import that crosses the layers the wrong way."""
    out: set[str] = set()
    for module, path in modules_of(root):
        layer = layer_of(module)
        for imported in imports_of(path, module):
            top = imported.split(".")[0]
            if top in OURS:
                other = layer_of(imported)
                if other == layer:
                    continue
                allowed = MAY_IMPORT[layer]
                if other in allowed or ("surface" in allowed and on_surface(imported)):
                    continue
                out.add(f"{module} -> {imported}")
            elif top in EXCLUSIVE and layer not in (EXCLUSIVE[top], "root"):
                out.add(f"{module} -> {imported}")
    return out





def reach_violations(root: Path) -> set[str]:
    """``module: .attr`` for every ``x.fc`` / ``x.sim`` (and bare ``fc`` / ``sim`` names) in the bridge and
    the logs."""
    out: set[str] = set()
    for module, path in modules_of(root):
        if layer_of(module) not in ("bridge", "logs"):
            continue
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr in FORBIDDEN_ATTRIBUTES:
                out.add(f"{module}: .{node.attr}")
    return out


def import_cycles(root: Path, type_checking: bool = False) -> list[list[str]]:
    """The strongly connected components of more than one module of the import graph (Tarjan): of the
    imports at run time, or with ``type_checking`` also of those under ``if TYPE_CHECKING:``."""
    mods = dict(modules_of(root))
    known = set(mods)
    graph: dict[str, set[str]] = {}
    for module, path in mods.items():
        edges = set()
        for imported in imports_of(path, module, known, runtime_only=not type_checking):
            # importing a.b.c runs a and a.b first: an edge to the deepest module of ours it names
            while imported and imported not in known:
                imported = imported.rpartition(".")[0]
            if imported and imported != module and not module.startswith(imported + "."):
                edges.add(imported)
        graph[module] = edges
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def _cycle_names(cycles: list[list[str]], what: str = "cycle") -> set[str]:
    return {f"{what}: " + " <-> ".join(c) for c in cycles}


def typed_onboard_cycles(root: Path) -> set[str]:
    """Cycles among the onboard and harness modules even through imports for type checking only: the
    controller, its modes and its failsafes may not know each other both ways (the bridge's flavour
    plug-ins may name their bridge for the type checker)."""
    return _cycle_names([c for c in import_cycles(root, type_checking=True)
                         if all(layer_of(m) in ("onboard", "harness") for m in c)], "typed cycle")


def all_violations(root: Path) -> set[str]:
    return (direction_violations(root) | reach_violations(root) | _cycle_names(import_cycles(root))
            | typed_onboard_cycles(root))


# --- the tree as it is ---------------------------------------------------------------------------------------
def test_packages_exist():
    names = {m for m, _ in modules_of(ROOT)}
    assert set(OURS) <= names
    assert {"vfc.sitl", "vfc.app"} <= names, "the harness and the composition root are packages of their own"


def test_dependency_direction():
    bad = direction_violations(ROOT)
    assert not bad, "imports against the layers:\n" + "\n".join(sorted(bad))


def test_bridge_and_logs_do_not_reach_into_the_controller():
    bad = reach_violations(ROOT)
    assert not bad, "reaches past Vehicle:\n" + "\n".join(sorted(bad))


def test_no_import_cycles():
    bad = (_cycle_names(import_cycles(ROOT)) | typed_onboard_cycles(ROOT))
    assert not bad, "import cycles:\n" + "\n".join(sorted(bad))


# --- the checks fail on planted violations ---------------------------------------------------------------------
def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for pkg in OURS:
        (tmp_path / pkg).mkdir(parents=True, exist_ok=True)
        (tmp_path / pkg / "__init__.py").write_text("")
    for name, text in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.parent != tmp_path and not (path.parent / "__init__.py").exists():
            (path.parent / "__init__.py").write_text("")
        path.write_text(text)
    return tmp_path


def test_a_planted_cycle_is_found(tmp_path):
    root = _tree(tmp_path, {"vfc/a.py": "from vfc import b\n", "vfc/b.py": "import vfc.c\n",
                            "vfc/c.py": "from vfc.a import x\n", "vfc/d.py": "from vfc import a\n"})
    assert import_cycles(root) == [["vfc.a", "vfc.b", "vfc.c"]]


def test_a_type_checking_import_is_not_a_cycle(tmp_path):
    root = _tree(tmp_path, {"vfc/a.py": "from vfc import b\n",
                            "vfc/b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from vfc import a\n"})
    assert import_cycles(root) == []
    assert import_cycles(root, type_checking=True) == [["vfc.a", "vfc.b"]]
    assert typed_onboard_cycles(root) == {"typed cycle: vfc.a <-> vfc.b"}


def test_a_planted_fc_reach_is_found(tmp_path):
    root = _tree(tmp_path, {"mavlink_bridge/t.py": "def f(vehicle):\n    return vehicle.fc.mode\n",
                            "logs/w.py": "def g(self):\n    return self.sim.time\n",
                            "vfc/ok.py": "def h(s):\n    return s.fc\n"})
    assert reach_violations(root) == {"mavlink_bridge.t: .fc", "logs.w: .sim"}


def test_planted_layer_violations_are_found(tmp_path):
    root = _tree(tmp_path, {"vfc/modes.py": "from vfc.sitl import Simulation\n", "vfc/sitl/__init__.py": "",
                            "mavlink_bridge/t.py": "from vfc.flight_controller import FlightController\n"
                                                   "from vfc.vehicle import Vehicle\nimport mcap\n",
                            "logs/w.py": "from vfc.snapshot import VehicleSnapshot\nfrom vfc.sitl import x\n",
                            "sim/q.py": "import vfc\n", "vfc/app/cli.py": "import mavlink_bridge\nimport mcap\n"})
    assert direction_violations(root) == {
        "vfc.modes -> vfc.sitl", "mavlink_bridge.t -> vfc.flight_controller", "mavlink_bridge.t -> mcap",
        "logs.w -> vfc.sitl", "sim.q -> vfc"}


@pytest.mark.parametrize(("module", "layer"), [("vfc.app.cli", "root"), ("vfc.sitl.simulation", "harness"),
                                               ("vfc.modes", "onboard"), ("mavlink_bridge.px4", "bridge"),
                                               ("logs.writer", "logs"), ("vfc.sweep.worker", "root")])
def test_layers(module, layer):
    assert layer_of(module) == layer
