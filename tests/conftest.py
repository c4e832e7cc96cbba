"""Suite-wide collection order: the longest test files first, in their measured order.

``python3 dev.py test`` hands whole files to two pytest-xdist workers (``--dist loadfile``) in collection
order, each worker taking the next file when it runs short; handing the files out longest first keeps one
worker from being left alone with a long file at the end. ``SLOWEST_FIRST`` lists the files with the most
worker time, longest first (measured with ``python3 dev.py test -q --durations=0`` on a quiet machine, summed per
file; update it when a file's time changes much); after them come the other files that hold a ``slow`` test, then the
rest. The order within a file is kept, and so is the order of the other files.

pytest-xdist (3.6 and later) would by default re-sort the files by their number of tests
(``--loadscope-reorder``), which put the long files, that hold few tests, behind the unit files with many
short ones: the hostile flood started minutes into the run and ended it alone. ``pytest_configure`` turns
that re-sorting off, so the order below is the order the workers get the files in.
"""

from __future__ import annotations

from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
SLOWEST_FIRST = (
    "reliability/test_fuzz_flood.py",
    "protocol/test_mavsdk.py",
    "reliability/test_gcs_loss.py",
    "reliability/test_lossy_links.py",
    "protocol/test_pymavlink.py",
    "protocol/test_arducopter_answers.py",
    "e2e/test_replay.py",
    "protocol/test_px4_mavsdk.py",
    "protocol/test_ftp_logs.py",
    "protocol/test_offboard.py",
    "protocol/test_px4_grpc.py",
    "testing/test_example_project.py",
    "reliability/test_signing.py",
    "protocol/test_mavproxy.py",
    "reliability/test_fuzz_vfc_run.py",
    "swarm/test_swarm_mavproxy_multi.py",
    "reliability/test_fuzz_memory.py",
    "sweep/test_cluster.py",
    "swarm/test_swarm_formation_pymavlink.py",
    "protocol/test_example_pymavlink.py",
    "unit/test_fleet.py",
    "sweep/test_local.py",
    "protocol/test_px4_user.py",
    "e2e/test_log_crash.py",
)
"""The files with the most worker time, longest first (paths under tests/)."""


def pytest_configure(config: pytest.Config) -> None:
    if hasattr(config.option, "loadscopereorder"):   # pytest-xdist is installed
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config, items: list[pytest.Item]) -> None:
    rank = {TESTS / name: i for i, name in enumerate(SLOWEST_FIRST)}
    slow_files = {item.path for item in items if item.get_closest_marker("slow") is not None}
    # stable: the listed files in their order, then the other slow files, then the rest as collected
    items.sort(key=lambda item: rank.get(item.path, len(rank) + (item.path not in slow_files)))
