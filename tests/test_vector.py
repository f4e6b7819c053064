"""The native vector env: same dynamics as the single env, batching, autoreset, errors."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import quad_env
from quad_env import QuadrotorParams

P = QuadrotorParams()


def make_vec(env_id, n, **kwargs):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


@pytest.mark.parametrize("env_id", list(quad_env.ENV_IDS))
def test_vector_env_equals_single_envs_bit_for_bit(env_id):
    n = 3
    venv = make_vec(env_id, n, gyro_noise_std=0.0)
    obs_v, info_v = venv.reset(seed=11)
    singles = [gym.make(env_id) for _ in range(n)]
    for i, env in enumerate(singles):
        obs, _ = env.reset(options={"state": info_v["state"][i]})
        if env_id != "quad_env/Hover-v0":  # Hover draws its reference heading at random
            np.testing.assert_array_equal(obs, obs_v[i])
    rng = np.random.default_rng(0)
    for _ in range(40):
        actions = rng.uniform(-0.2, 0.7, size=(n, 4))
        _, r_v, _, _, info_v = venv.step(actions)
        for i, env in enumerate(singles):
            _, r, _, _, info = env.step(actions[i])
            np.testing.assert_array_equal(info["state"], info_v["state"][i])
            if env_id != "quad_env/Hover-v0":
                assert r == pytest.approx(r_v[i], abs=1e-12)
    assert venv.observation_space.shape == (n, quad_env.OBS_DIM)


def test_vector_env_truncates_and_autoresets_next_step():
    venv = make_vec("quad_env/Flip-v0", 2)
    assert venv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    venv.reset(seed=0)
    a = np.full((2, 4), P.hover_action)
    for _ in range(299):
        _, _, term, trunc, _ = venv.step(a)
        assert not trunc.any() and not term.any()
    _, _, _, trunc, info = venv.step(a)
    assert trunc.all()
    _obs, reward, term, trunc, info = venv.step(a)
    np.testing.assert_array_equal(reward, 0.0)
    np.testing.assert_array_equal(info["t"], 0.0)
    assert not trunc.any()


def test_vector_env_same_step_autoreset_keeps_final_obs():
    venv = make_vec("quad_env/Flip-v0", 2, autoreset_mode="SameStep")
    venv.reset(seed=0)
    a = np.array([[-1.0] * 4, [P.hover_action] * 4])  # env 0 falls and crashes
    for _ in range(200):
        obs, _reward, term, _trunc, info = venv.step(a)
        if term[0]:
            break
    assert term[0] and not term[1]
    assert info["_final_obs"][0] and not info["_final_obs"][1]
    assert info["final_info"]["crashed"][0]
    assert quad_env.OBS.get(info["final_obs"][0], "pos")[2] <= 0.05
    assert quad_env.OBS.get(obs[0], "pos")[2] == pytest.approx(2.5, abs=1e-5)  # already reset


def test_vector_env_bad_input():
    venv = make_vec("quad_env/Hover-v0", 4)
    venv.reset(seed=0)
    before = venv.unwrapped.state
    with pytest.raises(ValueError, match=r"actions must have shape \(4, 4\)"):
        venv.step(np.zeros((3, 4)))
    bad = np.zeros((4, 4))
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"env\(s\) \[2\] contain NaN or inf; no state changed"):
        venv.step(bad)
    np.testing.assert_array_equal(venv.unwrapped.state, before)
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        make_vec("quad_env/Hover-v0", 2, autoreset_mode="sometimes")
    with pytest.raises(TypeError, match="unknown keyword"):
        make_vec("quad_env/Hover-v0", 2, colour="red")


def test_vector_env_is_seeded():
    a = make_vec("quad_env/Hover-v0", 5).reset(seed=4)[0]
    b = make_vec("quad_env/Hover-v0", 5).reset(seed=4)[0]
    c = make_vec("quad_env/Hover-v0", 5).reset(seed=5)[0]
    assert a.tobytes() == b.tobytes() != c.tobytes()
