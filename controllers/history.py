"""A trained policy's short memory: the observation followed by its last actions and gyro readings.

A policy trained with ``python -m train --history K`` sees, at every decision, the observation
(:data:`quad_env.OBS`) followed by its own last K actions and the last K body-rate readings
(the ``omega`` field of the K observations before this one), newest first::

    [obs_t, a_{t-1}, …, a_{t-K}, Ω_{t-1}, …, Ω_{t-K}]      (OBS_DIM + 7 K entries)

A memoryless policy cannot tell a slow motor, a heavy vehicle or a delayed sensor from the
nominal one in a single observation; the response of the rates to the last commands tells
them apart, and the actions still in the loop (up to the sensor plus actuator latency) are
what the next rates depend on. At the start of an episode the history holds a steady state:
every past action is the one that gives the measured rotor speeds (``a = 2 ω/ω_max − 1``)
and every past rate is the current one. Training (``train.vec_env.QuadVecEnv``) and loading
(``controllers.sb3``) build the input with this one class, so a policy sees in evaluation
exactly what it saw in training.
"""

from __future__ import annotations

import numpy as np

from quad_env import OBS, OBS_DIM

#: Entries of the history per step: the action (4) and the body rates (3).
PER_STEP = 7
#: The longest history accepted (steps).
MAX_STEPS = 32


def check_steps(steps: object) -> int:
    """``steps`` as a history length in [0, MAX_STEPS], or one ``ValueError`` that says so."""
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)):
        raise ValueError(f"history must be a whole number of steps, got {steps!r}")
    if not 0 <= steps <= MAX_STEPS:
        raise ValueError(f"history must be in [0, {MAX_STEPS}] steps, got {steps}")
    return int(steps)


def input_dim(steps: int) -> int:
    """Length of the policy's input for a history of ``steps``."""
    return OBS_DIM + PER_STEP * check_steps(steps)


def input_bounds(steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the policy's input, float32: the observation's, then [-1, 1] for the
    actions and the ``omega`` field's bounds for the rates."""
    omega = OBS.slices["omega"]
    low = [OBS.low, -np.ones(4 * steps), np.tile(OBS.low[omega], steps)]
    high = [OBS.high, np.ones(4 * steps), np.tile(OBS.high[omega], steps)]
    return np.concatenate(low).astype(np.float32), np.concatenate(high).astype(np.float32)


class History:
    """The last ``steps`` actions and body-rate readings of each of ``n`` episodes."""

    def __init__(self, steps: int, n: int) -> None:
        self.steps = check_steps(steps)
        self.n = int(n)
        self.actions = np.zeros((self.n, self.steps, 4))
        self.rates = np.zeros((self.n, self.steps, 3))

    def start(self, obs: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Begin the episodes of ``rows`` (a mask or indices; all when None) at ``obs``
        (the batch (n, OBS_DIM) of observations): a steady state (see the module)."""
        sel = slice(None) if rows is None else rows
        obs = np.asarray(obs, dtype=np.float64)
        hold = np.clip(2.0 * obs[sel, OBS.slices["rotor"]] - 1.0, -1.0, 1.0)
        self.actions[sel] = hold[:, None, :]
        self.rates[sel] = obs[sel, OBS.slices["omega"]][:, None, :]

    def inputs(self, obs: np.ndarray) -> np.ndarray:
        """The policy's input (n, OBS_DIM + 7 steps), float32, for observations ``obs``."""
        obs = np.asarray(obs, dtype=np.float64)
        parts = [obs, self.actions.reshape(self.n, -1), self.rates.reshape(self.n, -1)]
        return np.concatenate(parts, axis=1).astype(np.float32)

    def push(self, obs: np.ndarray, actions: np.ndarray) -> None:
        """Remember the decision just taken: ``actions`` (n, 4), chosen at ``obs``."""
        if not self.steps:
            return
        obs = np.asarray(obs, dtype=np.float64)
        self.actions[:, 1:] = self.actions[:, :-1]
        self.rates[:, 1:] = self.rates[:, :-1]
        self.actions[:, 0] = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
        self.rates[:, 0] = obs[:, OBS.slices["omega"]]


def positions(shorter: int, steps: int) -> np.ndarray:
    """Where each entry of the input with a history of ``shorter`` steps lies in the input
    with ``steps`` (≥ ``shorter``): the observation in place, each remembered action and rate
    at its own step (``train --init-from`` a run with a shorter history)."""
    shorter, steps = check_steps(shorter), check_steps(steps)
    if shorter > steps:
        raise ValueError(f"a history of {shorter} steps does not fit in one of {steps}")
    actions = OBS_DIM + np.arange(4 * shorter)
    rates = OBS_DIM + 4 * steps + np.arange(3 * shorter)
    return np.concatenate([np.arange(OBS_DIM), actions, rates])


def steady_statistics(mean: np.ndarray, var: np.ndarray, steps: int) -> tuple[np.ndarray, ...]:
    """(mean, var) of the input with a history of ``steps`` from those of the observation
    alone (each ``OBS_DIM`` long): a remembered action is distributed as the action that holds
    the measured rotor speeds, a remembered rate as the current rate (the steady state of
    :meth:`History.start`)."""
    rotor, omega = OBS.slices["rotor"], OBS.slices["omega"]
    means = [mean, np.tile(2.0 * mean[rotor] - 1.0, steps), np.tile(mean[omega], steps)]
    variances = [var, np.tile(4.0 * var[rotor], steps), np.tile(var[omega], steps)]
    return np.concatenate(means), np.concatenate(variances)
