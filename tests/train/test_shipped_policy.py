"""The shipped PPO flip policy, through the controller protocol, on seeds it never saw."""

from pathlib import Path

import gymnasium as gym
import numpy as np

import controllers
from evaluate.scenarios import SCENARIOS
from quad_env.envs.flip import flip_completed

MODEL = Path(__file__).resolve().parents[2] / "models" / "ppo_flip"
#: Not the training seed (1), nor the evaluation seeds of training (10 000+, 50 000+).
SEEDS = range(9000, 9020)


def test_shipped_ppo_completes_the_1s_roll_flip_on_the_full_plant():
    env = gym.make("quad_env/Flip-v1", plant="full")
    ctrl = controllers.make(f"sb3:{MODEL}", env)
    scenario = SCENARIOS["paper-flip"]
    completed = 0
    for seed in SEEDS:
        start = scenario.initial_state(seed)  # ≤ 1°, ≤ 0.05 rad/s
        obs, _ = env.reset(seed=seed, options={"state": start})
        ctrl.reset()
        quats, failed, done = [], False, False
        while not done:
            action, _ = ctrl.predict(obs)
            obs, _, term, trunc, info = env.step(action)
            quats.append(info["state"][6:10])
            failed = failed or info["crashed"] or info["diverged"]
            done = term or trunc
        completed += (not failed) and flip_completed(np.array(quats), "x", 1)
    print(f"shipped PPO: {completed}/20 flips completed")
    assert completed >= 18
