"""The cascaded attitude controller of common autopilots: quaternion P on attitude, PID on rates.

Attitude: with ``q_e = q* ⊗ q_d`` (the rotation from the body to the desired attitude, in
the body frame) the rate set point is ``Ω_sp = Rᵀ R_d Ω_d + k_q · 2 sgn(q_e,w) vec(q_e)``.
Rates: ``Γ = J (k_p e + k_i ∫e − k_d Ω̇_meas + Rᵀ R_d Ω̇_d) + Ω × J Ω`` with ``e = Ω_sp − Ω``,
the derivative on the measured rate (no kick on set-point steps), and an integrator that runs
only while the mixer is unsaturated and the rate error is small, and is clamped (anti-windup).
Per unit inertia the rate loop is first order with bandwidth k_p, so the cascade
``s² + k_p s + k_p k_q`` has ``ω_n = sqrt(k_p k_q)`` and ``ζ = k_p / (2 ω_n)``: the gains are
written from (ω_n, ζ).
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
from quad_env import TS, QuadrotorParams
from quad_env.sim.rotations import quat_conj, quat_mul


@dataclass(frozen=True)
class PIDGains(VehicleGains):
    """Cascade natural frequency and damping, integral and derivative terms (every axis).

    Defaults from ``benchmarks/tune_classical.py`` on ``AttitudeTracking-v1`` (full plant):
    ω_n = 30 rad/s on the paper's vehicle, scaled to slower motors (see
    :func:`controllers.classical.attitude_natural_frequency`), ζ = 0.9.
    """

    integral: float = 0.05
    """k_i / (k_p ω_n): the rate integral's zero at 0.05 ω_n (1.5 rad/s), kept low: the phase
    lag of a higher zero puts a limit cycle on vehicles whose motors are slower than nominal."""
    derivative: float = 0.01
    """k_d, s: derivative on the measured rate, per unit inertia."""
    integral_limit: float = 2.0
    """|∫e| clamp, rad."""
    integral_band: float = 1.0
    """|e| (rad/s, per axis) below which the rate integral runs: conditional integration, so
    the large rate errors of a flip do not wind it up."""

    @property
    def k_p(self) -> float:
        return 2.0 * self.damping * self.omega_n

    @property
    def k_q(self) -> float:
        return self.omega_n / (2.0 * self.damping)

    @property
    def k_i(self) -> float:
        return self.integral * self.omega_n * self.k_p


class PIDController(ClassicalController):
    """Quaternion-P / rate-PID cascade + altitude loop + air-mode mixer."""

    def __init__(
        self,
        params: QuadrotorParams | None = None,
        gains: PIDGains | None = None,
        altitude: AltitudeLoop | None = None,
        latency: MotorLagObserver | None = None,
        rotor_tau: float | None = None,
    ) -> None:
        super().__init__(params, altitude, latency, rotor_tau)
        self.gains = (gains or PIDGains()).for_vehicle(self.params)
        self._allocate(1)

    def _allocate(self, n: int) -> None:
        self._integral = np.zeros((n, 3))
        self._last_rate = np.full((n, 3), np.nan)

    def reset(self) -> None:
        super().reset()
        self._allocate(self._integral.shape[0])

    def reset_rows(self, rows: np.ndarray) -> None:
        super().reset_rows(rows)
        self._integral[rows] = 0.0
        self._last_rate[rows] = np.nan

    def prepare(self, n: int) -> None:
        super().prepare(n)
        if n != self._integral.shape[0]:
            self._allocate(n)

    def torque(self, m: Measured) -> np.ndarray:
        g = self.gains
        q_e = quat_mul(quat_conj(m.q), m.q_ref)
        sign = np.where(q_e[:, :1] < 0, -1.0, 1.0)
        rate_d, accel_d = relative_rates(m)
        vec = sign * q_e[:, 1:]
        angle = 2.0 * np.arctan2(np.linalg.norm(vec, axis=1), np.abs(q_e[:, 0]))
        setpoint = rate_d + self.braking.limit(g.k_q * 2.0 * vec, angle)
        err = setpoint - m.rate
        derivative = np.where(np.isnan(self._last_rate), 0.0, (m.rate - self._last_rate) / TS)
        self._last_rate = m.rate.copy()
        # conditional integration: hold the integrator while the mixer saturated last step
        hold = np.broadcast_to(self.saturated, (err.shape[0],))[:, None]
        hold = hold | (np.abs(err) > g.integral_band)
        self._integral = np.where(hold, self._integral, self._integral + err * TS)
        self._integral = np.clip(self._integral, -g.integral_limit, g.integral_limit)
        j = self.inertia
        normalised = g.k_p * err + g.k_i * self._integral - g.derivative * derivative + accel_d
        return j * normalised + np.cross(m.rate, j * m.rate)
