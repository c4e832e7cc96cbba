"""``vfc sweep --scheduler`` on a real cluster: a ``dask scheduler`` and two ``dask worker`` processes
started as a user would, on 127.0.0.1 with OS-chosen ports; one of the workers killed (SIGKILL) while it
flies a run, and every row still there exactly once."""

from __future__ import annotations

import os
import signal
import subprocess

import pytest
from distributed import Client
from sweep_harness import HOP, VFC, wait_for

from vfc.sweep.spec import AxisTexts, build_axes
from vfc.sweep.store import read_rows

pytestmark = pytest.mark.slow   # real clusters of worker processes: minutes on a busy machine


def test_sweep_through_scheduler_uses_both_workers(dask_cluster, tmp_path):
    results = tmp_path / "r.csv"
    done = subprocess.run([*VFC, "sweep", str(HOP), "--seed", "0:5", "--scheduler", dask_cluster.address,
                           "-o", str(results), "--no-progress"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    rows = read_rows(results)
    assert sorted(r["key"] for r in rows) == sorted(r.key for r in build_axes(AxisTexts(seed="0:5")).plan())
    assert all(r["completed"] and r["error"] == "" for r in rows)
    assert {r["worker"] for r in rows} == set(dask_cluster.workers)   # both workers flew runs


def test_worker_killed_mid_run_loses_only_that_run(dask_cluster, tmp_path):
    results = tmp_path / "r.csv"
    plan = build_axes(AxisTexts(seed="0:9")).plan()
    sweep = subprocess.Popen([*VFC, "sweep", str(HOP), "--seed", "0:9", "--scheduler", dask_cluster.address,
                              "-o", str(results), "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    victim = next(iter(dask_cluster.workers))
    try:
        with Client(dask_cluster.address, timeout="60s") as watcher:
            def victim_busy():   # a row is in, and the victim is flying a run that is not
                if not results.exists() or len(read_rows(results)) < 1:
                    return None
                done = {r["key"] for r in read_rows(results)}
                flying = [k.removeprefix("vfc-sweep-") for k in watcher.processing().get(victim, ())]
                return [k for k in flying if k not in done]
            in_flight = wait_for(victim_busy, 300, "the victim worker to fly a run", poll=0.02)
            os.kill(dask_cluster.workers[victim].pid, signal.SIGKILL)
            dask_cluster.workers[victim].wait(timeout=60)
            done_at_kill = {r["key"] for r in read_rows(results)}
        _out, err = sweep.communicate(timeout=600)
    finally:
        if sweep.poll() is None:
            sweep.kill()
            sweep.wait()
    assert sweep.returncode == 0, err
    rows = read_rows(results)
    keys = [r["key"] for r in rows]
    assert len(keys) == len(set(keys)) == len(plan) and set(keys) == {r.key for r in plan}   # exactly once
    assert all(r["completed"] and r["error"] == "" for r in rows)
    survivor = next(a for a in dask_cluster.workers if a != victim)
    assert {r["worker"] for r in rows} <= {victim, survivor}
    # The run the victim was flying (its row not in at the kill) was flown again by the survivor. (A run that
    # ended in the few ms between the check and the kill may have reached the client first: hence any.)
    by_key = {r["key"]: r for r in rows}
    assert any(by_key[k]["worker"] == survivor for k in in_flight if k not in done_at_kill)
