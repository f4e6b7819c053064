"""The closed-loop episode loop: a controller flies one episode per seed, batched in a vector env.

``rollout(env, controller, seeds)`` is the one place an episode is flown (evaluate, train,
benchmarks and tests use it); :class:`Trajectory` is what it logs. With the native vector env
(``num_envs == len(seeds)``) the controller decides for the whole batch at each step; with a
single env the seeds run one after the other. Either way episode i is exactly the episode of
a single env reset with ``seeds[i]`` (the vector env returns what Gymnasium's
``SyncVectorEnv`` returns), so the trajectories, and every metric computed from them, do not
depend on the batching.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass
class Trajectory:
    """What one episode logged, step by step (T rows)."""

    t: np.ndarray
    state: np.ndarray  # (T, 17) true plant state after each step
    q_ref: np.ndarray  # (T, 4)
    z_ref: np.ndarray  # (T,)
    action: np.ndarray  # (T, 4)
    decision_us: np.ndarray  # (T,)
    failed: bool  # crashed or diverged
    z_start: float
    omega_max: float
    reward: np.ndarray | None = None  # (T,) the env's reward of each step
    task_params: np.ndarray | None = None  # the episode's task parameters (e.g. flip axis)


class _OneEnvBatch:
    """A single env seen as a vector env of one sub-env (what :func:`_batch_rollout` needs)."""

    num_envs = 1

    def __init__(self, env: Any) -> None:
        self.env = env
        self.unwrapped = env.unwrapped

    def reset(self, seed: list[int], options: dict[str, Any] | None = None) -> tuple:
        opts = None if options is None else {k: v[0] for k, v in options.items()}
        obs, info = self.env.reset(seed=int(seed[0]), options=opts)
        return obs[None], _batched(info)

    def step(self, actions: np.ndarray) -> tuple:
        obs, reward, term, trunc, info = self.env.step(actions[0])
        return obs[None], np.array([reward]), np.array([term]), np.array([trunc]), _batched(info)


def _batched(info: dict[str, Any]) -> dict[str, Any]:
    return {
        "state": info["state"][None],
        "reference": {"q": info["reference"]["q"][None], "z": np.array([info["reference"]["z"]])},
        "t": np.array([info["t"]]),
        "crashed": np.array([info["crashed"]]),
        "diverged": np.array([info["diverged"]]),
    }


def rollout(
    env: Any,
    controller: Any,
    seeds: Sequence[int],
    states: np.ndarray | Sequence[np.ndarray] | None = None,
) -> list[Trajectory]:
    """One episode per seed under ``controller``; the trajectories in the order of ``seeds``.

    ``env``: the native vector env (``gym.make_vec(..., vectorization_mode=
    "vector_entry_point")``) with one sub-env per seed, every sub-env flying at once, or a
    single env (``gym.make``), the seeds one after the other. ``states``: each episode's
    initial plant state (``reset(options={"state": ...})``), or None for the task's own.
    An episode lasts until it terminates or is truncated (the env's time limit); its
    ``decision_us`` is the controller's time per decision (a batch's time shared by its
    episodes).
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("rollout needs at least one seed")
    if states is not None and len(states) != len(seeds):
        raise ValueError(f"give one initial state per seed: {len(states)} for {len(seeds)} seeds")
    if hasattr(env, "num_envs"):
        if env.num_envs != len(seeds):
            raise ValueError(
                f"the vector env has {env.num_envs} sub-envs for {len(seeds)} seeds; make it "
                "with num_envs=len(seeds)"
            )
        return _batch_rollout(env, controller, seeds, states)
    one = _OneEnvBatch(env)
    out: list[Trajectory] = []
    for i, seed in enumerate(seeds):
        start = None if states is None else np.asarray(states[i])[None]
        out += _batch_rollout(one, controller, [seed], start)
    return out


def _batch_rollout(env: Any, controller: Any, seeds: list[int], states: Any) -> list[Trajectory]:
    n = len(seeds)
    options = None if states is None else {"state": np.asarray(states, dtype=float)}
    obs, info = env.reset(seed=seeds, options=options)
    if hasattr(controller, "reset"):  # an SB3 model has none (and keeps no state)
        controller.reset()
    z_start = np.array(info["state"][:, 2], dtype=float)
    omega_max = _omega_max(env)
    live = np.ones(n, dtype=bool)
    length = np.zeros(n, dtype=np.int64)
    failed = np.zeros(n, dtype=bool)
    task_params = np.atleast_2d(np.array(env.unwrapped.task_params, dtype=float))  # (n, k)
    keys = ("t", "state", "q_ref", "z_ref", "action", "reward")
    log: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    us: list[float] = []
    while live.any():
        t0 = time.perf_counter_ns()
        action, _ = controller.predict(obs)
        us.append((time.perf_counter_ns() - t0) / 1e3 / n)
        action = np.asarray(action, dtype=float).reshape(n, 4)
        obs, reward, term, trunc, info = env.step(action)
        log["reward"].append(np.asarray(reward, dtype=float))
        log["t"].append(np.asarray(info["t"], dtype=float))
        log["state"].append(np.asarray(info["state"], dtype=float))
        log["q_ref"].append(np.asarray(info["reference"]["q"], dtype=float))
        log["z_ref"].append(np.asarray(info["reference"]["z"], dtype=float))
        log["action"].append(action)
        failed |= live & (np.asarray(info["crashed"]) | np.asarray(info["diverged"]))
        length += live
        live &= ~(np.asarray(term) | np.asarray(trunc))
    stacked = {k: np.stack(v, axis=1) for k, v in log.items()}  # (n, T, ...)
    decision = np.array(us)
    return [
        Trajectory(
            t=stacked["t"][i, : length[i]],
            state=stacked["state"][i, : length[i]],
            q_ref=stacked["q_ref"][i, : length[i]],
            z_ref=stacked["z_ref"][i, : length[i]],
            action=stacked["action"][i, : length[i]],
            decision_us=decision[: length[i]],
            failed=bool(failed[i]),
            z_start=float(z_start[i]),
            omega_max=omega_max,
            reward=stacked["reward"][i, : length[i]],
            task_params=task_params[i],
        )
        for i in range(n)
    ]


def _omega_max(env: Any) -> float:
    return float(env.unwrapped.config.params.omega_max)
