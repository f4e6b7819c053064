"""The open-loop baseline: every rotor at the hover speed, whatever the observation."""

from __future__ import annotations

from typing import Any

import numpy as np

from controllers.base import as_batch
from quad_env import OBS_DIM, QuadrotorParams


class HoverController:
    """Constant action ``2 ω_h/ω_max − 1`` (ω_h the hover speed): a floor for comparisons."""

    def __init__(self, params: QuadrotorParams | None = None) -> None:
        self.params = params or QuadrotorParams()

    def reset(self) -> None:
        pass

    def predict(
        self,
        obs: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        batch, single = as_batch(obs, OBS_DIM)
        action = np.full((batch.shape[0], 4), self.params.hover_action, dtype=np.float32)
        return (action[0] if single else action), state
