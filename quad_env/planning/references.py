"""Reference generators of the paper's tests, vectorised over time: RPY tracking, flips, hover.

Each returns reference vectors of shape (n, REF_DIM) in the layout
:data:`quad_env.sim.observation.REF_LAYOUT` (physical units): desired attitude, body rates and
angular acceleration (exact derivatives, not finite differences), the torque feed-forward
``J Ω̇_r − (J Ω_r) × Ω_r``, and the vertical set point. Thrust feed-forward is zero (none).
"""

from __future__ import annotations

import numpy as np

from quad_env.sim.observation import REF_DIM, REF_LAYOUT
from quad_env.sim.params import QuadrotorParams
from quad_env.sim.rotations import quat_exp, quat_mul, rpy_to_quat

#: Altitude of the paper's tests, m.
PAPER_ALTITUDE = 2.5

_R = REF_LAYOUT.slices


def pack_reference(
    q: np.ndarray,
    omega: np.ndarray,
    domega: np.ndarray,
    params: QuadrotorParams,
    z: np.ndarray | float,
    vz: np.ndarray | float = 0.0,
    az: np.ndarray | float = 0.0,
    thrust: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Reference vectors (n, REF_DIM) from their parts; the torque feed-forward is derived."""
    n = q.shape[0]
    out = np.zeros((n, REF_DIM))
    inertia = params.inertia
    out[:, _R["q_ref"]] = q
    out[:, _R["omega_ref"]] = omega
    out[:, _R["domega_ref"]] = domega
    # J Ω̇ − (J Ω) × Ω, the cross product written out (as np.cross computes it)
    h = inertia * omega
    torque = out[:, _R["torque_ref"]]
    np.multiply(inertia, domega, out=torque)
    torque[:, 0] -= h[:, 1] * omega[:, 2] - h[:, 2] * omega[:, 1]
    torque[:, 1] -= h[:, 2] * omega[:, 0] - h[:, 0] * omega[:, 2]
    torque[:, 2] -= h[:, 0] * omega[:, 1] - h[:, 1] * omega[:, 0]
    for name, value in (("z_ref", z), ("vz_ref", vz), ("az_ref", az), ("thrust_ref", thrust)):
        out[:, _R[name].start] = value  # a number or one per row
    return out


def rpy_rates_to_body(rpy: np.ndarray, drpy: np.ndarray, ddrpy: np.ndarray):
    """Body rates Ω and their derivative Ω̇ of Z-Y-X Euler angles and their derivatives.

    ``Ω = [φ̇ − ψ̇ sθ, θ̇ cφ + ψ̇ sφ cθ, −θ̇ sφ + ψ̇ cφ cθ]``, differentiated exactly.
    Shapes (n, 3) → two arrays (n, 3).
    """
    phi, th = rpy[:, 0], rpy[:, 1]
    dphi, dth, dpsi = drpy[:, 0], drpy[:, 1], drpy[:, 2]
    ddphi, ddth, ddpsi = ddrpy[:, 0], ddrpy[:, 1], ddrpy[:, 2]
    sf, cf, st, ct = np.sin(phi), np.cos(phi), np.sin(th), np.cos(th)
    omega = np.stack(
        [dphi - dpsi * st, dth * cf + dpsi * sf * ct, -dth * sf + dpsi * cf * ct], axis=-1
    )
    domega = np.stack(
        [
            ddphi - ddpsi * st - dpsi * dth * ct,
            ddth * cf
            - dth * dphi * sf
            + ddpsi * sf * ct
            + dpsi * dphi * cf * ct
            - dpsi * dth * sf * st,
            -ddth * sf
            - dth * dphi * cf
            + ddpsi * cf * ct
            - dpsi * dphi * sf * ct
            - dpsi * dth * cf * st,
        ],
        axis=-1,
    )
    return omega, domega


def tracking_reference(
    t: np.ndarray,
    params: QuadrotorParams,
    amplitude: float | np.ndarray = 0.5,
    phases: tuple[float, float, float] | np.ndarray = (1.0, 2.0, 3.0),
    frequency: float | np.ndarray = 1.0,
    altitude: float = PAPER_ALTITUDE,
) -> np.ndarray:
    """Paper test 1: roll, pitch, yaw ``y_di = A sin(w t − i)``, i = 1, 2, 3; altitude held.

    ``t`` (n,) in s, ``frequency`` w in rad/s; returns (n, REF_DIM). Per-sample sines: an
    amplitude and phases (n, 3) (roll, pitch, yaw) and a frequency (n, 1).
    """
    t = np.asarray(t, dtype=float)[:, None]
    arg = frequency * t - np.asarray(phases)
    rpy = amplitude * np.sin(arg)
    drpy = amplitude * frequency * np.cos(arg)
    ddrpy = -(frequency**2) * rpy
    omega, domega = rpy_rates_to_body(rpy, drpy, ddrpy)
    return pack_reference(rpy_to_quat(rpy), omega, domega, params, altitude)


def smooth_turn(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk profile s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ on τ ∈ [0, 1] with s', s'' (clamped)."""
    tau = np.clip(tau, 0.0, 1.0)
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    return s, ds, dds


#: Named flip axes, as degrees from body x toward body y.
FLIP_AXES = {"x": 0.0, "y": 90.0}


def axis_degrees(axis: str | float) -> float:
    """The flip axis as degrees from body x toward body y: "x" (roll) 0, "y" (pitch) 90, or
    any angle in the body x–y plane (a number)."""
    if isinstance(axis, str):
        if axis not in FLIP_AXES:
            raise ValueError(
                "axis must be 'x', 'y' or an angle in degrees from body x toward body y "
                f"(e.g. 45.0), got {axis!r}"
            )
        return FLIP_AXES[axis]
    if isinstance(axis, bool) or not isinstance(axis, (int, float, np.integer, np.floating)):
        raise ValueError(f"axis must be 'x', 'y' or an angle in degrees, got {axis!r}")
    angle = float(axis)
    if not np.isfinite(angle):
        raise ValueError(f"axis angle must be finite (degrees), got {axis!r}")
    return angle


def axis_unit(degrees: np.ndarray | float) -> np.ndarray:
    """Unit vectors (..., 3) of flip axes given in degrees from body x toward body y (exact
    zeros for the principal axes, where cos and sin round to ~1e-17)."""
    a = np.radians(np.asarray(degrees, dtype=float))
    unit = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=-1)
    return np.where(np.abs(unit) < 1e-15, 0.0, unit)


def flip_reference(
    t: np.ndarray,
    params: QuadrotorParams,
    axis: str | np.ndarray = "x",
    n_flips: int | np.ndarray = 1,
    flip_start: float | np.ndarray = 0.5,
    flip_duration: float | np.ndarray = 1.0,
    altitude: float | np.ndarray = PAPER_ALTITUDE,
) -> np.ndarray:
    """Paper test 2: level hover, then ``n_flips`` turns of 2π about body ``axis`` ("x", "y"
    or degrees from x toward y).

    The angle follows ``θ(t) = 2π n s((t − t0)/T)`` with the minimum-jerk s of
    :func:`smooth_turn`, so rates and accelerations start and end at zero; the other two
    angles and the altitude are held. Every argument but ``params`` may be an array (n,)
    (``axis`` then in degrees), one flip per sample.
    """
    t = np.asarray(t, dtype=float)
    n = t.shape[0]
    if isinstance(axis, str):
        degrees = np.full(n, axis_degrees(axis))
    else:
        degrees = np.broadcast_to(np.asarray(axis, dtype=float), (n,))
    duration = np.broadcast_to(np.asarray(flip_duration, dtype=float), (n,))
    turns = 2.0 * np.pi * np.broadcast_to(np.asarray(n_flips, dtype=float), (n,))
    s, ds, dds = smooth_turn((t - flip_start) / duration)
    theta = turns * s
    dtheta = turns * ds / duration
    ddtheta = turns * dds / duration**2
    unit = axis_unit(degrees)
    q = np.concatenate([np.cos(0.5 * theta)[:, None], np.sin(0.5 * theta)[:, None] * unit], 1)
    return pack_reference(q, dtheta[:, None] * unit, ddtheta[:, None] * unit, params, altitude)


def hover_reference(
    t: np.ndarray,
    params: QuadrotorParams,
    altitude: float | np.ndarray = PAPER_ALTITUDE,
    yaw: float | np.ndarray = 0.0,
) -> np.ndarray:
    """Level attitude at heading ``yaw``, zero rates, altitude held: the hover set point."""
    n = np.asarray(t).shape[0]
    half = 0.5 * np.asarray(yaw, dtype=float)  # () or (n,): the assignments broadcast
    out = np.zeros((n, REF_DIM))  # rates, accelerations, torque and thrust feed-forward: 0
    out[:, _R["q_ref"].start] = np.cos(half)
    out[:, _R["q_ref"].start + 3] = np.sin(half)
    out[:, _R["z_ref"].start] = altitude
    return out


def reorientation_reference(
    t: np.ndarray,
    params: QuadrotorParams,
    target: np.ndarray,
    rotvec: np.ndarray,
    duration: np.ndarray | float,
    altitude: np.ndarray | float = PAPER_ALTITUDE,
) -> np.ndarray:
    """From ``target ⊗ exp(rotvec)`` to ``target`` along the minimum-jerk rotation of
    :func:`smooth_turn` in ``duration`` s from t = 0, altitude held.

    ``q_r(t) = target ⊗ exp((1 − s(t/T)) r)``: a turn about the fixed body axis r/‖r‖, so
    ``Ω_r = −(s'/T) r`` and ``Ω̇_r = −(s''/T²) r``. ``target`` (n, 4), ``rotvec`` r (n, 3)
    in the target's body frame, ``duration`` and ``altitude`` numbers or (n,).
    """
    t = np.asarray(t, dtype=float)
    n = t.shape[0]
    duration = np.broadcast_to(np.asarray(duration, dtype=float), (n,))[:, None]
    s, ds, dds = smooth_turn(t[:, None] / duration)
    q = quat_mul(target, quat_exp((1.0 - s) * rotvec))
    return pack_reference(q, -ds / duration * rotvec, -dds / duration**2 * rotvec, params, altitude)
