"""The tabulated controller's simplex search: its limits against flight quality and against
the decision's cost on the Crazyflie's instruction set.

Run: ``.venv/bin/python benchmarks/search_limits.py [--episodes 40] [--limits 32,8,3 10,0,1]``.
For each setting of ``SimplexSearch``'s limits (map reads, walk steps, quasi-gradient jumps)
the controller the export holds (11 rate points, 16-bit values) flies the paper, planned and
robust flips of the default evaluation (the first ``--episodes`` seeds each), the planned
720° roll at the paper vehicle's 0.60 s limit and the wide robust flips, and prints success
and RMS attitude error. Where ``arm-none-eabi-gcc`` and ``qemu-system-arm`` are installed
(``make export-target``) its float export is also run on QEMU's Cortex-M4 over the decisions
of ``controllers.export.target`` (a paper flip, a planned flip at the vehicle's limit, that
flip with 2 + 2 steps of latency): instructions per decision, median / p99 / max, and the
worst at 168 MHz. Deterministic: one run is the measurement.
"""

from __future__ import annotations

import argparse
import shutil

from map_size import fly as fly_map

from controllers.export import TABULATED_MAP
from controllers.tabulated.prediction_map import GridSpec
from controllers.tabulated.simplex_search import SimplexSearch
from quad_env import QuadrotorParams

SCENARIO_NAMES = (
    "paper-flip", "planned-flip", "robust-flip", "robust-planned-flip", "limit-720",
    "robust-wide-flip", "robust-wide-planned-flip",
)  # fmt: skip


def parse_limits(text: str) -> SimplexSearch:
    reads, walk, jumps = (int(v) for v in text.split(","))
    return SimplexSearch(max_evaluations=reads, walk_steps=walk, max_jumps=jumps)


def fly(search: SimplexSearch, episodes: int) -> dict:
    grid = GridSpec(rate_points=TABULATED_MAP["rate_points"])
    return fly_map(grid, TABULATED_MAP["storage"], episodes, SCENARIO_NAMES, search=search)


def on_target(search: SimplexSearch) -> str:
    if not (shutil.which("arm-none-eabi-gcc") and shutil.which("qemu-system-arm")):
        return "– (no toolchain)"
    from controllers.export.target import measure

    i = measure("tabulated", QuadrotorParams(), search=search)["instructions"]
    return f"{i['median']:.0f} / {i['p99']:.0f} / {i['max']:.0f} | {i['max_us_at_168MHz']:.0f}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument(
        "--limits",
        nargs="+",
        default=["32,8,3", "24,4,2", "15,0,2", "12,2,1", "10,0,1", "16,8,1", "10,4,0", "5,0,0"],
        metavar="READS,WALK,JUMPS",
    )
    args = p.parse_args()
    heads = " | ".join(f"{s} success · RMS°" for s in SCENARIO_NAMES)
    print(f"| reads, walk, jumps | {heads} | instructions median / p99 / max | worst µs |")
    print("|---|" + "---:|" * (len(SCENARIO_NAMES) + 2))
    for text in args.limits:
        search = parse_limits(text)
        r = fly(search, args.episodes)
        cells = " | ".join(f"{r[s][0]:.0%} · {r[s][1]:.2f}" for s in SCENARIO_NAMES)
        print(f"| {text} | {cells} | {on_target(search)} |", flush=True)


if __name__ == "__main__":
    main()
