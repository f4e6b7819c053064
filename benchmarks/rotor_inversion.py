"""The classical controllers with the rotors' lag inverted (``rotor_tau=0``) beside their default.

Run: ``.venv/bin/python benchmarks/rotor_inversion.py [--scenarios NAME ...] [--episodes N]
[--output DIR] [--sensitivity-seeds 4]``.

1. ``python -m evaluate`` on the given scenarios (default: all) for ``geometric`` and ``pid``
   as shipped (rotors slower than the tuned 0.02 s ones driven to respond like them) and for
   ``geometric-inverted`` and ``pid-inverted`` (``rotor_tau=0``: every rotor driven to reach
   the mixer's command within one control period, wherever the rotor box allows). Those two
   names exist only in this script's process.
2. How much each one's delay and lag estimate depends on the observation's last digits: the
   same controller twice on the wide robust planned flip, one of the two seeing every
   observation with a relative perturbation of 1e-7 (about float32's rounding); the largest
   difference of their actions, and their estimated delay d̂ and response b̂ at the end.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import controllers
from evaluate.scenarios import ROBUST_WIDE_ENV

VARIANTS = {"geometric-inverted": "geometric", "pid-inverted": "pid"}


def register() -> None:
    """``geometric-inverted`` and ``pid-inverted`` in :data:`controllers.CONTROLLERS`."""
    for name, base in VARIANTS.items():
        make = controllers.CONTROLLERS[base]
        controllers.CONTROLLERS[name] = lambda env, _m=make, **kw: _m(
            env, **{"rotor_tau": 0.0, **kw}
        )


def sensitivity(name: str, rotor_tau: float | None, seed: int) -> tuple[float, tuple, tuple]:
    """Largest |Δ action| between ``name`` on the observations and on them perturbed by 1e-7
    (relative), and both copies' (d̂, b̂) at the end of the flight."""
    env = gym.make("quad_env/Flip-v1", **ROBUST_WIDE_ENV, reference="planned")
    kwargs = {} if rotor_tau is None else {"rotor_tau": rotor_tau}
    one, two = controllers.make(name, env, **kwargs), controllers.make(name, env, **kwargs)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(300):
        a, _ = one.predict(obs)
        nudged = (obs * (1.0 + 1e-7 * rng.standard_normal(obs.shape))).astype(np.float32)
        b, _ = two.predict(nudged)
        worst = max(worst, float(np.abs(a - b).max()))
        obs, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            break
    ends = tuple((int(c.latency.states[0, -1]), float(c.latency.states[0, -2])) for c in (one, two))
    return worst, ends[0], ends[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", nargs="+", default=[], help="default: every scenario")
    parser.add_argument("--episodes", type=int, default=0, help="per scenario (0: its own)")
    parser.add_argument("--output", default="results/rotor_inversion", help="evaluate's output")
    parser.add_argument("--sensitivity-seeds", type=int, default=4)
    args = parser.parse_args(argv)
    register()
    from evaluate.__main__ import main as evaluate

    cmd = ["--controllers", "geometric", "geometric-inverted", "pid", "pid-inverted"]
    cmd += ["--no-plots", "--output", args.output]
    if args.scenarios:
        cmd += ["--scenarios", *args.scenarios]
    if args.episodes:
        cmd += ["--episodes", str(args.episodes)]
    code = evaluate(cmd)
    print("\nwide robust planned flip, one copy seeing the observation perturbed by 1e-7:")
    print(f"{'controller':>20} {'seed':>4} {'max |Δa|':>9}  (d̂, b̂) both copies at the end")
    for name in ("geometric", "pid"):
        for label, tau in ((name, None), (f"{name}-inverted", 0.0)):
            for seed in range(args.sensitivity_seeds):
                worst, a, b = sensitivity(name, tau, seed)
                print(
                    f"{label:>20} {seed:>4} {worst:9.2e}  "
                    f"({a[0]}, {a[1]:.3f}) / ({b[0]}, {b[1]:.3f})"
                )
    return code


if __name__ == "__main__":
    raise SystemExit(main())
