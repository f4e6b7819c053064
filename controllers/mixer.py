"""The mixer inverse shared by the classical controllers: (f, Γ) → rotor speeds, with saturation.

Eq. (2) is ``[f, Γ] = M s`` with ``s_i = ω_i²``; its exact inverse ``s = M⁻¹ [f, Γ]`` is used
whenever the result lies in the rotor box ``0 ≤ s_i ≤ ω_max²``. Otherwise the request is split
into a collective part ``c = f/(4 kt)`` (the same on every rotor), a roll–pitch part
``s_rp = M⁻¹ [0, Γx, Γy, 0]`` and a yaw part ``s_y = M⁻¹ [0, 0, 0, Γz]`` (both zero sum), and
``s = c' + σ s_rp + k s_y`` is served in the priority order of common autopilots (PX4's
mixer, Betaflight's air mode) — roll and pitch, then thrust, then yaw:

1. roll and pitch in full (σ = 1) whenever some collective fits them; otherwise scaled down by
   the largest σ that fits, its direction kept, the collective centred;
2. thrust: ``c'`` is the request's collective moved into the interval of collectives that fit
   with some yaw share ``k ∈ [0, 1]`` (nearest point, so the tilt torque is delivered exactly);
3. yaw: the largest share k that fits at ``c'``.

A feasible request is met exactly, and the result is continuous in the request.
Yaw comes last because its torque ``kc Σ ±ω²`` is weak (kc/(kt L) = 0.58 on the paper's
vehicle): a yaw error asks for the largest rotor differences, and served first it would take
the thrust and the tilt authority that keep the vehicle in the air.

Batched: every function takes arrays with a leading batch axis.
"""

from __future__ import annotations

import numpy as np

from quad_env import QuadrotorParams
from quad_env.dynamics import mixer_matrix


class Mixer:
    """Exact inverse of eq. (2) with direction-preserving saturation for one vehicle."""

    def __init__(self, params: QuadrotorParams) -> None:
        self.params = params
        self.matrix = mixer_matrix(params)
        self.inverse = np.linalg.inv(self.matrix)
        self.s_max = params.omega_max**2

    def squared_speeds(self, wrench: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """ω² (n, 4) for requests [f, Γx, Γy, Γz] (n, 4), and whether each was saturated."""
        wrench = np.atleast_2d(np.asarray(wrench, dtype=float))
        s_max = self.s_max
        s_rp = wrench[:, 1:3] @ self.inverse[:, 1:3].T  # M⁻¹ [0, Γx, Γy, 0], sums to zero
        s_yaw = wrench[:, 3:4] * self.inverse[:, 3]  # M⁻¹ [0, 0, 0, Γz]
        c = wrench[:, 0] / (4.0 * self.params.kt)
        # 1. roll and pitch: scaled down only if no collective fits them
        span = s_rp.max(axis=1) - s_rp.min(axis=1)
        sigma = np.where(span <= s_max * (1 + 1e-12), 1.0, s_max / np.maximum(span, 1e-300))
        s_rp = sigma[:, None] * s_rp
        # 2. thrust: the nearest collective that fits with some yaw share k in [0, 1]
        c_lo, c_hi = self._collective_range(s_rp, s_yaw)
        c_new = np.clip(c, c_lo, np.maximum(c_lo, c_hi))
        # 3. yaw: the largest share that fits there
        k = self._yaw_share(c_new, s_rp, s_yaw)
        s = c_new[:, None] + s_rp + k[:, None] * s_yaw
        s = np.clip(s, 0.0, s_max)  # only rounding is clipped here
        tol = 1e-9 * s_max
        saturated = (sigma < 1.0) | (np.abs(c_new - c) > tol) | (k < 1.0 - 1e-9)
        return s, saturated

    def _collective_range(self, s_rp: np.ndarray, s_yaw: np.ndarray) -> tuple:
        """[min, max] of the collectives c for which some k ∈ [0, 1] fits
        ``c + s_rp + k s_yaw`` in the box: the projection of a convex polygon in (c, k),
        so its ends lie at k = 0, k = 1 or where two rotor bounds cross."""
        n, s_max = s_rp.shape[0], self.s_max
        ks = [np.zeros(n), np.ones(n)]
        for i in range(4):
            for j in range(4):
                dy = s_yaw[:, j] - s_yaw[:, i]
                safe = np.where(np.abs(dy) > 0, dy, 1.0)
                for gap in (0.0, s_max) if i < j else (s_max,):
                    # rotor i at a bound and rotor j at the same (gap 0) or the other one
                    k = (gap + s_rp[:, i] - s_rp[:, j]) / safe
                    ks.append(np.where(np.abs(dy) > 0, np.clip(k, 0.0, 1.0), 0.0))
        grid = np.stack(ks, axis=1)  # (n, candidates)
        rotors = s_rp[:, None, :] + grid[:, :, None] * s_yaw[:, None, :]
        lo = -rotors.min(axis=2)  # c + rotor >= 0
        hi = s_max - rotors.max(axis=2)  # c + rotor <= S
        feasible = lo <= hi + 1e-12 * s_max  # k = 0 always is (σ made it so)
        return np.where(feasible, lo, np.inf).min(axis=1), np.where(feasible, hi, -np.inf).max(
            axis=1
        )

    def _yaw_share(self, c: np.ndarray, s_rp: np.ndarray, s_yaw: np.ndarray) -> np.ndarray:
        """The largest k ∈ [0, 1] with 0 ≤ c + s_rp + k s_yaw ≤ ω_max² for every rotor."""
        base = c[:, None] + s_rp
        moves = np.abs(s_yaw) > 1e-12 * self.s_max  # below that, rounding of a zero yaw
        # room on each rotor, with the rounding of a request on the boundary (clipped later)
        room = np.maximum(np.where(s_yaw > 0, self.s_max - base, base), 0.0) + 1e-10 * self.s_max
        share = np.where(moves, room / np.where(moves, np.abs(s_yaw), 1.0), np.inf)
        return np.clip(share.min(axis=1), 0.0, 1.0)

    def actions(self, wrench: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Env actions a = 2 ω/ω_max − 1 (n, 4) float32 and the saturation flags."""
        s, saturated = self.squared_speeds(wrench)
        omega = np.sqrt(s)
        return (2.0 * omega / self.params.omega_max - 1.0).astype(np.float32), saturated

    def wrench(self, omega: np.ndarray) -> np.ndarray:
        """Eq. (2) forward: [f, Γ] (n, 4) of rotor speeds (n, 4)."""
        return np.atleast_2d(np.asarray(omega, dtype=float)) ** 2 @ self.matrix.T
