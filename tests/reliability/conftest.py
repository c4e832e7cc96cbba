"""Reliability tests: hostile MAVLink traffic and bad input at every edge (the fixtures; hostile.py has the
corpus and the bench they hand out).

- ``corpus(seed, ...)``: a ``hostile.HostileCorpus``, the seeded generator of hostile datagrams.
- ``bench(...)``: a ``hostile.Bench``, one in-process vehicle under fire (closed after the test).
- ``figures``: a session dict the tests put their measurements in; with ``VFC_RELIABILITY_MD=1`` in the
  environment the session writes them to RELIABILITY.md (``## Hostile traffic`` and ``## Bad input at the
  edges``, replacing only those sections, with ``benchmarks/report.py``'s ``write_section``).
- ``launch_vehicle``, ``mavlink_client``, ``protocol_kit``: the protocol tests' ``vfc run`` launcher and
  pymavlink client (tests/protocol/conftest.py), for the tests against a real process.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from hostile import ROOT, Bench, HostileCorpus, harness, load_module

launch_vehicle = harness.launch_vehicle
mavlink_client = harness.mavlink_client
protocol_kit = harness.protocol_kit


@pytest.fixture
def corpus() -> Callable[..., HostileCorpus]:
    """``corpus(seed, sysid=1, compid=1, commands=..., param_names=..., hold=True)`` -> HostileCorpus."""

    def make(seed: int, *, sysid: int = 1, compid: int = 1, commands: tuple[int, ...] = (),
             param_names: tuple[str, ...] = (), hold: bool = True) -> HostileCorpus:
        return HostileCorpus(np.random.default_rng(seed), sysid, compid, commands, param_names, hold)
    return make


@pytest.fixture
def bench(tmp_path: Path) -> Iterator[Callable[..., Bench]]:
    """``bench(**options)`` -> a :class:`hostile.Bench` (closed after the test)."""
    made: list[Bench] = []

    def make(**options) -> Bench:
        b = Bench(tmp_path / f"bench{len(made)}", **options)
        made.append(b)
        return b

    yield make
    for b in made:
        b.close()


# --- figures -------------------------------------------------------------------------------------------
RELIABILITY_MD = ROOT / "RELIABILITY.md"
RELIABILITY_HEADER = ("# Reliability\n\nThe figures of the reliability tests (tests/reliability and others); "
                      "each section names the tests and the command that produced it.\n")
SECTIONS = {"hostile": "## Hostile traffic", "edges": "## Bad input at the edges"}
INTROS = {
    "hostile": "`VFC_RELIABILITY_MD=1 .venv/bin/pytest -p no:xdist tests/reliability/test_fuzz*.py` "
               "(tests/reliability/hostile.py has the corpus and the bench: a real MavlinkBridge on "
               "127.0.0.1 UDP stepped in lockstep, its clock the simulated time, as at --speedup 1).",
    "edges": "`VFC_RELIABILITY_MD=1 .venv/bin/pytest tests/reliability/test_bad_input.py`: every bad value "
             "or file prints one line on stderr and exits 2, no traceback; the mission-file lines as "
             "printed:",
}


@pytest.fixture(scope="session")
def figures() -> Iterator[dict[str, dict[str, object]]]:
    """``figures[section][name] = text``; written to RELIABILITY.md at the end with VFC_RELIABILITY_MD=1."""
    found: dict[str, dict[str, object]] = {key: {} for key in SECTIONS}
    yield found
    if os.environ.get("VFC_RELIABILITY_MD") != "1":
        return
    report = load_module("_vfc_benchmarks_report", ROOT / "benchmarks" / "report.py")
    for key, title in SECTIONS.items():
        if found[key]:
            lines = [INTROS[key], ""] + [f"- {name}: {text}" for name, text in found[key].items()]
            report.write_section(RELIABILITY_MD, title, "\n".join(lines), header=RELIABILITY_HEADER)
