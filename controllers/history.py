"""A trained policy's short memory: the observation followed by its last actions and readings.

A policy trained with ``python -m train --history K`` sees, at every decision, the observation
(:data:`quad_env.OBS`) followed by its own last K actions and the last K readings of the
observation fields it remembers (``--history-obs``; by default ``omega``, the body rates),
newest first::

    [obs_t, a_{t-1}, …, a_{t-K}, s_{t-1}, …, s_{t-K}]      (OBS_DIM + (4 + S) K entries)

where ``s`` is the remembered fields' entries of one observation, in the order named (S of
them: 3 for ``omega``, 7 for ``omega rotor``). A memoryless policy cannot tell a slow motor, a
heavy vehicle or a delayed sensor from the nominal one in a single observation; the response
of the rates (and, with ``rotor``, of the measured rotor speeds) to the last commands tells
them apart, and the actions still in the loop (up to the sensor plus actuator latency) are
what the next rates depend on. At the start of an episode the history holds a steady state:
every past action is the one that gives the measured rotor speeds (``a = 2 ω/ω_max − 1``)
and every past reading is the current one. Training (``train.vec_env.QuadVecEnv``) and
loading (``controllers.sb3``) build the input with this one class, so a policy sees in
evaluation exactly what it saw in training.
"""

from __future__ import annotations

import numpy as np

from controllers import given as given_vehicle
from quad_env import OBS, OBS_DIM

#: The observation fields a memory remembers unless told otherwise: the body rates (the
#: layout of every run before ``--history-obs``).
RATES = ("omega",)
#: The longest history accepted (steps).
MAX_STEPS = 32


def check_steps(steps: object) -> int:
    """``steps`` as a history length in [0, MAX_STEPS], or one ``ValueError`` that says so."""
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)):
        raise ValueError(f"history must be a whole number of steps, got {steps!r}")
    if not 0 <= steps <= MAX_STEPS:
        raise ValueError(f"history must be in [0, {MAX_STEPS}] steps, got {steps}")
    return int(steps)


def check_fields(fields: object) -> tuple[str, ...]:
    """``fields`` as names of the observation's entries to remember, each a field of
    :data:`quad_env.OBS` or one component of it (``("omega", "rotor", "vel.z")``), no entry
    twice; or one ``ValueError`` that says what is valid."""
    if not isinstance(fields, (list, tuple)) or not all(isinstance(f, str) for f in fields):
        raise ValueError(f"the remembered fields must be a list of names, got {fields!r}")
    names = tuple(fields)
    entries: list[int] = []
    for name in names:
        try:
            entries += OBS.indices([name])
        except ValueError as exc:
            raise ValueError(f"cannot remember {name!r}: {exc}") from None
    if len(set(entries)) != len(entries):
        raise ValueError(f"each remembered entry once, got {list(names)}")
    return names


def remembered(fields: tuple[str, ...] = RATES) -> np.ndarray:
    """The observation's indices that one step of the memory keeps, in the order named."""
    return np.array([i for name in check_fields(fields) for i in OBS.indices([name])], dtype=int)


def per_step(fields: tuple[str, ...] = RATES) -> int:
    """Entries of the memory per step: the action (4) and the remembered readings."""
    return 4 + len(remembered(fields))


def input_dim(steps: int, fields: tuple[str, ...] = RATES, given: bool = False) -> int:
    """Length of the policy's input for a history of ``steps`` remembering ``fields``, then
    with ``given`` the vehicle given (:mod:`controllers.given`)."""
    return OBS_DIM + per_step(fields) * check_steps(steps) + given_vehicle.DIM * bool(given)


def input_bounds(
    steps: int, fields: tuple[str, ...] = RATES, given: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the policy's input, float32: the observation's, then [-1, 1] for the
    actions and the remembered fields' bounds for their readings, then with ``given`` those
    of the vehicle given."""
    seen = remembered(fields)
    told = given_vehicle.bounds() if given else (np.zeros(0), np.zeros(0))
    low = [OBS.low, -np.ones(4 * steps), np.tile(OBS.low[seen], steps), told[0]]
    high = [OBS.high, np.ones(4 * steps), np.tile(OBS.high[seen], steps), told[1]]
    return np.concatenate(low).astype(np.float32), np.concatenate(high).astype(np.float32)


class History:
    """The last ``steps`` actions and readings of ``fields`` of each of ``n`` episodes."""

    def __init__(self, steps: int, n: int, fields: tuple[str, ...] = RATES) -> None:
        self.steps = check_steps(steps)
        self.n = int(n)
        self.fields = check_fields(fields)
        self.index = remembered(self.fields)
        self.actions = np.zeros((self.n, self.steps, 4))
        self.readings = np.zeros((self.n, self.steps, len(self.index)))

    def start(self, obs: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Begin the episodes of ``rows`` (a mask or indices; all when None) at ``obs``
        (the batch (n, OBS_DIM) of observations): a steady state (see the module)."""
        sel = slice(None) if rows is None else rows
        obs = np.asarray(obs, dtype=np.float64)
        hold = np.clip(2.0 * obs[sel, OBS.slices["rotor"]] - 1.0, -1.0, 1.0)
        self.actions[sel] = hold[:, None, :]
        self.readings[sel] = obs[sel][:, self.index][:, None, :]

    def inputs(self, obs: np.ndarray) -> np.ndarray:
        """The policy's input (n, :func:`input_dim`), float32, for observations ``obs``."""
        obs = np.asarray(obs, dtype=np.float64)
        parts = [obs, self.actions.reshape(self.n, -1), self.readings.reshape(self.n, -1)]
        return np.concatenate(parts, axis=1).astype(np.float32)

    def push(self, obs: np.ndarray, actions: np.ndarray) -> None:
        """Remember the decision just taken: ``actions`` (n, 4), chosen at ``obs``."""
        if not self.steps:
            return
        obs = np.asarray(obs, dtype=np.float64)
        self.actions[:, 1:] = self.actions[:, :-1]
        self.readings[:, 1:] = self.readings[:, :-1]
        self.actions[:, 0] = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
        self.readings[:, 0] = obs[:, self.index]


def positions(
    shorter: int, steps: int, fields: tuple[str, ...] = RATES, given: bool = False
) -> np.ndarray:
    """Where each entry of the input with a history of ``shorter`` steps lies in the input
    with ``steps`` (≥ ``shorter``), both remembering ``fields`` (and both given the vehicle
    or neither): the observation in place, each remembered action and reading at its own
    step, the vehicle given last (``train --init-from`` a run with a shorter history)."""
    shorter, steps = check_steps(shorter), check_steps(steps)
    if shorter > steps:
        raise ValueError(f"a history of {shorter} steps does not fit in one of {steps}")
    size = len(remembered(fields))
    actions = OBS_DIM + np.arange(4 * shorter)
    readings = OBS_DIM + 4 * steps + np.arange(size * shorter)
    told = input_dim(steps, fields) + np.arange(given_vehicle.DIM * bool(given))
    return np.concatenate([np.arange(OBS_DIM), actions, readings, told])


def steady_statistics(
    mean: np.ndarray,
    var: np.ndarray,
    steps: int,
    fields: tuple[str, ...] = RATES,
    given: bool = False,
) -> tuple[np.ndarray, ...]:
    """(mean, var) of the input with a history of ``steps`` remembering ``fields`` from those
    of the observation alone (each ``OBS_DIM`` long): a remembered action is distributed as
    the action that holds the measured rotor speeds, a remembered reading as the current one
    (the steady state of :meth:`History.start`); with ``given``, the vehicle given as the
    paper's (mean 0, variance 1)."""
    rotor, seen = OBS.slices["rotor"], remembered(fields)
    told = given_vehicle.DIM * bool(given)
    means = [mean, np.tile(2.0 * mean[rotor] - 1.0, steps), np.tile(mean[seen], steps)]
    variances = [var, np.tile(4.0 * var[rotor], steps), np.tile(var[seen], steps)]
    return np.concatenate([*means, np.zeros(told)]), np.concatenate([*variances, np.ones(told)])
