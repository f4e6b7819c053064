"""The audit's bad inputs, as a table: each ends in one clear error and changes nothing."""

from __future__ import annotations

import os
import re
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import pytest

import controllers
from quad_env import OBS, QuadrotorParams


def hover_obs() -> np.ndarray:
    env = gym.make("quad_env/Flip-v1")
    obs, _ = env.reset(seed=0)
    return obs


def with_field(name: str, value) -> np.ndarray:
    obs = hover_obs().astype(np.float64)
    obs[OBS.slices[name]] = value
    return obs


def predict(name: str, obs, **kwargs) -> Callable[[], object]:
    return lambda: controllers.make(name, gym.make("quad_env/Flip-v1")).predict(obs, **kwargs)


CONTROLLER_CASES = [
    ("complex observation", lambda: hover_obs() * (1 + 1j), "must hold real numbers"),
    ("a 1e300 entry", lambda: with_field("omega", 1e300), "outside the observation space"),
    ("a zero quaternion", lambda: with_field("q", 0.0), "not a unit quaternion"),
]


@pytest.mark.parametrize("name", ["geometric", "pid", "tabulated", "hover"])
@pytest.mark.parametrize(
    ("case", "obs", "match"), CONTROLLER_CASES, ids=[c[0] for c in CONTROLLER_CASES]
)
def test_a_controller_refuses_what_no_env_returns(name, case, obs, match):
    with pytest.raises(ValueError, match=match):
        predict(name, obs())()


@pytest.mark.parametrize("flag", [["yes"], ["no"], [0.5], [2]])
def test_episode_start_must_be_booleans(flag):
    ctrl = controllers.make("geometric", gym.make("quad_env/Flip-v1"))
    with pytest.raises(ValueError, match="episode_start must be booleans"):
        ctrl.predict(hover_obs()[None], episode_start=np.array(flag))
    action, _ = ctrl.predict(hover_obs()[None], episode_start=np.array([1]))  # 0/1 is fine
    assert np.isfinite(action).all()


ENV_CASES = [
    ("randomize range of booleans", {"randomize": {"mass": (True, 1.2)}}, r"randomize\.mass"),
    ("randomize range of strings", {"randomize": {"mass": ("0.8", "1.2")}}, r"finite numbers"),
    ("gyro noise of 100 rad/s drawn", {"randomize": {"gyro_noise_std": (0.0, 100.0)}}, "at most 1"),
    ("gyro noise of 100 rad/s", {"gyro_noise_std": 100.0}, r"gyro_noise_std must be .* \[0, 1\]"),
]


@pytest.mark.parametrize(("case", "kwargs", "match"), ENV_CASES, ids=[c[0] for c in ENV_CASES])
def test_an_env_refuses_an_implausible_configuration(case, kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("quad_env/Flip-v1", **kwargs)


def test_a_reset_state_of_two_rows_is_refused_by_the_single_env():
    env = gym.make("quad_env/Flip-v1")
    state = np.tile(env.reset(seed=0)[1]["state"], (2, 1))
    with pytest.raises(ValueError, match=r"must have shape \(17,\)"):
        env.reset(seed=0, options={"state": state})


@pytest.mark.parametrize("vector", [False, True])
def test_a_refused_nan_action_leaves_the_wind_and_kicks_where_they_were(vector):
    kwargs = {
        "params": "crazyflie",
        "wind": {"speed": (2.0, 4.0), "turbulence": "moderate"},
        "kicks": {"rate": 50.0, "force": 0.05},
    }
    if vector:
        make = lambda: gym.make_vec(  # noqa: E731
            "quad_env/Flip-v1", num_envs=2, vectorization_mode="vector_entry_point", **kwargs
        )
    else:
        make = lambda: gym.make("quad_env/Flip-v1", **kwargs)  # noqa: E731
    a, b = make(), make()
    a.reset(seed=5)
    b.reset(seed=5)
    shape = (2, 4) if vector else (4,)
    with pytest.raises(ValueError, match="NaN or inf"):
        a.step(np.full(shape, np.nan, dtype=np.float32))
    for _ in range(20):
        oa = a.step(np.zeros(shape, dtype=np.float32))[0]
        ob = b.step(np.zeros(shape, dtype=np.float32))[0]
    np.testing.assert_array_equal(oa, ob)  # as if the refused step never happened


@pytest.mark.parametrize("bad", [None, 123, 1.5])
def test_make_refuses_a_name_that_is_not_a_string(bad):
    with pytest.raises(ValueError, match="controller name must be a string"):
        controllers.make(bad)


@pytest.mark.parametrize(
    ("name", "typo", "hint"),
    [
        ("geometric", "gainz", "'gains'"),
        ("pid", "gain", "'gains'"),
        ("tabulated", "serch", "'search'"),
        ("mpc", "horizn", "'horizon'"),
        ("hover", "altitude", None),
    ],
)
def test_make_names_the_keywords_a_controller_takes(name, typo, hint):
    """One TypeError before anything is built: the keyword, the closest one, all of them."""
    with pytest.raises(TypeError) as err:
        controllers.make(name, gym.make("quad_env/Flip-v1"), **{typo: 1})
    message = str(err.value)
    assert f"no keyword argument {typo!r}" in message and "it takes params" in message
    assert (f"did you mean {hint}?" in message) == (hint is not None)


@pytest.mark.parametrize("content", ["", "null", "[1, 2]", "7", "{}"])
def test_a_run_folder_with_unreadable_metadata_is_refused(content, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(controllers.shipped_path("ppo-general"), run)
    (run / "metadata.json").write_text(content)
    with pytest.raises(ValueError, match=r"metadata\.json"):
        controllers.make(f"sb3:{run}", gym.make("quad_env/Flip-v1"))


EVALUATE_CASES = [
    (["--controllers", "geometric", "geometric"], r"names \['geometric'\] more than once"),
    (["--scenarios", "paper-flip", "paper-flip"], r"names \['paper-flip'\] more than once"),
    (["--episodes", str(10**9)], "one run takes at most"),
    (["--workers", str((os.cpu_count() or 1) + 1)], "this machine's cores"),
]


@pytest.mark.parametrize(
    ("args", "match"), EVALUATE_CASES, ids=[" ".join(a) for a, _ in EVALUATE_CASES]
)
def test_evaluate_refuses_before_any_episode_runs(args, match, tmp_path, capsys):
    from evaluate.__main__ import main

    with pytest.raises(SystemExit):
        main(["--controllers", "geometric", "--scenarios", "paper-flip", *args,
              "--output", str(tmp_path / "out")])  # fmt: skip
    assert len(capsys.readouterr().err.strip().splitlines()[-1]) > 0
    assert not (tmp_path / "out" / "metrics.json").exists()


TRAIN_CASES = [
    (["--hyperparams", '{"gamma": 2}'], r"gamma=2: give a number in \(0, 1\]"),
    (["--hyperparams", '{"n_steps": 0}'], r"n_steps=0: give a whole number in \[2"),
    (["--hyperparams", '{"batch_size": 0}'], r"batch_size=0: give a whole number"),
    (["--hyperparams", '{"learning_rate": true}'], "learning_rate=True"),
]


@pytest.mark.parametrize(("args", "match"), TRAIN_CASES, ids=[a[1] for a, _ in TRAIN_CASES])
def test_train_refuses_hyperparameters_out_of_range(args, match, tmp_path, capsys):
    from train.__main__ import main

    assert main(["--output-dir", str(tmp_path / "runs"), *args]) == 2
    assert re.search(match, capsys.readouterr().err)
    assert not (tmp_path / "runs").exists()


def test_train_refuses_an_output_dir_that_is_a_file(tmp_path, capsys):
    from train.__main__ import main

    (tmp_path / "runs").write_text("a file")
    assert main(["--output-dir", str(tmp_path / "runs"), "--total-timesteps", "1024"]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    assert (tmp_path / "runs").read_text() == "a file"


def test_train_select_refuses_an_out_folder_that_does_not_exist_before_flying(tmp_path, capsys):
    from train.select import main

    with pytest.raises(SystemExit):
        main([str(controllers.shipped_path("ppo")), "--out", str(tmp_path / "no" / "sel.json")])
    assert "does not exist; create it first" in capsys.readouterr().err


def test_a_vehicle_that_cannot_hover_is_refused():
    weak = QuadrotorParams().replace(kt=1e-7)
    with pytest.raises(ValueError, match="hover"):
        gym.make("quad_env/Flip-v1", params=weak)


@pytest.mark.parametrize(
    ("kwargs", "options", "match"),
    [
        ({"max_episode_steps": 50}, None, "pass max_episode_steps >= 300"),
        ({}, {"flip_start": 2.5}, r"sub-env\(s\) \[0, 1\] move past the time limit"),
        ({}, {"flip_duration": 2.8}, "move past the time limit"),
    ],
)
def test_the_vector_env_refuses_a_flip_that_outlasts_its_time_limit(kwargs, options, match):
    with pytest.raises(ValueError, match=match):
        venv = gym.make_vec("quad_env/Flip-v1", num_envs=2, vectorization_mode="vector_entry_point",
                            **kwargs)  # fmt: skip
        venv.reset(seed=0, options=options)
    ok = gym.make_vec("quad_env/Flip-v1", num_envs=2, vectorization_mode="vector_entry_point")
    assert ok.reset(seed=0, options={"flip_start": 1.0})  # a later flip that still fits


@pytest.mark.parametrize(
    ("env_id", "kwargs", "options", "match"),
    [
        ("quad_env/Flip-v1", {"max_episode_steps": 50}, None, "pass max_episode_steps >= 300"),
        ("quad_env/TaskMix-v1", {"max_episode_steps": 100}, None, "max_episode_steps >= 350"),
        ("quad_env/Flip-v1", {}, {"flip_start": 2.5}, "this episode move past the time limit"),
        ("quad_env/Flip-v1", {"max_episode_steps": 250}, {"flip_start": 1.6}, "of 2.5 s"),
    ],
)
def test_gym_make_refuses_a_flip_that_outlasts_its_time_limit(env_id, kwargs, options, match):
    """gym.make's TimeLimit is not the unwrapped env's; the env reads it at the reset."""
    with pytest.raises(ValueError, match=match):
        gym.make(env_id, **kwargs).reset(seed=0, options=options)
    env = gym.make("quad_env/Flip-v1", max_episode_steps=250)
    env.reset(seed=0, options={"flip_start": 0.9})  # ends at 1.9 s < 2.5 s
    assert env.unwrapped.time_limit == 250
    env = gym.make("quad_env/Flip-v1", max_episode_steps=-1)  # no limit: nothing to cut
    env.reset(seed=0, options={"flip_start": 20.0})
    sync = gym.make_vec("quad_env/Flip-v1", num_envs=2, vectorization_mode="sync")
    with pytest.raises(ValueError, match="move past the time limit"):
        sync.reset(seed=0, options={"flip_start": 2.5})


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        ({"norm_obs": False}, "norm_obs is False"),
        ({"norm_obs": "no"}, "norm_obs is 'no'"),
        ({"format": "someone.else.v9"}, "format 'someone.else.v9'"),
        ({"clip_obs": "10"}, "not a number"),
        ({"count": True}, "not a number"),
    ],
)
def test_a_tampered_normalisation_is_refused(edit, match, tmp_path):
    import json
    import shutil

    run = tmp_path / "run"
    shutil.copytree(controllers.shipped_path("ppo-general"), run)
    norm = json.loads((run / "normalization.json").read_text())
    norm.update(edit)
    (run / "normalization.json").write_text(json.dumps(norm))
    with pytest.raises(ValueError, match=match):
        controllers.make(f"sb3:{run}", gym.make("quad_env/Flip-v1"))


@pytest.mark.parametrize("name", ["geometric", "pid"])
def test_a_classical_controller_refuses_a_vehicle_without_yaw_torque(name):
    env = gym.make("quad_env/Flip-v1", params=QuadrotorParams().replace(kc=0.0))
    with pytest.raises(ValueError, match=r"kc = 0: no yaw torque"):
        controllers.make(name, env)


def free_port() -> int:
    import socket

    with socket.socket() as s:  # bound and closed: nothing listens there now (loopback only)
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_ray_address_where_nothing_listens_is_refused_at_once(tmp_path, capsys, monkeypatch):
    from evaluate.__main__ import main

    address = f"127.0.0.1:{free_port()}"
    with pytest.raises(SystemExit):
        main(["--backend", "ray", "--ray-address", address, "--controllers", "geometric",
              "--scenarios", "paper-flip", "--output", str(tmp_path / "out")])  # fmt: skip
    assert f"nothing answers at the Ray address {address}" in capsys.readouterr().err
    monkeypatch.setenv("RAY_ADDRESS", address)  # the environment's address is checked too
    with pytest.raises(SystemExit):
        main(["--backend", "ray", "--controllers", "geometric", "--scenarios", "paper-flip",
              "--output", str(tmp_path / "out")])  # fmt: skip
    assert "nothing answers" in capsys.readouterr().err
