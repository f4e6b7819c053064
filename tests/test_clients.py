"""Other tools as clients, offline: SBX policies, rl-zoo3 train/enjoy/record_video and its run
folders, a CleanRL-style script through ``quad_env.launch``, Minari's DataCollector."""

import base64
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import controllers
from controllers.estimation.motor_lag import MotorLagObserver
from tests.train.test_loading import Payload, rewrite_data

SBX = Path(__file__).parent / "data" / "sbx"
OFF = MotorLagObserver(enabled=False)  # the policy's own response, nothing predicted


def _edit_data(src: Path, dst: Path, edit) -> None:
    shutil.copy(src, dst)
    rewrite_data(dst, edit)


# -- SBX -----------------------------------------------------------------------------------
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_sbx_policies_act_as_sbx_does_without_jax(algo):
    """The fixtures hold SBX's own deterministic actions (tests/data/sbx/make_fixtures.py)."""
    expected = np.load(SBX / "expected.npz")
    env = gym.make("quad_env/Hover-v1")
    with pytest.warns(UserWarning, match="raw observations"):  # SBX saved no normalisation
        policy = controllers.make(f"sb3:{SBX / f'{algo}.zip'}", env, latency=OFF)
    assert policy.algo == f"sbx-{algo}"
    actions, _ = policy.predict(expected["obs"].astype(np.float32))
    np.testing.assert_allclose(actions, expected[algo], atol=1e-6)  # measured 1.8e-7, 7.8e-8


def test_sbx_policies_load_where_jax_cannot_be_imported():
    code = (
        "import sys, warnings\n"
        "sys.modules['jax'] = sys.modules['flax'] = None  # import jax raises ImportError\n"
        "warnings.simplefilter('ignore')\n"
        "import gymnasium as gym, numpy as np, controllers\n"
        f"d = np.load({str(SBX / 'expected.npz')!r})\n"
        "for algo in ('ppo', 'sac'):\n"
        f"    p = controllers.make(f'sb3:{SBX}/{{algo}}.zip', gym.make('quad_env/Hover-v1'))\n"
        "    print(algo, p.algo)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["ppo", "sbx-ppo", "sac", "sbx-sac"]


def test_a_crafted_sbx_policy_entry_is_read_and_never_run(tmp_path):
    marker = tmp_path / "ran"
    crafted = tmp_path / "crafted.zip"
    blob = base64.b64encode(pickle.dumps(Payload(marker))).decode()
    _edit_data(SBX / "ppo.zip", crafted, lambda d: d["policy"].update({":serialized:": blob}))
    with pytest.raises(ValueError, match="its SBX policy cannot be read"):
        controllers.make(f"sb3:{crafted}", gym.make("quad_env/Hover-v1"))
    assert not marker.exists()


def test_an_sbx_algorithm_the_loader_does_not_evaluate_is_named(tmp_path):
    other = tmp_path / "tqc.zip"
    tqc = {"__module__": "sbx.tqc.policies"}
    _edit_data(SBX / "sac.zip", other, lambda d: d["policy_class"].update(tqc))
    with pytest.raises(ValueError, match=r"sbx\.tqc\.policies; supported: SBX's PPO and SAC"):
        controllers.make(f"sb3:{other}", gym.make("quad_env/Hover-v1"))


# -- rl-zoo3 -------------------------------------------------------------------------------
ZOO_CONFIG = """\
quad_env/Hover-v1:
  n_timesteps: 256
  policy: 'MlpPolicy'
  n_envs: 2
  n_steps: 64
  batch_size: 64
  n_epochs: 1
  normalize: true
  policy_kwargs: "dict(net_arch=[16])"
"""


def _run(args, cwd):
    out = subprocess.run(
        [sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=300,
        env={**os.environ, "MPLBACKEND": "agg"},
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout + out.stderr


@pytest.mark.slow
def test_rl_zoo3_trains_enjoys_and_records_and_its_run_folder_loads(tmp_path):
    """The documented commands, as printed (docs/getting-started.md), then ``sb3:<run>``."""
    import importlib.util

    if importlib.util.find_spec("rl_zoo3") is None:  # not imported here: it patches TimeLimit
        pytest.skip("rl_zoo3 is not installed (make setup installs it)")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    (tmp_path / "hover.yml").write_text(ZOO_CONFIG)
    env_args = ["--algo", "ppo", "--env", "quad_env/Hover-v1", "-f", "logs"]
    _run(["-m", "rl_zoo3.train", *env_args, "--gym-packages", "quad_env", "-conf",
          "hover.yml", "--eval-freq", "-1", "--seed", "0"], tmp_path)  # fmt: skip
    run = tmp_path / "logs" / "ppo" / "quad_env-Hover-v1_1"
    assert (run / "quad_env-Hover-v1.zip").is_file()
    assert (run / "quad_env-Hover-v1" / "vecnormalize.pkl").is_file()
    _run(["-m", "rl_zoo3.enjoy", *env_args, "--gym-packages", "quad_env", "-n", "20",
          "--no-render"], tmp_path)  # fmt: skip
    _run(["-m", "quad_env.launch", "rl_zoo3.record_video", *env_args, "-n", "20", "-o",
          "videos"], tmp_path)  # fmt: skip
    assert list((tmp_path / "videos").glob("*.mp4"))

    env = gym.make("quad_env/Hover-v1")
    policy = controllers.make(f"sb3:{run}", env, latency=OFF)  # the folder, nothing trusted
    # the same run read by SB3 itself, its VecNormalize unpickled (trusted: we made it)
    model = PPO.load(run / "quad_env-Hover-v1.zip", device="cpu")
    norm = VecNormalize.load(
        str(run / "quad_env-Hover-v1" / "vecnormalize.pkl"), DummyVecEnv([lambda: env])
    )
    norm.training = False
    obs = np.array([env.reset(seed=s)[0] for s in range(8)], dtype=np.float32)
    ours, _ = policy.predict(obs)
    theirs, _ = model.predict(norm.normalize_obs(obs), deterministic=True)
    np.testing.assert_allclose(ours, np.clip(theirs, -1, 1), atol=1e-6)


def test_a_run_folder_names_its_zips_when_it_holds_no_model(tmp_path):
    (tmp_path / "best_model.zip").write_bytes(b"")
    (tmp_path / "rl_model_100_steps.zip").write_bytes(b"")
    with pytest.raises(FileNotFoundError, match=r"name the zip to load: sb3:.*best_model\.zip"):
        controllers.make(f"sb3:{tmp_path}", gym.make("quad_env/Hover-v1"))


# -- CleanRL-style scripts, Minari ---------------------------------------------------------
SCRIPT = """\
import argparse
import gymnasium as gym

parser = argparse.ArgumentParser()
parser.add_argument("--env-id")
args = parser.parse_args()
envs = gym.vector.SyncVectorEnv([lambda: gym.make(args.env_id) for _ in range(2)])
print(envs.reset(seed=1)[0].shape)
"""


def test_a_script_that_takes_only_an_env_id_runs_through_quad_env_launch(tmp_path):
    script = tmp_path / "ppo_continuous_action.py"
    script.write_text(SCRIPT)
    out = _run(["-m", "quad_env.launch", str(script), "--env-id", "quad_env/Flip-v1"], tmp_path)
    assert "(2, 37)" in out
    bad = subprocess.run(
        [sys.executable, "-m", "quad_env.launch", "rl_zoo3.record_videos"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert bad.returncode == 2 and "no module rl_zoo3.record_videos" in bad.stderr


def test_minari_records_a_dataset_with_the_infos(tmp_path, monkeypatch):
    minari = pytest.importorskip("minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    env = minari.DataCollector(
        gym.make("quad_env/Flip-v1", randomize={"mass": (0.8, 1.2)}), record_infos=True
    )
    env.reset(seed=0)
    for _ in range(320):  # random actions: episodes that crash, then the next
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    with pytest.warns(UserWarning):  # Minari's own notes on an unset eval env and metadata
        dataset = env.create_dataset(dataset_id="quad/flip-random-v0", algorithm_name="random")
    assert dataset.total_steps == 320
    episode = next(dataset.iterate_episodes())
    masses = episode.infos["vehicle"]["mass"]
    assert len(masses) == len(episode.actions) + 1 and np.ptp(masses) == 0  # one vehicle
    assert 0.8 * 0.506 <= masses[0] <= 1.2 * 0.506
    np.testing.assert_array_equal(episode.infos["reward_alive"][0], 0.0)  # the reset's
