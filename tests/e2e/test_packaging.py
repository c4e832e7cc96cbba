"""Installing vfc as a user does (issue 11): the packages import from any folder, the build prints no
setuptools deprecation, and a wheel built and installed without a C compiler flies on the Python fallbacks.

The wheel and sdist are built from this checkout with ``python -m build --no-isolation`` (the venv's own
setuptools and wheel: no download), with ``CC=false`` so the optional C extensions cannot compile; the
wheel is installed into a fresh venv (no packages) by this venv's pip (``--python``, ``--no-deps``, again
with ``CC=false``); its dependencies are this test venv's copies (installed from PyPI), reached through a
path entry, and ``pip check`` confirms they meet the wheel's requirements. (A full download of numpy,
scipy and the rest took about 110 s here, the pip cache holding nothing.)
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# A short mission (the Python fallbacks fly several times slower than the C kernel): take off to 5 m, fly
# 20 m north, land there.
SHORT_MISSION = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t-35.363262\t149.165237\t584.09\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t5\t1
2\t0\t3\t16\t0\t0\t0\t0\t-35.36308\t149.165237\t5\t1
3\t0\t3\t21\t0\t0\t0\t0\t-35.36308\t149.165237\t0\t1
"""
DEPRECATION_MARKS = ("BuildBackendWarning", "SetuptoolsDeprecationWarning", "project.license",
                     "careful with folders")


def test_the_packages_import_from_a_folder_that_has_folders_of_their_names(tmp_path):
    """From a working directory with empty ``logs/``, ``sim/``, ``vfc/`` and ``mavlink_bridge/`` folders
    (users keep a ``logs/``), a fresh interpreter imports the real packages: ``logs.read`` exists and
    every package comes from this checkout. With setuptools' import-finder editable install the empty
    folder won as a namespace package (AttributeError: module 'logs' has no attribute 'read')."""
    for name in ("logs", "sim", "vfc", "mavlink_bridge"):
        (tmp_path / name).mkdir()
    code = ("import logs, sim, vfc, mavlink_bridge, json; logs.read; "
            "print(json.dumps([m.__file__ for m in (logs, sim, vfc, mavlink_bridge)]))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                          timeout=120, env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    assert done.returncode == 0, done.stderr
    files = [Path(f) for f in json.loads(done.stdout)]
    assert all(f is not None and tmp_path not in f.parents for f in files), files


def _run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 600) -> str:
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, env=env, timeout=timeout)
    assert done.returncode == 0, f"{cmd}: {done.returncode}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done.stdout + done.stderr


@pytest.mark.slow
def test_wheel_and_sdist_build_clean_and_the_wheel_flies_without_a_compiler(tmp_path):
    """Build (CC=false): a wheel and an sdist, and no setuptools deprecation or editable warning in the
    output (the license is an SPDX string). The sdist carries the C sources and setup.py; the wheel no
    compiled module. Installed into a fresh venv (CC=false): no such warning either, ``vfc fly`` of a
    short mission (take off, 20 m, land) completes, and the physics and attitude backends are the Python ones."""
    env = {**os.environ, "CC": "false", "CXX": "false"}
    env.pop("PYTHONPATH", None)
    dist = tmp_path / "dist"
    out = _run([sys.executable, "-m", "build", "--no-isolation", "--wheel", "--sdist", "--outdir", str(dist),
                str(ROOT)], tmp_path, env)
    assert not [m for m in DEPRECATION_MARKS if m in out], out[-3000:]
    wheels, sdists = list(dist.glob("vfc-*.whl")), list(dist.glob("vfc-*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1, list(dist.iterdir())
    names = zipfile.ZipFile(wheels[0]).namelist()
    assert "logs/__init__.py" in names and "vfc/app/cli.py" in names and not [n for n in names if n.endswith(".so")]
    listed = subprocess.run(["tar", "tzf", str(sdists[0])], capture_output=True, text=True, check=True).stdout
    assert all(name in listed for name in ("sim/_kernel.c", "vfc/_fastpath.c", "vfc/_estimator.c", "setup.py"))
    fresh = tmp_path / "fresh"
    venv.EnvBuilder(with_pip=False).create(fresh)   # this venv's pip installs into it (--python)
    python = str(fresh / "bin" / "python")
    site = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    # The dependencies: this venv's copies, as a plain path entry (its .pth files, the editable install's
    # among them, are not read from there), so nothing is downloaded and vfc comes only from the wheel.
    deps = [p for p in sys.path if p.endswith("site-packages") and Path(p).is_dir()]
    (Path(site) / "test-deps.pth").write_text("\n".join(deps) + "\n")
    out = _run([sys.executable, "-m", "pip", "--python", python, "install", "--no-deps",
                "--disable-pip-version-check", str(wheels[0])], tmp_path, env)
    assert not [m for m in DEPRECATION_MARKS if m in out], out[-3000:]
    _run([sys.executable, "-m", "pip", "--python", python, "check"], tmp_path, env)   # requirements met
    mission = tmp_path / "short.waypoints"
    mission.write_text(SHORT_MISSION)
    flown = _run([str(fresh / "bin" / "vfc"), "fly", str(mission), "--json", "--no-log"], tmp_path, env)
    summary = json.loads(flown.strip().splitlines()[-1])
    assert summary["completed"] and summary["ended_by"] == "mission_complete", summary
    probe = ("import vfc; from vfc.app.options import RunOptions, build_simulation; from vfc.control import fastpath; "
             "s = build_simulation(RunOptions()); print(vfc.__file__, s.quad.backend, fastpath.available())")
    where, *backends = _run([python, "-c", probe], tmp_path, env).split()
    assert Path(where).is_relative_to(fresh) and backends == ["python", "False"], (where, backends)
