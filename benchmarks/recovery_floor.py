"""The least altitude a recovery from hanging inverted can lose, beside what the controllers lose.

Run: ``.venv/bin/python benchmarks/recovery_floor.py``. The floor is the flip OCP
(:mod:`quad_env.planning.flip_ocp`, the planner's problem: motor lag, the rotor box with no margin,
the planar rigid body) started at rest at φ = π about x or y with the rotors at hover speed
and ended at rest and level, the altitude free, objective "loss" (the depth below the
start), over every duration from 0.20 to 1.00 s in 0.05 s steps; the smallest depth is the
floor. The controllers fly the same start at 10 m in ``Hover-v1`` (3 s), as in
``tests/test_recovery.py``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import controllers
from controllers.rollout import rollout
from quad_env import QuadrotorParams, dynamics, flip_ocp, rotations


def floor(params: QuadrotorParams, angle: float) -> tuple[float, float]:
    """(smallest depth m, its duration s) of a recovery from inverted about ``angle``."""
    end = flip_ocp.EndConditions(altitude=False, hover_rotors=False)
    best = (np.inf, np.nan)
    for duration in np.round(np.arange(0.20, 1.001, 0.05), 2):
        sol = flip_ocp.solve(
            params, True, angle, 1, "loss", 0.0, duration=float(duration), end=end,
            start_angle=np.pi,
        )  # fmt: skip
        if sol.success and sol.objective < best[0]:
            depth = float(max(0.0, -sol.states[:, flip_ocp.Z].min()))
            best = (depth, float(duration))
    return best


def drop(name: str, rotvec: np.ndarray) -> float:
    p = QuadrotorParams()
    env = gym.make("quad_env/Hover-v1", max_episode_steps=300, altitude=10.0)
    x0 = dynamics.hover_state(p, 10.0)
    x0[6:10] = rotations.quat_exp(rotvec)
    kwargs = {"progress": False} if name == "tabulated" else {}
    (tr,) = rollout(env, controllers.make(name, env, **kwargs), [0], [x0])
    return float(10.0 - tr.state[:, 2].min())


def main() -> None:
    p = QuadrotorParams()
    print("recovery from hanging inverted at rest, full plant, paper vehicle")
    print(f"{'axis':5s} {'OCP floor m':>12s} {'at T s':>7s}  tabulated  geometric  pid")
    for axis, angle, rotvec in (("x", 0.0, [np.pi, 0, 0]), ("y", np.pi / 2, [0, np.pi, 0])):
        depth, duration = floor(p, angle)
        drops = [drop(c, np.array(rotvec, dtype=float)) for c in ("tabulated", "geometric", "pid")]
        print(f"{axis:5s} {depth:12.3f} {duration:7.2f}  " + "  ".join(f"{d:9.2f}" for d in drops))


if __name__ == "__main__":
    main()
