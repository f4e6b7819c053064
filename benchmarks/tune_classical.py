"""The tuning procedure of the classical baselines, on quad_env/AttitudeTracking-v1 only.

For each controller (geometric, pid) and each natural frequency ω_n of a grid (damping fixed
at ζ = 0.9), one 10 s episode of the paper's tracking test is run on each plant; the score is
the RMS geodesic attitude error after the first 2 s on the *full* plant, and an ω_n is only
eligible if neither plant crashes and the rotors sit at a limit in under 5 % of the steps.
The chosen ω_n is the eligible one with the lowest score: it became the default of
``GeometricGains`` and ``PIDGains``. The flip tasks are never used, so the flip comparison
stays fair.

Run: ``.venv/bin/python benchmarks/tune_classical.py``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import controllers
from controllers.geometric import GeometricGains
from controllers.pid import PIDGains
from controllers.rollout import rollout
from quad_env import rotations

FREQUENCIES = (4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 25.0, 30.0, 40.0)
GAINS = {"geometric": GeometricGains, "pid": PIDGains}


def score(name: str, plant: str, omega_n: float) -> tuple[float, bool, float]:
    """(RMS error after 2 s in degrees, crashed, fraction of steps with a rotor at a limit)."""
    env = gym.make("quad_env/AttitudeTracking-v1", plant=plant)
    ctrl = controllers.make(name, env, gains=GAINS[name](natural_frequency=omega_n, damping=0.9))
    (tr,) = rollout(env, ctrl, [0])
    crashed = len(tr.t) < 1000  # the episode ended (crashed or diverged) before its 10 s
    at_limit = int(np.sum(np.any(np.abs(tr.action) >= 0.999, axis=1)))
    errors = list(rotations.geodesic_angle(tr.state[200:, 6:10], tr.q_ref[200:]))
    rms = float(np.degrees(np.sqrt(np.mean(np.square(errors))))) if errors else float("inf")
    return rms, crashed, at_limit / 1000


def main() -> None:
    for name in GAINS:
        print(f"\n{name}: ω_n (rad/s) | RMS° full | RMS° ideal | at-limit full | eligible")
        best = None
        for w in FREQUENCIES:
            full = score(name, "full", w)
            ideal = score(name, "ideal", w)
            ok = not full[1] and not ideal[1] and full[2] < 0.05 and ideal[2] < 0.05
            print(f"  {w:5.1f} | {full[0]:9.3f} | {ideal[0]:10.3f} | {full[2]:13.3f} | {ok}")
            if ok and (best is None or full[0] < best[1]):
                best = (w, full[0])
        print(f"  chosen ω_n = {best[0] if best else None} rad/s (ζ = 0.9)")


if __name__ == "__main__":
    main()
