"""Teacher–student distillation (``python -m train --teacher``): the student learns to act as
the teacher does, and then flies alone."""

import json

import gymnasium as gym
import numpy as np
import pytest

import controllers
from controllers.estimation.motor_lag import MotorLagObserver
from train.__main__ import main
from train.distill import flown

QUICK = [
    "--n-envs", "8", "--eval-episodes", "1", "--final-episodes", "2", "--tensorboard", "false",
    "--progress", "false", "--teacher", "geometric", "--teacher-epochs", "8",
]  # fmt: skip


def _teacher_flight(seed: int, steps: int = 120) -> tuple[np.ndarray, np.ndarray]:
    """Observations of a paper flip flown by the geometric controller, and its actions."""
    env = gym.make_vec("quad_env/Flip-v1", num_envs=4, vectorization_mode="vector_entry_point")
    teacher = controllers.make("geometric", env)
    obs, _ = env.reset(seed=seed)
    seen, acts = [], []
    for _ in range(steps):
        a, _ = teacher.predict(obs)
        seen.append(obs)
        acts.append(a)
        obs, *_ = env.step(a)
    return np.concatenate(seen), np.concatenate(acts)


def _gap(name: str, seen: np.ndarray, acts: np.ndarray) -> float:
    env = gym.make("quad_env/Flip-v1")
    policy = controllers.make(name, env)
    mine, _ = policy.predict(seen)
    return float(np.mean((np.clip(mine, -1, 1) - acts) ** 2))


def test_the_student_acts_as_the_teacher_on_flights_it_never_saw(tmp_path):
    root = tmp_path / "runs"
    before = [*QUICK, "--teacher-steps", "8", "--teacher-rounds", "1", "--teacher-epochs", "1"]
    before += ["--total-timesteps", "0"]
    assert main([*before, "--output-dir", str(root), "--run-name", "b"]) == 0
    args = [*QUICK, "--teacher-steps", "12000", "--teacher-rounds", "2", "--total-timesteps", "0"]
    assert main([*args, "--output-dir", str(root), "--run-name", "a"]) == 0
    seen, acts = _teacher_flight(seed=987)  # other seeds than the training envs'
    untaught = _gap(f"alone:sb3:{root / 'b'}", seen, acts)
    taught = _gap(f"alone:sb3:{root / 'a'}", seen, acts)
    print(f"mean squared gap to the teacher: {taught:.4f} taught, {untaught:.4f} untaught")
    assert taught < 0.2 * untaught, (taught, untaught)
    meta = json.loads((root / "a" / "metadata.json").read_text())
    report = meta["distillation"]
    assert report["teacher"] == "geometric" and report["rounds"] == 2
    assert report["samples"] == 2 * report["steps_per_round"] == 2 * 12000
    assert meta["teacher"]["steps"] == 12000 and meta["num_timesteps"] == 0
    assert meta["wall_time_s"] >= report["wall_time_s"] > 0  # the teacher's time counts


def test_a_teacher_with_a_delay_predictor_is_told_what_was_flown():
    env = gym.make_vec("quad_env/Flip-v1", num_envs=3, vectorization_mode="vector_entry_point")
    teacher = controllers.make("geometric", env)
    obs, _ = env.reset(seed=0)
    teacher.predict(obs)
    flown_actions = np.array([[-1.0, 0.0, 0.5, 1.0], [0.2] * 4, [-0.4] * 4])
    flown(teacher, flown_actions)
    np.testing.assert_allclose(teacher.latency.sent[:, 0], (flown_actions + 1) / 2)


@pytest.mark.parametrize("name", ["alone:geometric", "alone:sb3"])
def test_alone_takes_a_learned_policy_only(name):
    with pytest.raises(ValueError, match="takes a learned policy"):
        controllers.make(name, gym.make("quad_env/Flip-v1"))


def test_a_shipped_policy_alone_acts_without_its_delay_predictor():
    env = gym.make("quad_env/Flip-v1")
    alone = controllers.make("alone:ppo", env)
    assert not alone.latency.observer.enabled
    assert controllers.make("ppo", env).latency.observer.enabled
    plain = controllers.make("ppo", env, latency=MotorLagObserver(enabled=False))
    obs, _ = env.reset(seed=4)
    np.testing.assert_array_equal(alone.predict(obs)[0], plain.predict(obs)[0])


@pytest.mark.slow
def test_a_student_of_the_geometric_controller_flips_alone(tmp_path):
    """Behaviour cloning alone (no RL) of one minute's teacher data flies the paper's flip."""
    from evaluate.runner import Cell, fly
    from evaluate.scenarios import SCENARIOS

    root = tmp_path / "runs"
    args = [*QUICK, "--n-envs", "16", "--teacher-steps", "64000", "--teacher-rounds", "1"]
    args += ["--teacher-epochs", "20", "--total-timesteps", "0"]
    assert main([*args, "--output-dir", str(root), "--run-name", "s"]) == 0
    cell = Cell(f"alone:sb3:{root / 's'}", "paper-flip", tuple(range(20)), "full")
    results = fly(cell, SCENARIOS["paper-flip"])
    assert np.mean([r.metrics["success"] for r in results]) >= 0.95
    # the teacher's own RMS error on this flip is 0.19° (docs/results); the student's 0.24°
    assert np.mean([r.metrics["rms_error_deg"] for r in results]) < 1.0


def test_a_true_vehicle_teacher_is_built_for_each_envs_vehicle_of_its_episode():
    from stable_baselines3.common.vec_env import VecNormalize

    from train.distill import make_teacher
    from train.vec_env import QuadVecEnv

    venv = VecNormalize(
        QuadVecEnv("quad_env/Hover-v1", 3, seed=2, randomize={"family": {"mass": (0.03, 2.5)}})
    )
    teacher = make_teacher("geometric", venv, "true")
    native = venv.venv
    venv.reset()
    starts = np.ones(3, dtype=bool)
    built = []
    for step in range(400):  # episodes end and restart with other vehicles
        obs = native.observations.copy()
        actions, _ = teacher.predict(obs, episode_start=starts)
        for i in np.flatnonzero(starts):
            vehicle = native.venv.unwrapped.vehicles[i]
            assert teacher.rows[i].params == vehicle
            built.append(vehicle.mass)
            if step == 0:  # a fresh controller for that vehicle decides the same
                alone = controllers.make("geometric", None, params=vehicle)
                np.testing.assert_array_equal(actions[i], alone.predict(obs[i : i + 1])[0][0])
        _, _, starts, _ = venv.step(actions)
    assert len(set(built)) > 3  # new episodes, new vehicles
    masses = sorted(built)
    assert masses[0] < 0.3 and masses[-1] > 0.8, masses  # of every size


def test_a_true_vehicle_teacher_is_given_the_plans_feed_forward_for_its_vehicle():
    # a planned flip's feed-forward is made for the nominal vehicle: thrust m a and torque
    # J Ω̇_r − (J Ω_r) × Ω_r; for another vehicle it is m' a and J' Ω̇_r − (J' Ω_r) × Ω_r
    from quad_env import OBS, QuadrotorParams
    from train.distill import feedforward_for

    nominal = QuadrotorParams()
    env = gym.make("quad_env/Flip-v1", reference="planned")
    obs, _ = env.reset(seed=0)
    other = nominal.replace(mass=0.3, Ix=0.004, Iy=0.009, Iz=0.02)
    flying = 0
    for _ in range(120):
        obs, *_ = env.step(controllers.make("geometric", env).predict(obs[None])[0][0])
        rate, accel = OBS.get(obs, "omega_ref"), OBS.get(obs, "domega_ref")
        for vehicle in (nominal, other):
            j = np.array([vehicle.Ix, vehicle.Iy, vehicle.Iz])
            torque = j * accel - np.cross(j * rate, rate)
            seen = feedforward_for(obs, nominal, vehicle)
            assert seen.dtype == obs.dtype
            np.testing.assert_allclose(OBS.get(seen, "torque_ref"), torque, atol=1e-5)
            thrust = OBS.get(obs, "thrust_ref") * vehicle.mass / nominal.mass
            np.testing.assert_allclose(OBS.get(seen, "thrust_ref"), thrust, rtol=1e-6)
            rest = np.ones(OBS.dim, dtype=bool)
            rest[OBS.slices["torque_ref"]] = rest[OBS.slices["thrust_ref"]] = False
            np.testing.assert_array_equal(seen[rest], obs[rest])
        flying += bool(np.abs(rate).max() > 1.0)
        heavy = feedforward_for(obs, nominal, other.replace(mass=500.0, Ix=9.0, Iy=9.0, Iz=9.0))
        assert np.all((heavy >= OBS.low) & (heavy <= OBS.high))  # clipped as the env clips
    assert flying > 20  # the flip's rates, not only the hover before it
    # a task without a feed-forward (the paper's flip) is given none
    paper, _ = gym.make("quad_env/Flip-v1").reset(seed=0)
    assert not np.any(OBS.get(feedforward_for(paper, nominal, other), "torque_ref"))


def test_true_vehicle_teachers_of_the_family_hold_the_planned_altitude():
    # planned rolls over vehicles of every size (30 g to 2.5 kg), each flown by a geometric
    # controller for its own vehicle: given the plan's thrust for the paper's vehicle a light
    # one climbs away (measured here: mean |z − z_ref| 3.29 m, 95th percentile 16.8 m);
    # given the thrust for its own vehicle 0.035 m and 0.10 m
    from quad_env import OBS
    from train.distill import make_teacher
    from train.vec_env import QuadVecEnv

    family = {"family": {"mass": (0.03, 2.5)}}
    kwargs = {"weights": {"planned-roll": 1.0}, "randomize": family, "duration_step": 0.04}
    venv = QuadVecEnv("quad_env/TaskMix-v1", 8, seed=3, **kwargs)
    teacher = make_teacher("geometric", venv, "true")
    venv.reset()
    starts, gaps = np.ones(8, dtype=bool), []
    for _ in range(700):
        actions, _ = teacher.predict(venv.observations, episode_start=starts)
        _, _, starts, _ = venv.step(actions)
        seen = venv.observations
        gaps.append(np.abs(OBS.get(seen, "pos")[:, 2] - OBS.get(seen, "z_ref")[:, 0]))
    print(f"mean |z − z_ref| {np.mean(gaps):.3f} m, 95th percentile {np.percentile(gaps, 95):.3f}")
    assert np.mean(gaps) < 0.15 and np.percentile(gaps, 95) < 0.4


def test_teacher_kwargs_build_the_teacher_for_every_vehicle_and_bad_ones_are_refused():
    from stable_baselines3.common.vec_env import VecNormalize

    from train.config import parse_args
    from train.distill import make_teacher
    from train.vec_env import QuadVecEnv

    venv = VecNormalize(QuadVecEnv("quad_env/Flip-v1", 2, seed=0))
    inverted = {"rotor_tau": 0.0}  # b_t = 1: the rotors' lag inverted
    assert make_teacher("geometric", venv, "nominal", inverted).latency.b_target == 1.0
    assert make_teacher("geometric", venv).latency.b_target < 0.5  # 1 − e^(−Ts/0.02)
    per_env = make_teacher("pid", venv, "true", inverted)
    venv.reset()
    per_env.predict(venv.venv.observations.copy(), episode_start=np.ones(2, dtype=bool))
    assert [row.latency.b_target for row in per_env.rows] == [1.0, 1.0]
    with pytest.raises(ValueError, match=r"--teacher-kwargs .* do not build 'geometric'"):
        make_teacher("geometric", venv, "nominal", {"no_such_gain": 1})
    with pytest.raises(SystemExit):
        parse_args(["--teacher-kwargs", '{"rotor_tau": 0}'])  # no --teacher
    with pytest.raises(SystemExit):
        parse_args(["--teacher", "geometric", "--teacher-kwargs", "[0]"])  # not an object


def _linear_policy(seed: int):
    """An SB3 PPO policy whose action mean is one linear map of its 1-d input (no hidden
    layers), for fits with a closed-form answer."""
    import gymnasium.spaces as spaces
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy

    torch.manual_seed(seed)
    box = spaces.Box(-1.0, 1.0, (1,), np.float32)
    return ActorCriticPolicy(box, box, lambda _: 1e-3, net_arch={"pi": [], "vf": []})


@pytest.mark.parametrize("loss, slope", [("mse", 13 / 9), ("box", 3.0)])
def test_the_box_loss_matches_a_saturated_teacher_that_least_squares_pulls_inside(loss, slope):
    """Labels clip(3x, −1, 1) for x uniform on [−1, 1]. Least squares of a line through them
    has the slope E[x·clip(3x)]/E[x²] = (13/27)/(1/3) = 13/9 (closed form): its actions are
    inside the box where the teacher's are saturated. The box loss lets the mean pass the
    bound where the label is at it, so the line 3x, flown clipped, is every label exactly."""
    from train.distill import fit

    x = np.linspace(-1.0, 1.0, 4001, dtype=np.float32)[:, None]
    y = np.clip(3.0 * x, -1.0, 1.0)
    policy = _linear_policy(seed=0)
    fit(policy, x, y, epochs=150, lr=0.02, seed=0, batch=256, loss=loss)
    weight = float(policy.action_net.weight.detach()[0, 0])
    bias = float(policy.action_net.bias.detach()[0])
    print(f"{loss}: slope {weight:.4f} (closed form {slope:.4f}), intercept {bias:.2e}")
    assert weight == pytest.approx(slope, rel=0.02) and abs(bias) < 0.01
    flown_gap = np.abs(np.clip(weight * x + bias, -1, 1) - y).max()
    assert (flown_gap < 0.03) == (loss == "box"), flown_gap


def test_an_unknown_or_teacherless_distillation_loss_is_refused():
    from train.config import parse_args
    from train.distill import fit

    with pytest.raises(SystemExit):
        parse_args(["--teacher", "geometric", "--teacher-loss", "huber"])
    with pytest.raises(SystemExit):
        parse_args(["--teacher-loss", "box"])  # no --teacher
    with pytest.raises(ValueError, match="unknown distillation loss 'l1'"):
        fit(_linear_policy(0), np.zeros((4, 1)), np.zeros((4, 1)), 1, 1e-3, 0, loss="l1")
