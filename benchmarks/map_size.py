"""The tabulated controller's prediction map: its size against flight quality.

Run: ``.venv/bin/python benchmarks/map_size.py [--episodes 40] [--plot PATH]``. For each grid
(points per body-rate axis; the other axes at their defaults) and each storage of the tables'
values (float64 as today; float32; 16 bits, each output column in signed levels of its own
largest magnitude, :func:`~controllers.tabulated.prediction_map.quantize`), the map is built
for the paper's vehicle on the full plant, the controller reads its values as a table of that
storage holds them (its ``storage`` option: what the C export's tables hold) and flies the
paper, planned and robust flips of the default evaluation (the first ``--episodes`` seeds
each). Prints the bytes of the values the controller reads in that storage (what the C export
holds), the success and the RMS attitude error per scenario (and on the planned 720° roll at
the paper vehicle's 0.60 s limit, the fastest rates); ``--plot`` draws size against error.
Deterministic: one run is the measurement.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import controllers
from controllers.episode import episode_metrics
from controllers.export.tabulated import map_bytes
from controllers.rollout import rollout
from controllers.tabulated.prediction_map import STORAGES, GridSpec
from evaluate.scenarios import SCENARIOS

SCENARIO_NAMES = ("paper-flip", "planned-flip", "robust-flip", "robust-planned-flip", "limit-720")
#: Beyond the default scenarios: the planned 720° roll at the vehicle's limit (0.60 s), the
#: fastest rates the map must cover.
LIMIT_720 = {"reference": "planned", "n_flips": 2, "flip_duration": 0.6}


def fly(
    grid: GridSpec, storage: str, episodes: int, names=SCENARIO_NAMES, **settings: object
) -> dict:
    """Success and RMS error of the tabulated controller with this map (``settings``: its
    other keywords) on the scenarios ``names`` (``limit-720``: :data:`LIMIT_720`)."""
    out: dict = {}
    for name in names:
        sc = SCENARIOS["planned-double-flip" if name == "limit-720" else name]
        kwargs = {**sc.env_kwargs, **LIMIT_720} if name == "limit-720" else sc.env_kwargs
        env = gym.make_vec(
            sc.env_id, num_envs=episodes, vectorization_mode="vector_entry_point",
            max_episode_steps=sc.episode_steps, **kwargs,
        )  # fmt: skip
        nominal = gym.make(sc.env_id, params=sc.vehicle)
        ctrl = controllers.make(
            "tabulated", nominal, grid=grid, storage=storage, progress=False, **settings
        )
        trs = rollout(env, ctrl, list(range(episodes)))
        metrics = [episode_metrics(t, sc.flip_axis, sc.n_flips, sc.flip_end) for t in trs]
        out[name] = (
            float(np.mean([m["success"] for m in metrics])),
            float(np.mean([m["rms_error_deg"] for m in metrics])),
        )
        if "bytes" not in out:
            out["bytes"] = map_bytes(ctrl)  # what the export holds
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--rate-points", type=int, nargs="+", default=[21, 11, 7, 5, 3])
    p.add_argument("--plot", default=None, help="write the size-quality figure here (PNG)")
    args = p.parse_args()
    heads = " | ".join(f"{s} success · RMS°" for s in SCENARIO_NAMES)
    print(f"| rate points | storage | map KB | {heads} |")
    print("|---:|---|---:|" + "---:|" * len(SCENARIO_NAMES))
    rows = []
    for points in args.rate_points:
        for storage in STORAGES:
            r = fly(GridSpec(rate_points=points), storage, args.episodes)
            rows.append((points, storage, r))
            cells = " | ".join(f"{r[s][0]:.0%} · {r[s][1]:.2f}" for s in SCENARIO_NAMES)
            print(f"| {points} | {storage} | {r['bytes'] / 1024:.0f} | {cells} |", flush=True)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, len(SCENARIO_NAMES), figsize=(16, 3.4), sharey=True)
        today = next(r for points, s, r in rows if s == "float64")  # the first grid's
        for ax, name in zip(axes, SCENARIO_NAMES, strict=True):
            for storage, marker in zip(STORAGES, "os^", strict=True):
                mine = [r for _, s, r in rows if s == storage]
                pts = [(r["bytes"] / 1024, r[name][1] / today[name][1], r[name][0]) for r in mine]
                kb, ratio, ok = (np.array(v) for v in zip(*pts, strict=True))
                ax.plot(kb, ratio, marker=marker, label=storage)
                for x, y, s in zip(kb, ratio, ok, strict=True):
                    if s < 1.0:
                        ax.annotate(f"{s:.0%}", (x, y), fontsize=7)
            ax.axvline(256, color="grey", lw=0.8, ls="--")
            ax.axhline(1.5, color="red", lw=0.8, ls=":")
            ax.set_xscale("log")
            ax.set_ylim(0.5, 1.7)
            ax.set_title(f"{name} ({today[name][1]:.2f}° today)", fontsize=9)
            ax.set_xlabel("map size, KB")
        axes[0].set_ylabel("RMS error / today's")
        axes[0].legend(fontsize=7)
        fig.suptitle(
            "tabulated controller: prediction-map size against flight quality (every "
            "success below 100 % annotated; dashed: 256 KB; dotted: 1.5x today's RMS)",
            fontsize=9,
        )
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)


if __name__ == "__main__":
    main()
