"""Episodes per second of ``python -m evaluate`` per controller, this tree beside a git revision.

Run: ``.venv/bin/python benchmarks/evaluate_throughput.py --baseline REV [--scenarios ...]
[--controllers ...]``. For each controller it runs the same command (``--scenarios
paper-tracking paper-flip planned-flip --episodes N --workers 1 --no-plots`` by default) in a
temporary worktree of REV and in this tree, in turn, ``--repeats`` times, and prints the
median episodes per second (wall time of the whole command, start-up included, after one
warm-up run per tree and controller that fills the compile caches) and their ratio. One
worker in both, so the ratio is what batching buys per core.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SCENARIOS = ("paper-tracking", "paper-flip", "planned-flip")
CONTROLLERS = ("tabulated", "geometric", "pid", "ppo")


def timed_run(
    tree: Path, controller: str, episodes: int, out: Path, scenarios: tuple[str, ...] = SCENARIOS
) -> float:
    """Episodes per second of one evaluate command run with ``tree`` on the path."""
    cmd = [
        sys.executable,
        "-m",
        "evaluate",
        "--controllers",
        controller,
        "--scenarios",
        *scenarios,
        "--episodes",
        str(episodes),
        "--workers",
        "1",
        "--no-plots",
        "--output",
        str(out),
    ]
    env = {**os.environ, "PYTHONPATH": str(tree)}
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=tree, env=env, check=True, capture_output=True)
    return episodes * len(scenarios) / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", required=True, metavar="REV")
    parser.add_argument("--episodes", type=int, default=30, help="episodes per scenario")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--controllers", nargs="+", default=list(CONTROLLERS))
    args = parser.parse_args()
    scenarios = tuple(args.scenarios)
    from _trees import ROOT as root
    from _trees import baseline_tree

    with tempfile.TemporaryDirectory() as tmp, baseline_tree(args.baseline) as base:
        print(
            f"episodes/s of python -m evaluate ({', '.join(scenarios)}; {args.episodes} "
            f"episodes each, 1 worker), median of {args.repeats}: {args.baseline} vs this "
            "tree\n"
        )
        print(f"{'controller':12s} {'baseline':>10s} {'this tree':>10s} {'ratio':>7s}")
        for c in args.controllers:  # warm up: numba's cache of each tree, the map caches
            for name, tree in (("base", base), ("new", root)):
                timed_run(tree, c, 1, Path(tmp) / f"warm-{name}-{c}", scenarios)
        for c in args.controllers:
            rates: dict[str, list[float]] = {"base": [], "new": []}
            for k in range(args.repeats):
                for name, tree in (("base", base), ("new", root)):
                    out = Path(tmp) / f"{name}-{c}-{k}"
                    rates[name].append(timed_run(tree, c, args.episodes, out, scenarios))
            b, n = statistics.median(rates["base"]), statistics.median(rates["new"])
            print(f"{c:12s} {b:10.1f} {n:10.1f} {n / b:6.1f}×")


if __name__ == "__main__":
    main()
