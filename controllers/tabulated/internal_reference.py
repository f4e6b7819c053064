"""InternalReference (Figure 3's "Trajectory"): the first-order reference systems of eq. (6)-(7).

``x^g_{k+1} = e^{A Ts} (x_k − x_c) + x_c`` with ``A = −1/τ`` per axis (the paper's canonical
first-order ``W(s) = 1/(τ s + 1)``), so ``e^{A Ts} = exp(−Ts/τ)``. The paper's time constants
(section 4) are 1/30 s for the attitude error e_R, 1/50 s for the body rates Ω and 1/2 s for
the vertical velocity v_z. :func:`reference_targets` is the compiled block the controller
runs: the targets y^g_{k+1} = [Ω^g, v_z^g] of one observation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.tabulated.observer import (
    FIELD_AZ_REF,
    FIELD_DOMEGA_REF,
    FIELD_OMEGA_REF,
    FIELD_ROT_ERR,
    FIELD_VZ_REF,
    FIELD_Z_REF,
    X_RATE,
    X_VZ,
    field,
)
from quad_env import TS
from quad_env.infra.jit import njit as _jit

#: Entries of the decays array: e^{−Ts/τ} of the attitude, rate and vertical references.
D_ATTITUDE, D_RATE, D_VERTICAL = 0, 1, 2
#: Entries of the altitude-gains array (k_z, k_v).
G_Z, G_V = 0, 1


@_jit
def reference_step(x, x_c, decay):  # pragma: no cover - compiled
    """Eq. (7) for one axis: e^{A Ts} (x − x_c) + x_c with e^{A Ts} = decay."""
    return decay * (x - x_c) + x_c


@_jit
def reference_targets(obs, idx, scale, xs, z, decays, alt, weight, target):  # pragma: no cover
    """target ← W y^g_{k+1} = W [Ω^g, v_z^g] of the internal references (eq. 7), (4,).

    ``xs`` are the measured outputs (:mod:`observer`), ``z`` the altitude, ``decays`` and
    ``alt`` the arrays of :meth:`InternalReference.decays` and
    :meth:`InternalReference.altitude_gains`, ``weight`` W (4,).

    With e = log(q_r* ⊗ q) and δR = R(exp e), the reference rates seen from the body are
    δRᵀ Ω_r; the rate set point is Ω_c = δRᵀ Ω_r − (1 − e^{−Ts/τ_R}) e / Ts and the vertical
    one v_c = v_{z,r} + k_z (z_r − z) + k_v (v_{z,r} − v_z). Eq. (7) holds for the error
    x − x_c, so a moving set point enters as x^g_{k+1} = e^{A Ts} (x_k − x_c,k) + x_c,k+1,
    with x_c,k+1 − x_c,k taken from the reference's acceleration (δRᵀ Ω̇_r, a_{z,r}) over
    the step.
    """
    e0 = field(obs, idx, scale, FIELD_ROT_ERR, 0)
    e1 = field(obs, idx, scale, FIELD_ROT_ERR, 1)
    e2 = field(obs, idx, scale, FIELD_ROT_ERR, 2)
    ang = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    k = 0.5 if ang < 1e-9 else math.sin(0.5 * ang) / ang
    dw, dx, dy, dz = math.cos(0.5 * ang), k * e0, k * e1, k * e2
    rot = np.empty((3, 3))
    rot[0, 0] = 1 - 2 * (dy * dy + dz * dz)
    rot[0, 1] = 2 * (dx * dy - dw * dz)
    rot[0, 2] = 2 * (dx * dz + dw * dy)
    rot[1, 0] = 2 * (dx * dy + dw * dz)
    rot[1, 1] = 1 - 2 * (dx * dx + dz * dz)
    rot[1, 2] = 2 * (dy * dz - dw * dx)
    rot[2, 0] = 2 * (dx * dz - dw * dy)
    rot[2, 1] = 2 * (dy * dz + dw * dx)
    rot[2, 2] = 1 - 2 * (dx * dx + dy * dy)
    gain = (1.0 - decays[D_ATTITUDE]) / TS
    err = (e0, e1, e2)
    for j in range(3):
        rate_r = 0.0
        accel_r = 0.0
        for i in range(3):
            rate_r += rot[i, j] * field(obs, idx, scale, FIELD_OMEGA_REF, i)
            accel_r += rot[i, j] * field(obs, idx, scale, FIELD_DOMEGA_REF, i)
        rate_c = rate_r - gain * err[j]
        step = reference_step(xs[X_RATE + j], rate_c, decays[D_RATE])
        target[j] = weight[j] * (step + TS * accel_r)
    vz_r = field(obs, idx, scale, FIELD_VZ_REF, 0)
    vz = xs[X_VZ]
    z_r = field(obs, idx, scale, FIELD_Z_REF, 0)
    v_c = vz_r + alt[G_Z] * (z_r - z) + alt[G_V] * (vz_r - vz)
    accel_z = field(obs, idx, scale, FIELD_AZ_REF, 0)
    target[3] = weight[3] * (reference_step(vz, v_c, decays[D_VERTICAL]) + TS * accel_z)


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
    proportional law with k_z = 1/(4 τ_v) (a 1 s time constant). k_z defaults to 2/τ_v
    (4 1/s for τ_v = 1/2 s). ``altitude_lead=False`` gives the plain law ``k_v = 0``.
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
