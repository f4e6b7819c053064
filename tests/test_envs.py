"""The Gymnasium environments: API checks, determinism, pickling, reward terms, bad input."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import quad_env
from quad_env import OBS, QuadrotorParams, dynamics, rotations

IDS = list(quad_env.ENV_IDS)
P = QuadrotorParams()


@pytest.mark.parametrize("plant", quad_env.PLANTS)
@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_and_sb3_checkers_pass_without_warnings(env_id, plant):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym_check_env(gym.make(env_id, plant=plant, render_mode="rgb_array").unwrapped)
        sb3_check_env(gym.make(env_id, plant=plant), warn=True)
    assert [str(w.message) for w in caught] == []


def rollout(env_id, seed, actions, **kwargs):
    env = gym.make(env_id, **kwargs)
    obs, _ = env.reset(seed=seed)
    traj = [obs]
    for a in actions:
        obs, reward, _term, _trunc, info = env.step(a)
        traj.append(obs)
        traj.append(np.array([reward]))
        traj.append(info["state"])
    return np.concatenate([np.ravel(x) for x in traj])


def test_same_seed_and_actions_give_bit_identical_trajectories():
    actions = np.random.default_rng(0).uniform(-0.2, 0.6, size=(120, 4))
    kw = {"gyro_noise_std": 0.01}
    a = rollout("quad_env/Hover-v1", 7, actions, **kw)
    b = rollout("quad_env/Hover-v1", 7, actions, **kw)
    c = rollout("quad_env/Hover-v1", 8, actions, **kw)
    assert a.tobytes() == b.tobytes()
    assert a.tobytes() != c.tobytes()


def test_env_pickles_and_continues_identically():
    env = gym.make("quad_env/Flip-v1", gyro_noise_std=0.02)
    env.reset(seed=3)
    for _ in range(60):
        env.step(np.full(4, 0.4))
    clone = pickle.loads(pickle.dumps(env))
    a = np.array([0.5, 0.5, 0.1, 0.1])
    for _ in range(20):
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = clone.step(a)
    assert o1.tobytes() == o2.tobytes() and r1 == r2


@pytest.mark.parametrize("env_id", IDS)
def test_reward_is_the_sum_of_its_info_terms(env_id):
    env = gym.make(env_id)
    env.reset(seed=1)
    rng = np.random.default_rng(2)
    for _ in range(50):
        _, reward, term, _, info = env.step(rng.uniform(-1, 1, 4))
        terms = [info[f"reward_{n}"] for n in quad_env._kernel.REWARD_TERMS]
        assert reward == sum(terms)
        if term:
            break


def test_reward_terms_match_their_equation():
    env = gym.make("quad_env/AttitudeTracking-v1")
    env.reset(seed=0)
    a0 = np.full(4, P.hover_action)
    env.step(a0)
    a1 = a0 + np.array([0.1, 0.0, -0.1, 0.2])
    _, _, _, _, info = env.step(a1)
    s, ref = info["state"], info["reference"]
    theta = rotations.geodesic_angle(s[6:10], ref["q"])
    w = quad_env.RewardWeights()
    assert info["reward_attitude"] == pytest.approx(-w.attitude * theta / np.pi, abs=1e-12)
    rate_err = np.linalg.norm(s[10:13] - ref["omega"])
    assert info["reward_rate"] == pytest.approx(-w.rate * min(rate_err / 10, 1), abs=1e-12)
    assert info["reward_altitude"] == pytest.approx(-w.altitude * abs(s[2] - ref["z"]), abs=1e-12)
    assert info["reward_smoothness"] == pytest.approx(-w.smoothness * 0.06 / 16, rel=1e-9)
    assert info["reward_alive"] == 1.0 and info["reward_crash"] == 0.0


def test_observation_fields_read_by_name_are_the_state():
    env = gym.make("quad_env/Hover-v1")
    obs, info = env.reset(seed=5)
    s = info["state"]
    np.testing.assert_allclose(OBS.get(obs, "q"), s[6:10], atol=1e-7)
    np.testing.assert_allclose(OBS.get(obs, "omega"), s[10:13], atol=1e-6)
    np.testing.assert_allclose(OBS.get(obs, "pos"), s[0:3], atol=1e-6)
    np.testing.assert_allclose(OBS.get(obs, "rotor"), s[13:] / P.omega_max, atol=1e-7)
    d = rotations.quat_mul(rotations.quat_conj(info["reference"]["q"]), s[6:10])
    np.testing.assert_allclose(OBS.get(obs, "rot_err"), rotations.quat_log(d), atol=1e-6)
    np.testing.assert_allclose(OBS.get(obs, "q_ref"), info["reference"]["q"], atol=1e-7)
    assert OBS.get(obs, "z_ref")[0] == pytest.approx(2.5, abs=1e-6)


def test_crash_on_the_ground_terminates_with_penalty():
    env = gym.make("quad_env/Flip-v1")
    env.reset(seed=0)
    for _ in range(300):
        _, _reward, term, _trunc, info = env.step(-np.ones(4))  # rotors off: free fall from 2.5 m
        if term:
            break
    assert term and info["crashed"] and not info["diverged"]
    assert info["reward_crash"] == -100.0
    assert info["t"] == pytest.approx(np.sqrt(2 * 2.5 / 9.81), abs=0.03)


def test_divergence_flag_on_excessive_rate():
    env = gym.make("quad_env/Hover-v1")
    x0 = dynamics.hover_state(P)
    x0[10] = 99.9
    env.reset(seed=0, options={"state": x0})
    _, _, term, _, info = env.step(np.array([1.0, 1.0, -1.0, -1.0]))
    assert term and info["diverged"]
    assert env.observation_space.contains(env.step(np.zeros(4))[0])


def test_state_round_trips_through_reset_option_and_is_a_copy():
    env = gym.make("quad_env/Hover-v1")
    x0 = dynamics.hover_state(P)
    x0[:3] = [1.0, -2.0, 3.0]
    env.reset(options={"state": x0})
    s = env.unwrapped.state
    np.testing.assert_array_equal(s, x0)
    s[0] = 99.0
    assert env.unwrapped.state[0] == 1.0


def test_time_limits_come_from_registration():
    env = gym.make("quad_env/Flip-v1")
    env.reset(seed=0)
    a = np.full(4, P.hover_action)
    for k in range(300):
        _, _, term, trunc, _ = env.step(a)
        assert not term
        assert trunc == (k == 299)
    assert env.unwrapped.dt == 0.01


def test_render_rgb_array_draws_a_frame():
    env = gym.make("quad_env/Flip-v1", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(80):
        env.step(np.array([0.6, 0.6, 0.2, 0.2]))
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    assert (frame < 250).any(axis=2).mean() > 0.005  # something was drawn
    red = (frame[..., 0] > 180) & (frame[..., 1] < 80)
    assert red.any()  # the body x axis


# -- bad input: one clear error each ----------------------------------------------------
def test_nan_action_raises_and_leaves_state_unchanged():
    env = gym.make("quad_env/Hover-v1")
    env.reset(seed=0)
    before = env.unwrapped.state
    with pytest.raises(ValueError, match=r"NaN or inf.*state is unchanged"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.array([0.0, np.inf, 0.0, 0.0]))
    np.testing.assert_array_equal(env.unwrapped.state, before)


def test_wrong_action_shape_raises():
    env = gym.make("quad_env/Hover-v1").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(4,\)"):
        env.step(np.zeros(3))


def test_unknown_keyword_and_plant_name_raise():
    with pytest.raises(TypeError, match=r"unknown keyword argument\(s\) \['colour'\].*plant"):
        gym.make("quad_env/Flip-v1", colour="red")
    with pytest.raises(
        ValueError, match=r"unknown plant 'real'; valid plants: \['full', 'ideal'\]"
    ):
        gym.make("quad_env/Flip-v1", plant="real")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"physics_substeps": 0}, "physics_substeps must be in"),
        ({"physics_substeps": 2.5}, "physics_substeps must be an integer"),
        ({"gyro_noise_std": -1.0}, "gyro_noise_std must be >= 0"),
        ({"params": {"mass": 1.0}}, "params must be a quad_env.QuadrotorParams"),
        ({"axis": "z"}, r"axis must be one of \['x', 'y'\]"),
        ({"n_flips": 0}, "n_flips must be an integer >= 1"),
        ({"flip_duration": -1.0}, "flip_duration must be in"),
        ({"render_mode": "rgb"}, "unknown render_mode"),
    ],
)
@pytest.mark.filterwarnings("ignore:.*render_mode")
def test_invalid_env_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("quad_env/Flip-v1", **kwargs)


def test_invalid_parameters_through_the_env():
    with pytest.raises(ValueError, match=r"QuadrotorParams\.kt="):
        gym.make("quad_env/Hover-v1", params=QuadrotorParams(kt=-1.0))


@pytest.mark.parametrize(
    ("state", "match"),
    [
        (np.zeros(16), r"must have shape \(17,\)"),
        (np.r_[dynamics.hover_state(P)[:6], [1.0, 0.1, 0.0, 0.0], np.zeros(7)], "unit norm"),
        (np.r_[dynamics.hover_state(P)[:16], np.nan], "must be finite"),
        (np.r_[dynamics.hover_state(P)[:16], 400.0], "rotor speeds"),
    ],
)
def test_bad_state_option_raises(state, match):
    env = gym.make("quad_env/Hover-v1")
    with pytest.raises(ValueError, match=match):
        env.reset(options={"state": state})


def test_unknown_reset_option_raises():
    env = gym.make("quad_env/Flip-v1")
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['speed'\]"):
        env.reset(options={"speed": 1})
    _, info = env.reset(options={"flip_duration": 0.6, "axis": "y"})
    assert info["reference"]["q"][0] == 1.0


def test_max_attitude_error_ends_the_episode_as_lost_track():
    env = gym.make("quad_env/Flip-v1", max_attitude_error=0.3)
    env.reset(seed=0)
    for _ in range(300):
        _, _, term, _, info = env.step(np.full(4, P.hover_action))  # ignores the flip
        if term:
            break
    theta = rotations.geodesic_angle(info["state"][6:10], info["reference"]["q"])
    assert term and info["lost_track"] and not info["crashed"] and theta > 0.3
    assert info["reward_crash"] == -100.0
    with pytest.raises(ValueError, match="max_attitude_error must be in"):
        gym.make("quad_env/Flip-v1", max_attitude_error=4.0)
