"""The geometric attitude controller on SO(3) of Lee, Leok and McClamroch (CDC 2010).

``e_Ω = Ω − Rᵀ R_d Ω_d`` and

``Γ = J (−k_R e_R − k_Ω e_Ω) + Ω × J Ω − J (Ω × Rᵀ R_d Ω_d − Rᵀ R_d Ω̇_d)``

(their eq. 11 with the gains written per unit inertia), so that for small errors every axis
obeys ``ë + k_Ω ė + k_R e = 0``: ``k_R = ω_n²``, ``k_Ω = 2 ζ ω_n``. Thrust from the shared
altitude loop, rotor speeds from the shared mixer (:mod:`controllers.classical`).

Attitude error. Lee 2010's ``e_R = ½ (R_dᵀ R − Rᵀ R_d)^∨ = sin θ n`` vanishes at θ = 180°:
exactly inverted there is no torque at all, and near it only a weak one (the error function
``½ tr(I − R_dᵀ R)`` has a critical point there). By default the error is the rotation vector
``e_R = θ n = log(R_dᵀ R)^∨`` (θ ≤ π, the short way; exponential coordinates, Bullo & Murray,
"Proportional derivative (PD) control on the Euclidean group", 1995; the quaternion form of
Brescianini, Hehn & D'Andrea, "Nonlinear quadrocopter attitude control", ETH 2013), which
equals Lee's to first order (same gains) and has magnitude π, with a definite axis, when
inverted. ``error_function="lee2010"`` gives the original for comparison.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.classical import (
    AltitudeLoop,
    ClassicalController,
    Measured,
    VehicleGains,
    relative_rates,
)
from controllers.estimation.motor_lag import MotorLagObserver
from quad_env import QuadrotorParams
from quad_env.sim.rotations import quat_conj, quat_log, quat_mul, vee

#: Attitude error functions: the rotation vector (default) or Lee 2010's sin θ n.
ERROR_FUNCTIONS = ("log", "lee2010")


@dataclass(frozen=True)
class GeometricGains(VehicleGains):
    """Closed-loop natural frequency and damping of the attitude error (every axis).

    Defaults from ``benchmarks/tune_classical.py`` on ``AttitudeTracking-v1`` (full plant):
    ω_n = 30 rad/s on the paper's vehicle, scaled to slower motors (see
    :func:`controllers.classical.attitude_natural_frequency`), ζ = 0.9.
    """

    @property
    def k_r(self) -> float:
        return self.omega_n**2

    @property
    def k_omega(self) -> float:
        return 2.0 * self.damping * self.omega_n


class GeometricController(ClassicalController):
    """Lee–Leok–McClamroch attitude control + altitude loop + air-mode mixer."""

    def __init__(
        self,
        params: QuadrotorParams | None = None,
        gains: GeometricGains | None = None,
        altitude: AltitudeLoop | None = None,
        error_function: str = "log",
        latency: MotorLagObserver | None = None,
        rotor_tau: float | None = None,
    ) -> None:
        super().__init__(params, altitude, latency, rotor_tau)
        self.gains = (gains or GeometricGains()).for_vehicle(self.params)
        if error_function not in ERROR_FUNCTIONS:
            raise ValueError(
                f"error_function must be one of {list(ERROR_FUNCTIONS)}, got {error_function!r}"
            )
        self.error_function = error_function

    def errors(self, m: Measured) -> tuple[np.ndarray, np.ndarray]:
        """(e_R, e_Ω), each (n, 3), body frame."""
        if self.error_function == "log":
            e_r = quat_log(quat_mul(quat_conj(m.q_ref), m.q))  # R_dᵀ R = R(q_d* ⊗ q)
        else:
            rt = np.swapaxes(m.rot, 1, 2)
            rdt = np.swapaxes(m.rot_ref, 1, 2)
            e_r = 0.5 * vee(rdt @ m.rot - rt @ m.rot_ref)
        rate_d, _ = relative_rates(m)
        return e_r, m.rate - rate_d

    def torque(self, m: Measured) -> np.ndarray:
        e_r, e_w = self.errors(m)
        rate_d, accel_d = relative_rates(m)
        j = self.inertia
        # −k_R e_R − k_Ω e_Ω = k_Ω (ω_c − e_Ω) with ω_c = −(k_R/k_Ω) e_R, capped by the
        # braking curve of the error angle |e_R| (log error; the same cap for Lee 2010's)
        k_r, k_w = self.gains.k_r, self.gains.k_omega
        angle = np.linalg.norm(e_r, axis=1)
        rate_c = self.braking.limit(-(k_r / k_w) * e_r, angle)
        feedback = j * (k_w * (rate_c - e_w))
        gyro = np.cross(m.rate, j * m.rate)
        feed_forward = -j * (np.cross(m.rate, rate_d) - accel_d)
        return feedback + gyro + feed_forward
