#!/usr/bin/env python3
"""Bootstrap and run vfc from a fresh checkout with nothing but Python 3.10+.

    python3 dev.py run [vfc run options]   # make .venv, install vfc, start a vehicle
    python3 dev.py test [pytest options]   # make .venv, install vfc[test], run the test suite (2 workers)
    python3 dev.py lint                    # make .venv, install vfc[test], run ruff check . and mypy
    python3 dev.py vfc ARGS...             # any other vfc command inside the venv

The virtual environment lives in ``.venv`` next to this file. It is (re)installed only when
``pyproject.toml``, ``setup.py`` or a C extension's source changed since the last install, so repeated calls
start at once.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
STAMP = VENV / ".dev-stamp"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
INSTALL_INPUTS = ("pyproject.toml", "setup.py", "sim/_kernel.c", "sim/_kernel_api.h", "vfc/_fastpath.c",
                  "vfc/_fastpath_api.h", "vfc/_estimator.c", "vfc/_estimator_api.h", "vfc/_pymath.h",
                  "vfc/sitl/_tick.c")


def _fingerprint(extra: str) -> str:
    digest = hashlib.sha256(extra.encode())
    for name in INSTALL_INPUTS:
        path = ROOT / name
        if path.exists():
            digest.update(path.read_bytes())
    return digest.hexdigest()


def _installed() -> set[str]:
    """Fingerprints of the installs already done into .venv (one per extras set)."""
    return set(STAMP.read_text().split()) if STAMP.exists() else set()


def _ensure_venv(extras: str, also_ok: str | None = None) -> None:
    if not (BIN / "python").exists():
        print(f"dev.py: creating {VENV}", file=sys.stderr)
        venv.EnvBuilder(with_pip=True).create(VENV)
    want = _fingerprint(extras)
    done = _installed()
    if want in done or (also_ok is not None and _fingerprint(also_ok) in done):
        return
    print(f"dev.py: installing vfc{extras} into {VENV}", file=sys.stderr)
    pip = [str(BIN / "python"), "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.check_call([*pip, "install", "--upgrade", "pip", "setuptools>=77", "wheel"])
    subprocess.check_call([*pip, "install", "-e", f".{extras}"], cwd=ROOT)
    STAMP.write_text(" ".join(sorted(done | {want})))


def _parallel(args: list[str]) -> list[str]:
    """pytest-xdist options for the suite: two workers, each test file on one worker (its module-scoped
    flights run once), unless the arguments choose (``-n``, ``--numprocesses``, ``-p no:xdist``)."""
    chosen = any(a == "-n" or a.startswith(("-n", "--numprocesses", "--dist")) for a in args) or \
        "no:xdist" in args
    return [] if chosen else ["-n", "2", "--dist", "loadfile"]


def _lint() -> int:
    """ruff over the whole tree, then mypy over the packages its config names (pyproject.toml [tool.mypy]);
    both run, and the exit code is non-zero when either found something."""
    failed = []
    for name, cmd in (("ruff", ["-m", "ruff", "check", "."]), ("mypy", ["-m", "mypy"])):
        if subprocess.call([str(BIN / "python"), *cmd], cwd=ROOT) != 0:
            failed.append(name)
    if failed:
        print(f"dev.py lint: {' and '.join(failed)} failed", file=sys.stderr)
    return 1 if failed else 0


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("run", "test", "lint", "vfc"):
        print(__doc__, file=sys.stderr)
        return 2
    command, rest = argv[0], argv[1:]
    if command == "test":
        _ensure_venv("[test]")
        return subprocess.call([str(BIN / "python"), "-m", "pytest", *_parallel(rest), *rest], cwd=ROOT)
    if command == "lint":
        if rest:
            print(f"dev.py lint takes no arguments, got {' '.join(rest)}", file=sys.stderr)
            return 2
        _ensure_venv("[test]")
        return _lint()
    _ensure_venv("", also_ok="[test]")
    args = ["run", *rest] if command == "run" else rest
    return subprocess.call([str(BIN / "vfc"), *args])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
