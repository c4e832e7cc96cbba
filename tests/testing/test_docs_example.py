"""docs/testing.md's example project (its script and its test file, as printed) passes under pytest-xdist,
and the workflow it prints is the file in examples/gcs_ci/."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs" / "testing.md").read_text()


def block_after(name: str, language: str = "python") -> str:
    """The first ``language`` code block after the line that names ``name`` in backquotes."""
    match = re.search(rf"`{re.escape(name)}`.*?```{language}\n(.*?)```", DOC, re.S)
    assert match is not None, f"docs/testing.md has no {language} block after `{name}`"
    return match.group(1)


def test_the_workflow_printed_is_the_example_file():
    printed = re.search(r"```yaml\n(.*?)```", DOC, re.S).group(1)
    lines = (ROOT / "examples" / "gcs_ci" / "github-actions.yml").read_text().splitlines(keepends=True)
    assert "".join(line for line in lines if not line.startswith("#")) == printed


@pytest.mark.slow
def test_the_documented_project_passes_with_two_workers(run_user_tests, tmp_path: Path):
    (tmp_path / "takeoff_gcs.py").write_text(block_after("takeoff_gcs.py"))
    result = run_user_tests(block_after("tests/test_takeoff_gcs.py"), "-n", "2", "-o", "pythonpath=.")
    assert result.returncode == 0, result.stdout[-6000:] + result.stderr[-2000:]
    assert "3 passed" in result.stdout.splitlines()[-1], result.stdout[-3000:]
