"""Sensor and actuator imperfections: latencies exact, noise statistics, the truth untouched."""

import gymnasium as gym
import numpy as np
import pytest

from quad_env import OBS, QuadrotorParams, SensorModel, dynamics, rotations

P = QuadrotorParams()


def actions(n, seed=0, spread=0.05):
    return P.hover_action + np.random.default_rng(seed).uniform(-spread, spread, size=(n, 4))


def run(steps, seed=0, spread=0.05, **kwargs):
    env = gym.make("quad_env/Hover-v1", max_episode_steps=5000, **kwargs)
    obs, info = env.reset(seed=seed, options={"state": dynamics.hover_state(P, 10.0)})
    out = [(obs, info["state"], 0.0)]
    for a in actions(steps, spread=spread):
        obs, r, term, _, info = env.step(a)
        assert not term
        out.append((obs, info["state"], r))
    return out


def test_observation_delay_shows_the_measurements_of_k_steps_ago():
    plain = run(60)
    late = run(60, sensors={"observation_delay": 3})
    for k in range(60):
        seen = OBS.get(late[k][0], "pos")
        np.testing.assert_array_equal(seen, OBS.get(plain[max(k - 3, 0)][0], "pos"))
        np.testing.assert_array_equal(late[k][1], plain[k][1])  # the truth is not late
        # the reference part is current
        np.testing.assert_array_equal(
            late[k][0][OBS.slices["q_ref"]], plain[k][0][OBS.slices["q_ref"]]
        )
    # the rotation error stays consistent with the (late) attitude shown and the current reference
    obs = late[40][0]
    d = rotations.quat_mul(rotations.quat_conj(OBS.get(obs, "q_ref")), OBS.get(obs, "q"))
    np.testing.assert_allclose(OBS.get(obs, "rot_err"), rotations.quat_log(d), atol=1e-5)


def test_action_delay_applies_each_command_k_steps_late():
    env = gym.make("quad_env/Hover-v1", max_episode_steps=1000, sensors={"action_delay": 2})
    ref = gym.make("quad_env/Hover-v1", max_episode_steps=1000)
    start = {"state": dynamics.hover_state(P, 10.0)}
    env.reset(seed=0, options=start)
    ref.reset(seed=0, options=start)
    a = actions(50)
    shifted = np.concatenate([np.full((2, 4), P.hover_action), a[:-2]])
    for k in range(50):
        _, _, _, _, info = env.step(a[k])
        _, _, _, _, info_ref = ref.step(shifted[k])
        np.testing.assert_array_equal(info["state"], info_ref["state"])


def test_measurement_noise_has_its_standard_deviations_and_leaves_the_truth():
    model = SensorModel(
        attitude_noise=0.02, velocity_noise=0.1, position_noise=0.05, rotor_noise=0.01
    )
    noisy = run(2000, spread=0.0, sensors=model)  # hovering: the truth holds still
    plain = run(2000, spread=0.0)
    for (_, s, r), (_, s0, r0) in zip(noisy, plain, strict=True):
        np.testing.assert_array_equal(s, s0)  # info["state"] is the truth
        assert r == r0  # and so is the reward
    obs = np.array([o for o, _, _ in noisy])
    truth = np.array([s for _, s, _ in noisy])
    # each component of N(0, σ²): the sample std within 5 % (2000 samples: error ~1.6 %)
    dv = OBS.get(obs, "vel") - truth[:, 3:6]
    dp = OBS.get(obs, "pos") - truth[:, 0:3]
    drot = OBS.get(obs, "rotor") - truth[:, 13:17] / P.omega_max
    for err, sigma in ((dv, 0.1), (dp, 0.05), (drot, 0.01)):
        assert err.std(axis=0) == pytest.approx(np.full(err.shape[1], sigma), rel=0.05)
    # a rotation of N(0, σ² I) rotation vector: mean squared angle 3σ²
    angle = rotations.geodesic_angle(OBS.get(obs, "q"), truth[:, 6:10])
    assert np.sqrt(np.mean(angle**2)) == pytest.approx(np.sqrt(3) * 0.02, rel=0.05)


def test_gyro_bias_walks_with_variance_sigma_squared_t():
    n, steps, walk = 400, 100, 0.2  # 1 s of walk, σ_b = 0.2 rad/s/√s
    venv = gym.make_vec("quad_env/Hover-v1", num_envs=n, vectorization_mode="vector_entry_point",
                        max_tilt=0.0, max_rate=0.0, sensors={"gyro_bias_walk": walk})  # fmt: skip
    obs, _ = venv.reset(seed=0)
    for _ in range(steps):
        obs, _, _, _, info = venv.step(np.full((n, 4), P.hover_action))
    bias = OBS.get(obs, "omega") - info["state"][:, 10:13]
    # after T = 1 s each component is N(0, σ_b² T): sample std within 10 % (n = 400: ~3.5 %)
    assert bias.std(axis=0) == pytest.approx(np.full(3, walk * np.sqrt(steps * 0.01)), rel=0.1)


@pytest.mark.parametrize(
    ("sensors", "match"),
    [
        ({"observation_delay": -1}, r"sensors.observation_delay must be an integer in \[0, 100\]"),
        ({"observation_delay": (3, 1)}, "low <= high"),
        ({"action_delay": 1.5}, "sensors.action_delay must be an integer"),
        ({"attitude_noise": "high"}, "sensors.attitude_noise must be a finite number"),
        ({"wind": 3}, r"sensors: unknown field\(s\) \['wind'\]"),
        (3, "sensors must be a quad_env.SensorModel"),
    ],
)
def test_bad_sensor_models_raise(sensors, match):
    with pytest.raises(ValueError, match=match):
        gym.make("quad_env/Hover-v1", sensors=sensors)


def test_drawn_delays_are_uniform_per_episode_and_each_delays_by_its_draw():
    """observation_delay=(0, 3): each sub-env's episode draws its delay; the observed
    position equals the true one of exactly that many steps before."""
    n, steps = 64, 12
    venv = gym.make_vec(
        "quad_env/Hover-v1",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        sensors={"observation_delay": (0, 3), "action_delay": (1, 2)},
    )
    venv.reset(seed=1)
    sensors = venv.unwrapped.pipeline.sensors
    delays = sensors.obs_delay.copy()
    assert set(delays.tolist()) == {0, 1, 2, 3}
    assert set(sensors.act_delay.tolist()) == {1, 2}
    truth, seen = [], []
    for k in range(steps):
        obs, _, _, _, info = venv.step(actions(n, seed=k, spread=0.3))
        truth.append(info["state"][:, 0:3].copy())
        seen.append(OBS.get(obs, "pos").astype(float))
    truth, seen = np.array(truth), np.array(seen)
    for i in range(n):
        d = delays[i]
        np.testing.assert_allclose(seen[-1, i], truth[-1 - d, i], atol=1e-6)
