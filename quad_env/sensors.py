"""Sensor imperfections drawn per env from its own generator: white gyro noise.

Noise is drawn in blocks of :data:`BLOCK` steps (``normal(0, σ, (BLOCK, 3))``) so a batch of
envs with a generator each draws a few times per second rather than once per env and step.
The single env and the vector env share this class, so the same seed gives the same noise
in both; a new episode starts a new block.
"""

from __future__ import annotations

import numpy as np

#: Steps of noise drawn at a time (1 s at the control rate).
BLOCK = 100


class GyroNoise:
    """White noise on the observed body rates of n envs, σ per env (0 = off, draws nothing)."""

    def __init__(self, n: int) -> None:
        self.std = np.zeros(n)
        self._buf = np.zeros((n, BLOCK, 3))
        self._pos = np.full(n, BLOCK)
        self._rows = np.arange(n)

        self.active = False
        """Whether any env has noise (checked before drawing on every step)."""

    def restart(self, rows: np.ndarray, std: np.ndarray) -> None:
        """New episodes in ``rows`` (indices) with noise std ``std``; their old block is dropped."""
        self.std[rows] = std
        self._pos[rows] = BLOCK
        self.active = bool(self.std.any())

    def draw(self, rngs: list[np.random.Generator], out: np.ndarray, rows: np.ndarray) -> None:
        """Write the next noise sample of each env in ``rows`` (indices) into ``out[rows]``."""
        on = self.std[rows] > 0.0
        out[rows[~on]] = 0.0
        rows = rows[on]
        if rows.size == 0:
            return
        for i in rows[self._pos[rows] >= BLOCK]:
            self._buf[i] = rngs[i].normal(0.0, self.std[i], size=(BLOCK, 3))
            self._pos[i] = 0
        out[rows] = self._buf[rows, self._pos[rows]]
        self._pos[rows] += 1
