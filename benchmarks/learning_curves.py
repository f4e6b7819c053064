"""Learning curves on evaluate's scenarios: success of each snapshot of a training run.

Run: ``.venv/bin/python benchmarks/learning_curves.py RUN [RUN ...] [--episodes 20]``.
Each RUN is a ``python -m train`` folder trained with ``--snapshot-freq`` (or the
``--snapshot-dir`` of one); every snapshot (``RUN/snapshots/<steps>``, a loadable run folder
with the training wall time so far; ``--every N``: every N-th and the last) is
flown on evaluate's own scenarios (``--scenarios``, default every scenario without a duration
search; seeds 0 … ``--episodes`` − 1, evaluate's success: the flip completed, level and at
altitude at the end, no crash) exactly as ``python -m evaluate`` flies ``sb3:RUN``. Writes
``--out``/learning_curves.json (strict JSON) and learning_curves.png: success against
training wall time, one panel per scenario and one for their mean, one line per run
(``--add`` draws the curves of earlier outputs alongside, e.g. PPO beside SAC).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from evaluate.runner import Cell, fly
from evaluate.scenarios import SCENARIOS
from train.run import SNAPSHOTS, write_json


def snapshots(run: Path, every: int = 1) -> list[Path]:
    """The run's snapshot folders in training order (``run/snapshots``, or ``run`` itself
    when it is a ``--snapshot-dir``), every ``every``-th and the last; ``SystemExit`` if there
    are none."""
    where = run / SNAPSHOTS if (run / SNAPSHOTS).is_dir() else run
    found = sorted(p for p in where.glob("*") if (p / "model.zip").is_file())
    if found:
        found = [p for i, p in enumerate(found) if i % every == every - 1 or p == found[-1]]
    if not found:
        raise SystemExit(
            f"{run}: no snapshots in {run / SNAPSHOTS}; train with --snapshot-freq N to keep them"
        )
    return found


def curve(run: Path, scenarios: list[str], episodes: int, every: int = 1) -> dict:
    """Success per scenario of every snapshot of ``run``."""
    meta = (
        json.loads((run / "metadata.json").read_text()) if (run / "metadata.json").is_file() else {}
    )
    points = []
    for snap in tqdm(snapshots(run, every), desc=run.name, unit="snapshot"):
        info = json.loads((snap / "metadata.json").read_text())
        success = {}
        for name in scenarios:
            cell = Cell(f"sb3:{snap}", name, tuple(range(episodes)), "full")
            results = fly(cell, SCENARIOS[name])
            success[name] = float(np.mean([r.metrics["success"] for r in results]))
        points.append(
            {
                "num_timesteps": info["num_timesteps"],
                "wall_time_s": info["wall_time_s"],
                "success": success,
                "mean_success": float(np.mean(list(success.values()))),
            }
        )
    return {"run": str(run), "algo": meta.get("algo", info.get("algo")), "points": points}


def plot(curves: list[dict], scenarios: list[str], path: Path) -> None:
    """One panel per scenario and one for the mean: success against wall time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = ["mean", *scenarios]
    cols = 4
    rows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.4 * rows), dpi=110, squeeze=False)
    for ax, name in zip(axes.flat, panels, strict=False):
        for i, c in enumerate(curves):
            t = [p["wall_time_s"] / 60 for p in c["points"]]
            y = [p["mean_success"] if name == "mean" else p["success"][name] for p in c["points"]]
            label = f"{c['algo']}: {Path(c['run']).name}"
            ax.plot(t, y, marker=".", color=f"C{i}", label=label)
        ax.set_title(name, fontsize=8)
        ax.set_ylim(-0.05, 1.05)
        ax.axhline(0.95, color="0.6", lw=0.6, ls="--")
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    for ax in axes.flat[len(panels) :]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=6, loc="lower right")
    fig.supxlabel("training wall time, min", fontsize=8)
    fig.supylabel("success", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "runs", nargs="*", type=Path, help="run folders trained with --snapshot-freq"
    )
    parser.add_argument(
        "--add", nargs="+", type=Path, default=[],
        help="learning_curves.json files of earlier runs of this script to draw alongside",
    )  # fmt: skip
    default = [n for n, s in SCENARIOS.items() if not s.search_duration]
    parser.add_argument("--scenarios", nargs="+", default=default, choices=list(SCENARIOS))
    parser.add_argument("--episodes", type=int, default=20, help="seeds per scenario and snapshot")
    parser.add_argument(
        "--every", type=int, default=1, help="fly every N-th snapshot (and the last)"
    )
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    args = parser.parse_args()
    if args.episodes < 1 or args.every < 1:
        parser.error("--episodes and --every must be >= 1")
    if not args.runs and not args.add:
        parser.error("give run folders, --add files, or both")
    earlier = []
    for path in args.add:
        try:
            earlier += json.loads(path.read_text())["curves"]
        except (OSError, ValueError, KeyError) as exc:
            parser.error(f"--add {path}: not a learning_curves.json ({exc})")
    for run in args.runs:
        snapshots(run)  # every run checked before any episode flies
    curves = [curve(run, args.scenarios, args.episodes, args.every) for run in args.runs]
    curves += earlier
    flown = [set(p["success"]) for c in curves for p in c["points"]]
    args.scenarios = [s for s in args.scenarios if all(s in f for f in flown)]
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "learning_curves.json", {"episodes": args.episodes, "curves": curves})
    plot(curves, args.scenarios, args.out / "learning_curves.png")
    for c in curves:
        last = c["points"][-1]
        print(
            f"{c['run']} ({c['algo']}): {last['num_timesteps']:,} steps, "
            f"{last['wall_time_s'] / 60:.1f} min, mean success {last['mean_success']:.0%}"
        )
        for name, value in last["success"].items():
            print(f"  {name:24s} {value:.0%}")
    print(f"wrote {args.out / 'learning_curves.json'} and {args.out / 'learning_curves.png'}")


if __name__ == "__main__":
    main()
