"""The shipped PPO flip policy, through the controller protocol, on seeds it never saw."""

from pathlib import Path

import gymnasium as gym

import controllers
from controllers.rollout import rollout
from evaluate.scenarios import SCENARIOS
from quad_env.envs.flip import flip_completed

MODEL = Path(__file__).resolve().parents[2] / "models" / "ppo_flip"
#: Not the training seed (1), nor the evaluation seeds of training (10 000+, 50 000+).
SEEDS = range(9000, 9020)


def test_shipped_ppo_completes_the_1s_roll_flip_on_the_full_plant():
    env = gym.make("quad_env/Flip-v1", plant="full")
    ctrl = controllers.make(f"sb3:{MODEL}", env)
    scenario = SCENARIOS["paper-flip"]
    starts = [scenario.initial_state(seed) for seed in SEEDS]  # ≤ 1°, ≤ 0.05 rad/s
    completed = sum(
        (not tr.failed) and flip_completed(tr.state[:, 6:10], "x", 1)
        for tr in rollout(env, ctrl, SEEDS, starts)
    )
    print(f"shipped PPO: {completed}/20 flips completed")
    assert completed >= 18
