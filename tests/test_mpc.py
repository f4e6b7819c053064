"""The nonlinear MPC baseline: its model against the plant's integration, closed loops, errors."""

import gymnasium as gym
import numpy as np
import pytest

import controllers
from controllers.mpc import MPC_Q, MPC_RATE, MPC_ROTOR, MPC_VZ, MPC_Z, MPCController, MPCWeights
from controllers.rollout import rollout
from quad_env import OBS, QuadrotorParams, dynamics, rotations
from quad_env.envs.flip import flip_completed

P = QuadrotorParams()


@pytest.fixture(scope="module")
def mpc_full():
    return MPCController(params=P, plant="full", horizon=0.2)


@pytest.mark.parametrize("motor", [True, False])
def test_model_step_matches_a_fine_integration_of_the_plant(motor):
    ctrl = MPCController(params=P, plant="full" if motor else "ideal", horizon=0.02)
    step = ctrl.model()
    rng = np.random.default_rng(3)
    worst = np.zeros(3)
    for _ in range(50):
        s = dynamics.hover_state(P, 2.0)
        s[6:10] = rotations.quat_exp(rng.normal(size=3))
        s[10:13] = rng.uniform(-10, 10, 3)
        s[5] = rng.uniform(-2, 2)
        s[13:] = rng.uniform(0.2, 1.0, 4) * P.omega_max
        u = rng.uniform(0, 1, 4)
        after = dynamics.integrate(s, P.omega_max * u, P, 0.01, 50, motor=motor)
        x = np.r_[s[6:10], s[10:13], s[2], s[5], s[13:] / P.omega_max][: ctrl.nx]
        y = np.asarray(step(x, u)).ravel()
        worst = np.maximum(
            worst,
            [
                np.abs(y[MPC_RATE] - after[10:13]).max(),
                np.abs(y[MPC_VZ] - after[5]) + np.abs(y[MPC_Z] - after[2]),
                np.abs(rotations.geodesic_angle(y[MPC_Q] / np.linalg.norm(y[MPC_Q]), after[6:10])),
            ],
        )
        if motor:
            # one RK4 step of the lag: |1 − h/τ + … − e^{−h/τ}| = 2.8e-4 of the command step
            np.testing.assert_allclose(y[MPC_ROTOR], after[13:] / P.omega_max, atol=3e-4)
    print(f"one-step model error (rate rad/s, vertical m/s + m, attitude rad): {worst}")
    # one RK4 step against 50, measured: with the motor lag 2.2e-3 rad/s, 1.2e-4, 6.4e-5 rad
    # (the lag's h/τ = 0.5 dominates); rotors following the command 1.2e-6, 4e-7, 4.5e-7
    bound = [1e-2, 5e-4, 3e-4] if motor else [5e-6, 2e-6, 2e-6]
    assert np.all(worst < bound)


def test_levels_a_tilted_vehicle_and_holds_altitude(mpc_full):
    env = gym.make("quad_env/Hover-v1", max_episode_steps=150)
    x0 = dynamics.hover_state(P, 2.5)
    x0[6:10] = rotations.quat_exp(np.radians(30.0) * np.array([1.0, 1.0, 0.0]) / np.sqrt(2))
    (tr,) = rollout(env, mpc_full, [0], [x0])
    err = np.degrees(rotations.geodesic_angle(tr.state[:, 6:10], tr.q_ref))
    print(
        f"error after 0.5 s {err[50]:.3f}°, final {err[-1]:.4f}°, altitude {tr.state[-1, 2]:.3f} m"
    )
    assert not tr.failed and err[50] < 1.0 and err[-1] < 0.05  # measured 0.04° and 0.000°
    assert abs(tr.state[-1, 2] - 2.5) < 0.05


@pytest.mark.slow
def test_completes_the_planned_flip_and_warm_starts(mpc_full):
    env = gym.make("quad_env/Flip-v1", reference="planned")
    (tr,) = rollout(env, mpc_full, [0])
    err = np.degrees(rotations.geodesic_angle(tr.state[:, 6:10], tr.q_ref))
    rms = float(np.sqrt(np.mean(err**2)))
    print(f"planned 1 s roll: RMS {rms:.3f}°, altitude loss {2.5 - tr.state[:, 2].min():.3f} m")
    assert not tr.failed and flip_completed(tr.state[:, 6:10], "x", 1)
    assert rms < 2.0 and 2.5 - tr.state[:, 2].min() < 0.05  # measured 0.6° and 0.000 m
    # mid-flip, a solve warm-started from the shifted solution needs fewer IPOPT iterations
    # than the same decision from cold (hover guess)
    obs, _ = env.reset(seed=0)
    mpc_full.reset()
    for _ in range(70):  # 0.2 s into the roll
        obs = env.step(mpc_full.predict(obs)[0])[0]
    mpc_full.predict(obs)
    warm = mpc_full.last_diagnostics["iterations"]
    cold = MPCController(params=P, plant="full", horizon=0.2)
    cold.predict(obs)
    print(f"IPOPT iterations mid-flip: warm {warm}, cold {cold.last_diagnostics['iterations']}")
    assert warm < cold.last_diagnostics["iterations"]


def test_the_horizon_reference_extrapolates_the_observed_one():
    ctrl = MPCController(params=P, plant="ideal", horizon=0.05)
    obs = OBS.pack(
        q_ref=np.array([1.0, 0.0, 0.0, 0.0]),
        omega_ref=np.array([2.0, 0.0, 0.0]),
        domega_ref=np.array([10.0, 0.0, 0.0]),
        z_ref=np.array([2.5]),
        vz_ref=np.array([1.0]),
        az_ref=np.array([-2.0]),
    )
    q_r, rate_r, z_r = ctrl.horizon_reference(obs)
    t = 0.05
    angle = 2.0 * t + 0.5 * 10.0 * t**2  # constant angular acceleration about x
    np.testing.assert_allclose(q_r[:, -1], [np.cos(angle / 2), np.sin(angle / 2), 0, 0], atol=1e-6)
    np.testing.assert_allclose(rate_r[:, -1], [2.0 + 10.0 * t, 0, 0], atol=1e-5)
    np.testing.assert_allclose(z_r[:, -1], [2.5 + t - t**2, 1.0 - 2.0 * t], atol=1e-6)


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="horizon must be at least 2 control periods"):
        MPCController(horizon=0.01)
    with pytest.raises(ValueError, match="unknown plant"):
        MPCController(plant="wet")
    with pytest.raises(ValueError, match=r"MPCWeights\.attitude"):
        MPCWeights(attitude=-1.0)
    ctrl = controllers.make("mpc", gym.make("quad_env/Hover-v1"), horizon=0.05)
    with pytest.raises(ValueError, match="NaN or inf"):
        ctrl.predict(np.full(OBS.dim, np.nan))
