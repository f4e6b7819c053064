"""The vehicle given to a learned policy (--given-vehicle): its entries, the same input in
training and loading, the error of training's vehicle given."""

import json

import numpy as np
import pytest

import controllers
from controllers import given
from controllers.history import input_dim
from quad_env import OBS, QuadrotorParams
from train.__main__ import main
from train.vec_env import QuadVecEnv

from .test_train import SMOKE

HIDE = ["pos.x", "pos.y", "vel.x", "vel.y"]
RANDOM = {"randomize": {"mass": [0.7, 1.3], "Ix": [0.7, 1.3], "motor_tau": [0.5, 2.0]}}


def test_the_vehicle_given_is_its_log_ratios_to_the_papers():
    paper, crazyflie = QuadrotorParams(), QuadrotorParams.preset("crazyflie")
    np.testing.assert_array_equal(given.describe([paper]), np.zeros((1, given.DIM)))
    out = given.describe([paper, crazyflie])
    assert out.shape == (2, given.DIM)
    # the Crazyflie's own numbers, field by field
    assert out[1, 0] == pytest.approx(np.log(crazyflie.mass / 0.506))
    assert out[1, 1] == pytest.approx(np.log(crazyflie.Ix / paper.Ix))
    assert out[1, 8] == pytest.approx(np.log(crazyflie.motor_tau / 0.02))
    assert out[1, 0] < -2.5  # 27 g against 506 g
    # an ideal motor (τ = 0) is the bound, not −inf
    assert given.describe([paper.replace(motor_tau=0.0)])[0, 8] == -given.BOUND


@pytest.mark.parametrize("bad", [True, "0.2", -0.1, 1.5, float("nan")])
def test_a_spread_that_is_not_one_is_refused(bad):
    with pytest.raises(ValueError, match="spread"):
        given.check_spread(bad)


def test_a_spread_without_a_vehicle_given_is_refused(tmp_path, capsys):
    argv = [*SMOKE, "--given-spread", "0.1", "--output-dir", str(tmp_path), "--run-name", "x"]
    with pytest.raises(SystemExit):
        main(argv)
    assert "pass --given-vehicle" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_training_gives_each_episode_its_true_vehicle_off_by_the_spread():
    n, spread = 4, 0.2
    venv = QuadVecEnv(
        "quad_env/Hover-v1", n, seed=5, given=spread, max_episode_steps=30, **RANDOM
    )  # fmt: skip
    assert venv.observation_space.shape == (input_dim(0, given=True),)
    inputs = venv.reset()
    told = inputs[:, -given.DIM :].copy()
    errors, restarts = [], 0
    for _ in range(95):  # three episodes each
        truth = given.describe(venv.venv.unwrapped.vehicles)
        errors.append(told - truth)
        inputs, _, dones, infos = venv.step(np.zeros((n, 4)))
        for i in np.flatnonzero(dones):  # the episode that ended was given its own vehicle
            np.testing.assert_array_equal(infos[i]["terminal_observation"][-given.DIM :], told[i])
            restarts += 1
        now = inputs[:, -given.DIM :]
        np.testing.assert_array_equal(now[~dones], told[~dones])  # held within an episode
        assert not np.any(np.all(now[dones] == told[dones], axis=1))  # redrawn at a restart
        told = now.copy()
    errors = np.concatenate(errors)
    assert restarts >= 2 * n
    assert np.abs(errors).max() <= spread + 1e-6  # float32 inputs
    assert np.abs(errors).max() > 0.9 * spread and abs(errors.mean()) < 0.05  # uniform
    np.testing.assert_array_equal(inputs[:, : OBS.dim], venv._obs.astype(np.float32))


@pytest.fixture(scope="module")
def given_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    args = [*SMOKE, "--env-id", "quad_env/Hover-v1", "--history", "2", "--hide-obs", *HIDE]
    args += ["--max-episode-steps", "40", "--given-vehicle", "--env-kwargs", json.dumps(RANDOM)]
    assert main([*args, "--output-dir", str(root), "--run-name", "given"]) == 0
    return root / "given"


def test_the_feed_forward_is_seen_in_the_papers_vehicles_units():
    paper, crazyflie = QuadrotorParams(), QuadrotorParams.preset("crazyflie")
    np.testing.assert_array_equal(given.feedforward_scale(paper), np.ones(OBS.dim))
    scale = given.feedforward_scale(crazyflie)
    assert scale[OBS.slices["thrust_ref"]][0] == pytest.approx(0.506 / crazyflie.mass)
    assert scale[OBS.slices["torque_ref"]][2] == pytest.approx(paper.Iz / crazyflie.Iz)
    rest = np.ones(OBS.dim, dtype=bool)
    rest[OBS.slices["thrust_ref"]] = rest[OBS.slices["torque_ref"]] = False
    assert np.all(scale[rest] == 1.0)


@pytest.fixture(scope="module")
def remembering_run(tmp_path_factory):
    """A run given its vehicle whose memory also keeps the planned thrust (trained on planned
    flips: its normalisation has seen the thrust)."""
    root = tmp_path_factory.mktemp("runs")
    args = [*SMOKE, "--env-id", "quad_env/Flip-v1", "--history", "2", "--hide-obs", *HIDE]
    args += ["--env-kwargs", json.dumps({"reference": "planned", "flip_start": 0.1})]
    args += ["--given-vehicle", "--history-obs", "omega", "thrust_ref"]
    assert main([*args, "--output-dir", str(root), "--run-name", "given"]) == 0
    return root / "given"


@pytest.mark.parametrize("vehicle", ["paper", "crazyflie"])
@pytest.mark.parametrize("memory", ["rates", "rates and planned thrust"])
def test_the_loaded_policy_is_given_the_vehicle_it_is_built_for(memory, vehicle, request):
    import gymnasium as gym

    run = request.getfixturevalue("given_run" if memory == "rates" else "remembering_run")
    fields = ("omega",) if memory == "rates" else ("omega", "thrust_ref")
    meta = json.loads((run / "metadata.json").read_text())
    assert meta["given_vehicle"] == 0.2
    norm = json.loads((run / "normalization.json").read_text())
    assert len(norm["mean"]) == input_dim(2, fields, given=True)
    # training's input for exactly this nominal vehicle (spread 0, no randomisation) on a
    # planned flip (a feed-forward in the observation)
    n, kwargs = 3, {"params": vehicle, "reference": "planned", "flip_start": 0.1}
    venv = QuadVecEnv(
        "quad_env/Flip-v1", n, seed=7, hidden=OBS.indices(HIDE), history=2, given=0.0,
        fields=fields, **kwargs,
    )  # fmt: skip
    env = gym.make("quad_env/Flip-v1", **kwargs)
    ctrl = controllers.make(f"sb3:{run}", env)
    np.testing.assert_allclose(ctrl.told, given.describe([env.unwrapped.params]), atol=1e-6)
    assert np.any(ctrl.told != 0.0) == (vehicle != "paper")
    mean, var = np.array(norm["mean"]), np.array(norm["var"])
    std = np.sqrt(var + norm["epsilon"])
    std[OBS.indices(HIDE)] = np.inf
    inputs, starts, fed = venv.reset(), np.ones(n, dtype=bool), 0
    for _ in range(250):
        trained, _ = ctrl.model.predict(np.clip((inputs - mean) / std, -10, 10), deterministic=True)
        loaded, _ = ctrl.predict(venv.observations, episode_start=starts)
        np.testing.assert_allclose(loaded, np.clip(trained, -1, 1), atol=1e-5)
        fed += int(np.any(OBS.get(venv.observations, "thrust_ref") > 0))
        inputs, _, starts, _ = venv.step(loaded)
    assert fed > 10  # the plan's feed-forward was in the observations


def test_a_vehicle_given_or_not_is_kept_by_init_from(given_run, tmp_path, capsys):
    argv = [*SMOKE, "--env-id", "quad_env/Hover-v1", "--history", "2", "--hide-obs", *HIDE]
    argv += ["--init-from", str(given_run), "--output-dir", str(tmp_path), "--run-name", "x"]
    assert main(argv) == 2
    assert "pass --given-vehicle" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    assert main([*argv[:-1], "y", "--given-vehicle"]) == 0  # the same layout: it goes on


def test_a_run_given_its_vehicle_resumes_given_it(tmp_path, capsys):
    args = [*SMOKE, "--history", "2", "--given-vehicle", "--checkpoint-freq", "1024"]
    args += ["--output-dir", str(tmp_path), "--run-name", "r"]
    assert main(args) == 0
    folder = tmp_path / "r"
    assert (folder / "checkpoint.zip").is_file()
    before = json.loads((folder / "normalization.json").read_text())
    drop = args.index("--given-vehicle")
    assert main([*args[:drop], *args[drop + 1 :], "--resume"]) == 2  # the layout differs
    assert "given_vehicle" in capsys.readouterr().err
    longer = [*args, "--resume", "--total-timesteps", "4096"]
    assert main(longer) == 0
    meta = json.loads((folder / "metadata.json").read_text())
    assert meta["given_vehicle"] == 0.2 and meta["num_timesteps"] >= 4096
    after = json.loads((folder / "normalization.json").read_text())
    assert len(after["mean"]) == len(before["mean"]) == input_dim(2, given=True)
