"""Seconds to plan one flip, cold (no cache) and cached, beside the solve of the physical limit.

Run: ``.venv/bin/python benchmarks/planner_time.py [--repeats 5]``. For each case it plans
with an empty cache directory (the whole ``plan_flip`` call: building the CasADi problem,
IPOPT, the margin search if the duration needs one, the re-simulation and its check) and then
again from the disk cache in a fresh process state, ``--repeats`` times, and prints the
medians, IPOPT's own share and the iterations. The shortest-duration solve (minimum time,
then whole control periods) is timed the same way.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

CASES = (
    ("x", 1, 1.0),
    ("x", 1, 0.5),
    ("x", 1, 0.41),
    ("y", 1, 1.0),
    ("x", 2, 1.5),
    (45.0, 1, 1.0),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--plant", default="full")
    args = parser.parse_args()
    from quad_env import planner

    def fresh() -> None:
        planner._plan.cache_clear()
        planner._shortest.cache_clear()

    print(f"plant {args.plant}, median of {args.repeats}")
    print("axis   turns  duration_s  cold_s  ipopt_s  cached_s  margin")
    for axis, turns, duration in CASES:
        cold, cached, ipopt = [], [], []
        plan = None
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as folder:
                os.environ["QUAD_CACHE_DIR"] = folder
                planner.shortest_duration(axis, turns, plant=args.plant)  # not timed here
                fresh()
                planner.shortest_duration(axis, turns, plant=args.plant)
                t0 = time.perf_counter()
                plan = planner.plan_flip(duration, axis, turns, plant=args.plant)
                cold.append(time.perf_counter() - t0)
                ipopt.append(plan.solve_time)
                fresh()
                t0 = time.perf_counter()
                planner.plan_flip(duration, axis, turns, plant=args.plant)
                cached.append(time.perf_counter() - t0)
        assert plan is not None
        print(
            f"{axis!s:>5}  {turns:5d}  {duration:10.2f}  {statistics.median(cold):6.2f}  "
            f"{statistics.median(ipopt):7.2f}  {statistics.median(cached):8.3f}  "
            f"{plan.margin:6.3f}"
        )
    print("shortest-duration solve (minimum time + whole periods), cold:")
    for axis, turns in (("x", 1), ("y", 1), ("x", 2)):
        times = []
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as folder:
                os.environ["QUAD_CACHE_DIR"] = folder
                fresh()
                t0 = time.perf_counter()
                shortest = planner.shortest_duration(axis, turns, plant=args.plant)
                times.append(time.perf_counter() - t0)
        print(f"  {axis} x{turns}: {shortest:.2f} s in {statistics.median(times):.2f} s")


if __name__ == "__main__":
    main()
