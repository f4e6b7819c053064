"""Model selection on held-out episodes of the training task: ``python -m train.select``.

Each snapshot of one or more runs (``--snapshot-freq``) is flown on ``--episodes`` episodes of
a validation task, by default the training task of the first run (its env id, keyword arguments
and episode length from ``run_config.json``, or a finished run's ``metadata.json``), with seeds
from ``--seed`` on, which no training, training evaluation (seeds from 10,000 and 50,000) or
evaluate scenario (seeds 0–999) uses. An episode succeeds by evaluate's rule: no crash, within
5° of the reference attitude and 0.5 m of the altitude set point at the end, and for a flip
every turn flown; the policy acts through the delay predictor as evaluate flies it
(``--policy-alone``: on the observations as measured). The snapshot with the highest
validation success (then the higher mean return) is the selected one; evaluate's own
scenarios are never flown, so choosing by this number does not fit the model to the test.
Prints one line per snapshot, the success per task of the mix for the selected one, and
writes ``--out`` (strict JSON) when given. ``--export FOLDER`` writes the selected snapshot
as a run folder (model, normalisation, and the run's metadata with the snapshot's steps and
wall time and this selection, its command included); it is never an existing folder.

    python -m train.select runs/a/snapshots runs/b --episodes 300 --out select.json
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np

from train.run import NORMALIZATION_FILE, RUN_CONFIG, SNAPSHOTS, episode_task, write_json

#: First seed of the validation episodes (disjoint from every seed training and evaluate use).
VALIDATION_SEED = 1_000_000


def snapshot_folders(path: Path) -> list[Path]:
    """The snapshots of ``path``: a run folder (its ``snapshots`` and its final model), a
    ``--snapshot-dir``, or one loadable folder; in training order."""
    if (path / SNAPSHOTS).is_dir():
        found = sorted(p for p in (path / SNAPSHOTS).iterdir() if (p / "model.zip").is_file())
        return found + ([path] if (path / "model.zip").is_file() else [])
    found = sorted(p for p in path.glob("*") if (p / "model.zip").is_file())
    if found:
        return found
    if (path / "model.zip").is_file():
        return [path]
    raise ValueError(
        f"{path}: no model.zip in it or in its sub-folders; give a run folder trained with "
        "--snapshot-freq, its --snapshot-dir, or a run folder"
    )


def run_config(run: Path) -> dict[str, Any]:
    """What a run was trained with: its ``run_config.json`` (here or one folder up), or the
    ``metadata.json`` of a finished run."""
    for file in (run / RUN_CONFIG, run.parent / RUN_CONFIG, run / "metadata.json"):
        config = json.loads(file.read_text()) if file.is_file() else {}
        if "env_id" in config:
            return config
    raise ValueError(
        f"{run}: no {RUN_CONFIG} here or one folder up, nor a run's metadata.json; pass "
        "--task-from RUN_FOLDER (the run whose training task validates)"
    )


def task_of(config: dict[str, Any]) -> dict[str, Any]:
    """The env id and keyword arguments (episode length included) of a run's config.

    A run of a ``-v0`` id that ``-v1`` replaced (only the reward changed) validates on the
    ``-v1`` id: the success rule judges the flight, not the reward.
    """
    import gymnasium as gym

    import quad_env  # noqa: F401  (registers the ids)

    kwargs = dict(config["env_kwargs"])
    if config.get("max_episode_steps"):
        kwargs["max_episode_steps"] = config["max_episode_steps"]
    env_id = config["env_id"]
    newer = env_id.rsplit("-v", 1)[0] + "-v1"
    if env_id not in gym.registry and env_id.endswith("-v0") and newer in gym.registry:
        print(f"note: {env_id} was replaced by {newer} (its reward only); validating on it",
              file=sys.stderr)  # fmt: skip
        env_id = newer
    return {"env_id": env_id, "env_kwargs": kwargs}


def origin_metadata(snapshot: Path, task_run: Path) -> dict[str, Any]:
    """What the export of ``snapshot`` starts from: its own metadata when it is a finished run
    (its training command in it), else its run's (the folder above ``<run>/snapshots``),
    else ``task_run``'s (a ``--snapshot-dir``'s snapshots belong to --task-from's run)."""
    above = snapshot.parent.parent if snapshot.parent.name == SNAPSHOTS else None
    for folder in (snapshot, above, task_run):
        file = folder / "metadata.json" if folder is not None else None
        meta = json.loads(file.read_text()) if file is not None and file.is_file() else {}
        if "command" in meta:
            return meta
    return run_config(task_run)


def export(
    best: dict[str, Any], run: dict[str, Any], selection: dict[str, Any], dest: Path
) -> None:
    """The selected snapshot as the run folder ``dest`` (written whole, then renamed), with
    ``run``'s metadata (see :func:`origin_metadata`) and the snapshot's."""
    source = Path(best["snapshot"])
    snap = json.loads((source / "metadata.json").read_text())
    meta = {k: v for k, v in run.items() if k not in ("final_evaluation", "best_eval_mean_reward")}
    wall = snap.get("wall_time_s")
    meta |= snap  # its algorithm, observation layout, steps and wall time
    meta |= {
        "steps_per_s": round(snap["num_timesteps"] / wall, 1) if wall else None,
        "stopped_at_wall_limit": False,
        "snapshot": str(source),
        "selection": selection,
    }
    partial = dest.with_name(dest.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    for name in ("model.zip", NORMALIZATION_FILE):
        shutil.copy2(source / name, partial / name)
    write_json(partial / "metadata.json", meta)
    os.replace(partial, dest)


def validation_envs(task: dict[str, Any], episodes: int) -> tuple[Any, Any]:
    """The vector env that flies the validation episodes at once, and one env of the task
    (whose ``task`` names the mix's task of each episode)."""
    import gymnasium as gym

    env = gym.make_vec(
        task["env_id"],
        num_envs=episodes,
        vectorization_mode="vector_entry_point",
        **task["env_kwargs"],
    )
    return env, gym.make(task["env_id"], **task["env_kwargs"]).unwrapped


def validate_snapshot(
    folder: Path, envs: tuple[Any, Any], seed: int, alone: bool = False
) -> dict[str, Any]:
    """Success (evaluate's rule) and mean return of one snapshot on the validation episodes
    (one per sub-env of ``envs``, see :func:`validation_envs`), overall and per task of a
    mix. The policy acts through the delay predictor, as evaluate flies it; ``alone``: on
    the observations as measured."""
    import controllers
    from controllers.episode import episode_metrics
    from controllers.estimation.motor_lag import MotorLagObserver
    from controllers.rollout import rollout

    env, one = envs
    seeds = list(range(seed, seed + env.num_envs))
    latency = MotorLagObserver(enabled=False) if alone else None
    ctrl = controllers.make(f"sb3:{folder}", env, latency=latency)
    per_task: dict[str, list[float]] = {}
    wins, returns = [], []
    for tr in rollout(env, ctrl, seeds):
        assert tr.reward is not None and tr.task_params is not None
        name, axis, turns = episode_task(one.task, tr.task_params)  # type: ignore[attr-defined]
        won = episode_metrics(tr, axis, turns, 0.0)["success"]
        wins.append(won)
        returns.append(float(tr.reward.sum()))
        per_task.setdefault(name, []).append(won)
    return {
        "snapshot": str(folder),
        "num_timesteps": _steps(folder),
        "success_rate": float(np.mean(wins)),
        "mean_return": float(np.mean(returns)),
        "per_task": {k: float(np.mean(v)) for k, v in sorted(per_task.items())},
    }


def _steps(folder: Path) -> int | None:
    meta = folder / "metadata.json"
    if meta.is_file():
        value = json.loads(meta.read_text()).get("num_timesteps")
        return int(value) if value is not None else None
    return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m train.select", description=__doc__.splitlines()[0]
    )
    parser.add_argument("runs", nargs="+", type=Path, help="run folders or --snapshot-dirs")
    parser.add_argument(
        "--task-from", type=Path, help="run whose training task validates (default: the first)"
    )
    parser.add_argument("--episodes", type=int, default=300, help="validation episodes")
    parser.add_argument("--seed", type=int, default=VALIDATION_SEED, help="first seed")
    parser.add_argument("--out", type=Path, help="JSON file to write (never overwritten)")
    parser.add_argument(
        "--export", type=Path, help="write the selected snapshot as this new run folder"
    )
    parser.add_argument(
        "--policy-alone",
        action="store_true",
        help="fly the policies on the observations as measured, without the delay predictor "
        "evaluate flies them through",
    )
    argv = sys.argv[1:] if argv is None else argv
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.seed < 0:
        parser.error("--episodes must be ≥ 1 and --seed ≥ 0")
    for flag, path in (("--out", args.out), ("--export", args.export)):
        if path is not None and path.exists():
            parser.error(f"{flag} {path} exists; give another path (nothing is overwritten)")
        if path is not None and not path.parent.is_dir():  # found now, not after validating
            parser.error(f"{flag} {path}: the folder {path.parent} does not exist; create it first")
    try:
        folders = [f for run in args.runs for f in snapshot_folders(run)]
        config = run_config(args.task_from or args.runs[0])
        task = task_of(config)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from tqdm.auto import tqdm

    envs = validation_envs(task, args.episodes)
    rows = []
    for folder in tqdm(folders, desc="validating", unit="snapshot"):
        rows.append(validate_snapshot(folder, envs, args.seed, args.policy_alone))
        tqdm.write(
            f"{folder}: success {rows[-1]['success_rate']:.1%}, "
            f"mean return {rows[-1]['mean_return']:.1f}"
        )
    envs[0].close()
    best = max(rows, key=lambda r: (r["success_rate"], r["mean_return"]))
    print(f"selected: {best['snapshot']} ({best['success_rate']:.1%} of {args.episodes})")
    for name, rate in best["per_task"].items():
        print(f"  {name:>22s}: {rate:.0%}")
    if args.export is not None:
        selection = {
            "command": "python -m train.select " + " ".join(shlex.quote(a) for a in argv),
            "rule": "highest success on the validation episodes (evaluate's rule)",
            "episodes": args.episodes,
            "seed": args.seed,
            "candidates": len(rows),
            "delay_predictor": not args.policy_alone,
            "validation": {k: best[k] for k in ("success_rate", "mean_return", "per_task")},
        }
        origin = origin_metadata(Path(best["snapshot"]), args.task_from or args.runs[0])
        export(best, origin, selection, args.export)
        print(f"exported to {args.export}")
    if args.out is not None:
        write_json(
            args.out,
            {
                "task": task,
                "episodes": args.episodes,
                "seed": args.seed,
                "delay_predictor": not args.policy_alone,
                "snapshots": rows,
                "selected": best["snapshot"],
            },
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
