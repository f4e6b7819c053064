"""The asymmetric actor–critic (``python -m train --critic privileged``): what the critic is
told is the episode's truth, the actor never reads it, and the saved policy is a plain one."""

import json
import math

import numpy as np
import pytest
import torch

import controllers
from quad_env.sim.params import QuadrotorParams
from train.__main__ import main
from train.privileged import DIM, FEATURES, SCALED
from train.vec_env import QuadVecEnv

#: Randomised vehicles, weak rotors, wind and latency: every feature varies. (Tasks that
#: need no flip plan: the planned ones for this vehicle are not in the shipped bank.)
KWARGS = {
    "weights": {"tracking": 1.0, "hover": 1.0, "recovery": 1.0, "tumble": 1.0, "paper-flip": 1.0},
    "params": {"rotor_drag_xy": 0.000133, "rotor_drag_z": 9.8e-05},
    "randomize": {"mass": [0.7, 1.3], "Ix": [0.7, 1.3], "kt": [0.9, 1.1], "motor_tau": [0.5, 2]},
    "faults": {"rotor_loss": [0.1, 0.5]},
    "wind": {"speed": [1.0, 5.0], "turbulence": "light"},
    "sensors": {"observation_delay": [0, 1], "action_delay": [0, 1]},
}
QUICK = [
    "--env-id", "quad_env/TaskMix-v1", "--n-envs", "8", "--history", "2", "--eval-episodes",
    "1", "--final-episodes", "2", "--tensorboard", "false", "--progress", "false",
]  # fmt: skip


def test_the_critic_is_told_each_episodes_true_vehicle_faults_air_and_latency():
    n = 32
    env = QuadVecEnv("quad_env/TaskMix-v1", n, seed=3, history=2, privileged=True, **KWARGS)
    inputs = env.reset()
    assert inputs.shape == (n, env.observation_space.shape[0])
    extra = inputs[:, -DIM:]
    for _ in range(5):  # a few steps in: the air has moved, nothing else of the episode has
        inputs, *_ = env.step(np.zeros((n, 4)))
        extra = inputs[:, -DIM:]
    vec = env.venv.unwrapped
    nominal = QuadrotorParams()
    vehicles = vec.vehicles
    col = {name: i for i, name in enumerate(FEATURES)}
    for name in SCALED:  # log(true / nominal), from the episode's vehicle as info reports it
        truth = [math.log(getattr(v, name) / getattr(nominal, name)) for v in vehicles]
        np.testing.assert_allclose(extra[:, col[f"log_{name}"]], truth, atol=1e-12)
    assert np.ptp(extra[:, col["log_mass"]]) > 0.3  # drawn in 0.7–1.3: spread
    faults = vec.pipeline.fault_table  # rotor (1–4) and its efficiency, as info["fault"] says
    for i in range(n):
        eff = np.ones(4)
        eff[int(faults[0, i]) - 1] = faults[1, i]
        np.testing.assert_allclose(extra[i, col["efficiency_1"] : col["efficiency_4"] + 1], eff - 1)
    assert np.all(extra[:, col["efficiency_1"] : col["efficiency_4"] + 1].min(axis=1) <= -0.1)
    np.testing.assert_allclose(extra[:, col["wind_x"] : col["wind_z"] + 1], vec.wind / 5.0)
    assert np.all(np.linalg.norm(vec.wind, axis=1) > 0.5)
    for delay in ("observation_delay", "action_delay"):
        assert set(extra[:, col[delay]].tolist()) == {0.0, 1.0}


def test_the_actor_never_reads_the_critics_entries():
    from train.privileged import policy_class

    env = QuadVecEnv("quad_env/TaskMix-v1", 4, seed=0, history=2, privileged=True, **KWARGS)
    dim = env.observation_space.shape[0] - DIM
    policy = policy_class()(
        env.observation_space, env.action_space, lambda _: 1e-3, actor_dim=dim, net_arch=[32, 32]
    )
    x = torch.as_tensor(env.reset(), dtype=torch.float32)
    y = x.clone()
    y[:, dim:] = torch.randn(4, DIM) * 10.0
    with torch.no_grad():
        same = policy.get_distribution(x).distribution.mean
        moved = policy.get_distribution(y).distribution.mean
        np.testing.assert_array_equal(same.numpy(), moved.numpy())
        assert not torch.allclose(policy.predict_values(x), policy.predict_values(y))


def test_a_privileged_run_saves_a_plain_policy(tmp_path):
    root = tmp_path / "runs"
    args = [*QUICK, "--env-kwargs", json.dumps(KWARGS), "--total-timesteps", "4096"]
    assert (
        main([*args, "--critic", "privileged", "--output-dir", str(root), "--run-name", "p"]) == 0
    )
    folder = root / "p"
    meta = json.loads((folder / "metadata.json").read_text())
    assert meta["critic"] == "privileged" and meta["num_timesteps"] == 4096
    norm = json.loads((folder / "normalization.json").read_text())
    assert len(norm["mean"]) == 37 + 7 * 2  # the policy's input, not the critic's
    policy = controllers.make(f"alone:sb3:{folder}", None)  # the plain loader, nothing else
    env = QuadVecEnv("quad_env/TaskMix-v1", 1, seed=5, **KWARGS)
    action, _ = policy.predict(env.reset())
    assert action.shape == (1, 4) and np.all(np.isfinite(action))


def test_a_student_distilled_with_a_privileged_critic_acts_on_its_own_input(tmp_path):
    # distillation fits the actor alone, through its view of the input
    args = [*QUICK, "--env-kwargs", json.dumps(KWARGS), "--critic", "privileged"]
    args += ["--teacher", "geometric", "--teacher-steps", "4000", "--teacher-rounds", "1"]
    args += ["--teacher-epochs", "20", "--total-timesteps", "0", "--output-dir", str(tmp_path)]
    assert main([*args, "--run-name", "s"]) == 0
    meta = json.loads((tmp_path / "s" / "metadata.json").read_text())
    # measured 0.011; a network blind to its input does no better than the labels' variance,
    # 0.137 on this task
    assert meta["distillation"]["fit_mse_per_round"][0] < 0.04
    assert meta["critic"] == "privileged"
    policy = controllers.make(f"alone:sb3:{tmp_path / 's'}", None)
    obs = QuadVecEnv("quad_env/TaskMix-v1", 2, seed=1, **KWARGS).reset()
    assert policy.predict(obs)[0].shape == (2, 4)


def test_snapshots_change_nothing_of_a_privileged_run(tmp_path):
    # a snapshot saves the actor as a plain policy; building it must not draw from the run's
    # random stream (it did: the two runs below then parted after the first snapshot)
    from stable_baselines3.common.save_util import load_from_zip_file

    args = [*QUICK, "--env-kwargs", json.dumps(KWARGS), "--total-timesteps", "4096"]
    args += ["--critic", "privileged", "--output-dir", str(tmp_path)]
    assert main([*args, "--run-name", "plain"]) == 0
    assert main([*args, "--run-name", "snapped", "--snapshot-freq", "2048"]) == 0
    assert (tmp_path / "snapped" / "snapshots" / "0000002048" / "model.zip").is_file()
    weights = [
        load_from_zip_file(tmp_path / run / "model.zip", device="cpu")[1]["policy"]
        for run in ("plain", "snapped")
    ]
    for key, value in weights[0].items():
        assert torch.equal(value, weights[1][key]), key


def test_the_saved_policy_acts_exactly_as_the_trained_actor(tmp_path):
    from stable_baselines3 import PPO

    from train.privileged import policy_class, save_actor

    env = QuadVecEnv("quad_env/TaskMix-v1", 4, seed=2, history=2, privileged=True, **KWARGS)
    dim = env.observation_space.shape[0] - DIM
    model = PPO(
        policy_class(), env, device="cpu", n_steps=64, batch_size=64, seed=0,
        policy_kwargs={"net_arch": [64, 64], "actor_dim": dim},
    )  # fmt: skip
    model.learn(256)  # weights moved from their start, the critic's first layer included
    save_actor(model, tmp_path / "model.zip")
    assert isinstance(model.policy, policy_class())  # left as it was
    plain = PPO.load(tmp_path / "model.zip", device="cpu")
    assert plain.observation_space.shape == (dim,) and plain.policy.share_features_extractor
    x = torch.as_tensor(np.random.default_rng(1).normal(size=(32, dim + DIM)), dtype=torch.float32)
    with torch.no_grad():
        ours = model.policy.get_distribution(x).distribution.mean
        theirs = plain.policy.get_distribution(x[:, :dim]).distribution.mean
    np.testing.assert_allclose(theirs.numpy(), ours.numpy(), rtol=0, atol=1e-6)
    np.testing.assert_array_equal(plain.policy.log_std.detach(), model.policy.log_std.detach())


def test_init_from_a_plain_run_keeps_its_actor_and_critic(tmp_path):
    """A privileged run started from a plain one acts and values as it did (the critic's new
    columns are zero), so fine-tuning starts from the policy it was given."""
    from stable_baselines3 import PPO

    from train.privileged import policy_class
    from train.run import start_from

    root = tmp_path / "runs"
    args = [*QUICK, "--env-kwargs", json.dumps(KWARGS), "--total-timesteps", "2048"]
    assert main([*args, "--output-dir", str(root), "--run-name", "plain"]) == 0
    plain = PPO.load(root / "plain" / "model.zip", device="cpu")
    env = QuadVecEnv("quad_env/TaskMix-v1", 4, seed=9, history=2, privileged=True, **KWARGS)
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(env, norm_obs=True, norm_reward=False)
    dim = env.observation_space.shape[0] - DIM
    model = PPO(
        policy_class(), venv, device="cpu", n_steps=64, batch_size=64,
        policy_kwargs={"net_arch": [256, 256], "log_std_init": -1.0, "actor_dim": dim},
    )  # fmt: skip
    start_from(model, venv, root / "plain", 2)
    x = torch.as_tensor(np.random.default_rng(0).normal(size=(16, dim + DIM)), dtype=torch.float32)
    with torch.no_grad():
        ours = model.policy.get_distribution(x).distribution.mean
        theirs = plain.policy.get_distribution(x[:, :dim]).distribution.mean
        np.testing.assert_allclose(ours.numpy(), theirs.numpy(), atol=1e-6)
        np.testing.assert_allclose(
            model.policy.predict_values(x).numpy(),
            plain.policy.predict_values(x[:, :dim]).numpy(),
            atol=1e-5,
        )
    assert venv.obs_rms.mean.shape == (dim + DIM,)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--algo", "sac"], "PPO's state-value critic"),
        (["--resume"], "does not continue a --critic privileged run"),
        (["--critic", "oracle"], "invalid choice: 'oracle'"),
    ],
)
def test_refused_combinations_say_what_to_do(tmp_path, capsys, extra, message):
    with pytest.raises(SystemExit):
        main([*QUICK, "--critic", "privileged", *extra, "--output-dir", str(tmp_path / "r")])
    assert message in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
