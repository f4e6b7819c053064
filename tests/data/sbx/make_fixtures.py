"""Writes the SBX fixtures of tests/train/test_clients.py: a PPO and a SAC policy of SBX
(trained a few steps on quad_env/Hover-v1) and SBX's own actions on a batch of observations.

Needs SBX (``pip install sbx-rl``, which brings JAX) in an environment with this project
installed; the tests themselves need neither. Run: ``python tests/data/sbx/make_fixtures.py``.
The zips are SBX's own, re-stored compressed (the same entries).
"""

import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
from sbx import PPO, SAC

import quad_env  # noqa: F401  (registers the ids)

HERE = Path(__file__).parent


def compress(path: Path) -> None:
    with zipfile.ZipFile(path) as archive:
        entries = {n: archive.read(n) for n in archive.namelist()}
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, blob in entries.items():
            archive.writestr(name, blob)


def main() -> None:
    env = gym.make("quad_env/Hover-v1")
    env.action_space.seed(0)
    obs = []  # observations the env gives: 4 episodes' starts and 3 random steps after each
    for seed in range(4):
        obs.append(env.reset(seed=seed)[0])
        obs += [env.step(env.action_space.sample())[0] for _ in range(3)]
    obs = np.array(obs)
    actions = {}
    for name, algo, kwargs in (
        ("ppo", PPO, {"n_steps": 64, "batch_size": 32, "n_epochs": 1}),
        ("sac", SAC, {"learning_starts": 32, "batch_size": 32}),
    ):
        model = algo("MlpPolicy", env, policy_kwargs={"net_arch": [16, 16]}, seed=0, **kwargs)
        model.learn(128)
        model.save(HERE / f"{name}.zip")
        compress(HERE / f"{name}.zip")
        actions[name] = model.predict(obs, deterministic=True)[0]
    np.savez(HERE / "expected.npz", obs=obs, **actions)


if __name__ == "__main__":
    main()
