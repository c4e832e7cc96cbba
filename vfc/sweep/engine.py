"""Runs a sweep's plan on Dask distributed and writes each row as it arrives.

Every run is one Dask task (``vfc.sweep.worker.fly_run``) whose Dask key is the run's stable key, so a
task is never computed twice for one result and the results file holds every row exactly once. A worker
that dies mid-run loses only the tasks it held: the scheduler runs them again on another worker (up to
``distributed.scheduler.allowed-failures`` times, then the row records ``KilledWorker``); ``retries``
re-runs a task whose function raised (``fly_run`` records a flight's own errors in its row, so that is
left for failures of the worker itself, such as a ``MemoryError``).
"""

from __future__ import annotations

import logging
import os
import sys
import tempfile
from pathlib import Path

from vfc.sweep.axes import Axes, Run
from vfc.sweep.store import ResultsFile, columns_for, to_table
from vfc.sweep.worker import RESULT_COLUMNS, MissionText, RunSettings, fly_run


def failed(row: dict) -> bool:
    """A run that did not complete (or did not run: its ``error`` says why)."""
    return bool(row.get("error")) or not row.get("completed")


def local_client(workers: int | None = None):
    """A ``LocalCluster`` on 127.0.0.1 of worker processes, one thread each (a flight holds the GIL), its
    dashboard (when the cluster can serve one) on a free port."""
    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.WARNING)
    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address="127.0.0.1:0", silence_logs=logging.WARNING)
    return Client(cluster)


def close_local(client) -> None:
    """Close a ``local_client`` and its cluster."""
    cluster = client.cluster
    client.close()
    cluster.close()


def dashboard_link(client) -> str | None:
    """The cluster's dashboard address, or None when it has none."""
    if "dashboard" not in client.scheduler_info().get("services", {}):
        return None
    return client.dashboard_link


def _lost_row(run: Run, err: BaseException) -> dict:
    row = {"key": run.key, **run.values, **dict.fromkeys(RESULT_COLUMNS)}
    row.update(completed=False, error=f"{type(err).__name__}: {err}", worker="")
    return row


def run_plan(mission: MissionText, axes: Axes, results: str | os.PathLike[str], client=None, resume: bool = False,
             settings: RunSettings | None = None, retries: int = 2, workers: int | None = None,
             progress: bool = False, out=sys.stderr) -> list[dict]:
    """Run every run of ``axes.plan()`` not yet in ``results``; every row of the plan, in plan order."""
    plan = axes.plan()
    settings = settings or RunSettings()
    store = ResultsFile(results, columns_for(axes.columns())).open(resume)
    own = client is None
    try:
        todo = [run for run in plan if run.key not in store.rows]
        if todo:
            if own:
                client = local_client(workers)
            _run(client, mission, todo, store, settings, retries, progress, out, len(plan))
    finally:
        store.close()
        if own and client is not None:
            close_local(client)
    return [store.rows[run.key] for run in plan]


def _run(client, mission: MissionText, todo: list[Run], store: ResultsFile, settings: RunSettings, retries: int,
         progress: bool, out, total: int) -> None:
    from distributed import as_completed
    from tqdm import tqdm

    link = dashboard_link(client)
    if progress and link:
        print(f"vfc sweep: Dask dashboard {link}", file=out, flush=True)
    by_key = {f"vfc-sweep-{run.key}": run for run in todo}
    futures = [client.submit(fly_run, mission, run.key, run.values, settings, key=key, retries=retries)
               for key, run in by_key.items()]
    failures = sum(failed(r) for r in store.rows.values())
    with tqdm(total=total, initial=total - len(todo), unit="run", disable=not progress, file=out,
              dynamic_ncols=True) as bar:
        bar.set_postfix(failures=failures)
        for future in as_completed(futures):
            run = by_key[future.key]
            try:
                row = future.result()
            except Exception as err:   # the task itself was lost (KilledWorker) or cancelled
                row = _lost_row(run, err)
            row["mission"] = mission.path
            if store.add(row):
                failures += failed(row)
                bar.update(1)
                bar.set_postfix(failures=failures)
            future.release()


def run(mission: str | os.PathLike[str], axes: Axes, client=None, results: str | os.PathLike[str] | None = None,
        resume: bool = False, settings: RunSettings | None = None, **kwargs):
    """Fly every run of ``axes`` (a ``vfc.sweep.Axes``) on Dask and return the rows as a ``pyarrow.Table``,
    one row per run in plan order. ``client``: a ``distributed.Client`` (None = a LocalCluster for this
    call). ``results``: the CSV the rows are written to as they arrive (None = a temporary file)."""
    text = MissionText.read(str(mission))
    axis_columns = axes.columns()
    if results is None:
        with tempfile.TemporaryDirectory(prefix="vfc-sweep-") as tmp:
            rows = run_plan(text, axes, Path(tmp) / "results.csv", client, resume, settings, **kwargs)
    else:
        rows = run_plan(text, axes, results, client, resume, settings, **kwargs)
    return to_table(rows, columns_for(axis_columns))
