"""A trained policy acting through the delay predictor (the classical controllers' own)."""

import gymnasium as gym
import numpy as np

import controllers
from controllers.estimation.motor_lag import MotorLagObserver
from controllers.rollout import rollout
from evaluate.runner import episode_result
from evaluate.scenarios import DRAG_VEHICLE, SCENARIOS
from quad_env import QuadrotorParams
from quad_env.envs.flip import flip_completed

RAW = MotorLagObserver(enabled=False)


def test_the_predictor_uses_the_vehicle_the_policy_trained_for_or_the_envs():
    alone = controllers.shipped_path("ppo-general")
    from controllers.sb3 import SB3Controller

    # its metadata's env_kwargs: the paper's vehicle with rotor drag (rounded to 3 digits)
    assert SB3Controller(alone).params == QuadrotorParams(
        rotor_drag_xy=1.33e-4, rotor_drag_z=9.8e-5
    )
    crazyflie = gym.make("quad_env/Flip-v1", params="crazyflie")
    ctrl = controllers.make("ppo-general", crazyflie)
    assert ctrl.params == QuadrotorParams.preset("crazyflie")
    assert ctrl.stateful and not controllers.make("ppo", crazyflie, latency=RAW).stateful


def test_without_latency_the_policy_acts_as_it_was_trained():
    # nominal vehicle, no latency: no delay is found and the rotors are nominal, so the
    # predictor passes every observation and command unchanged (measured: identical)
    env = gym.make("quad_env/Flip-v1", params=DRAG_VEHICLE)
    (on,) = rollout(env, controllers.make("ppo-general", env), [3])
    (off,) = rollout(env, controllers.make("ppo-general", env, latency=RAW), [3])
    assert len(on.t) == len(off.t) == 300
    assert np.abs(on.action - off.action).max() < 1e-6


def test_the_predictor_carries_the_policy_over_the_wide_vehicles_and_latencies():
    # robust-wide-planned-flip's first 100 vehicles (mass and inertia ±40 %, motor τ 0.5–4×,
    # 0–2 steps of each latency; the policy trained on ±25 %, ≤ 2.5×, ≤ 1 step)
    sc = SCENARIOS["robust-wide-planned-flip"]
    seeds = list(range(100))
    done = {}
    for name, latency in (("raw", RAW), ("predicted", None)):
        env = gym.make_vec(
            sc.env_id,
            num_envs=len(seeds),
            vectorization_mode="vector_entry_point",
            max_episode_steps=sc.episode_steps,
            **sc.env_kwargs,
        )
        ctrl = controllers.make("ppo-general", env, latency=latency)
        trs = rollout(env, ctrl, seeds, [sc.initial_state(s) for s in seeds])
        done[name] = sum(episode_result(sc, "full", tr)["success"] for tr in trs)
    print(f"flips completed of 100: {done}")
    # measured: raw 63, predicted 100 (on 1,000 vehicles 65 % and 100 %)
    assert done["raw"] <= 80
    assert done["predicted"] >= 95


def test_rotors_faster_than_it_trained_on_are_eased_to_the_lag_the_policy_learnt():
    # the ideal plant's rotors follow the command at once; the policy, trained on rotors with
    # the nominal 0.02 s lag, overdrives them and misses the flip unless its commands are
    # eased so that the rotors respond as the nominal ones (measured: 0/5 alone, 5/5 eased)
    env = gym.make("quad_env/Flip-v1", plant="ideal")
    done = {}
    for name, latency in (("alone", RAW), ("eased", None)):
        trs = rollout(env, controllers.make("ppo-general", env, latency=latency), range(5))
        done[name] = sum(
            (not tr.failed) and flip_completed(tr.state[:, 6:10], "x", 1) for tr in trs
        )
    print(f"1 s roll on the ideal plant, of 5: {done}")
    assert done == {"alone": 0, "eased": 5}
