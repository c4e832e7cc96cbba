"""Paired A/B of ``bench_stack.fly()`` between two source trees: each flight in its own process, the trees
alternating, the CPU-time real-time factor per flight and the median of the paired ratios after/before.

    python benchmarks/bench_ab.py --before /tmp/base_tree --after . --rounds 6 [--cases headless,stack]

Each tree must hold its built C extensions (``sim/_kernel*.so``, ``vfc/_fastpath*.so``, ``vfc/_estimator*.so``);
the flights import the tree's own packages first. On a shared machine the paired ratio is the figure to read
(both trees see the same load at nearly the same moment).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys

CASES = {"headless": (False, False), "log": (False, True), "bridge": (True, False), "stack": (True, True)}
FLIGHT = r"""
import pathlib, sys, tempfile
root = sys.argv[1]
sys.path.insert(0, root)
sys.path.insert(0, root + "/benchmarks")
import bench_stack
bridge, log = sys.argv[2] == "1", sys.argv[3] == "1"
path = pathlib.Path(tempfile.mkdtemp()) / "b.mcap" if log else None
print(*bench_stack.fly(bridge, path))
"""


def flight(tree: str, bridge: bool, log: bool) -> tuple[float, float, float]:
    """(simulated s, wall s, CPU s) of one flight of ``tree`` in a fresh process."""
    out = subprocess.run([sys.executable, "-c", FLIGHT, tree, str(int(bridge)), str(int(log))],
                         capture_output=True, text=True, cwd="/tmp", check=True)
    flown, wall, cpu = map(float, out.stdout.split()[-3:])
    return flown, wall, cpu


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--before", required=True)
    p.add_argument("--after", required=True)
    p.add_argument("--rounds", type=int, default=6)
    p.add_argument("--cases", default=",".join(CASES))
    args = p.parse_args()
    trees = {"before": args.before, "after": args.after}
    cases = {c: CASES[c] for c in args.cases.split(",")}
    res: dict[tuple[str, str], list[float]] = {(t, c): [] for t in trees for c in cases}
    for r in range(args.rounds):
        for c, (bridge, log) in cases.items():
            for t in (list(trees) if r % 2 == 0 else list(trees)[::-1]):
                flown, _wall, cpu = flight(trees[t], bridge, log)
                res[(t, c)].append(flown / cpu)
    for c in cases:
        before, after = res[("before", c)], res[("after", c)]
        ratio = statistics.median(a / b for a, b in zip(after, before))
        print(f"{c}: CPU-time real-time factor before {statistics.median(before):.1f}x after "
              f"{statistics.median(after):.1f}x (median paired ratio after/before {ratio:.3f})")


if __name__ == "__main__":
    main()
