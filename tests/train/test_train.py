"""The train command: smoke runs, seeding, the sb3 loader, the SB3 VecEnv adapter."""

import json
import shutil

import gymnasium as gym
import numpy as np
import pytest

import controllers
from train.__main__ import main
from train.vec_env import QuadVecEnv

SMOKE = [
    "--total-timesteps",
    "2048",
    "--n-envs",
    "2",
    "--eval-freq",
    "1024",
    "--eval-episodes",
    "1",
    "--final-episodes",
    "1",
    "--tensorboard",
    "false",
    "--progress",
    "false",
    "--hyperparams",
    '{"n_steps": 512, "batch_size": 256}',
]


@pytest.fixture(scope="module")
def smoke_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    for name in ("a", "b"):
        assert main([*SMOKE, "--output-dir", str(root), "--run-name", name, "--seed", "3"]) == 0
    return root


def first_action(folder):
    env = gym.make("quad_env/Flip-v1")
    ctrl = controllers.make(f"sb3:{folder}", env)
    obs, _ = env.reset(seed=0)
    action, _ = ctrl.predict(obs)
    return action, env


def test_smoke_run_writes_a_model_that_loads_and_acts(smoke_runs):
    folder = smoke_runs / "a"
    for name in ("model.zip", "normalization.json", "metadata.json", "training_curve.png"):
        assert (folder / name).exists(), name
    meta = json.loads((folder / "metadata.json").read_text())
    assert meta["command"].startswith("python -m train ") and "--seed 3" in meta["command"]
    assert meta["algo"] == "ppo" and meta["total_timesteps"] == 2048 and meta["seed"] == 3
    action, env = first_action(folder)
    assert action.shape == (4,) and env.action_space.contains(action)
    batch, _ = controllers.make(f"sb3:{folder}").predict(np.zeros((3, 37), dtype=np.float32))
    assert batch.shape == (3, 4)


def test_same_seed_gives_identical_first_actions(smoke_runs):
    a, _ = first_action(smoke_runs / "a")
    b, _ = first_action(smoke_runs / "b")
    np.testing.assert_array_equal(a, b)


def test_loader_refuses_another_observation_layout(smoke_runs, tmp_path):
    copy = tmp_path / "old"
    shutil.copytree(smoke_runs / "a", copy)
    meta = json.loads((copy / "metadata.json").read_text())
    meta["observation_layout"] = "quad_env.obs.v0"
    (copy / "metadata.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"trained for observation layout 'quad_env\.obs\.v0'"):
        controllers.make(f"sb3:{copy}")


def test_loader_explains_a_missing_model(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"no trained model.*python -m train"):
        controllers.make(f"sb3:{tmp_path}")


def test_bad_arguments_exit_with_a_message(capsys):
    with pytest.raises(SystemExit):
        main(["--algo", "dqn"])
    with pytest.raises(SystemExit):
        main(["--env-kwargs", "{not json"])
    assert "must be JSON" in capsys.readouterr().err


def test_vec_env_restarts_in_the_same_step_with_terminal_observation():
    venv = QuadVecEnv("quad_env/Flip-v1", 2, seed=0)
    venv.reset()
    actions = np.array([[-1.0] * 4, [0.3] * 4])  # env 0 falls
    for _ in range(200):
        obs, rewards, dones, infos = venv.step(actions)
        if dones[0]:
            break
    assert dones[0] and not dones[1]
    assert infos[0]["crashed"] and not infos[0]["TimeLimit.truncated"]
    assert infos[0]["terminal_observation"].shape == (37,)
    assert obs.shape == (2, 37) and rewards.dtype == np.float32
