"""One training run: envs, algorithm from the table, callbacks, saved model and metadata."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from train.config import Args
from train.hyperparams import HYPERPARAMS


def _algorithms() -> dict[str, Any]:
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}


def run_name(args: Args) -> str:
    """<task>__<algo>__s<seed>__<UTC time>, unless --run-name says otherwise."""
    if args.run_name:
        return args.run_name
    task = args.env_id.split("/")[-1]
    return f"{task}__{args.algo}__s{args.seed}__{time.strftime('%Y%m%d-%H%M%S', time.gmtime())}"


def _commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).parent,
            timeout=5,
            check=False,
        )
        return out.stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def make_vec_env(args: Args, n_envs: int, seed: int):
    """The native batched env as an SB3 VecEnv."""
    from train.vec_env import QuadVecEnv

    kwargs = args.env_kwargs_dict()
    if args.max_episode_steps:
        kwargs["max_episode_steps"] = args.max_episode_steps
    from stable_baselines3.common.vec_env import VecMonitor

    return VecMonitor(QuadVecEnv(args.env_id, n_envs, seed=seed, **kwargs))


def evaluate_success(model_dir: Path, args: Args, episodes: int, seed: int) -> dict[str, float]:
    """Final evaluation through the controller protocol: mean return and flip success rate."""
    import gymnasium as gym

    import controllers
    from controllers.rollout import rollout
    from quad_env.envs.flip import flip_completed

    kwargs = args.env_kwargs_dict()
    if args.max_episode_steps:
        kwargs["max_episode_steps"] = args.max_episode_steps
    env = gym.make(args.env_id, **kwargs)
    ctrl = controllers.make(f"sb3:{model_dir}", env)
    returns, successes = [], []
    for tr in rollout(env, ctrl, range(seed, seed + episodes)):
        assert tr.reward is not None and tr.task_params is not None
        returns.append(float(tr.reward.sum()))
        if args.env_id.endswith("Flip-v1"):
            axis, n = "xy"[int(tr.task_params[0])], int(tr.task_params[1])
            successes.append((not tr.failed) and flip_completed(tr.state[:, 6:10], axis, n))
        else:
            successes.append(not tr.failed)
    return {
        "mean_return": float(np.mean(returns)),
        "success_rate": float(np.mean(successes)),
        "episodes": episodes,
    }


def plot_curve(folder: Path, title: str) -> None:
    """training_curve.png from the periodic evaluations (evaluations.npz)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = np.load(folder / "evaluations.npz")
    steps, results = data["timesteps"], data["results"]
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=120)
    mean, std = results.mean(axis=1), results.std(axis=1)
    ax.plot(steps, mean, color="C0")
    ax.fill_between(steps, mean - std, mean + std, color="C0", alpha=0.25)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("evaluation return")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(folder / "training_curve.png")
    plt.close(fig)


def train(args: Args, argv: list[str] | None = None) -> Path:
    """Train, evaluate, save; returns the run folder."""
    import torch
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize

    import quad_env

    torch.set_num_threads(args.torch_threads)
    set_random_seed(args.seed)
    name = run_name(args)
    folder = Path(args.output_dir) / name
    folder.mkdir(parents=True, exist_ok=True)

    if args.env_id not in HYPERPARAMS:
        raise ValueError(f"no hyperparameters for {args.env_id!r}; tasks: {sorted(HYPERPARAMS)}")
    hyper = dict(HYPERPARAMS[args.env_id][args.algo])
    hyper.update(args.hyperparams_dict())

    venv = VecNormalize(
        make_vec_env(args, args.n_envs, args.seed),
        norm_obs=True,
        norm_reward=args.normalize_reward,
        gamma=hyper.get("gamma", 0.99),
    )
    eval_env = VecNormalize(
        make_vec_env(args, min(4, args.eval_episodes), args.seed + 10_000),
        norm_obs=True,
        norm_reward=False,
        training=False,
    )
    algo_cls = _algorithms()[args.algo]
    tb = args.tensorboard_dir or None
    model = algo_cls(
        "MlpPolicy", venv, seed=args.seed, verbose=0, tensorboard_log=tb, device="cpu", **hyper
    )
    callback = EvalCallback(
        eval_env,
        n_eval_episodes=args.eval_episodes,
        eval_freq=max(args.eval_freq // args.n_envs, 1),
        best_model_save_path=str(folder),
        log_path=str(folder),
        deterministic=True,
        verbose=0,
    )
    t0 = time.time()
    model.learn(
        total_timesteps=args.total_timesteps,
        callback=callback,
        progress_bar=args.progress,
        tb_log_name=name,
    )
    wall = time.time() - t0
    model.save(folder / "model.zip")
    venv.save(str(folder / "vecnormalize.pkl"))

    command = "python -m train " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    meta: dict[str, Any] = {
        "env_id": args.env_id,
        "env_kwargs": args.env_kwargs_dict(),
        "max_episode_steps": args.max_episode_steps or None,
        "algo": args.algo,
        "hyperparams": hyper,
        "total_timesteps": args.total_timesteps,
        "n_envs": args.n_envs,
        "seed": args.seed,
        "wall_time_s": round(wall, 1),
        "steps_per_s": round(args.total_timesteps / wall, 1),
        "observation_layout": quad_env.LAYOUT_VERSION,
        "obs_dim": quad_env.OBS_DIM,
        "package_version": quad_env.__version__,
        "commit": _commit(),
        "command": command,
        "run_name": name,
        "best_eval_mean_reward": float(callback.best_mean_reward),
    }
    (folder / "metadata.json").write_text(json.dumps(meta, indent=2))
    meta["final_evaluation"] = evaluate_success(folder, args, args.final_episodes, 50_000)
    (folder / "metadata.json").write_text(json.dumps(meta, indent=2))
    if (folder / "evaluations.npz").exists():
        plot_curve(
            folder, f"{name}: {args.algo.upper()} on {args.env_id}, wall {wall / 60:.1f} min"
        )
    venv.close()
    eval_env.close()
    return folder
