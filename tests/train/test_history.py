"""A policy's memory (--history, --history-obs): what it holds, the same input in training and
loading."""

import json
import shutil

import gymnasium as gym
import numpy as np
import pytest

import controllers
from controllers.history import History, check_fields, input_bounds, input_dim
from quad_env import OBS, OBS_DIM
from train.__main__ import main
from train.vec_env import QuadVecEnv

from .test_train import SMOKE

HIDE = ["pos.x", "pos.y", "vel.x", "vel.y"]


def test_history_holds_the_last_actions_and_rates_newest_first():
    rng = np.random.default_rng(0)
    obs = [OBS.pack(rotor=rng.uniform(0, 1, (2, 4)), omega=rng.normal(0, 3, (2, 3)))]
    h = History(3, 2)
    h.start(obs[0])
    steady = h.inputs(obs[0])
    assert steady.shape == (2, OBS_DIM + 21) == (2, input_dim(3))
    # before any decision: the actions that hold the measured rotor speeds, the current rates
    hold = 2 * OBS.get(obs[0], "rotor") - 1
    np.testing.assert_allclose(steady[:, OBS_DIM : OBS_DIM + 12], np.tile(hold, 3), atol=1e-6)
    rates = obs[0][:, OBS.slices["omega"]]
    np.testing.assert_allclose(steady[:, OBS_DIM + 12 :], np.tile(rates, 3), atol=1e-6)
    actions = []
    for k in range(4):
        actions.append(rng.uniform(-1.5, 1.5, (2, 4)))  # out of range: clipped as the env does
        h.push(obs[k], actions[k])
        obs.append(OBS.pack(rotor=rng.uniform(0, 1, (2, 4)), omega=rng.normal(0, 3, (2, 3))))
    got = h.inputs(obs[4])
    np.testing.assert_array_equal(got[:, :OBS_DIM], obs[4])
    want_a = np.concatenate([np.clip(actions[k], -1, 1) for k in (3, 2, 1)], axis=1)
    want_r = np.concatenate([obs[k][:, OBS.slices["omega"]] for k in (3, 2, 1)], axis=1)
    np.testing.assert_allclose(got[:, OBS_DIM : OBS_DIM + 12], want_a, atol=1e-6)
    np.testing.assert_allclose(got[:, OBS_DIM + 12 :], want_r, atol=1e-6)
    h.start(obs[4], np.array([False, True]))  # row 1 begins a new episode, row 0 goes on
    again = h.inputs(obs[4])
    np.testing.assert_array_equal(again[0], got[0])
    hold = 2 * OBS.get(obs[4][1], "rotor") - 1
    np.testing.assert_allclose(again[1, OBS_DIM : OBS_DIM + 12], np.tile(hold, 3), atol=1e-6)
    low, high = input_bounds(3)
    assert low.shape == high.shape == (input_dim(3),) and np.all(low < high)
    assert np.all((again >= low) & (again <= high))


def test_a_memory_of_more_fields_holds_each_reading_newest_first():
    rng = np.random.default_rng(1)
    fields = ("rotor", "omega", "vel.z")  # in the order named: 4 + 3 + 1 readings per step

    def draw():
        return OBS.pack(
            rotor=rng.uniform(0, 1, (2, 4)),
            omega=rng.normal(0, 3, (2, 3)),
            vel=rng.normal(0, 1, (2, 3)),
        )

    obs = [draw()]
    h = History(2, 2, fields)
    h.start(obs[0])
    per_step = 4 + 8
    assert input_dim(2, fields) == OBS_DIM + 2 * per_step == h.inputs(obs[0]).shape[1]
    for k in range(3):
        h.push(obs[k], rng.uniform(-1, 1, (2, 4)))
        obs.append(draw())
    got = h.inputs(obs[3])
    readings = got[:, OBS_DIM + 8 :].reshape(2, 2, 8)  # (rows, steps, readings), newest first
    for step, k in enumerate((2, 1)):
        vz = obs[k][:, OBS.indices(["vel.z"])]
        want = np.hstack([obs[k][:, OBS.slices["rotor"]], obs[k][:, OBS.slices["omega"]], vz])
        np.testing.assert_allclose(readings[:, step], want, atol=1e-6)
    low, high = input_bounds(2, fields)
    assert np.all((got >= low) & (got <= high))
    # the default remembers the rates alone: the layout of every run before --history-obs
    assert input_dim(2) == input_dim(2, ("omega",)) == OBS_DIM + 14
    for bad, match in (
        (("omega", "nope"), "cannot remember 'nope': no observation field"),
        (("vel.q",), "cannot remember 'vel.q': no component"),
        (("omega", "omega.z"), "each remembered entry once"),
        ("omega", "a list of names"),
    ):
        with pytest.raises(ValueError, match=match):
            check_fields(bad)


@pytest.fixture(scope="module")
def history_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    args = [*SMOKE, "--env-id", "quad_env/Hover-v1", "--history", "3", "--hide-obs", *HIDE]
    args += ["--max-episode-steps", "40"]
    assert main([*args, "--output-dir", str(root), "--run-name", "memory"]) == 0
    return root / "memory"


@pytest.fixture(scope="module")
def rotor_run(tmp_path_factory):
    """A smoke run whose memory also keeps the measured rotor speeds."""
    root = tmp_path_factory.mktemp("runs")
    args = [*SMOKE, "--env-id", "quad_env/Hover-v1", "--history", "3", "--hide-obs", *HIDE]
    args += ["--max-episode-steps", "40", "--history-obs", "omega", "rotor"]
    assert main([*args, "--output-dir", str(root), "--run-name", "rotors"]) == 0
    return root / "rotors"


@pytest.mark.parametrize("which", ["rates", "rates and rotors"])
def test_the_loaded_policy_sees_what_it_saw_in_training(which, request):
    run = request.getfixturevalue("history_run" if which == "rates" else "rotor_run")
    fields = ("omega",) if which == "rates" else ("omega", "rotor")
    meta = json.loads((run / "metadata.json").read_text())
    assert meta["history"] == 3 and meta["obs_dim"] == OBS_DIM
    assert meta["history_obs"] == list(fields)
    snapshot_free = json.loads((run / "normalization.json").read_text())
    assert len(snapshot_free["mean"]) == input_dim(3, fields)
    ctrl = controllers.make(f"sb3:{run}")
    assert ctrl.stateful and ctrl.steps == 3 and ctrl.fields == fields
    n = 3
    venv = QuadVecEnv(
        "quad_env/Hover-v1", n, seed=7, hidden=OBS.indices(HIDE), history=3,
        max_episode_steps=40, fields=fields,
    )  # fmt: skip
    assert venv.observation_space.shape == (input_dim(3, fields),)
    mean, var = np.array(snapshot_free["mean"]), np.array(snapshot_free["var"])
    std = np.sqrt(var + snapshot_free["epsilon"])
    std[OBS.indices(HIDE)] = np.inf
    inputs = venv.reset()
    starts, ends = np.ones(n, dtype=bool), 0
    for _ in range(100):  # 2.5 episodes of 40 steps: restarts included
        seen = np.clip((inputs - mean) / std, -10, 10).astype(np.float32)
        trained, _ = ctrl.model.predict(seen, deterministic=True)
        loaded, _ = ctrl.predict(venv._obs, episode_start=starts)
        np.testing.assert_allclose(loaded, np.clip(trained, -1, 1), atol=1e-5)
        venv.step_async(loaded)
        inputs, _, starts, infos = venv.step_wait()
        ends += int(starts.sum())
        for i in np.flatnonzero(starts):
            assert infos[i]["terminal_observation"].shape == (input_dim(3, fields),)
    assert ends >= n * 2  # the loop went through restarts


def test_a_history_that_does_not_fit_is_refused(history_run, tmp_path):
    for claim, match in ((0, "history of 0|trained for observations"), (40, r"\[0, 32\]")):
        copy = tmp_path / f"claims{claim}"
        shutil.copytree(history_run, copy)
        meta = json.loads((copy / "metadata.json").read_text())
        meta["history"] = claim
        (copy / "metadata.json").write_text(json.dumps(meta))
        with pytest.raises(ValueError, match=match):
            controllers.make(f"sb3:{copy}")
    code = main([*SMOKE, "--output-dir", str(tmp_path), "--init-from", str(history_run)])
    assert code == 2  # --init-from a run with a history, this one has none
    assert not any(p.name.startswith("Flip") for p in tmp_path.iterdir())


def test_a_memory_of_other_fields_is_not_widened(history_run, tmp_path, capsys):
    # --init-from a memory of the rates into one of rates and rotors: the layouts differ
    args = [*SMOKE, "--env-id", "quad_env/Hover-v1", "--hide-obs", *HIDE, "--history", "3"]
    args += ["--history-obs", "omega", "rotor", "--init-from", str(history_run)]
    assert main([*args, "--output-dir", str(tmp_path)]) == 2
    assert "pass --history-obs omega" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_a_memoryless_policy_given_a_memory_starts_acting_as_before(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from controllers.rollout import rollout
    from train.hyperparams import resolve
    from train.run import save_policy, start_from

    args = [*SMOKE, "--env-id", "quad_env/Hover-v1", "--hide-obs", *HIDE]
    assert main([*args, "--output-dir", str(tmp_path), "--run-name", "source"]) == 0
    source = tmp_path / "source"
    hidden = OBS.indices(HIDE)
    venv = VecNormalize(QuadVecEnv("quad_env/Hover-v1", 2, seed=0, hidden=hidden, history=4))
    hyper = json.loads((source / "metadata.json").read_text())["hyperparams"]
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", **resolve(hyper))  # the same network
    start_from(model, venv, source, 4)
    assert np.all(venv.obs_rms.var[OBS_DIM:] > 0)  # the steady state's, not zero
    first = model.policy.mlp_extractor.policy_net[0].weight.detach().numpy()
    assert first.shape[1] == input_dim(4) and np.all(first[:, OBS_DIM:] == 0)
    save_policy(model, venv, tmp_path / "widened", {"history": 4})
    env = gym.make_vec("quad_env/Hover-v1", num_envs=5, vectorization_mode="vector_entry_point")
    before = rollout(env, controllers.make(f"sb3:{source}"), range(5))
    after = rollout(env, controllers.make(f"sb3:{tmp_path / 'widened'}"), range(5))
    for a, b in zip(before, after, strict=True):
        assert len(a.action) == len(b.action) > 50
        np.testing.assert_allclose(b.action, a.action, atol=1e-4)
    with pytest.raises(ValueError, match="at least as long a history"):
        from train.config import Args
        from train.run import init_source

        init_source(Args(init_from=str(tmp_path / "widened"), history=2), {})


def test_a_memory_of_more_fields_is_kept_by_init_from(rotor_run, tmp_path):
    # the same history and fields: the weights and the statistics as they were
    args = [*SMOKE, "--env-id", "quad_env/Hover-v1", "--history", "3", "--hide-obs", *HIDE]
    args += ["--max-episode-steps", "40", "--history-obs", "omega", "rotor", "--init-from"]
    argv = [*args, str(rotor_run), "--output-dir", str(tmp_path)]
    assert main([*argv, "--run-name", "again"]) == 0
    before = json.loads((rotor_run / "normalization.json").read_text())
    after = json.loads((tmp_path / "again" / "normalization.json").read_text())
    assert len(after["mean"]) == input_dim(3, ("omega", "rotor"))
    np.testing.assert_allclose(after["mean"], before["mean"], rtol=0.2, atol=0.2)
