"""The ``vfc sweep`` and ``vfc sweep report`` subcommands (parsers and handlers; ``vfc.app.cli`` adds them)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

SWEEP_HELP = """\
Fly one mission many times, each run vfc fly's headless flight in a Dask worker process, one row per run
in RESULTS (CSV, each row on disk as it arrives). Without --runs the runs are the Cartesian product of
every axis; with --runs N they are N runs, each axis drawn independently (a uniform choice among its
values, a uniform draw for lo~hi) from --sample-seed. VALUES is a comma list of: a number, lo:hi[:step]
(hi included when on the grid), lo~hi#N (N uniform draws). A killed sweep loses no finished row; run it
again with --resume to fly only the runs RESULTS lacks. `vfc sweep report RESULTS` summarises a results
file (a mission file named "report" must be given as ./report)."""


def add_sweep_commands(sub) -> None:
    """Add ``sweep`` and the hidden ``sweep-report`` (what ``vfc sweep report`` becomes) to ``sub``."""
    p = sub.add_parser("sweep", help="fly a mission over axes of seeds, wind, parameters, faults on Dask",
                       description=SWEEP_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mission", nargs="?", default=None,
                   help="QGroundControl .plan or QGC WPL 110 file (or the sweep file's mission)")
    p.add_argument("--file", dest="sweep_file", default=None, metavar="SWEEP.toml",
                   help="axes from a TOML (or, with PyYAML, YAML) sweep file; flags given here replace its axes")
    p.add_argument("--seed", default=None, metavar="VALUES", help="random seeds (default 0)")
    p.add_argument("--wind", action="append", default=[], metavar="SPD,DIR[,GUST]",
                   help="wind speed m/s, direction deg from, gust m/s, each one item (e.g. 0:12:3,0:360:45); "
                        "repeatable: the axis is the union; directions modulo 360")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUES",
                   help="any parameter, SIM_* faults included (SIM_ENGINE_MUL=0.6:1:0.1); repeatable")
    p.add_argument("--airframe", action="append", default=[], metavar="NAMES",
                   help="airframe presets, comma separated (vfc airframes)")
    p.add_argument("--fault", action="append", default=[], metavar="FAULTS",
                   help="comma list of none, gps@T, baro@T, motorN@T[:THRUST] (T a value or lo:hi:step, "
                        "simulated seconds), + joins faults of one run")
    p.add_argument("--runs", type=int, default=None, metavar="N", help="sample N runs instead of the product")
    p.add_argument("--sample-seed", type=int, default=None, metavar="S", help="seed of the sampling (default 0)")
    p.add_argument("-o", "--results", default="sweep.csv", metavar="RESULTS", help="results CSV (default sweep.csv)")
    p.add_argument("--resume", action="store_true", help="fly only the runs RESULTS does not have yet")
    p.add_argument("--keep-logs", choices=("failures", "all", "none"), default="failures",
                   help="MCAP logs to keep, in --logs-dir/KEY/ (default failures)")
    p.add_argument("--logs-dir", default=None, metavar="DIR", help="default: RESULTS without .csv, + -logs")
    p.add_argument("--timeout", type=float, default=600.0, metavar="S",
                   help="wall-clock seconds a run may take before its row records a timeout (default 600)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                   help="a running Dask scheduler (default: a LocalCluster of worker processes)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="LocalCluster worker processes (default: one per core)")
    p.add_argument("--retries", type=int, default=2, metavar="N",
                   help="Dask retries of a task that raised (default 2)")
    p.add_argument("--dry-run", action="store_true", help="print the number of runs and the first few; fly none")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
    q = sub.add_parser("sweep-report", prog="vfc sweep report", help=argparse.SUPPRESS,
                       description="Completion rate with a 95 % Wilson interval per axis value, the worst runs "
                                   "with the vfc fly command that replays each, and a PNG.")
    q.add_argument("results", help="results CSV of vfc sweep")
    q.add_argument("--png", default=None, metavar="PNG", help="default: RESULTS with .png")
    q.add_argument("--worst", type=int, default=10, metavar="N", help="worst runs to list (default 10)")
    q.set_defaults(func=cmd_report)


def sweep_argv(argv: list[str]) -> list[str]:
    """``sweep report ...`` -> ``sweep-report ...`` (one positional word cannot be both a subcommand and a
    mission file in argparse)."""
    for i, word in enumerate(argv):
        if not word.startswith("-"):
            if word == "sweep" and argv[i + 1: i + 2] == ["report"]:
                return [*argv[:i], "sweep-report", *argv[i + 2:]]
            return argv
    return argv


def cmd_sweep(args: argparse.Namespace) -> int:
    from sim import airframes
    from vfc.sitl import parameter_specs
    from vfc.sweep.engine import failed, run_plan
    from vfc.sweep.spec import AxisTexts, build_axes, file_texts, merged
    from vfc.sweep.worker import MissionText, RunSettings

    texts = AxisTexts(seed=args.seed, wind=args.wind, airframe=args.airframe, fault=args.fault, param=args.param,
                      runs=args.runs, sample_seed=args.sample_seed)
    mission = args.mission
    if args.sweep_file:
        in_file, file_mission = file_texts(args.sweep_file)
        texts = merged(in_file, texts)
        mission = mission or file_mission
    if mission is None:
        raise ValueError("vfc sweep: no mission: name MISSION_FILE or set mission in the sweep file")
    axes = build_axes(texts, airframes.names(), {spec.name for spec in parameter_specs()})
    plan = axes.plan()
    kind = f"{len(plan)} sampled runs" if axes.runs else f"the product of the axes, {len(plan)} runs"
    if args.dry_run:
        print(f"vfc sweep: {kind}")
        for run in plan[:10]:
            print(f"  {run.key}  {run.values}")
        return 0
    results = Path(args.results)
    logs_dir = args.logs_dir or str(results.with_suffix("")) + "-logs"
    settings = RunSettings(keep_logs=args.keep_logs, logs_dir=str(Path(logs_dir).resolve()), timeout_s=args.timeout)
    client = None
    if args.scheduler:
        from distributed import Client

        client = Client(args.scheduler, timeout="30s")
    print(f"vfc sweep: {mission}: {kind} -> {results}", file=sys.stderr, flush=True)
    try:
        rows = run_plan(MissionText.read(mission), axes, results, client=client, resume=args.resume,
                        settings=settings, retries=args.retries, workers=args.workers,
                        progress=not args.no_progress)
    finally:
        if client is not None:
            client.close()
    bad = sum(failed(r) for r in rows)
    print(f"vfc sweep: {len(rows)} runs, {len(rows) - bad} completed, {bad} not; `vfc sweep report {results}`")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from vfc.sweep.report import format_report, plot_report
    from vfc.sweep.store import read_rows

    rows = read_rows(args.results)
    if not rows:
        raise ValueError(f"{args.results}: no rows")
    print(format_report(rows, args.worst))
    png = args.png or str(Path(args.results).with_suffix(".png"))
    print(f"\n{plot_report(rows, png)}")
    return 0
