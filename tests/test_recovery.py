"""Every controller brings the vehicle back to level hover from the worst attitudes and rates."""

import functools

import gymnasium as gym
import numpy as np
import pytest

import controllers
from controllers.rollout import rollout
from quad_env import QuadrotorParams, dynamics, rotations

P = QuadrotorParams()
CASES = {
    "inverted about x": ((np.pi, 0.0, 0.0), (0.0, 0.0, 0.0)),
    "inverted about y": ((0.0, np.pi, 0.0), (0.0, 0.0, 0.0)),
    "179° about x": ((np.radians(179.0), 0.0, 0.0), (0.0, 0.0, 0.0)),
    "inverted, 10 rad/s": ((np.pi, 0.0, 0.0), (6.0, -6.0, 5.0)),
    "90° about a diagonal, 10 rad/s": (
        (np.pi / 2 / np.sqrt(2), np.pi / 2 / np.sqrt(2), 0.0),
        (-10.0, 0.0, 0.0),
    ),
}


def free_fall_floor(inertia: float) -> float:
    """A lower bound on the drop of a half turn from rest: bang-bang rotation by π at the
    rotors' largest torque (2 kt L ω_max²) with no thrust at all, then braking the fall at
    the largest thrust. Real recoveries also pay the motor lag and the torque's thrust."""
    torque = 2 * P.kt * P.L * P.omega_max**2
    t = 2 * np.sqrt(np.pi * inertia / torque)
    v = P.g * t
    return 0.5 * P.g * t**2 + v**2 / (2 * (P.max_thrust / P.mass - P.g))


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("name", ["tabulated", "geometric", "pid"])
def test_recovers_level_hover_from_the_worst_cases(name, case):
    rotvec, rates = CASES[case]
    env = gym.make("quad_env/Hover-v1", max_episode_steps=300, altitude=10.0)
    x0 = dynamics.hover_state(P, 10.0)
    x0[6:10] = rotations.quat_exp(np.array(rotvec))
    x0[10:13] = rates
    kwargs = {"progress": False} if name == "tabulated" else {}
    (tr,) = rollout(env, controllers.make(name, env, **kwargs), [0], [x0])
    err = np.degrees(rotations.geodesic_angle(tr.state[:, 6:10], tr.q_ref))
    drop = 10.0 - tr.state[:, 2].min()
    floor = free_fall_floor(P.Iy if "y" in case else P.Ix)
    print(f"{name}, {case}: final {err[-1]:.3f}°, drop {drop:.2f} m (free-fall floor {floor:.2f})")
    assert len(tr.t) == 300 and not tr.failed
    assert err[-1] < 0.5 and err[100:].max() < 30.0  # level (and the heading) back within 1 s
    # measured: 0.78–1.06 m from inverted (the crude floors: 0.31 m about x, 0.50 m about y;
    # the optimal-control ones, in the test below, 0.65 and 0.82 m), 0.12 m from 90°
    assert drop < 2.6
    if np.allclose(rates, 0.0) and np.linalg.norm(rotvec) > np.radians(170.0):
        assert drop > floor  # the bound is a bound (a drop below it would be a physics bug)


@functools.cache
def ocp_floor(angle: float, duration: float) -> float:
    """The flip OCP's least depth from hanging inverted about ``angle`` (motor lag, rotor
    box, at rest and level at the end, altitude free) for one duration."""
    from quad_env import flip_ocp

    end = flip_ocp.EndConditions(altitude=False, hover_rotors=False)
    sol = flip_ocp.solve(P, True, angle, 1, "loss", 0.0, duration=duration, end=end,
                         start_angle=np.pi)  # fmt: skip
    assert sol.success
    return float(-sol.states[:, flip_ocp.Z].min())


# the best durations of benchmarks/recovery_floor.py's scan of 0.2–1 s and their depths
FLOORS = {"x": (0.0, 0.45, 0.648), "y": (np.pi / 2, 0.50, 0.816)}


@pytest.mark.parametrize("axis", ["x", "y"])
@pytest.mark.parametrize("name", ["tabulated", "geometric", "pid"])
def test_recovery_from_inverted_is_near_the_optimal_control_floor(name, axis):
    angle, duration, depth = FLOORS[axis]
    floor = ocp_floor(angle, duration)
    assert floor == pytest.approx(depth, abs=0.01)
    # the OCP pays the motor lag that the crude bound ignores
    assert floor > free_fall_floor(P.Ix if axis == "x" else P.Iy)
    env = gym.make("quad_env/Hover-v1", max_episode_steps=300, altitude=10.0)
    x0 = dynamics.hover_state(P, 10.0)
    x0[6:10] = rotations.quat_exp(np.pi * np.array([axis == "x", axis == "y", 0.0], float))
    kwargs = {"progress": False} if name == "tabulated" else {}
    (tr,) = rollout(env, controllers.make(name, env, **kwargs), [0], [x0])
    drop = 10.0 - tr.state[:, 2].min()
    print(f"{name} about {axis}: drop {drop:.3f} m, OCP floor {floor:.3f} m ({drop / floor:.2f}×)")
    # measured 1.19–1.33× (tabulated 1.30× about both axes)
    assert floor < drop < 1.5 * floor
