"""What the classical controllers share: reading observations, the altitude loop, mixing.

A classical controller computes a collective thrust from the altitude loop and a body torque
from its attitude law, and turns both into rotor speeds with :class:`controllers.mixer.Mixer`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from controllers.base import BatchController
from controllers.estimation.latency import DelayPredictor
from controllers.estimation.motor_lag import MotorLagObserver
from controllers.mixer import Mixer
from quad_env import OBS, TS, QuadrotorParams
from quad_env.sim.dynamics import mixer_matrix
from quad_env.sim.rotations import quat_to_matrix


@dataclass
class Measured:
    """The fields of a batch of observations a controller needs, physical units."""

    rot: np.ndarray  # R, body to world (n, 3, 3)
    rate: np.ndarray  # Ω, body (n, 3)
    rot_ref: np.ndarray  # R_d (n, 3, 3)
    rate_ref: np.ndarray  # Ω_d in the desired body frame (n, 3)
    accel_ref: np.ndarray  # Ω̇_d (n, 3)
    q: np.ndarray
    q_ref: np.ndarray
    z: np.ndarray
    vz: np.ndarray
    z_ref: np.ndarray
    vz_ref: np.ndarray
    az_ref: np.ndarray
    thrust_ref: np.ndarray

    @classmethod
    def read(cls, batch: np.ndarray) -> Measured:
        q = OBS.get(batch, "q")
        q_ref = OBS.get(batch, "q_ref")
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        q_ref = q_ref / np.linalg.norm(q_ref, axis=1, keepdims=True)
        return cls(
            rot=quat_to_matrix(q),
            rate=OBS.get(batch, "omega"),
            rot_ref=quat_to_matrix(q_ref),
            rate_ref=OBS.get(batch, "omega_ref"),
            accel_ref=OBS.get(batch, "domega_ref"),
            q=q,
            q_ref=q_ref,
            z=OBS.get(batch, "pos")[:, 2],
            vz=OBS.get(batch, "vel")[:, 2],
            z_ref=OBS.get(batch, "z_ref")[:, 0],
            vz_ref=OBS.get(batch, "vz_ref")[:, 0],
            az_ref=OBS.get(batch, "az_ref")[:, 0],
            thrust_ref=OBS.get(batch, "thrust_ref")[:, 0],
        )


#: ω_n of the attitude laws tuned on the paper's vehicle (``benchmarks/tune_classical.py``).
TUNED_NATURAL_FREQUENCY = 30.0
#: The motor time constant of the vehicle those gains were tuned on (the paper's), s.
TUNED_MOTOR_TAU = 0.02
#: ω_n τ_motor of those gains: the attitude loop stays this fraction of the motors'
#: bandwidth on a vehicle with slower motors.
MOTOR_BANDWIDTH_RATIO = TUNED_NATURAL_FREQUENCY * TUNED_MOTOR_TAU


def attitude_natural_frequency(params: QuadrotorParams) -> float:
    """ω_n for ``params``: the tuned 30 rad/s, lowered to 0.6/τ_motor for slower motors.

    A Crazyflie (τ = 0.072 s) gets 8.3 rad/s. Its commands are shaped to the tuned motors' lag
    (:class:`ClassicalController`), but only as far as the rotor box allows: at 30 rad/s its
    planned limit flips, which saturate the rotors, fail.
    """
    tau = params.motor_tau
    if tau <= 0.0:
        return TUNED_NATURAL_FREQUENCY
    return min(TUNED_NATURAL_FREQUENCY, MOTOR_BANDWIDTH_RATIO / tau)


@dataclass(frozen=True)
class VehicleGains:
    """Attitude gains written from (ω_n, ζ); ω_n None means "scaled to the vehicle"."""

    natural_frequency: float | None = None
    """ω_n, rad/s (None: :func:`attitude_natural_frequency` of the controller's vehicle)."""
    damping: float = 0.9
    """ζ."""

    @property
    def omega_n(self) -> float:
        if self.natural_frequency is None:
            raise ValueError("natural_frequency is not set: call for_vehicle(params) first")
        return self.natural_frequency

    def for_vehicle(self, params: QuadrotorParams):  # -> same type
        """These gains with ω_n resolved for the vehicle ``params`` (if it was None)."""
        if self.natural_frequency is not None:
            return self
        return dataclasses.replace(self, natural_frequency=attitude_natural_frequency(params))


#: Share of the vehicle's largest angular acceleration the attitude laws plan to brake with
#: (the rest covers the motor lag, the gyroscopic torques and the thrust's claim on the box).
BRAKING_SHARE = 0.2


class BrakingLimit:
    """The fastest approach to the attitude set point that can still stop on it.

    A large attitude error θ makes a linear attitude law command a rate its torque cannot
    brake in time: the vehicle overshoots. The error-driven rate command is therefore capped
    by the braking curve ``ω ≤ √(2 α θ + (α τ)²) − α τ`` — the speed from which a
    deceleration α stops within θ after a delay τ (the motor time constant) — with
    α = BRAKING_SHARE of the angular acceleration the rotors can give about the command's axis
    (``min_i α_i / |n_i|``, α_i = Γ_i,max / J_i from eq. 2). On the paper's vehicle the cap
    binds above about 20° of error, so tracking is unchanged; the share is tuned on inverted
    recoveries against the flip OCP's floor (``benchmarks/recovery_floor.py``).
    """

    def __init__(self, params: QuadrotorParams) -> None:
        torque_max = np.abs(mixer_matrix(params)[1:]).sum(axis=1) * params.omega_max**2 / 2
        self.alpha = BRAKING_SHARE * torque_max / params.inertia
        self.delay = params.motor_tau

    def limit(self, rate: np.ndarray, angle: np.ndarray) -> np.ndarray:
        """``rate`` (n, 3), the error-driven rate command, scaled to the braking curve of
        the error angle (n,) along its own axis."""
        speed = np.linalg.norm(rate, axis=1)
        axis = rate / np.maximum(speed, 1e-12)[:, None]
        reach = np.max(np.abs(axis) / self.alpha, axis=1)  # 0 for a zero command
        alpha = 1.0 / np.where(reach > 0.0, reach, 1.0 / self.alpha.min())
        lag = alpha * self.delay
        cap = np.sqrt(2.0 * alpha * angle + lag * lag) - lag
        return rate * np.minimum(1.0, cap / np.maximum(speed, 1e-12))[:, None]


@dataclass(frozen=True)
class AltitudeLoop:
    """PID on altitude, thrust along the body z axis divided by the tilt cosine, bounded.

    With ``F = m (g + a_r + ω_z² e + 2 ζ_z ω_z ė + k_i ∫e)``, ``e = z_r − z``, the thrust is
    ``F / R33``
    while the tilt cosine R33 ≥ cos_min, and ``F R33 / cos_min²`` below it (continuous, and
    zero from 90° of tilt on, where any thrust pushes the vehicle down), clipped to
    ``[f_min_ratio m g, f_max]``. When the task gives a thrust feed-forward f_r > 0 (a planned
    flip), it is used as it is, along the body axis, and only the PD part is tilted:
    ``f_r + m (ω_z² e + 2 ζ_z ω_z ė + k_i ∫e) · (1/R33 …)``. The floor keeps some thrust, so
    torque, while inverted.

    The integral removes the steady altitude error of a vehicle heavier or weaker than the
    nominal one (a PD alone leaves ``Δ(m g)/(m ω_z²)``: 0.22 m for 20 % extra mass). It
    integrates only while upright (R33 ≥ cos_min), within ``integral_band`` of the set point
    and while the mixer did not saturate, and is
    clamped to ``integral_limit`` (anti-windup), so a flip does not wind it up.
    """

    natural_frequency: float = 3.0
    """ω_z, rad/s."""
    damping: float = 1.0
    """ζ_z."""
    cos_min: float = 0.5
    """Smallest tilt cosine divided by (beyond 60° of tilt the thrust stops growing)."""
    f_min_ratio: float = 0.1
    """Thrust floor as a fraction of the weight m g."""
    integral: float = 0.5
    """k_i / ω_z³: the integral's pole −integral·ω_z next to the PD pair (0 = PD only)."""
    integral_limit: float = 1.5
    """|∫e| clamp, m s (with the defaults k_i ∫e reaches ±6 m/s², 60 % of the weight)."""
    integral_band: float = 0.3
    """|e| below which the integral runs, m (conditional integration: a flip's metre of
    altitude loss would otherwise wind it up and the climb back overshoot)."""

    def thrust(
        self, m: Measured, params: QuadrotorParams, integral: np.ndarray, hold: np.ndarray
    ) -> np.ndarray:
        """Collective thrust (n,); ``integral`` (n,) ∫e is advanced in place unless ``hold``."""
        w, zeta = self.natural_frequency, self.damping
        err = m.z_ref - m.z
        cos_tilt = m.rot[:, 2, 2]
        advance = ~hold & (cos_tilt >= self.cos_min) & (np.abs(err) <= self.integral_band)
        integral[:] = np.clip(
            np.where(advance, integral + err * TS, integral),
            -self.integral_limit,
            self.integral_limit,
        )
        k_i = self.integral * w**3
        accel = w * w * err + 2 * zeta * w * (m.vz_ref - m.vz) + k_i * integral
        upright = cos_tilt >= self.cos_min
        divisor = np.where(upright, np.maximum(cos_tilt, self.cos_min), 1.0)
        gain = np.where(upright, 1.0 / divisor, np.maximum(cos_tilt, 0.0) / self.cos_min**2)
        planned = m.thrust_ref > 0
        # a planned thrust is already along the body axis; only the correction is tilted
        vertical = params.mass * (accel + np.where(planned, 0.0, params.g + m.az_ref))
        f = np.where(planned, m.thrust_ref, 0.0) + vertical * gain
        return np.clip(f, self.f_min_ratio * params.mass * params.g, params.max_thrust)


class ClassicalController(BatchController):
    """Base: altitude loop + an attitude law (:meth:`torque`) + the shared mixer."""

    stateful = True  # the altitude integral

    def __init__(
        self,
        params: QuadrotorParams | None = None,
        altitude: AltitudeLoop | None = None,
        latency: MotorLagObserver | None = None,
        rotor_tau: float | None = None,
    ) -> None:
        self.params = params or QuadrotorParams()
        self.altitude = altitude or AltitudeLoop()
        # the rotors are driven to respond with ``rotor_tau`` while the command lies inside the
        # rotor box (lag shaping, :meth:`DelayPredictor.send`); by default rotors slower than
        # those the gains were tuned on respond like them. 0 inverts the lag: each rotor
        # reaches the mixer's command within one period
        if rotor_tau is None:
            tau = self.params.motor_tau
            rotor_tau = min(tau, TUNED_MOTOR_TAU) if tau > 0 else None
        self.latency = DelayPredictor(self.params, latency, target_tau=rotor_tau)
        self.mixer = Mixer(self.params)
        self.braking = BrakingLimit(self.params)
        self.inertia = self.params.inertia
        self.saturated = np.zeros(1, dtype=bool)
        self._z_integral = np.zeros(1)

    def reset(self) -> None:
        super().reset()
        self.saturated = np.zeros(1, dtype=bool)
        self._z_integral = np.zeros(self._z_integral.shape[0])
        self.latency.allocate(self.latency.n)

    def prepare(self, n: int) -> None:
        if self.latency.n != n:
            self.latency.allocate(n)
        if self.saturated.shape[0] not in (1, n):  # a new batch size: no saturation history
            self.saturated = np.zeros(1, dtype=bool)
        if self._z_integral.shape[0] != n:
            self._z_integral = np.zeros(n)

    def reset_rows(self, rows: np.ndarray) -> None:
        self.latency.reset_rows(rows)
        self._z_integral[rows] = 0.0
        if self.saturated.shape[0] == rows.shape[0]:
            self.saturated = np.where(rows, False, self.saturated)

    def torque(self, m: Measured) -> np.ndarray:
        """Body torque Γ (n, 3) of the attitude law."""
        raise NotImplementedError

    def act(self, batch: np.ndarray, deterministic: bool) -> np.ndarray:
        seen = self.latency.observe(batch)
        m = Measured.read(seen)
        hold = np.broadcast_to(self.saturated, (batch.shape[0],))
        thrust = self.altitude.thrust(m, self.params, self._z_integral, hold)
        wrench = np.concatenate([thrust[:, None], self.torque(m)], 1)
        actions, self.saturated = self.mixer.actions(wrench)
        return self.latency.send(actions, seen)


def relative_rates(m: Measured) -> tuple[np.ndarray, np.ndarray]:
    """``RᵀR_d Ω_d`` and ``RᵀR_d Ω̇_d``: the reference rates seen from the body."""
    rel = np.einsum("nji,njk->nik", m.rot, m.rot_ref)
    return np.einsum("nij,nj->ni", rel, m.rate_ref), np.einsum("nij,nj->ni", rel, m.accel_ref)
