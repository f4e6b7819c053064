"""The controller protocol every agent implements (the shape of Stable-Baselines3's predict)."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from quad_env import OBS_DIM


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


class BatchController:
    """The protocol's ``predict`` for controllers that act on a batch of observations.

    Subclasses implement :meth:`act` (a batch (n, obs_dim) → actions (n, 4)) and, if they
    keep per-row state, :meth:`prepare` (called with the batch size first) and
    :meth:`reset_rows` (rows where ``episode_start`` is set).
    """

    def reset(self) -> None:
        """Start of an episode (stateless by default)."""

    def prepare(self, n: int) -> None:
        """Called with the batch size before every decision."""

    def reset_rows(self, rows: np.ndarray) -> None:
        """Forget the episode of the rows flagged (stateless by default)."""

    def act(self, batch: np.ndarray, deterministic: bool) -> np.ndarray:
        """Actions (n, 4) in [-1, 1] for observations (n, obs_dim)."""
        raise NotImplementedError

    def predict(
        self,
        obs: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Action(s) in [-1, 1]⁴ for one observation (obs_dim,) or a batch (n, obs_dim)."""
        batch, single = as_batch(obs, OBS_DIM)
        self.prepare(batch.shape[0])
        if episode_start is not None:
            self.reset_rows(np.asarray(episode_start, dtype=bool).reshape(batch.shape[0]))
        actions = np.asarray(self.act(batch, deterministic), dtype=np.float32)
        return (actions[0] if single else actions), state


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
