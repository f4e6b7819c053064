"""The controller protocol every agent implements (the shape of Stable-Baselines3's predict)."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from quad_env import OBS, OBS_DIM
from quad_env.infra.jit import njit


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

    #: Whether the controller keeps per-row state between decisions (then a batch of another
    #: size is refused while episodes are under way: it would silently restart them).
    stateful: bool = False
    _rows: int | None = None

    def reset(self) -> None:
        """Start of an episode: forget every row (subclasses call this from theirs)."""
        self._rows = None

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
        """Action(s) in [-1, 1]⁴ for one observation (obs_dim,) or a batch (n, obs_dim).

        ``episode_start`` (n,) flags the rows whose episode starts now. Non-finite
        observations, a malformed ``episode_start`` and (for a stateful controller) a batch
        size that changes while episodes are under way raise ``ValueError`` and change
        nothing.
        """
        batch, single = as_batch(obs, OBS_DIM)
        n = batch.shape[0]
        starts = None
        if episode_start is not None:
            raw = np.asarray(episode_start)
            if raw.dtype.kind not in "biu" or (
                raw.dtype.kind != "b" and not np.isin(raw, (0, 1)).all()
            ):
                raise ValueError(
                    "episode_start must be booleans (or 0/1), one per observation; got "
                    f"{raw.dtype} values {raw.ravel()[:4].tolist()}"
                )
            starts = raw.astype(bool)
            if starts.size != n:
                raise ValueError(
                    f"episode_start must have one flag per observation ({n}), got shape "
                    f"{starts.shape}"
                )
            starts = starts.reshape(n)
        if (
            self.stateful
            and self._rows is not None
            and n != self._rows
            and not (starts is not None and starts.all())
        ):
            raise ValueError(
                f"{type(self).__name__} holds the state of {self._rows} running episode(s); a "
                f"batch of {n} would silently restart them. Call reset() first, or pass "
                "episode_start with every row True when a new batch of episodes begins."
            )
        self.prepare(n)
        self._rows = n
        if starts is not None:
            self.reset_rows(starts)
        actions = np.asarray(self.act(batch, deterministic), dtype=np.float32)
        return (actions[0] if single else actions), state


#: How far an observation may lie outside its space's bounds (float32 rounding) before it is
#: refused, in observation units.
BOUND_SLACK = 1e-4
#: A unit quaternion's norm may differ from 1 by this much (rounding, noise) before refusal.
UNIT_SLACK = 0.05
# the bounds with their slack, and the attitude's columns, computed once (a hot path)
_LOW, _HIGH = OBS.low - BOUND_SLACK, OBS.high + BOUND_SLACK
_Q = OBS.slices["q"]
_Q0, _Q1 = _Q.start, _Q.stop


@njit
def _first_fault(batch):  # pragma: no cover - compiled
    """0 when every row is finite, within the bounds with their slack and has a unit attitude
    q; else 1 (an entry is NaN, inf or outside the bounds: NaN fails both comparisons) or 3
    (not a unit quaternion, by more than UNIT_SLACK). One compiled pass, so the check costs a
    decision almost nothing."""
    low, high, q0, q1, unit_slack = _LOW, _HIGH, _Q0, _Q1, UNIT_SLACK
    for i in range(batch.shape[0]):
        inside = True
        for j in range(batch.shape[1]):  # no branch in the loop: it vectorises
            x = batch[i, j]
            inside &= (x >= low[j]) & (x <= high[j])
        if not inside:
            return 1
        n2 = 0.0
        for j in range(q0, q1):
            n2 += batch[i, j] * batch[i, j]
        if abs(np.sqrt(n2) - 1.0) > unit_slack:
            return 3
    return 0


def as_batch(obs: np.ndarray, obs_dim: int) -> tuple[np.ndarray, bool]:
    """``obs`` as a float64 batch (n, obs_dim) and whether it was a single observation.

    Refused with ``ValueError``: another shape, anything but real numbers, NaN or inf, an
    entry outside the observation space's bounds, and an attitude that is not a unit
    quaternion — the quad_env envs never return any of them.
    """
    raw = np.asarray(obs)
    if raw.dtype.kind not in "biuf":
        raise ValueError(f"observation must hold real numbers, got dtype {raw.dtype}")
    arr = raw.astype(np.float64)
    single = arr.ndim == 1
    batch = arr[None] if single else arr
    if batch.ndim != 2 or batch.shape[1] != obs_dim:
        raise ValueError(
            f"observation must have shape ({obs_dim},) or (n, {obs_dim}), got {arr.shape}"
        )
    if obs_dim == OBS_DIM:
        fault = _first_fault(batch)
    else:
        fault = 0 if np.isfinite(batch).all() else 1
    if fault == 0:
        return batch, single
    if not np.isfinite(batch).all():  # the slow path: say what is wrong, and where
        bad = ~np.isfinite(batch)
        rows = np.flatnonzero(bad.any(axis=1)).tolist()
        fields = [name for name in OBS.names if bad[:, OBS.slices[name]].any()]
        raise ValueError(
            f"observation row(s) {rows} contain NaN or inf in field(s) {fields}; the "
            "controller's state is unchanged. Pass finite observations (the quad_env envs "
            "never return others)."
        )
    if obs_dim == OBS_DIM:
        outside = (batch < _LOW) | (batch > _HIGH)
        if outside.any():
            rows = np.flatnonzero(outside.any(axis=1)).tolist()
            fields = [name for name in OBS.names if outside[:, OBS.slices[name]].any()]
            raise ValueError(
                f"observation row(s) {rows} lie outside the observation space's bounds in "
                f"field(s) {fields} (quad_env.OBS.low/high); the controller's state is "
                "unchanged. Pass observations of a quad_env env."
            )
        q = batch[:, _Q]
        norm = np.sqrt(np.einsum("ij,ij->i", q, q))
        if (np.abs(norm - 1.0) > UNIT_SLACK).any():
            rows = np.flatnonzero(np.abs(norm - 1.0) > UNIT_SLACK).tolist()
            raise ValueError(
                f"observation row(s) {rows}: the attitude q is not a unit quaternion (norm "
                f"{norm[rows[0]]:.3g}); the controller's state is unchanged"
            )
    return batch, single
