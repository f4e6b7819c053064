"""The per-env runtime of wind and kicks: the arrays the kernel reads and their updates per step."""

from __future__ import annotations

import math

import numpy as np

from quad_env.disturbances.kicks import KickModel, _direction
from quad_env.disturbances.wind import TF_COEF, TF_MEAN, TF_SIZE, TF_Z, WindModel, turbulence_step
from quad_env.sim import _kernel
from quad_env.sim.params import TS


class Disturbances:
    """Wind and kicks of n envs: the arrays the kernel reads and their updates per step."""

    def __init__(
        self, n: int, wind: WindModel | None, kicks: KickModel | None, substeps: int
    ) -> None:
        self._n = n
        self.wind_model = wind
        self.kick_model = kicks if kicks is not None and kicks.on else None
        self.active = wind is not None or self.kick_model is not None
        """Whether the kernel integrates with wind and an external wrench."""
        rows = n if self.active else 0
        self.wind = np.zeros((rows, substeps, 3))
        """World air velocity over each RK4 step of the last (or coming) control step, m/s."""
        self.ext = np.zeros((rows, _kernel.N_E))
        """World force (N) and body torque (N m) of the current kicks (rows ``E_*``)."""
        self.arm = wind.torque_arm if wind is not None else 0.0
        self._h = TS / substeps
        self._turbulent = wind is not None and wind.turbulent
        # each env's mean wind and turbulence filters, by column, as the compiled step reads them
        self._filters = np.zeros((n if wind is not None else 0, TF_SIZE))
        if self._turbulent:
            self._streams = np.zeros(n, dtype=np.uint64)
        if self.kick_model is not None:
            self._p = 1.0 - math.exp(-self.kick_model.rate * TS)
            self._next = np.zeros(n, dtype=np.int64)
            self._left = np.zeros(n, dtype=np.int64)

    def restart(self, rngs: list, rows: np.ndarray) -> None:
        """New episodes in ``rows`` (indices): their mean wind, turbulence and kick clock."""
        if not self.active or rows.size == 0:
            return
        w, kick = self.wind_model, self.kick_model
        filters = self._filters
        for i in rows:
            rng = rngs[i]
            if w is not None:
                mean = w.draw_mean(rng)
                filters[i, TF_MEAN:TF_SIZE] = mean
                self.wind[i] = mean
                if self._turbulent:
                    filters[i, TF_COEF:TF_MEAN] = w.coefficients(mean, self._h)
                    filters[i, TF_Z:TF_COEF] = w.initial_state(mean, rng)
                    self._streams[i] = rng.integers(0, 2**64, dtype=np.uint64)
            if kick is not None:
                self._next[i] = rng.geometric(self._p) - 1
        if kick is not None:
            self.ext[rows] = 0.0
            self._left[rows] = 0

    def step(self, rngs: list, rows: np.ndarray) -> None:
        """Before the kernel steps ``rows``: this step's kicks and wind."""
        kick = self.kick_model
        if kick is not None:
            left = self._left[rows] - 1
            self._left[rows] = np.maximum(left, 0)
            self.ext[rows[left <= 0]] = 0.0
            nxt = self._next[rows]
            self._next[rows] = nxt - 1
            for i in rows[nxt == 0]:
                rng = rngs[i]
                if kick.force > 0:
                    self.ext[i, _kernel.E_FORCE : _kernel.E_FORCE + 3] = kick.force * _direction(
                        rng
                    )
                if kick.torque > 0:
                    self.ext[i, _kernel.E_TORQUE : _kernel.E_TORQUE + 3] = kick.torque * _direction(
                        rng
                    )
                self._left[i] = kick.steps
                self._next[i] = rng.geometric(self._p) - 1
        if self._turbulent and rows.size:
            turbulence_step(self._filters, self._streams, rows, self.wind)

    def air_velocity(self) -> np.ndarray:
        """Each env's air velocity over the last RK4 step (n, 3), m/s (a copy)."""
        if self.wind_model is None:
            return np.zeros((self._n, 3))
        return self.wind[:, -1].copy()
