"""The nonlinear MPC baseline beside the tabulated controller: decision time and tracking.

Run: ``.venv/bin/python benchmarks/mpc_controller.py [--horizons 0.2 0.3]``. One vehicle
(single env, one observation per decision, as on a vehicle), the full plant, on the paper's
tracking test (its first 4 s) and the planned 1 s roll. Prints, per controller, the decision
time (median, p99 and maximum over every decision of both runs, first decision excluded:
it compiles / starts IPOPT cold), the RMS attitude error of each run and the altitude lost
on the roll. The evaluate table compares them over more episodes (``python -m evaluate
--controllers mpc tabulated ...``).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import controllers
import quad_env  # noqa: F401  (registers the envs)
from quad_env import rotations


def run(env, ctrl, steps: int) -> tuple[np.ndarray, float, float]:
    """Decision times (µs), RMS attitude error (°) and altitude loss (m) of one episode."""
    obs, info = env.reset(seed=0)
    ctrl.reset()
    times, errors, z = [], [], [info["state"][2]]
    for _ in range(steps):
        t0 = time.perf_counter_ns()
        action, _ = ctrl.predict(obs)
        times.append((time.perf_counter_ns() - t0) / 1e3)
        obs, _, term, trunc, info = env.step(action)
        errors.append(rotations.geodesic_angle(info["state"][6:10], info["reference"]["q"]))
        z.append(info["state"][2])
        if term or trunc:
            break
    rms = float(np.degrees(np.sqrt(np.mean(np.square(errors)))))
    return np.array(times[1:]), rms, float(z[0] - min(z))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizons", type=float, nargs="+", default=[0.2, 0.3])
    args = parser.parse_args()
    tracking = gym.make("quad_env/AttitudeTracking-v1")
    flip = gym.make("quad_env/Flip-v1", reference="planned")
    rows = [("tabulated", {"progress": False})]
    rows += [(f"mpc H={h:g} s", {"horizon": h}) for h in args.horizons]
    print("full plant, paper vehicle; decision times over both runs (µs)")
    print(f"{'controller':16s} {'median':>9s} {'p99':>9s} {'max':>9s} "
          f"{'track RMS°':>11s} {'roll RMS°':>10s} {'roll loss m':>12s}")  # fmt: skip
    for label, kwargs in rows:
        name = label.split()[0]
        t_track, rms_track, _ = run(tracking, controllers.make(name, tracking, **kwargs), 400)
        t_flip, rms_flip, loss = run(flip, controllers.make(name, flip, **kwargs), 300)
        t = np.r_[t_track, t_flip]
        p = np.percentile(t, [50, 99])
        print(f"{label:16s} {p[0]:9.0f} {p[1]:9.0f} {t.max():9.0f} "
              f"{rms_track:11.2f} {rms_flip:10.2f} {loss:12.3f}")  # fmt: skip


if __name__ == "__main__":
    main()
