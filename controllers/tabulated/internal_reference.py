"""InternalReference: the discrete first-order reference system of every axis, eq. (6)-(7).

``x^g_{k+1} = e^{A Ts} (x_k − x_c) + x_c`` with ``A = −1/τ`` per axis (the paper's canonical
first-order ``W(s) = 1/(τ s + 1)``), so ``e^{A Ts} = exp(−Ts/τ)``. The paper's time constants
(section 4) are 1/30 s for the attitude error e_R, 1/50 s for the body rates Ω and 1/2 s for
the vertical velocity v_z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_env import TS
from quad_env.jit import njit as _jit


@_jit
def reference_step(x, x_c, decay):  # pragma: no cover - compiled
    """Eq. (7) for one axis: e^{A Ts} (x − x_c) + x_c with e^{A Ts} = decay."""
    return decay * (x - x_c) + x_c


@dataclass(frozen=True)
class InternalReference:
    """Time constants (s) of the reference systems and the altitude gain that sets v_c.

    The attitude reference drives the attitude error e to zero, ``e^g_{k+1} = e^{−Ts/τ_R} e_k``;
    the rotation it needs over the step is the body-rate set point
    ``Ω_c = Ω_r − (1 − e^{−Ts/τ_R}) e_k / Ts`` (eq. 15, e_R ≈ −Ts Ω). The rate reference then
    gives ``Ω^g_{k+1}`` toward ``Ω_c`` (plus the reference's acceleration over the step), and the
    vertical reference ``v^g_{k+1}`` (the paper's first order with τ_v) toward

    ``v_c = v_{z,r} + k_z (z_r − z) + k_v (v_{z,r} − v_z)``,  ``k_v = k_z τ_v``.

    The altitude-to-v_z law is ours (the paper gives none): the lead term k_v cancels the pole
    of the v_z reference, so that altitude follows with the poles −1/τ_v and −k_z,
    ``(τ_v s + 1)(s + k_z) = 0``, instead of the double pole −1/(2 τ_v) of the plain
    proportional law with k_z = 1/(4 τ_v) (a 1 s time constant that left the vehicle 1.4 m
    low 1.5 s after the paper's flip). k_z defaults to 2/τ_v (4 1/s for τ_v = 1/2 s).
    ``altitude_lead=False`` gives the plain law ``k_v = 0``.
    """

    attitude: float = 1.0 / 30.0
    rate: float = 1.0 / 50.0
    vertical: float = 1.0 / 2.0
    altitude_gain: float | None = None
    altitude_lead: bool = True

    def __post_init__(self) -> None:
        for name in ("attitude", "rate", "vertical"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(
                    f"InternalReference.{name} time constant must be > 0 s, got {value!r}"
                )
        if self.altitude_gain is not None and not (
            math.isfinite(self.altitude_gain) and self.altitude_gain >= 0
        ):
            raise ValueError(f"altitude_gain must be >= 0 1/s, got {self.altitude_gain!r}")

    @property
    def k_z(self) -> float:
        """Gain from altitude error to vertical-velocity set point, 1/s."""
        if self.altitude_gain is not None:
            return self.altitude_gain
        return 2.0 / self.vertical if self.altitude_lead else 1.0 / (4.0 * self.vertical)

    @property
    def k_v(self) -> float:
        """Gain of the vertical-velocity error in v_c (the lead), dimensionless."""
        return self.k_z * self.vertical if self.altitude_lead else 0.0

    def altitude_gains(self) -> np.ndarray:
        """(k_z, k_v) as the compiled step reads them."""
        return np.array([self.k_z, self.k_v])

    def decays(self) -> np.ndarray:
        """e^{A Ts} for attitude, rate and vertical velocity."""
        return np.exp(-TS / np.array([self.attitude, self.rate, self.vertical]))

    def step(self, x: np.ndarray, x_c: np.ndarray, axis: str) -> np.ndarray:
        """x^g_{k+1} of eq. (7) on ``axis`` ("attitude", "rate" or "vertical")."""
        decay = self.decays()[("attitude", "rate", "vertical").index(axis)]
        return reference_step(np.asarray(x, dtype=float), np.asarray(x_c, dtype=float), decay)
