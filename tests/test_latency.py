"""Latency and motor-lag estimation, and the decisions made for the predicted state."""

import gymnasium as gym
import numpy as np
import pytest

import controllers
from controllers.estimation.latency import DelayPredictor
from controllers.estimation.motor_lag import M_DELAY, M_RESPONSE, MAX_DELAY, MotorLagObserver
from controllers.rollout import rollout
from quad_env import OBS, QuadrotorParams, rotations
from quad_env.envs.flip import flip_completed
from quad_env.sim.dynamics import QUAT

P = QuadrotorParams()


def flip_env(obs_delay, act_delay, tau_factor=1.0, **kwargs):
    return gym.make(
        "quad_env/Flip-v1",
        sensors={"observation_delay": obs_delay, "action_delay": act_delay},
        randomize={"motor_tau": (tau_factor, tau_factor)},
        **kwargs,
    )


@pytest.mark.parametrize("name", ["tabulated", "geometric"])
@pytest.mark.parametrize(
    ("obs_delay", "act_delay", "factor"),
    [(0, 0, 1.0), (1, 0, 2.0), (1, 1, 0.5), (2, 1, 1.5), (2, 2, 4.0)],
)
def test_the_delay_and_the_lag_are_estimated(name, obs_delay, act_delay, factor):
    env = flip_env(obs_delay, act_delay, factor)
    kwargs = {"progress": False} if name == "tabulated" else {}
    ctrl = controllers.make(name, env, **kwargs)
    rollout(env, ctrl, [0])
    state = ctrl.row_state["motor"][0] if name == "tabulated" else ctrl.latency.states[0]
    b_true = 1 - np.exp(-0.01 / (factor * P.motor_tau))  # closed form of the first-order lag
    print(f"{name} {obs_delay}+{act_delay}, τ×{factor}: d̂ {state[-1]:.0f}, b̂ {state[-2]:.5f}")
    assert state[-1] == obs_delay + act_delay
    assert state[-2] == pytest.approx(b_true, rel=0.01)  # measured within 2e-5 (or = b_m)


def prediction_errors(env):
    """Largest gap between the observation predicted at step k and the one the env shows at
    k + 2, per field, over a roll flown by the geometric law on the predictions."""
    pred = DelayPredictor(P)
    ctrl = controllers.make("geometric", env, latency=MotorLagObserver(enabled=False))
    obs, _ = env.reset(seed=0)
    seen, shown = [], []
    for _ in range(100):  # into the roll (it starts at 0.5 s)
        ahead = pred.observe(obs[None])
        action = pred.send(ctrl.predict(ahead)[0], ahead)[0]
        seen.append(ahead[0])
        shown.append(obs.copy())
        obs = env.step(action)[0]
    assert pred.delay[0] == 2
    errors = {
        f: max(np.abs(OBS.get(seen[k], f) - OBS.get(shown[k + 2], f)).max() for k in range(60, 98))
        for f in ("omega", "vel", "q", "rotor", "rot_err")
    }
    print(f"largest prediction error over the roll: {errors}")
    return errors


def test_prediction_ahead_is_the_future_observation_of_the_nominal_vehicle():
    # no model error, 2 steps of delay: the observation predicted at k is what the env
    # shows at k + 2 (the geometric law decides on it; its own predictor is off)
    errors = prediction_errors(flip_env(1, 1))
    # measured: Ω 6.5e-5 rad/s, v 2e-6 m/s, q 6.5e-7, rotors 7e-6 (the env integrates 4 RK4
    # steps per period, the predictor 2), rotation error 2.5e-4 rad (the reference is
    # extrapolated at constant angular acceleration, the paper's has a jerk)
    assert errors["omega"] < 3e-4 and errors["vel"] < 1e-5 and errors["q"] < 3e-6
    assert errors["rotor"] < 3e-5 and errors["rot_err"] < 1e-3


def test_prediction_of_rotors_without_lag_stays_finite():
    # the ideal plant's rotors follow the command at once (b̂ = 1): a lag of τ → 0 is stiff,
    # and RK4 at TS/2 gave Ω errors of 4e9 rad/s; τ̂ >= TS/8 integrated in steps of τ̂
    errors = prediction_errors(
        gym.make(
            "quad_env/Flip-v1", plant="ideal", sensors={"observation_delay": 1, "action_delay": 1}
        )
    )
    # measured: Ω 0.084 rad/s (of up to ~10 rad/s in the roll), v 8.7e-3 m/s, q 5.8e-4,
    # rotors 1.1e-4, rotation error 9.6e-4 rad: the rotors modelled 1.25 ms slow
    assert errors["omega"] < 0.3 and errors["vel"] < 0.03 and errors["q"] < 2e-3
    assert errors["rotor"] < 5e-4 and errors["rot_err"] < 3e-3


@pytest.mark.parametrize("name", ["tabulated", "geometric", "pid"])
def test_two_steps_of_latency_are_compensated(name):
    env = flip_env(1, 1, max_episode_steps=350)
    kwargs = {"progress": False} if name == "tabulated" else {}
    results = {}
    for compensate in (False, True):
        observer = MotorLagObserver(compensate_delay=compensate)
        key = "motor_observer" if name == "tabulated" else "latency"
        ctrl = controllers.make(name, env, **kwargs, **{key: observer})
        (tr,) = rollout(env, ctrl, [0])
        ok = not tr.failed and flip_completed(tr.state[:, 6:10], "x", 1)
        results[compensate] = (ok, float(2.5 - tr.state[:, 2].min()))
    print(f"{name}: (flip completed, altitude loss m) without / with compensation {results}")
    # measured: without, every controller falls (2.50–2.54 m, the ground); with, 1.55–1.60 m
    assert not results[False][0] and results[False][1] > 2.4
    assert results[True][0] and results[True][1] < 2.0


@pytest.mark.parametrize("slow_faster", [False, True])
def test_commands_to_faster_rotors_are_eased_only_when_asked(slow_faster):
    # rows: rotors without lag (b̂ = 1), nominal ones, rotors twice as slow; the command asks
    # every rotor from 0.5 to 0.7 of ω_max (the slow ones' sped-up command, 0.85, unclipped).
    # A rotor of response b then reaches r + b (c_sent − r); the nominal one r + b_m (c − r)
    # (closed form of the lag)
    from controllers.estimation.motor_lag import M_RESPONSE, model_response

    pred = DelayPredictor(P, slow_faster=slow_faster)
    pred.allocate(3)
    b_m = model_response(P.motor_tau)
    b = np.array([1.0, b_m, model_response(2 * P.motor_tau)])
    pred.states[:, M_RESPONSE] = b
    seen = np.zeros((3, OBS.dim))
    seen[:, OBS.slices["rotor"]] = 0.5
    sent = (pred.send(np.full((3, 4), 2 * 0.7 - 1), seen) + 1) / 2
    reached = 0.5 + b[:, None] * (sent - 0.5)
    nominal = 0.5 + b_m * 0.2
    np.testing.assert_allclose(reached[1:], nominal, rtol=1e-6)  # slower: always sped up
    if slow_faster:
        np.testing.assert_allclose(reached[0], nominal, rtol=1e-6)
    else:
        np.testing.assert_allclose(sent[0], 0.7, rtol=1e-6)  # left as it is


def test_commands_are_shaped_to_the_target_lag():
    # rows: rotors of the modelled response, and rotors twice as slow; the controller asks
    # 0.5 → 0.55 of ω_max (unclipped after shaping). With target_tau = τ_m / 3 each row's
    # rotors then reach r + b_t (c − r) after one period, b_t = 1 − e^{−Ts/τ_t} (closed form)
    from controllers.estimation.motor_lag import M_RESPONSE, model_response

    pred = DelayPredictor(P, target_tau=P.motor_tau / 3)
    pred.allocate(2)
    b = np.array([model_response(P.motor_tau), model_response(2 * P.motor_tau)])
    pred.states[:, M_RESPONSE] = b
    seen = np.zeros((2, OBS.dim))
    seen[:, OBS.slices["rotor"]] = 0.5
    sent = (pred.send(np.full((2, 4), 2 * 0.55 - 1), seen).astype(float) + 1) / 2
    reached = 0.5 + b[:, None] * (sent - 0.5)
    np.testing.assert_allclose(reached, 0.5 + model_response(P.motor_tau / 3) * 0.05, rtol=1e-5)
    # a target slower than the rotors leaves the faster rotors' commands as they are
    slow = DelayPredictor(P, target_tau=3 * P.motor_tau)
    np.testing.assert_allclose(
        (slow.send(np.full((1, 4), 0.1), seen[:1]).astype(float) + 1) / 2, 0.55, rtol=1e-6
    )
    # target_tau = 0 inverts the lag: both rows reach the command itself after one period
    deadbeat = DelayPredictor(P, target_tau=0.0)
    deadbeat.allocate(2)
    deadbeat.states[:, M_RESPONSE] = b
    sent = (deadbeat.send(np.full((2, 4), 2 * 0.55 - 1), seen).astype(float) + 1) / 2
    np.testing.assert_allclose(0.5 + b[:, None] * (sent - 0.5), 0.55, rtol=1e-5)
    for bad in (-0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="target_tau must be a time constant"):
            DelayPredictor(P, target_tau=bad)


@pytest.mark.parametrize("name", ["geometric", "pid"])
@pytest.mark.parametrize(("rotor_tau", "loss"), [(None, 1.2), (0.0, 0.08)])
def test_slow_rotors_are_driven_like_the_tuned_ones_on_a_limit_flip(name, rotor_tau, loss):
    # The Crazyflie's motors (τ = 0.072 s) are 3.6× slower than the paper vehicle's the gains
    # were tuned on. Its planned 720° roll at 1.1× its own limit (0.77 s): without lag shaping
    # both laws fell to the ground (2.5 m) at every duration up to 1.5 s; shaped to respond
    # like the tuned 0.02 s motors (the default) they complete it on every seed, losing at
    # most 0.38 m (geometric) / 0.33 m (PID) on 10 seeds; with the lag inverted
    # (rotor_tau=0) 0.015 m for both.
    env = gym.make_vec(
        "quad_env/Flip-v1", num_envs=3, vectorization_mode="vector_entry_point",
        params="crazyflie", reference="planned", n_flips=2, flip_duration=0.77,
    )  # fmt: skip
    ctrl = controllers.make(name, env, **({} if rotor_tau is None else {"rotor_tau": rotor_tau}))
    for tr in rollout(env, ctrl, [0, 1, 2]):
        errors = np.degrees(rotations.geodesic_angle(tr.state[:, QUAT], tr.q_ref))
        assert not tr.failed and flip_completed(tr.state[:, QUAT], "x", 2)
        assert errors[-1] < 1.0
        assert tr.z_start - tr.state[:, 2].min() < loss


@pytest.mark.parametrize("name", ["geometric", "pid"])
def test_inverting_the_rotor_lag_follows_the_shortest_planned_roll_closer(name):
    # The planner's shortest roll of the paper's vehicle (0.41 s, 1.04× its limit): shaped to
    # respond like their own 0.02 s motors (the default) the laws trail the plan's boost and
    # overshoot its stop (RMS 16.4° / 16.2° on this seed, 83° at worst); with the lag
    # inverted (rotor_tau=0), 5.6° / 5.5°.
    env = gym.make("quad_env/Flip-v1", reference="planned", flip_duration=0.41)
    rms = {}
    for tau in (None, 0.0):
        ctrl = controllers.make(name, env, **({} if tau is None else {"rotor_tau": tau}))
        (tr,) = rollout(env, ctrl, [0])
        errors = rotations.geodesic_angle(tr.state[:, QUAT], tr.q_ref)
        assert not tr.failed and flip_completed(tr.state[:, QUAT], "x", 1)
        rms[tau] = float(np.degrees(np.sqrt(np.mean(errors**2))))
    print(f"{name}: RMS {rms[0.0]:.2f}° inverted, {rms[None]:.2f}° as 0.02 s motors")
    assert rms[0.0] < 0.5 * rms[None]


def test_a_rows_prediction_does_not_depend_on_the_rows_beside_it():
    # each row is integrated with the RK4 substeps of its own estimated rotor lag: fast rotors
    # beside slow ones (5 substeps against 2) leave the slow row's prediction as it is alone
    params = QuadrotorParams()
    env = gym.make("quad_env/Flip-v1")
    obs = np.stack([env.reset(seed=seed)[0] for seed in (0, 1, 2)])
    sent = np.random.default_rng(0).uniform(0.3, 0.7, (3, MAX_DELAY + 1, 4))
    batch = DelayPredictor(params)
    batch.allocate(3)
    batch.states[:, M_DELAY] = (2, 3, 1)
    batch.states[:, M_RESPONSE] = (0.2, 0.95, 0.5)
    batch.sent[:] = sent
    states = batch.states.copy()
    together = batch.observe(obs)
    for i in range(3):
        alone = DelayPredictor(params)
        alone.states[0], alone.sent[0] = states[i], sent[i]
        assert np.array_equal(alone.observe(obs[i : i + 1])[0], together[i])
    assert not np.array_equal(together, obs)  # it predicted


@pytest.mark.parametrize("name", ["tabulated", "geometric"])
def test_a_copied_controller_estimates_and_decides_as_the_original(name):
    """A deep copy mid-flight (as a worker or a checkpoint makes one) keeps its estimator's
    rows as one array: the copy's delay and lag estimates move with its own observations."""
    import copy

    env = flip_env(1, 1, 2.0)
    kwargs = {"progress": False} if name == "tabulated" else {}
    ctrl = controllers.make(name, env, **kwargs)
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    for _ in range(5):  # before the estimate has settled
        obs = env.step(ctrl.predict(obs)[0])[0]
    twin = copy.deepcopy(ctrl)
    a, b = [], []
    for _ in range(80):
        a.append(ctrl.predict(obs)[0])
        b.append(twin.predict(obs)[0])
        obs = env.step(a[-1])[0]
    assert np.array_equal(np.array(a), np.array(b))
    rows = ctrl.row_state["motor"] if name == "tabulated" else ctrl.latency.states
    copied = twin.row_state["motor"] if name == "tabulated" else twin.latency.states
    assert rows[0, M_DELAY] == 2 and np.array_equal(rows, copied)
