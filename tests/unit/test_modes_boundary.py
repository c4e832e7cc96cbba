"""The modes (vfc/modes/) and the mission runner (vfc/mission/runner.py) reach the controller only through
its public members (``vfc.modes.context.Controller``): no ``fc._yaw_manual``, no ``pc._integral[2]``. Checked
on the source: a private attribute (one leading underscore) may be read or written on ``self`` only."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FILES = [*sorted((ROOT / "vfc" / "modes").glob("*.py")), ROOT / "vfc" / "mission" / "runner.py"]


def private_reaches(source: str) -> list[str]:
    """``line: expression`` for every ``x._name`` whose ``x`` is not ``self``."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                and not (isinstance(node.value, ast.Name) and node.value.id == "self")):
            out.append(f"{node.lineno}: {ast.unparse(node)}")
    return out


def test_modes_and_runner_touch_no_private_member_of_another_object():
    assert len(FILES) > 10
    bad = {path.name: found for path in FILES if (found := private_reaches(path.read_text()))}
    assert not bad, bad


def test_a_planted_reach_is_found():
    source = "def f(self, fc):\n    fc._yaw_manual = 1.0\n    self._ok = fc.position_control._integral[2]\n"
    assert private_reaches(source) == ["2: fc._yaw_manual", "3: fc.position_control._integral"]
