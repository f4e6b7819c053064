"""ErrorAdaptation: the low-pass filtered prediction error of eq. (10).

The raw error of the map is ``ε_k = p(x_{k−1}, u_{k−1}) − v_k`` (prediction minus measurement);
eq. (10)'s numerical low-pass filter with damping α ∈ (0, 1] is
``ε̄_k = ε̄_{k−1} + α (ε_k − ε̄_{k−1})`` (α = 1: no filtering; α → 0: very slow). The search
then uses the corrected prediction ``p(x_k, u) − ε̄_k``. α = 0 switches adaptation off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_env.infra.jit import njit as _jit


@_jit
def adapt(eps, predicted, measured, alpha):  # pragma: no cover - compiled
    """In place: eps += alpha (predicted − measured − eps), eq. (10)."""
    for i in range(eps.shape[0]):
        eps[i] += alpha * (predicted[i] - measured[i] - eps[i])


@dataclass(frozen=True)
class ErrorAdaptation:
    """Damping coefficient α of eq. (10); 0 turns the adaptation off."""

    alpha: float = 0.1

    def __post_init__(self) -> None:
        if not (
            isinstance(self.alpha, (int, float))
            and math.isfinite(self.alpha)
            and 0.0 <= self.alpha <= 1.0
        ):
            raise ValueError(f"alpha must be in (0, 1] (0 = adaptation off), got {self.alpha!r}")

    def update(self, eps: np.ndarray, predicted: np.ndarray, measured: np.ndarray) -> np.ndarray:
        """ε̄_k from ε̄_{k−1}, the prediction made at k−1 and the measurement at k."""
        out = np.array(eps, dtype=float)
        adapt(
            out, np.asarray(predicted, dtype=float), np.asarray(measured, dtype=float), self.alpha
        )
        return out
