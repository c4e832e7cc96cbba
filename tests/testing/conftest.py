"""Tests of the pytest plugin ``vfc.testing``: its fixtures are active here as in any project that has vfc
installed. ``run_user_tests(source, *args)`` runs a user's test file in a subprocess pytest (no repository
configuration: its own rootdir and basetemp) and returns the CompletedProcess."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest


@pytest.fixture
def run_user_tests(tmp_path: Path) -> Callable[..., subprocess.CompletedProcess]:
    def run(source: str, *args: str) -> subprocess.CompletedProcess:
        (tmp_path / "test_user.py").write_text(source)
        env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_", "VFC_"))}
        return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q", "-o", "addopts=",
                               f"--rootdir={tmp_path}", f"--basetemp={tmp_path / 'base'}", *args, "test_user.py"],
                              cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    return run
