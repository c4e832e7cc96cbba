"""examples/gcs_ci, a user's project that imports nothing of vfc's internals, passes its own test suite under
pytest-xdist (``pytest -n 2``) with only the installed plugin: the acceptance test of issue 13."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "gcs_ci"


def test_the_example_project_does_not_import_vfc():
    for path in EXAMPLE.rglob("*.py"):
        text = path.read_text()
        assert "import vfc" not in text and "from vfc" not in text, path


@pytest.mark.slow
def test_the_example_project_passes_its_suite_with_two_workers(tmp_path: Path):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_", "VFC_"))}
    result = subprocess.run([sys.executable, "-m", "pytest", "-n", "2", "-q", "-p", "no:cacheprovider",
                             f"--basetemp={tmp_path / 'base'}"], cwd=EXAMPLE, env=env, capture_output=True,
                            text=True, timeout=900)
    summary = result.stdout.strip().splitlines()[-1] if result.stdout.strip() else ""
    assert result.returncode == 0, result.stdout[-6000:] + result.stderr[-2000:]
    assert "5 passed" in summary and "failed" not in summary, summary
    assert "bringing up nodes" in result.stdout, result.stdout[:2000]   # xdist ran it
