"""The simulated plant: the batch of arrays the compiled kernel steps, and its limits."""

from __future__ import annotations

from functools import lru_cache
from typing import Protocol

import numpy as np

from quad_env.sim import _kernel
from quad_env.sim.dynamics import STATE_DIM
from quad_env.sim.observation import OBS
from quad_env.sim.params import PARAM_FIELDS, TS, QuadrotorParams
from quad_env.sim.reward import REWARD_TERMS, RewardWeights

PLANTS = ("full", "ideal")

#: Beyond these the episode ends with ``diverged``: |Ω| rad/s, |v| m/s, |p_i| m.
RATE_LIMIT, SPEED_LIMIT, POSITION_LIMIT = 100.0, 30.0, 100.0
#: The ground: the episode ends with ``crashed`` when z falls to it, m.
GROUND_Z = 0.0


class Plant(Protocol):
    """What the batch needs of a plant configuration (``quad_env.envs.config.PlantConfig``)."""

    @property
    def params(self) -> QuadrotorParams: ...
    @property
    def physics_substeps(self) -> int: ...
    @property
    def motor(self) -> bool: ...


class Air(Protocol):
    """What a step needs of the disturbances (``quad_env.disturbances.batch.Disturbances``):
    wind (n, substeps, 3) and external wrench (n, 6), updated in place (0 rows: still air,
    no wrench), and the height ``arm`` (m) of the wind's centre of pressure."""

    wind: np.ndarray
    ext: np.ndarray
    arm: float


@lru_cache(maxsize=64)
def _settings(dt: float, substeps: int, motor: bool) -> np.ndarray:
    return _kernel.step_settings(dt, substeps, motor)


def integrate(
    state: np.ndarray,
    cmd: np.ndarray,
    params: np.ndarray,
    dt: float,
    substeps: int,
    motor: bool,
) -> np.ndarray:
    """The plant's compiled RK4 integration of states (n, 17) under rotor commands (n, 4)
    in still air, for vehicles ``params`` (one row, or one per state, ``as_array`` order);
    the new states (in place)."""
    _kernel.integrate(state, cmd, params, _settings(dt, substeps, motor), _kernel.still_air())
    return state


class PlantBatch:
    """The arrays the compiled kernel works on for n vehicles, and its two calls.

    Shared by the single env (n = 1) and the vector env, so both step the same code.
    ``params`` is one row for every vehicle, or one row each once :meth:`set_vehicle` gave a
    vehicle its own (domain randomisation). ``air`` (None: still air) gives the wind and
    wrench arrays the steps read.
    """

    def __init__(
        self,
        n: int,
        config: Plant,
        weights: RewardWeights,
        max_attitude_error: float | None,
        air: Air | None = None,
    ) -> None:
        p = config.params
        lost = np.inf if max_attitude_error is None else float(max_attitude_error)
        self.config = config
        self.weights = weights.as_array()
        limits = np.empty(_kernel.N_LIMITS)
        limits[_kernel.L_RATE], limits[_kernel.L_SPEED] = RATE_LIMIT, SPEED_LIMIT
        limits[_kernel.L_POSITION], limits[_kernel.L_GROUND] = POSITION_LIMIT, GROUND_Z
        limits[_kernel.L_ATTITUDE] = lost
        self.limits = limits
        arm = air.arm if air is not None else 0.0
        self.settings = _kernel.step_settings(
            TS, config.physics_substeps, config.motor, arm, self.weights, limits, p.hover_action
        )
        """The kernel's fixed settings (one ``_kernel.SETTINGS`` record): period, substeps,
        motor lag, the wind's torque arm ``arm`` (m), reward weights and limits, and the hover
        action a reset leaves as the last action."""
        self.state = np.zeros((n, STATE_DIM))
        """The plant states (n, 17)."""
        self.last_action = np.full((n, 4), p.hover_action)
        """The last clipped actions (n, 4)."""
        self.cmd = np.zeros((n, 4))
        """The last rotor-speed commands (n, 4), rad/s."""
        self.noise = np.zeros((n, 3))
        """The gyro noise added to the observed Ω (n, 3), rad/s."""
        self.obs = np.zeros((n, OBS.dim), dtype=np.float32)
        """The observations (n, OBS_DIM), float32."""
        self.terms = np.zeros((len(REWARD_TERMS) + 1, n))
        """The reward terms of every vehicle's last step, then the reward: a row each (``T_*``)."""
        self.flags = np.zeros((_kernel.N_FLAGS, n), dtype=np.bool_)
        """The failure flags of every vehicle now: a row each (``F_*``)."""
        self._params = p.as_array()[None]
        self._air = (air.wind, air.ext) if air is not None else _kernel.STILL_AIR_ARRAYS
        self.batch = self._bind()
        """All these arrays (and the air's), by name, as the compiled step reads them."""

    def _bind(self) -> _kernel.Batch:
        wind, ext = self._air
        return _kernel.Batch(
            state=self.state,
            cmd=self.cmd,
            last_action=self.last_action,
            params=self._params,
            noise=self.noise,
            wind=wind,
            ext=ext,
            obs=self.obs,
            terms=self.terms,
            flags=self.flags,
        )

    def __getstate__(self) -> dict:
        """The arrays, without their compiled view (rebuilt on unpickling)."""
        state = self.__dict__.copy()
        del state["batch"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.batch = self._bind()

    @property
    def params(self) -> np.ndarray:
        """The vehicle parameter rows: one for every vehicle (n, P) or one shared (1, P)."""
        return self._params

    @params.setter
    def params(self, rows: np.ndarray) -> None:
        self._params = rows
        _kernel.set_params(self.batch, rows)

    def set_vehicle(self, rows: np.ndarray, params: list[QuadrotorParams]) -> None:
        """Simulate the vehicles ``params`` in ``rows`` (indices) from now on."""
        if self.params.shape[0] == 1 and self.state.shape[0] > 1:
            self.params = np.repeat(self.params, self.state.shape[0], axis=0)
        for i, p in zip(rows, params, strict=True):  # (fault columns, if any, stay)
            self.params[i if self.params.shape[0] > 1 else 0, : len(PARAM_FIELDS)] = p.as_array()

    def observe(self, refs: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Observation, reward terms and flags of the rows (indices; all when None) at their
        references ``refs`` (one row each)."""
        which = np.arange(self.state.shape[0]) if rows is None else np.asarray(rows, np.int64)
        _kernel.observe_rows(self.batch, which, refs, self.settings)

    def restart(self, rows: np.ndarray, states: np.ndarray, refs: np.ndarray) -> None:
        """New episodes in ``rows`` (indices): their ``states`` (one row each), the nominal
        hover action as the last action, and their observation, reward terms and flags at
        ``refs`` (one row each), as :meth:`observe`."""
        states, refs = np.ascontiguousarray(states, float), np.ascontiguousarray(refs, float)
        _kernel.restart_rows(self.batch, rows, states, refs, self.settings)

    def step(self, actions: np.ndarray, refs: np.ndarray) -> bool:
        """One control step of every vehicle at the references ``refs`` in the air given at
        construction; False (nothing changed) on a non-finite action."""
        return bool(_kernel.env_step(actions, self.batch, refs, self.settings))
