"""Time to skill: wall time for PPO from scratch to complete the 1 s paper flip ≥ 95 % of the time.

Run: ``.venv/bin/python benchmarks/time_to_skill.py [--seeds 0 1 2] [--budget-min 10]
[--hyperparams JSON] [--n-envs N] [--teacher NAME]``.
For each seed, PPO with the project's defaults (``train/hyperparams.py``, or those overridden by
``--hyperparams`` as ``python -m train`` takes them, 16 envs of
``quad_env/Flip-v1``, or ``--env-id``, on the full plant, the native batched VecEnv,
observations and rewards normalised as ``python -m train`` does) trains from scratch; every
``--eval-every`` environment steps the policy so far is saved as a run folder and flown on
evaluate's ``paper-flip`` scenario (``--episodes`` seeds, evaluate's own success: flip
completed, level and at altitude at the end), with the clock stopped. The seed's time to
skill is the training wall time at the first evaluation at ≥ 95 %; the median over seeds is
printed, with where the time went (collecting rollouts, i.e. stepping the envs and the
policy's forward passes, against the PPO updates). A seed that does not get there within
``--budget-min`` minutes of training is reported as not reached.

With ``--teacher NAME`` the policy is first distilled from that model-based controller
(:mod:`train.distill`, as ``python -m train --teacher``), the teacher's flights and the fit
counted as training time, and checked at once before any PPO step.

The reference point: the C++ Learning-to-Fly trains a hover policy in 18 s; our goal for the
flip is 5 min on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from evaluate.runner import Cell, fly
from evaluate.scenarios import SCENARIOS
from train.distill import Distillation, distill
from train.hyperparams import HYPERPARAMS, resolve
from train.run import save_policy, silent_logger
from train.vec_env import QuadVecEnv

ENV_ID = "quad_env/Flip-v1"
TARGET = 0.95
#: Training episodes end once the attitude error exceeds 90° (as for the shipped policy):
#: without it, seed 0 had not learned the flip after 7.25 M steps (10 min); with it, 4 M.
TRAIN_KWARGS = {"max_attitude_error": 1.5708}


def success_rate(model: PPO, venv: VecNormalize, folder: Path, episodes: int) -> float:
    """The policy so far, saved as a run folder, on evaluate's paper-flip scenario."""
    save_policy(model, venv, folder, {}, exclude=["collect_rollouts", "train"])  # the timers
    cell = Cell(f"sb3:{folder}", "paper-flip", tuple(range(episodes)), "full")
    results = fly(cell, SCENARIOS["paper-flip"])
    return float(np.mean([r.metrics["success"] for r in results]))


class Timed(BaseCallback):
    """Evaluates every ``every`` steps with the training clock stopped; stops at the target."""

    def __init__(self, every: int, episodes: int, budget_s: float, folder: Path) -> None:
        super().__init__()
        self.every, self.episodes, self.budget_s, self.folder = every, episodes, budget_s, folder
        self.next = every
        self.train_s = 0.0
        self.eval_s = 0.0
        self.reached: tuple[float, int] | None = None
        self.curve: list[tuple[int, float, float]] = []
        self._t = 0.0

    def _on_training_start(self) -> None:
        self._t = time.perf_counter()

    def _on_step(self) -> bool:
        if self.num_timesteps < self.next:
            return True
        self.next += self.every
        now = time.perf_counter()
        self.train_s += now - self._t
        venv = self.model.get_vec_normalize_env()
        folder = self.folder / f"at{self.num_timesteps}"
        rate = success_rate(self.model, venv, folder, self.episodes)
        self.curve.append((self.num_timesteps, self.train_s, rate))
        print(f"  {self.num_timesteps:>9,} steps, {self.train_s:6.1f} s: success {rate:.0%}")
        self._t = time.perf_counter()
        self.eval_s += self._t - now
        if rate >= TARGET:
            self.reached = (self.train_s, self.num_timesteps)
            return False
        return self.train_s < self.budget_s


def one_seed(seed: int, args: argparse.Namespace) -> dict[str, float | None]:
    torch.set_num_threads(1)
    hyper = dict(HYPERPARAMS[ENV_ID]["ppo"]) | args.hyperparams
    venv = VecNormalize(
        VecMonitor(
            QuadVecEnv(args.env_id, args.n_envs, seed=seed, plant="full", **args.env_kwargs)
        ),
        gamma=hyper["gamma"],
    )
    model = PPO("MlpPolicy", venv, seed=seed, verbose=0, device="cpu", **resolve(hyper))
    model.set_logger(silent_logger())
    spent = {"rollouts": 0.0, "updates": 0.0, "teacher": 0.0}

    def timed(name: str, fn):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[name] += time.perf_counter() - t0

        return wrapper

    model.collect_rollouts = timed("rollouts", model.collect_rollouts)  # type: ignore[method-assign]
    model.train = timed("updates", model.train)  # type: ignore[method-assign]
    with tempfile.TemporaryDirectory() as tmp:
        cb = Timed(args.eval_every, args.episodes, args.budget_min * 60, Path(tmp))
        if args.teacher:  # the teacher's data and the fit count as training time
            t0 = time.perf_counter()
            spec = Distillation(
                args.teacher, args.teacher_steps, args.teacher_rounds, args.teacher_noise,
                args.teacher_epochs,
            )  # fmt: skip
            distill(model, venv, spec, seed)
            spent["teacher"] = cb.train_s = time.perf_counter() - t0
            rate = success_rate(model, venv, Path(tmp) / "distilled", args.episodes)
            cb.curve.append((0, cb.train_s, rate))
            print(f"  distilled from {args.teacher}, {cb.train_s:6.1f} s: success {rate:.0%}")
            if rate >= TARGET:
                cb.reached = (cb.train_s, 0)
        if cb.reached is None:
            model.learn(total_timesteps=10**9, callback=cb)
    return {
        "seed": seed,
        "time_s": cb.reached[0] if cb.reached else None,
        "steps": cb.reached[1] if cb.reached else None,
        "train_s": cb.train_s,
        "eval_s": cb.eval_s,
        "rollouts_s": spent["rollouts"],
        "updates_s": spent["updates"],
        "teacher_s": spent["teacher"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument(
        "--env-id", default=ENV_ID, help="task to train on (the check is always paper-flip)"
    )
    parser.add_argument(
        "--env-kwargs",
        type=json.loads,
        default=dict(TRAIN_KWARGS),
        help=f"JSON of training env arguments (default {json.dumps(TRAIN_KWARGS)})",
    )
    parser.add_argument(
        "--hyperparams",
        type=json.loads,
        default={},
        help="JSON overriding train/hyperparams.py's PPO defaults for Flip-v1, as in python -m "
        "train, e.g. '{\"n_epochs\": 4}'",
    )
    parser.add_argument("--n-envs", type=int, default=16)
    parser.add_argument("--eval-every", type=int, default=200_000, help="environment steps")
    parser.add_argument("--episodes", type=int, default=20, help="paper-flip episodes per check")
    parser.add_argument("--budget-min", type=float, default=10.0, help="training minutes per seed")
    parser.add_argument(
        "--teacher",
        default="",
        help="distil this controller first (as python -m train --teacher; its time counts), "
        "checked at once, then PPO as without it",
    )
    parser.add_argument("--teacher-steps", type=int, default=64_000)
    parser.add_argument("--teacher-rounds", type=int, default=1)
    parser.add_argument("--teacher-epochs", type=int, default=20)
    parser.add_argument("--teacher-noise", type=float, default=0.1)
    args = parser.parse_args()
    hyper = dict(HYPERPARAMS[ENV_ID]["ppo"]) | args.hyperparams
    resolve(hyper)  # a bad schedule is refused before any training
    print(f"PPO, {args.n_envs} envs of {args.env_id}: {json.dumps(hyper)}")
    rows = []
    for seed in args.seeds:
        print(f"seed {seed}:")
        rows.append(one_seed(seed, args))
    print(
        f"\n{'seed':>4s} {'time to 95 %':>13s} {'PPO steps':>11s} {'teacher':>8s} "
        f"{'rollouts':>9s} {'updates':>9s}"
    )
    for r in rows:
        when = f"{r['time_s']:.0f} s" if r["time_s"] is not None else "not reached"
        steps = f"{r['steps']:,}" if r["steps"] is not None else "–"
        share = (r["rollouts_s"] + r["updates_s"] + r["teacher_s"]) or 1.0
        print(
            f"{r['seed']:>4d} {when:>13s} {steps:>11s} {r['teacher_s'] / share:>8.0%} "
            f"{r['rollouts_s'] / share:>8.0%} {r['updates_s'] / share:>8.0%}"
        )
    times = [r["time_s"] if r["time_s"] is not None else float("inf") for r in rows]
    median = statistics.median(times)
    text = f"{median:.0f} s ({median / 60:.1f} min)" if np.isfinite(median) else "not reached"
    worst = max(times)
    slowest = f"{worst:.0f} s" if np.isfinite(worst) else "not reached"
    print(
        f"median time to skill over {len(rows)} seeds: {text}, slowest seed {slowest}; "
        "goal: median ≤ 60 s, every seed ≤ 3 min"
    )


if __name__ == "__main__":
    main()
