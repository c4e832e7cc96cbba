"""Suite-wide collection order: the test files that hold a ``slow`` test run first.

``python3 dev.py test`` hands whole files to two pytest-xdist workers (``--dist loadfile``) in collection
order; starting the longest files first keeps one worker from being left alone with a long file at the end.
The order within a file is kept, and so is the order of the other files.

pytest-xdist (3.6 and later) would by default re-sort the files by their number of tests
(``--loadscope-reorder``), which put the long files, that hold few tests, behind the unit files with many
short ones: the hostile flood started minutes into the run and ended it alone. ``pytest_configure`` turns
that re-sorting off, so the order below is the order the workers get the files in.
"""

from __future__ import annotations

import pytest


def pytest_configure(config: pytest.Config) -> None:
    if hasattr(config.option, "loadscopereorder"):   # pytest-xdist is installed
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config, items: list[pytest.Item]) -> None:
    slow_files = {item.path for item in items if item.get_closest_marker("slow") is not None}
    items.sort(key=lambda item: item.path not in slow_files)   # stable: False (slow files) first
