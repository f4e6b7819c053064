"""The mixer inverse shared by the classical controllers: (f, Γ) → rotor speeds, with saturation.

Eq. (2) is ``[f, Γ] = M s`` with ``s_i = ω_i²``; its exact inverse ``s = M⁻¹ [f, Γ]`` is used
whenever the result lies in the rotor box ``0 ≤ s_i ≤ ω_max²``. Otherwise the request is split
into a collective part ``c = f/(4 kt)`` (the same on every rotor) and a torque part
``s_Γ = M⁻¹ [0, Γ]`` (zero sum), and, like an "air mode" mixer:

1. the collective thrust is moved first, into the interval where ``c + s_Γ`` fits the box,
   so the torque is delivered exactly at the nearest feasible thrust;
2. if no thrust fits (the torque alone spans more than the box), the torque is scaled down
   by the largest factor that fits and the collective centred: the torque direction is kept.

Batched: every function takes arrays with a leading batch axis.
"""

from __future__ import annotations

import numpy as np

from quad_env import QuadrotorParams
from quad_env.sim.dynamics import mixer_matrix


class Mixer:
    """Exact inverse of eq. (2) with direction-preserving saturation for one vehicle."""

    def __init__(self, params: QuadrotorParams) -> None:
        self.params = params
        self.matrix = mixer_matrix(params)
        if params.kc <= 0.0 or np.linalg.cond(self.matrix) > 1e12:
            raise ValueError(
                f"the nominal vehicle's rotors cannot make every torque (kc = {params.kc:g}: "
                "no yaw torque), so eq. (2) has no inverse; the classical controllers need "
                "kc > 0 (the tabulated controller searches the rotor box instead)"
            )
        self.inverse = np.linalg.inv(self.matrix)
        self.s_max = params.omega_max**2

    def squared_speeds(self, wrench: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """ω² (n, 4) for requests [f, Γx, Γy, Γz] (n, 4), and whether each was saturated."""
        wrench = np.atleast_2d(np.asarray(wrench, dtype=float))
        s_torque = wrench[:, 1:] @ self.inverse[:, 1:].T  # M⁻¹ [0, Γ], sums to zero
        c = wrench[:, 0] / (4.0 * self.params.kt)
        lo = -s_torque.min(axis=1)  # c must be >= this for every s_i >= 0
        hi = self.s_max - s_torque.max(axis=1)  # and <= this for every s_i <= s_max
        fits = lo <= hi + 1e-12 * self.s_max  # rounding of requests on the boundary
        span = s_torque.max(axis=1) - s_torque.min(axis=1)
        scale = np.where(fits, 1.0, self.s_max / np.maximum(span, self.s_max))
        c_new = np.where(fits, np.clip(c, lo, np.maximum(lo, hi)), scale * lo)
        s = c_new[:, None] + scale[:, None] * s_torque
        s = np.clip(s, 0.0, self.s_max)  # only rounding is clipped here
        saturated = (~fits) | (np.abs(c_new - c) > 1e-9 * self.s_max)
        return s, saturated

    def actions(self, wrench: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Env actions a = 2 ω/ω_max − 1 (n, 4) float32 and the saturation flags."""
        s, saturated = self.squared_speeds(wrench)
        omega = np.sqrt(s)
        return (2.0 * omega / self.params.omega_max - 1.0).astype(np.float32), saturated

    def wrench(self, omega: np.ndarray) -> np.ndarray:
        """Eq. (2) forward: [f, Γ] (n, 4) of rotor speeds (n, 4)."""
        return np.atleast_2d(np.asarray(omega, dtype=float)) ** 2 @ self.matrix.T
