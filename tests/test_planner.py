"""The flip planner: self-consistent with the plant, inside the rotor limits, and in closed loop."""

import gymnasium as gym
import numpy as np
import pytest

import controllers
from controllers.rollout import rollout
from quad_env import QuadrotorParams, rotations
from quad_env.envs.flip import flip_completed
from quad_env.planner import MARGIN, minimum_duration, physical_limits, plan_flip

P = QuadrotorParams()
START = 0.5


@pytest.mark.parametrize(
    ("axis", "duration"), [("x", 0.5), ("x", 1.0), ("x", 2.0), ("y", 0.7), ("y", 1.0), ("y", 2.0)]
)
def test_open_loop_feed_forward_reproduces_the_plan_on_the_ideal_plant(axis, duration):
    plan = plan_flip(duration, axis)
    env = gym.make(
        "quad_env/Flip-v1",
        plant="ideal",
        axis=axis,
        flip_duration=duration,
        reference="planned",
        max_episode_steps=400,
    )
    env.reset(seed=0)
    worst_q = worst_z = 0.0
    hover = np.full(4, P.hover_omega / P.omega_max)
    for k in range(round((START + duration) / 0.01)):
        t0, t1 = k * 0.01 - START, (k + 1) * 0.01 - START
        ratio = hover if t1 <= 0 else plan.mean_rotor(max(t0, 0.0), min(t1, duration))
        _, _, term, _, info = env.step(2 * ratio - 1)  # the plan's own rotor speeds
        assert not term
        s, ref = info["state"], info["reference"]
        worst_q = max(worst_q, np.degrees(rotations.geodesic_angle(s[6:10], ref["q"])))
        worst_z = max(worst_z, abs(s[2] - ref["z"]))
    assert worst_q < 1.0 and worst_z < 0.02
    assert abs(plan.end_error["turns"]) < 1e-6 and abs(plan.end_error["rate"]) < 1e-6


@pytest.mark.parametrize("axis", ["x", "y"])
def test_nominal_rotor_speeds_stay_inside_the_margin_for_every_duration(axis):
    for duration in np.linspace(minimum_duration(axis), 2.0, 12):
        plan = plan_flip(duration, axis)
        assert plan.rotor.min() >= MARGIN - 1e-9 and plan.rotor.max() <= 1 - MARGIN + 1e-9
        assert plan.angle[-1] == pytest.approx(2 * np.pi, abs=1e-6)
        # thrust and torque join hover continuously at both ends
        assert plan.thrust[0] == pytest.approx(P.mass * P.g, rel=1e-6)
        assert plan.thrust[-1] == pytest.approx(P.mass * P.g, rel=1e-6)


def test_planned_flips_end_at_rest_where_they_started():
    for axis, shortest in (("x", 0.5), ("y", 0.7)):
        for duration in (shortest, 1.0, 1.5, 2.0):
            end = plan_flip(duration, axis).end_error
            assert abs(end["z"]) < 0.01 and abs(end["vz"]) < 0.01, (axis, duration, end)


def test_too_short_a_flip_is_refused_with_the_shortest_duration():
    with pytest.raises(ValueError, match=r"needs flip_duration >= 0\.\d+ s"):
        plan_flip(0.2, "x")
    with pytest.raises(ValueError, match="needs flip_duration"):
        gym.make("quad_env/Flip-v1", reference="planned", flip_duration=0.2)
    with pytest.raises(ValueError, match=r"reference must be one of \['paper', 'planned'\]"):
        gym.make("quad_env/Flip-v1", reference="optimal")


def test_physical_limit_table_is_the_shared_one():
    limits = physical_limits()
    assert limits["roll_x"]["motor_lag_0.02s_end_at_rest_s"] == 0.39444
    assert limits["roll_x"]["instant_rotors_end_at_rest_s"] == 0.36063
    torque = 2 * P.kt * P.L * P.omega_max**2
    bang_bang = 2 * np.sqrt(2 * np.pi * P.Ix / torque)  # the closed form quoted with the table
    assert limits["roll_x"]["bang_bang_closed_form_s"] == pytest.approx(bang_bang, abs=1e-6)


@pytest.mark.parametrize(("duration", "max_loss"), [(1.0, 0.15), (0.5, 0.25)])
def test_tabulated_planned_roll_flip_loses_little_altitude_on_the_full_plant(duration, max_loss):
    env = gym.make("quad_env/Flip-v1", plant="full", flip_duration=duration, reference="planned")
    ctrl = controllers.make("tabulated", env, progress=False)
    (tr,) = rollout(env, ctrl, [0])
    loss = 2.5 - tr.state[:, 2].min()
    print(f"planned {duration} s roll flip, tabulated, full plant: altitude loss {loss:.3f} m")
    assert not tr.failed and flip_completed(tr.state[:, 6:10], "x", 1)
    assert loss <= max_loss
