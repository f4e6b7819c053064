"""The tabulated controller's float and double exports beside the Python controller they hold,
decision by decision on a flight of Flip-v1 (tests/test_export.py, benchmarks/float_parity.py)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from controllers.export import build
from controllers.export.host import CController
from controllers.export.tabulated import float_state, state_tail


def three_builds(
    kwargs: dict[str, Any],
    seeds: int,
    steps: int,
    double_of: Callable[[Any], Path],
    float_of: Callable[[Any], Path],
) -> dict[str, np.ndarray]:
    """The Python controller the export holds (:func:`controllers.export.build`) flies
    ``quad_env/Flip-v1`` with ``kwargs`` for ``seeds`` episodes of at most ``steps``; the double
    and float exports (folders given by ``double_of`` / ``float_of`` of the env's nominal
    vehicle) decide on the same observations, the float export's state set from the double's
    at every step. Returns each one's actions (T, 4) under ``"python"``, ``"double"`` and
    ``"float"``, and the chosen u and the prediction of both exports (``"u_double"``, ...)."""
    import gymnasium as gym

    import controllers

    env = gym.make("quad_env/Flip-v1", **kwargs)
    params, plant = controllers.env_model(env)
    py = build("tabulated", params, plant=plant)
    double = CController(double_of(params), params, plant)
    single = CController(float_of(params), params, plant)
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("python", "double", "float")}
    out.update({f"{k}_{r}": [] for k in ("u", "pred") for r in ("double", "float")})
    for seed in range(seeds):
        obs, _ = env.reset(seed=seed)
        for k in range(steps):
            start = np.array([True]) if k == 0 else None
            if k:
                single._states[:] = float_state(double._states)
            for name, ctrl in (("python", py), ("double", double), ("float", single)):
                out[name].append(ctrl.predict(obs, episode_start=start)[0])
            for real, ctrl in (("double", double), ("float", single)):
                tail = state_tail(ctrl._states, real)
                out[f"u_{real}"].append(tail[4:8].astype(np.float64))
                out[f"pred_{real}"].append(tail[8:12].astype(np.float64))
            obs, _, term, trunc, _ = env.step(out["python"][-1])
            if term or trunc:
                break
    return {k: np.array(v) for k, v in out.items()}
