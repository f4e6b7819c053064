"""Disturbance kicks: random force and torque impulses.

Kicks are force and torque impulses in the spirit of Learning-to-Fly's random disturbances
(Eschmann et al., 2024): they arrive as a Poisson process of ``rate`` per second (resolved to
control steps), each a force of magnitude ``force`` in a uniformly random world direction and a
torque of magnitude ``torque`` in a uniformly random body direction, held for ``duration``
(whole control steps). Everything is drawn from each env's own generator, so a sub-env of the
vector env sees what a single env with the same seed sees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from quad_env.infra.checks import check_number, coerce_config
from quad_env.sim.params import TS


@dataclass(frozen=True)
class KickModel:
    """Random force/torque impulses (``kicks=``); rate 0 = off."""

    rate: float = 0.0
    """Mean number of kicks per second (Poisson arrivals)."""
    force: float = 0.0
    """Magnitude of each kick's force, N (direction uniform on the sphere, world frame)."""
    torque: float = 0.0
    """Magnitude of each kick's torque, N m (direction uniform on the sphere, body frame)."""
    duration: float = TS
    """How long each kick lasts, s (rounded to whole control steps, at least one)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "rate", check_number("kicks.rate", self.rate, 0, 100, unit="/s"))
        object.__setattr__(self, "force", check_number("kicks.force", self.force, 0, 1e3, unit="N"))
        object.__setattr__(
            self, "torque", check_number("kicks.torque", self.torque, 0, 1e2, unit="N m")
        )
        d = check_number("kicks.duration", self.duration, 0, 10, low_open=True, unit="s")
        object.__setattr__(self, "duration", d)

    @classmethod
    def coerce(cls, value: Any) -> KickModel | None:
        """``None``, a :class:`KickModel`, or a dict of its fields."""
        return coerce_config(cls, value, "kicks", "{'rate': 1.0, 'force': 2.0}")

    @property
    def steps(self) -> int:
        """Control steps each kick lasts."""
        return max(1, round(self.duration / TS))

    @property
    def on(self) -> bool:
        """Whether any kick ever happens."""
        return self.rate > 0 and (self.force > 0 or self.torque > 0)


def _direction(rng: np.random.Generator) -> np.ndarray:
    v = rng.standard_normal(3)
    return v / max(math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]), 1e-300)
