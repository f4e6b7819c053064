"""Running controllers on scenarios: one seeded episode at a time, in parallel if asked."""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np

import controllers
import quad_env  # noqa: F401  (registers the ids)
from evaluate.metrics import Trajectory, episode_metrics
from evaluate.scenarios import SCENARIOS, Scenario
from quad_env import QuadrotorParams
from quad_env.planner import physical_limits, shortest_at_rest

#: The shipped RL policies (controller name → run folder), found wherever the package is.
SHIPPED = {name: controllers.shipped_path(name) for name in controllers.SHIPPED}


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


_CACHE: dict[tuple[str, str, Any], Any] = {}


def _controller(name: str, plant: str, scenario: Scenario) -> Any:
    vehicle = scenario.vehicle
    key = (name, plant, vehicle)
    if key not in _CACHE:
        nominal = gym.make(scenario.env_id, plant=plant, params=vehicle)
        kwargs: dict[str, Any] = {"progress": False} if name == "tabulated" else {}
        ctrl = controllers.make(name, nominal, **kwargs)
        ctrl.predict(nominal.reset(seed=0)[0])  # compile / warm up outside the timed steps
        _CACHE[key] = ctrl
    return _CACHE[key]


def run_job(job: Job) -> Result:
    """One episode (or, for a duration search, the bisection's episodes)."""
    sc = SCENARIOS[job.scenario]
    if sc.search_duration:
        return shortest_flip(job)
    return run_episode(job, sc)


def run_episode(job: Job, sc: Scenario) -> Result:
    """One episode; the controller is given the nominal vehicle, the env maybe another."""
    kwargs = dict(sc.env_kwargs)
    if sc.max_episode_steps:
        kwargs["max_episode_steps"] = sc.max_episode_steps
    elif sc.flip_duration is not None:  # the flip, then 1.5 s to settle
        kwargs["max_episode_steps"] = max(300, round((0.5 + sc.flip_duration + 1.5) / 0.01))
    env = gym.make(sc.env_id, plant=job.plant, **kwargs)
    ctrl = _controller(job.controller, job.plant, sc)
    obs, info = env.reset(seed=job.seed, options={"state": sc.initial_state(job.seed)})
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
        omega_max=env.unwrapped.params.omega_max,  # type: ignore[attr-defined]
    )
    settle_from = sc.flip_end if sc.flip_axis else 2.0
    metrics = episode_metrics(tr, sc.flip_axis, sc.n_flips, settle_from)
    if sc.flip_duration is not None:
        # the limits are known for the paper's vehicle in still air only
        paper = sc.vehicle == QuadrotorParams() and "wind" not in sc.env_kwargs
        limit = flip_limit(sc.flip_axis or "x", job.plant) if paper else float("nan")
        metrics["flip_duration_s"] = sc.flip_duration
        metrics["limit_s"] = limit
        metrics["duration_over_limit"] = sc.flip_duration / limit
        # a roll that ends at rest need lose nothing from 0.3607 s on; below, no number is known
        rolls_at_rest = paper and sc.flip_axis == "x" and sc.flip_duration >= ZERO_LOSS_FROM
        metrics["limit_altitude_loss_m"] = 0.0 if rolls_at_rest else float("nan")
    return Result(job, metrics, tr)


#: Roll flips that end at rest need lose no altitude from this duration on (physical limit).
ZERO_LOSS_FROM = physical_limits()["roll_altitude_loss_end_at_rest"][
    "zero_loss_for_duration_at_least_s"
]


def flip_limit(axis: str, plant: str) -> float:
    """Shortest physically possible flip that ends at rest, s (with motor lag if known)."""
    limits = physical_limits()["roll_x" if axis == "x" else "pitch_y"]
    if plant == "full" and "motor_lag_0.02s_end_at_rest_s" in limits:
        return float(limits["motor_lag_0.02s_end_at_rest_s"])
    return float(limits["instant_rotors_end_at_rest_s"])


def shortest_flip(job: Job, upper: float = 1.5, iterations: int = 7) -> Result:
    """Bisection on the planned flip's duration: the shortest one the controller completes.

    Only plans that end at rest are tried (from :func:`quad_env.planner.shortest_at_rest` up),
    like the physical limit they are compared with.
    """
    sc = SCENARIOS[job.scenario]
    lower = shortest_at_rest(sc.flip_axis or "x", sc.n_flips)

    def attempt(duration: float) -> Result:
        trial = replace(
            sc,
            env_kwargs={**sc.env_kwargs, "flip_duration": duration},
            flip_end=0.5 + duration,
            search_duration=False,
        )
        return run_episode(job, trial)

    best = attempt(upper)
    if not best.metrics["success"]:  # not even the longest: no shortest flip to report
        for key in ("shortest_flip_s", "flip_duration_s", "duration_over_limit"):
            best.metrics[key] = float("inf")
        return best
    low, high = lower, upper
    first = attempt(lower)
    if first.metrics["success"]:
        best, high = first, lower
    else:
        for _ in range(iterations):
            mid = 0.5 * (low + high)
            res = attempt(mid)
            if res.metrics["success"]:
                best, high = res, mid
            else:
                low = mid
    best.metrics["shortest_flip_s"] = high
    return best


def one_torch_thread() -> None:
    """Compute with one torch thread (PyTorch would use every core in each worker), if torch
    is installed at all: classical and tabulated runs do not need it."""
    try:
        import torch
    except ImportError:
        return
    torch.set_num_threads(1)


class Interrupted(Exception):
    """Ctrl-C during the episodes; ``results`` holds those that finished, in order."""

    def __init__(self, results: list[Result]) -> None:
        super().__init__(f"interrupted after {len(results)} episodes")
        self.results = results


def run_jobs(
    jobs: list[Job],
    workers: int = 1,
    progress: Callable[[Iterable[Result], int], Iterable[Result]] | None = None,
) -> list[Result]:
    """Every job, in order; ``workers`` > 1 runs them in as many processes.

    A KeyboardInterrupt becomes :class:`Interrupted` with the results finished so far.
    """
    results: list[Result] = []
    try:
        if workers <= 1:
            stream: Iterable[Result] = (run_job(j) for j in jobs)
            results.extend(progress(stream, len(jobs)) if progress else stream)
        else:
            with mp.get_context("fork").Pool(workers, initializer=one_torch_thread) as pool:
                stream = pool.imap(run_job, jobs)
                results.extend(progress(stream, len(jobs)) if progress else stream)
    except KeyboardInterrupt:
        raise Interrupted(results) from None
    return results
