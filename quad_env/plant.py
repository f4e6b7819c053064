"""The simulated plant: its validated configuration and the batch of arrays the kernel steps."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quad_env import _kernel
from quad_env.disturbances import Disturbances
from quad_env.dynamics import STATE_DIM
from quad_env.observation import OBS
from quad_env.params import PRESETS, TS, QuadrotorParams, check_can_hover
from quad_env.randomization import VehicleRandomization
from quad_env.reward import REWARD_TERMS, RewardWeights
from quad_env.task import check_number

PLANTS = ("full", "ideal")

#: Beyond these the episode ends with ``diverged``: |Ω| rad/s, |v| m/s, |p_i| m.
RATE_LIMIT, SPEED_LIMIT, POSITION_LIMIT = 100.0, 30.0, 100.0
#: The ground: the episode ends with ``crashed`` when z falls to it, m.
GROUND_Z = 0.0


def coerce_params(value: Any) -> QuadrotorParams:
    """``None`` (paper Table 2), a :class:`QuadrotorParams`, a dict of its fields, or the
    name of a preset (``QuadrotorParams.preset``)."""
    if value is None:
        return QuadrotorParams()
    if isinstance(value, QuadrotorParams):
        return value
    if isinstance(value, dict):
        return QuadrotorParams().replace(**value)
    if isinstance(value, str):
        return QuadrotorParams.preset(value)
    raise ValueError(
        "params must be a quad_env.QuadrotorParams (e.g. QuadrotorParams().replace(mass=0.6)), "
        f"a dict of its fields (e.g. {{'mass': 0.6}}), a preset name ({sorted(PRESETS)}) or "
        f"None, got {type(value).__name__}"
    )


@dataclass(frozen=True)
class PlantConfig:
    """Which plant is simulated and how (validated keyword arguments of every env)."""

    plant: str = "full"
    params: QuadrotorParams = field(default_factory=QuadrotorParams)
    """The nominal vehicle."""
    physics_substeps: int = 4
    gyro_noise_std: float = 0.0
    randomize: VehicleRandomization | None = None

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise ValueError(f"unknown plant {self.plant!r}; valid plants: {list(PLANTS)}")
        object.__setattr__(self, "params", coerce_params(self.params))
        check_can_hover(self.params)
        substeps = self.physics_substeps
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)):
            raise ValueError(f"physics_substeps must be an integer >= 1, got {substeps!r}")
        if not 1 <= substeps <= 1000:
            raise ValueError(f"physics_substeps must be in [1, 1000], got {substeps}")
        std = check_number("gyro_noise_std", self.gyro_noise_std, 0.0, 1.0, unit="rad/s")
        object.__setattr__(self, "gyro_noise_std", std)
        randomize = VehicleRandomization.coerce(self.randomize)
        if randomize is not None:
            randomize.check(self.params)
        object.__setattr__(self, "randomize", randomize)

    @property
    def motor(self) -> bool:
        """Whether rotor speeds follow the first-order motor model (the ``"full"`` plant)."""
        return self.plant == "full"


class PlantBatch:
    """The arrays the compiled kernel works on for n vehicles, and its two calls.

    Shared by the single env (n = 1) and the vector env, so both step the same code.
    ``params`` is one row for every vehicle, or one row each once :meth:`set_vehicle` gave a
    vehicle its own (domain randomisation).
    """

    def __init__(
        self, n: int, config: PlantConfig, weights: RewardWeights, max_attitude_error: float | None
    ) -> None:
        p = config.params
        lost = np.inf if max_attitude_error is None else float(max_attitude_error)
        self.config = config
        self.params = p.as_array()[None]
        self.weights = weights.as_array()
        limits = np.empty(_kernel.N_LIMITS)
        limits[_kernel.L_RATE], limits[_kernel.L_SPEED] = RATE_LIMIT, SPEED_LIMIT
        limits[_kernel.L_POSITION], limits[_kernel.L_GROUND] = POSITION_LIMIT, GROUND_Z
        limits[_kernel.L_ATTITUDE] = lost
        self.limits = limits
        self.state = np.zeros((n, STATE_DIM))
        self.last_action = np.full((n, 4), p.hover_action)
        self.cmd = np.zeros((n, 4))
        self.noise = np.zeros((n, 3))
        self.obs = np.zeros((n, OBS.dim), dtype=np.float32)
        self.terms = np.zeros((n, len(REWARD_TERMS) + 1))  # the terms, then the reward
        self.flags = np.zeros((n, _kernel.N_FLAGS), dtype=np.bool_)

    def set_vehicle(self, rows: np.ndarray, params: list[QuadrotorParams]) -> None:
        """Simulate the vehicles ``params`` in ``rows`` (indices) from now on."""
        if self.params.shape[0] == 1 and self.state.shape[0] > 1:
            self.params = np.repeat(self.params, self.state.shape[0], axis=0)
        for i, p in zip(rows, params, strict=True):
            self.params[i if self.params.shape[0] > 1 else 0] = p.as_array()

    def observe(self, refs: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Observation, reward terms and flags of the rows (all when None) at ``refs``."""
        if rows is None:
            self._observe(
                self.state,
                refs,
                self.noise,
                self.last_action,
                self.params,
                self.obs,
                self.terms,
                self.flags,
            )
            return
        params = self.params if self.params.shape[0] == 1 else self.params[rows]
        obs, terms, flags = self.obs[rows], self.terms[rows], self.flags[rows]
        self._observe(
            self.state[rows],
            refs,
            self.noise[rows],
            self.last_action[rows],
            params,
            obs,
            terms,
            flags,
        )
        self.obs[rows], self.terms[rows], self.flags[rows] = obs, terms, flags

    def _observe(self, state, refs, noise, last, params, obs, terms, flags) -> None:
        _kernel.observe(
            state,
            refs,
            noise,
            last,
            last,
            params,
            self.weights,
            self.limits,
            obs,
            terms,
            flags,
        )

    def step(self, actions: np.ndarray, refs: np.ndarray, air: Disturbances) -> bool:
        """One control step of every vehicle in the wind and external wrench of ``air`` (its
        arrays have 0 rows when it is off: still air, no wrench); False (nothing changed) on
        a non-finite action."""
        return bool(
            _kernel.env_step(
                actions,
                self.last_action,
                self.cmd,
                self.state,
                self.params,
                TS,
                self.config.physics_substeps,
                self.config.motor,
                air.wind,
                air.ext,
                air.arm,
                refs,
                self.noise,
                self.weights,
                self.limits,
                self.obs,
                self.terms,
                self.flags,
            )
        )
