"""Controllers hovering vehicles across the vehicle family: where in vehicle space one fails.

Run: ``.venv/bin/python benchmarks/student_vehicles.py CONTROLLER [CONTROLLER ...] [--draws N]
[--family JSON] [--seed S]``, each CONTROLLER a name of ``controllers.make`` (``geometric``,
``alone:ppo-student``, ``alone:sb3:PATH`` for a learned policy without the delay predictor). Each
flies ``quad_env/Hover-v1`` from its reset (the same seed for every vehicle and controller) on
the zoo, the paper's vehicle and ``--draws`` vehicles of the family ``--family`` (default: the
family that contains the whole zoo), every controller built for the vehicle it flies. Printed:
one row per vehicle, with its mass, thrust-to-weight ratio and motor τ, and each controller's
largest attitude error from 1 s after the reset on (degrees: the reset's own tilt is gone by
then; a crash is marked ``crash``). Deterministic: one run is the measurement.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

#: Seconds after the reset before the error counts (the reset's own tilt is corrected in it).
SETTLE = 1.0

#: A family that contains every vehicle of the zoo (``VehicleFamily.contains``).
ZOO_FAMILY = {"mass": (0.02, 3.0), "thrust_to_weight": (1.7, 5.0), "spread": 1.3}


def vehicles(draws: int, family: dict, seed: int) -> list[tuple[str, object]]:
    """(name, QuadrotorParams): the zoo, the paper's vehicle, then ``draws`` of ``family``."""
    from quad_env import QuadrotorParams, VehicleFamily
    from quad_env.sim.presets import ZOO

    out = [(name, QuadrotorParams.preset(name)) for name in ZOO]
    out.append(("paper", QuadrotorParams()))
    fam = VehicleFamily.coerce(family)
    rng = np.random.default_rng(seed)
    out += [(f"family {i}", fam.draw(rng, QuadrotorParams(), 0.0)[0]) for i in range(draws)]
    return out


def hover(name: str, params: object, seed: int) -> tuple[float, bool]:
    """The largest attitude error (degrees) of ``name`` hovering ``params`` from ``SETTLE``
    after the reset on, and whether the episode ended early (a crash)."""
    import gymnasium as gym

    import controllers
    import quad_env  # noqa: F401  (registers the ids)
    from quad_env import OBS, TS

    env = gym.make("quad_env/Hover-v1", params=params)
    ctrl = controllers.make(name, env)
    obs, _ = env.reset(seed=seed)
    errors, start = [], True
    while True:
        action, _ = ctrl.predict(obs[None], episode_start=np.array([start]))
        start = False
        obs, _, terminated, truncated, _ = env.step(action[0])
        errors.append(float(np.degrees(np.linalg.norm(OBS.get(obs, "rot_err")))))
        if terminated or truncated:
            env.close()
            settled = errors[round(SETTLE / TS) :] or errors[-1:]
            return max(settled), bool(terminated)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("controllers", nargs="+")
    parser.add_argument("--draws", type=int, default=14, help="family vehicles (default 14)")
    parser.add_argument(
        "--family", type=json.loads, default=ZOO_FAMILY, help="the family's fields, JSON"
    )
    parser.add_argument("--seed", type=int, default=1, help="seeds the draws and the resets")
    args = parser.parse_args(argv)
    if args.draws < 0:
        parser.error("--draws must be >= 0")
    header = "| vehicle | mass kg | T/W | motor τ s | " + " | ".join(args.controllers) + " |"
    print(header)
    print("|---|---:|---:|---:|" + "---:|" * len(args.controllers))
    for label, p in vehicles(args.draws, args.family, args.seed):
        cells = []
        for name in args.controllers:
            worst, crashed = hover(name, p, args.seed)
            cells.append(f"{worst:.1f}°" + (" crash" if crashed else ""))
        tw = p.max_thrust / (p.mass * p.g)
        print(
            f"| {label} | {p.mass:.3f} | {tw:.2f} | {p.motor_tau:.3f} | " + " | ".join(cells) + " |"
        )


if __name__ == "__main__":
    main()
