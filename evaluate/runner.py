"""Running controllers on scenarios: one seeded episode at a time, in parallel if asked."""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import controllers
import quad_env  # noqa: F401  (registers the ids)
from evaluate.metrics import Trajectory, episode_metrics
from evaluate.scenarios import SCENARIOS, Scenario

#: The shipped RL policy, available as the controller name "ppo".
SHIPPED = {"ppo": Path(__file__).resolve().parent.parent / "models" / "ppo_flip"}


def controller_spec(name: str) -> str:
    """The ``controllers.make`` name of an evaluation name ("ppo" → "sb3:models/ppo_flip")."""
    return f"sb3:{SHIPPED[name]}" if name in SHIPPED else name


@dataclass(frozen=True)
class Job:
    controller: str
    scenario: str
    seed: int
    plant: str


@dataclass
class Result:
    job: Job
    metrics: dict[str, float]
    trajectory: Trajectory


_CACHE: dict[tuple[str, str], Any] = {}


def _controller(name: str, plant: str, scenario: Scenario) -> Any:
    key = (name, plant)
    if key not in _CACHE:
        nominal = gym.make(scenario.env_id, plant=plant)
        kwargs: dict[str, Any] = {"progress": False} if name == "tabulated" else {}
        ctrl = controllers.make(controller_spec(name), nominal, **kwargs)
        ctrl.predict(nominal.reset(seed=0)[0])  # compile / warm up outside the timed steps
        _CACHE[key] = ctrl
    return _CACHE[key]


def run_job(job: Job) -> Result:
    """One episode; the controller is given the nominal vehicle, the env maybe another."""
    sc = SCENARIOS[job.scenario]
    params, noise = sc.plant_params(job.seed)
    kwargs = dict(sc.env_kwargs)
    if sc.max_episode_steps:
        kwargs["max_episode_steps"] = sc.max_episode_steps
    env = gym.make(sc.env_id, plant=job.plant, params=params, gyro_noise_std=noise, **kwargs)
    ctrl = _controller(job.controller, job.plant, sc)
    obs, info = env.reset(seed=job.seed, options={"state": sc.initial_state(job.seed, params)})
    ctrl.reset()
    z_start = float(info["state"][2])
    log: dict[str, list] = {k: [] for k in ("t", "state", "q_ref", "z_ref", "action", "us")}
    failed, done = False, False
    while not done:
        t0 = time.perf_counter_ns()
        action, _ = ctrl.predict(obs)
        log["us"].append((time.perf_counter_ns() - t0) / 1e3)
        obs, _, term, trunc, info = env.step(action)
        log["t"].append(info["t"])
        log["state"].append(info["state"])
        log["q_ref"].append(info["reference"]["q"])
        log["z_ref"].append(info["reference"]["z"])
        log["action"].append(np.asarray(action, dtype=float))
        failed = failed or bool(info["crashed"] or info["diverged"])
        done = term or trunc
    tr = Trajectory(
        t=np.array(log["t"]),
        state=np.array(log["state"]),
        q_ref=np.array(log["q_ref"]),
        z_ref=np.array(log["z_ref"]),
        action=np.array(log["action"]),
        decision_us=np.array(log["us"]),
        failed=failed,
        z_start=z_start,
        omega_max=params.omega_max,
    )
    settle_from = sc.flip_end if sc.flip_axis else 2.0
    return Result(job, episode_metrics(tr, sc.flip_axis, sc.n_flips, settle_from), tr)


def run_jobs(
    jobs: list[Job],
    workers: int = 1,
    progress: Callable[[Iterable[Result], int], Iterable[Result]] | None = None,
) -> list[Result]:
    """Every job, in order; ``workers`` > 1 runs them in as many processes."""
    if workers <= 1:
        stream: Iterable[Result] = (run_job(j) for j in jobs)
        results = list(progress(stream, len(jobs)) if progress else stream)
    else:
        with mp.get_context("fork").Pool(workers) as pool:
            stream = pool.imap(run_job, jobs)
            results = list(progress(stream, len(jobs)) if progress else stream)
    return results
