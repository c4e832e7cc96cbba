"""``launch_swarm``: a ``vfc swarm`` child process in its own process group, its output in a file, stopped
(SIGTERM, then SIGKILL) at the end of the test if the test did not stop it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest


@dataclass
class SwarmProcess:
    """One running ``vfc swarm``."""

    process: subprocess.Popen
    output_path: Path

    def output(self) -> str:
        """Everything it printed so far."""
        return self.output_path.read_text(errors="replace")

    def describe(self) -> str:
        """Its state and output, for failure messages."""
        state = "running" if self.process.poll() is None else f"exited {self.process.returncode}"
        return f"vfc swarm {state}; output:\n{self.output()}"

    def stop(self) -> int:
        """SIGTERM to its group (SIGKILL after 30 s); its exit status."""
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGTERM)
        try:
            return self.process.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            return self.process.wait(10)


@pytest.fixture
def launch_swarm(tmp_path: Path) -> Iterator[Callable[[list[str]], SwarmProcess]]:
    """``launch_swarm(["--count", "3", ...])`` starts ``python -m vfc swarm ...``."""
    started: list[SwarmProcess] = []

    def start(args: list[str]) -> SwarmProcess:
        path = tmp_path / f"swarm{len(started)}.out"
        with open(path, "w") as out:   # the child keeps its own copy of the descriptor
            proc = subprocess.Popen([sys.executable, "-m", "vfc", "swarm", *args], stdout=out,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        started.append(SwarmProcess(proc, path))
        return started[-1]
    yield start
    for swarm in started:
        swarm.stop()
