"""A trained policy with and without the delay predictor: success on the robust scenarios, time.

Run: ``.venv/bin/python benchmarks/policy_latency.py [--controllers ppo-general ppo]
[--episodes 1000] [--repeats 5] [--out FILE.json]``. Each policy flies every robust scenario
(and paper test 1, where there is no latency to find) on the scenario's own vehicles and seeds,
once acting on the observation as measured (``latency=MotorLagObserver(enabled=False)``) and
once through the delay predictor (the default, as ``python -m evaluate`` flies it), judged by
evaluate's success rule. Then the time per decision of both, for one observation and for a
batch of 1,000 (median of ``--repeats`` runs of 300 decisions each, the two interleaved).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import controllers
from controllers.estimation.motor_lag import MotorLagObserver
from controllers.rollout import rollout
from evaluate.metrics import wilson_interval
from evaluate.runner import episode_result
from evaluate.scenarios import SCENARIOS

SCENARIO_NAMES = (
    "paper-tracking",
    "robust-flip",
    "robust-planned-flip",
    "robust-fast-flip",
    "robust-planned-fast-flip",
    "robust-wide-flip",
    "robust-wide-planned-flip",
)
MODES = {"measured": MotorLagObserver(enabled=False), "predicted": None}


def fly(name: str, scenario: str, latency: MotorLagObserver | None, episodes: int) -> dict:
    """Success rate (with its Wilson interval) and mean RMS error of one cell."""
    sc = SCENARIOS[scenario]
    seeds = list(range(min(episodes, sc.episodes)))
    env = gym.make_vec(
        sc.env_id,
        num_envs=len(seeds),
        vectorization_mode="vector_entry_point",
        max_episode_steps=sc.episode_steps,
        **sc.env_kwargs,
    )
    nominal = gym.make(sc.env_id, params=sc.vehicle)
    ctrl = controllers.make(name, nominal, latency=latency)
    trs = rollout(env, ctrl, seeds, [sc.initial_state(s) for s in seeds])
    metrics = [episode_result(sc, "full", tr) for tr in trs]
    ok = int(sum(m["success"] for m in metrics))
    low, high = wilson_interval(ok, len(seeds))
    rms = float(np.mean([m["rms_error_deg"] for m in metrics]))
    return {"episodes": len(seeds), "success": ok / len(seeds), "ci": [low, high], "rms": rms}


def decision_us(name: str, batch: int, repeats: int) -> dict[str, float]:
    """Median µs per decision (per observation) of each mode on the robust-wide vehicles."""
    sc = SCENARIOS["robust-wide-planned-flip"]
    env = gym.make_vec(
        sc.env_id,
        num_envs=batch,
        vectorization_mode="vector_entry_point",
        max_episode_steps=sc.episode_steps,
        **sc.env_kwargs,
    )
    nominal = gym.make(sc.env_id, params=sc.vehicle)
    ctrls = {m: controllers.make(name, nominal, latency=lat) for m, lat in MODES.items()}
    times: dict[str, list[float]] = {m: [] for m in MODES}
    for r in range(repeats):
        for mode, ctrl in ctrls.items():  # interleaved: drift hits both alike
            obs, _ = env.reset(seed=list(range(r * batch, (r + 1) * batch)))
            ctrl.reset()
            spent = 0.0
            for _ in range(300):
                t0 = time.perf_counter()
                action, _ = ctrl.predict(obs)
                spent += time.perf_counter() - t0
                obs = env.step(action)[0]
            times[mode].append(spent / 300 / batch * 1e6)
    return {m: float(np.median(v)) for m, v in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controllers", nargs="+", default=["ppo-general", "ppo"])
    parser.add_argument("--episodes", type=int, default=1000, help="at most, per scenario")
    parser.add_argument("--repeats", type=int, default=5, help="timing runs per mode")
    parser.add_argument("--out", type=Path, help="write the results as JSON")
    args = parser.parse_args()
    if args.episodes < 1 or args.repeats < 1:
        parser.error("--episodes and --repeats must be at least 1")
    results: dict[str, Any] = {}
    for name in args.controllers:
        results[name] = {"scenarios": {}, "decision_us": {}}
        print(f"\n{name}: success [95 % CI] (mean RMS error°), measured → predicted")
        for sc in SCENARIO_NAMES:
            cells = {m: fly(name, sc, lat, args.episodes) for m, lat in MODES.items()}
            results[name]["scenarios"][sc] = cells
            text = " → ".join(
                f"{c['success']:.1%} [{c['ci'][0]:.1%}–{c['ci'][1]:.1%}] ({c['rms']:.1f}°)"
                for c in cells.values()
            )
            print(f"  {sc:26s} {text}", flush=True)
        for batch in (1, 1000):
            us = decision_us(name, batch, args.repeats)
            results[name]["decision_us"][str(batch)] = us
            print(
                f"  µs per decision, batch of {batch:4d}: measured {us['measured']:.1f}, "
                f"predicted {us['predicted']:.1f}",
                flush=True,
            )
    if args.out:
        tmp = args.out.with_suffix(".tmp")
        tmp.write_text(json.dumps(results, indent=1, allow_nan=False))
        tmp.replace(args.out)


if __name__ == "__main__":
    main()
