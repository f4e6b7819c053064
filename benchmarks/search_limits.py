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

import gymnasium as gym
import numpy as np

import controllers
from controllers.episode import episode_metrics
from controllers.export import TABULATED_MAP
from controllers.rollout import rollout
from controllers.tabulated.prediction_map import GridSpec
from controllers.tabulated.simplex_search import SimplexSearch
from evaluate.scenarios import SCENARIOS
from quad_env import QuadrotorParams

SCENARIO_NAMES = (
    "paper-flip", "planned-flip", "robust-flip", "robust-planned-flip", "limit-720",
    "robust-wide-flip", "robust-wide-planned-flip",
)  # fmt: skip
#: The planned 720° roll at the paper vehicle's limit (0.60 s): the fastest rates.
LIMIT_720 = {"reference": "planned", "n_flips": 2, "flip_duration": 0.6}


def parse_limits(text: str) -> SimplexSearch:
    reads, walk, jumps = (int(v) for v in text.split(","))
    return SimplexSearch(max_evaluations=reads, walk_steps=walk, max_jumps=jumps)


def fly(search: SimplexSearch, episodes: int) -> dict[str, tuple[float, float]]:
    out = {}
    for name in SCENARIO_NAMES:
        sc = SCENARIOS["planned-double-flip" if name == "limit-720" else name]
        kwargs = {**sc.env_kwargs, **LIMIT_720} if name == "limit-720" else sc.env_kwargs
        env = gym.make_vec(
            sc.env_id, num_envs=episodes, vectorization_mode="vector_entry_point",
            max_episode_steps=sc.episode_steps, **kwargs,
        )  # fmt: skip
        nominal = gym.make(sc.env_id, params=sc.vehicle)
        ctrl = controllers.make(
            "tabulated", nominal, grid=GridSpec(rate_points=TABULATED_MAP["rate_points"]),
            storage=TABULATED_MAP["storage"], search=search, progress=False,
        )  # fmt: skip
        trs = rollout(env, ctrl, list(range(episodes)))
        metrics = [episode_metrics(t, sc.flip_axis, sc.n_flips, sc.flip_end) for t in trs]
        out[name] = (
            float(np.mean([m["success"] for m in metrics])),
            float(np.mean([m["rms_error_deg"] for m in metrics])),
        )
    return out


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
