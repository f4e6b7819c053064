"""Training throughput: the native batched VecEnv against SB3's DummyVecEnv, side by side.

Run: ``.venv/bin/python benchmarks/train_throughput.py``. For 16 envs of quad_env/Flip-v1
(full plant) it prints env-steps/s of stepping alone (random actions) and of PPO training
(the shipped hyperparameters), median of ``--repeats`` runs, for both vector envs.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import quad_env  # noqa: F401
from train.hyperparams import HYPERPARAMS
from train.run import silent_logger
from train.vec_env import QuadVecEnv

ENV_ID = "quad_env/Flip-v1"


def batched(n: int):
    return QuadVecEnv(ENV_ID, n, seed=0, plant="full")


def dummy(n: int):
    return DummyVecEnv([lambda: gym.make(ENV_ID, plant="full") for _ in range(n)])


def stepping_rate(make, n: int, steps: int) -> float:
    venv = make(n)
    venv.reset()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.2, 0.5, size=(steps, n, 4)).astype(np.float32)
    t0 = time.perf_counter()
    for a in actions:
        venv.step(a)
    return steps * n / (time.perf_counter() - t0)


def training_rate(make, n: int, timesteps: int) -> float:
    torch.set_num_threads(1)
    venv = VecNormalize(make(n))
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", **HYPERPARAMS[ENV_ID]["ppo"])
    model.set_logger(silent_logger())
    t0 = time.perf_counter()
    model.learn(total_timesteps=timesteps)
    return timesteps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-envs", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--timesteps", type=int, default=65_536)
    args = parser.parse_args()
    n = args.n_envs
    print(f"{n} envs of {ENV_ID} (full plant), median of {args.repeats} runs")
    print(f"{'':34s} {'native batched VecEnv':>22s} {'DummyVecEnv':>14s} {'ratio':>6s}")
    for label, fn, arg in (
        ("stepping, env-steps/s", stepping_rate, 2000),
        ("PPO training, env-steps/s", training_rate, args.timesteps),
    ):
        a = statistics.median(fn(batched, n, arg) for _ in range(args.repeats))
        b = statistics.median(fn(dummy, n, arg) for _ in range(args.repeats))
        print(f"{label:34s} {a:22,.0f} {b:14,.0f} {a / b:6.1f}")


if __name__ == "__main__":
    main()
