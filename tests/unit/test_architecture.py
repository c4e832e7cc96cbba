"""The dependency direction of DESIGN.md holds: sim <- vfc <- mavlink_bridge; logs observes; only the
composition roots (vfc.app, vfc.cli) wire all four packages together."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
OURS = ("sim", "vfc", "mavlink_bridge", "logs")
COMPOSITION_ROOTS = {"vfc.app", "vfc.cli", "vfc.__main__", "vfc.replay",
                     # The pytest plugin builds whole vehicles for users' tests as vfc.app does: its vehicle
                     # wires sim, vfc and mavlink_bridge with the logs, its report reads logs, its client
                     # and proxy are pymavlink ground-station tooling, not part of the vehicle.
                     "vfc.testing.vehicle", "vfc.testing.report", "vfc.testing.client", "vfc.testing.plugin"}
# Packages every module of which is a composition root. vfc.sweep: it runs vfc.app's headless flight (the
# whole stack) in Dask workers and its CLI is part of vfc.cli's, so it stands where vfc.app does.
COMPOSITION_ROOT_PACKAGES = {"vfc.sweep"}


def _is_root(module: str) -> bool:
    return module in COMPOSITION_ROOTS or any(module == p or module.startswith(p + ".")
                                              for p in COMPOSITION_ROOT_PACKAGES)

# package -> packages of ours it may import (besides itself)
ALLOWED = {
    "sim": set(),
    "vfc": {"sim"},
    "mavlink_bridge": {"sim", "vfc"},
    "logs": {"sim", "vfc"},
}
# Third-party modules only one package may import.
EXCLUSIVE = {"pymavlink": "mavlink_bridge", "mcap": "logs"}


def _modules():
    for pkg in OURS:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts.pop()
            yield ".".join(parts), path


def _imports(path: Path, module: str) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative import: resolve against the module's package
                base = module.split(".")[: -node.level] if path.name != "__init__.py" else \
                    module.split(".")[: len(module.split(".")) - node.level + 1]
                found.add(".".join([*base, node.module] if node.module else base))
            elif node.module:
                found.add(node.module)
    return found


MODULES = list(_modules())


def test_packages_exist():
    names = {m for m, _ in MODULES}
    assert set(OURS) <= names


@pytest.mark.parametrize(("module", "path"), MODULES, ids=[m for m, _ in MODULES])
def test_dependency_direction(module: str, path: Path):
    pkg = module.split(".")[0]
    for imported in _imports(path, module):
        top = imported.split(".")[0]
        if top in OURS and top != pkg and not _is_root(module):
            assert top in ALLOWED[pkg], f"{module} imports {imported}: {pkg} may not depend on {top}"
        owner = EXCLUSIVE.get(top)
        if owner is not None and not _is_root(module):
            assert pkg == owner, f"{module} imports {imported}: only {owner} may import {top}"
