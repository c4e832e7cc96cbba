"""Fixtures of the sweep tests: a 2-worker LocalCluster client, a real dask scheduler + 2 workers."""

from __future__ import annotations

import pytest

pytest.importorskip("distributed")

from sweep_harness import start_cluster


@pytest.fixture(scope="module")
def local_client():
    """A 2-worker LocalCluster of processes (as ``vfc sweep`` makes by default)."""
    from vfc.sweep.engine import close_local
    from vfc.sweep.engine import local_client as make

    client = make(2)
    yield client
    close_local(client)


@pytest.fixture
def dask_cluster(tmp_path):
    cluster = start_cluster(tmp_path)
    yield cluster
    cluster.stop()
