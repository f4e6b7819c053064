"""Entry point of ``python -m evaluate`` / ``quad-evaluate``: run controllers on the tasks."""

from __future__ import annotations

import argparse
import sys

import gymnasium as gym
import numpy as np

import controllers
import quad_env
from quad_env import rotations


def run_episode(env_id: str, name: str, plant: str, seed: int) -> dict[str, float]:
    """One episode of controller ``name`` on ``env_id``: return and attitude errors (deg)."""
    env = gym.make(env_id, plant=plant)
    ctrl = controllers.make(name, env)
    obs, info = env.reset(seed=seed)
    ctrl.reset()
    ret, errors, crashed = 0.0, [], False
    done = False
    while not done:
        action, _ = ctrl.predict(obs)
        obs, reward, term, trunc, info = env.step(action)
        ret += float(reward)
        errors.append(rotations.geodesic_angle(info["state"][6:10], info["reference"]["q"]))
        crashed = info["crashed"] or info["diverged"]
        done = term or trunc
    err = np.degrees(np.array(errors))
    return {
        "return": ret,
        "rms_deg": float(np.sqrt(np.mean(err**2))),
        "final_deg": float(err[-1]),
        "failed": float(crashed),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="quad-evaluate", description=__doc__)
    parser.add_argument("--plant", default="full", choices=quad_env.PLANTS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--controllers",
        nargs="+",
        default=sorted(controllers.CONTROLLERS),
        help=f"controller names (default: all of {sorted(controllers.CONTROLLERS)})",
    )
    args = parser.parse_args(argv)
    for name in args.controllers:
        if name not in controllers.CONTROLLERS:
            parser.error(f"unknown controller {name!r}; valid: {sorted(controllers.CONTROLLERS)}")
    print(f"plant={args.plant} seed={args.seed}")
    print(f"{'task':32s} {'controller':12s} {'return':>9s} {'RMS err°':>9s} {'final°':>8s} fail")
    for env_id in quad_env.ENV_IDS:
        for name in args.controllers:
            m = run_episode(env_id, name, args.plant, args.seed)
            print(
                f"{env_id:32s} {name:12s} {m['return']:9.1f} {m['rms_deg']:9.2f} "
                f"{m['final_deg']:8.2f} {'yes' if m['failed'] else 'no'}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
