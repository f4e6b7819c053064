"""The controller protocol every agent implements (the shape of Stable-Baselines3's predict)."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    """Maps an observation (obs_dim,) or a batch (n, obs_dim) to an action of the same batch."""

    def reset(self) -> None:
        """Forget the past: the start of an episode."""
        ...

    def predict(
        self,
        obs: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Action(s) in [-1, 1]⁴ for ``obs`` and the (unused) recurrent state."""
        ...


def as_batch(obs: np.ndarray, obs_dim: int) -> tuple[np.ndarray, bool]:
    """``obs`` as a float64 batch (n, obs_dim) and whether it was a single observation."""
    arr = np.asarray(obs, dtype=np.float64)
    single = arr.ndim == 1
    batch = arr[None] if single else arr
    if batch.ndim != 2 or batch.shape[1] != obs_dim:
        raise ValueError(
            f"observation must have shape ({obs_dim},) or (n, {obs_dim}), got {arr.shape}"
        )
    return batch, single
