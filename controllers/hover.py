"""The open-loop baseline: every rotor at the hover speed, whatever the observation."""

from __future__ import annotations

import numpy as np

from controllers.base import BatchController
from quad_env import QuadrotorParams


class HoverController(BatchController):
    """Constant action ``2 ω_h/ω_max − 1`` (ω_h the hover speed): a floor for comparisons."""

    def __init__(self, params: QuadrotorParams | None = None) -> None:
        self.params = params or QuadrotorParams()

    def act(self, batch: np.ndarray, deterministic: bool) -> np.ndarray:
        return np.full((batch.shape[0], 4), self.params.hover_action, dtype=np.float32)
