"""Every controller: non-finite observations, batch-size changes and the env's nominal vehicle."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.evaluation import evaluate_policy

import controllers
import quad_env
from quad_env import OBS, QuadrotorParams

NAMES = ("tabulated", "geometric", "pid", "hover", "ppo", "ppo-general")


def make(name, env):
    return controllers.make(name, env, **({"progress": False} if name == "tabulated" else {}))


@pytest.mark.parametrize("name", NAMES)
def test_non_finite_observation_raises_and_keeps_the_state(name):
    env = gym.make("quad_env/Flip-v1")
    ctrl = make(name, env)
    obs, _ = env.reset(seed=0)
    for _ in range(30):
        obs, *_ = env.step(ctrl.predict(obs)[0])
    bad = obs.copy()
    bad[OBS.slices["omega"].start + 1] = np.nan
    clone = make(name, env)
    clone_obs, _ = env.reset(seed=0)
    for _ in range(30):
        clone_obs, *_ = env.step(clone.predict(clone_obs)[0])
    with pytest.raises(
        ValueError, match=r"row\(s\) \[0\] contain NaN or inf in field\(s\) \['omega'\]"
    ):
        ctrl.predict(bad)
    with pytest.raises(ValueError, match="NaN or inf"):
        ctrl.predict(np.where(np.arange(OBS.dim) == 3, np.inf, obs))
    # the failed calls changed nothing: both continue alike
    np.testing.assert_array_equal(ctrl.predict(obs)[0], clone.predict(clone_obs)[0])


@pytest.mark.parametrize("name", ("tabulated", "pid"))
def test_batch_size_change_mid_episode_is_refused_and_allowed_at_episode_starts(name):
    venv = gym.make_vec("quad_env/Hover-v1", num_envs=3, vectorization_mode="vector_entry_point")
    ctrl = make(name, venv)
    obs, _ = venv.reset(seed=0)
    for _ in range(5):
        obs, *_ = venv.step(ctrl.predict(obs)[0])
    with pytest.raises(ValueError, match=r"holds the state of 3 running episode\(s\)"):
        ctrl.predict(obs[1])
    ctrl.predict(obs[1], episode_start=np.array([True]))  # a new episode: fine
    ctrl.reset()
    ctrl.predict(obs)
    with pytest.raises(ValueError, match="episode_start must have one flag per observation"):
        ctrl.predict(obs, episode_start=np.array([True, False]))


@pytest.mark.parametrize("name", ("tabulated", "geometric", "pid"))
def test_evaluate_policy_on_a_vector_env_then_a_single_env(name):
    venv = gym.make_vec("quad_env/Hover-v1", num_envs=2, vectorization_mode="vector_entry_point")
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    def short():
        return Monitor(gym.make("quad_env/Hover-v1", max_episode_steps=50))

    ctrl = make(name, venv)
    single, many = DummyVecEnv([short]), DummyVecEnv([short, short])
    r2, _ = evaluate_policy(ctrl, many, n_eval_episodes=2)
    r1, _ = evaluate_policy(ctrl, single, n_eval_episodes=1)
    assert r1 > 30 and r2 > 30  # 50 steps near 1 each: the controller flew


def test_make_reads_the_nominal_vehicle_of_any_vector_env_or_refuses():
    heavy = QuadrotorParams().replace(mass=0.6)
    sync = gym.make_vec(
        "quad_env/Hover-v1", 2, vectorization_mode="sync", params=heavy, plant="ideal"
    )
    native = gym.make_vec(
        "quad_env/Hover-v1", 2, vectorization_mode="vector_entry_point", params=heavy
    )
    assert controllers.env_model(sync) == (heavy, "ideal")
    assert controllers.env_model(native) == (heavy, "full")
    for name in ("geometric", "pid", "hover"):
        assert controllers.make(name, sync).params == heavy
    tab = controllers.make("tabulated", sync, progress=False)
    assert tab.params == heavy and tab.plant == "ideal"
    with pytest.raises(ValueError, match="cannot read the nominal vehicle from CartPoleEnv"):
        controllers.make("pid", gym.make("CartPole-v1"))
    assert controllers.make("pid").params == QuadrotorParams()  # no env: the paper's vehicle
    mixed = gym.vector.SyncVectorEnv(
        [lambda: gym.make("quad_env/Hover-v1"), lambda: gym.make("quad_env/Hover-v1", params=heavy)]
    )
    with pytest.raises(ValueError, match="different nominal vehicles"):
        controllers.make("geometric", mixed)
    assert quad_env  # registered
