"""Planned flip references near the physical limit: a manoeuvre optimised offline, tabulated.

For a flip of duration T about body x (roll) or y (pitch), n turns, the planner chooses the
nominal rotor speeds of a planar manoeuvre: the two rotors on one side of the axis at speed²
``s_a``, the two opposite at ``s_b`` (eq. 2 then gives no torque on the other axes), with the
torque part ``Δ = s_a − s_b`` and the collective part ``Σ = s_a + s_b`` (normalised by ω_max²,
piecewise constant on cells of about Ts). Both are found by box-constrained least squares
(``scipy.optimize.lsq_linear``), so every rotor stays within ``[MARGIN, 1 − MARGIN] ω_max``:

1. *rotate*: over a window T_r ≤ T centred in the flip (as short as the torque allows when
   T is short, half of T otherwise, at most ``ROTATION_CAP``), Δ turns the vehicle by 2πn
   and stops it, as smoothly as possible, using at most ``TORQUE_SHARE`` of the torque
   range so thrust keeps some room;
2. *boost, coast, recover*: with the attitude known, the vertical motion is linear in Σ:
   ``z̈ = k Σ cos θ / m − g``. Σ brings the vehicle back to its starting altitude at rest at T,
   joins hover at both ends, and keeps z close to a small climb-first bump (``CLIMB`` m),
   which is what the optimal flips of ``quad_env/data/flip_limits.json`` do.

The result is integrated by RK4 and tabulated at 1 ms: attitude, body rate and acceleration,
altitude, vertical velocity and acceleration, thrust and torque feed-forward, rotor speeds —
consistent with the ideal plant (a test integrates the plan's own rotor speeds open loop).
When T is too short for the vertical part, the end conditions are met as nearly as the rotors
allow and ``FlipPlan.end_error`` says by how much. Plans are cached per process.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quad_env.params import QuadrotorParams

#: Rotor speeds stay within [MARGIN, 1 − MARGIN] ω_max.
MARGIN = 0.05
#: Share of the torque range the rotation may use (the rest is room for thrust).
TORQUE_SHARE = 0.8
#: Longest rotation window, s (a slower turn only spends longer inverted).
ROTATION_CAP = 0.5
#: Height of the climb-first bump the altitude is pulled toward, m.
CLIMB = 0.05
#: Time resolution of the tabulated plan, s.
RESOLUTION = 0.001
_CELL = 0.01  # control cells of about Ts

LIMITS_FILE = Path(__file__).parent / "data" / "flip_limits.json"


def physical_limits() -> dict:
    """The physical-limit table of the paper's vehicle (see its ``source`` field)."""
    return json.loads(LIMITS_FILE.read_text())


@dataclass(frozen=True)
class FlipPlan:
    """A planned flip, tabulated on ``t`` ∈ [0, T] (relative to the flip start)."""

    duration: float
    axis: str
    n_flips: int
    t: np.ndarray
    angle: np.ndarray
    rate: np.ndarray
    accel: np.ndarray
    z: np.ndarray
    """Altitude relative to the start, m."""
    vz: np.ndarray
    az: np.ndarray
    thrust: np.ndarray
    torque: np.ndarray
    rotor: np.ndarray
    """Nominal rotor speeds ω_i/ω_max (K, 4), rotor order of eq. (2)."""
    cell: float
    """Duration of one control cell, s."""
    s_a: np.ndarray
    """(ω/ω_max)² of the pair that turns the vehicle positively, per cell."""
    s_b: np.ndarray
    """(ω/ω_max)² of the opposite pair, per cell."""

    @property
    def end_error(self) -> dict[str, float]:
        """How far the plan ends from its goal (turns, rad/s, m, m/s)."""
        return {
            "turns": float(self.angle[-1] / (2 * np.pi) - self.n_flips),
            "rate": float(self.rate[-1]),
            "z": float(self.z[-1]),
            "vz": float(self.vz[-1]),
        }

    def mean_rotor(self, t0: float, t1: float) -> np.ndarray:
        """Rotor speed ratios whose squares average the plan's over [t0, t1] ⊂ [0, T].

        That is the constant command with the same thrust and torque impulse over a ZOH step.
        """
        mids = t0 + (np.arange(20) + 0.5) * (t1 - t0) / 20
        cells = np.clip((mids / self.cell).astype(int), 0, self.s_a.size - 1)
        sa, sb = self.s_a[cells].mean(), self.s_b[cells].mean()
        side_a = (0, 1) if self.axis == "x" else (1, 2)
        return np.array([np.sqrt(sa if i in side_a else sb) for i in range(4)])

    def sample(self, tau: np.ndarray) -> dict[str, np.ndarray]:
        """Every profile at times ``tau`` (n,) after the flip start (clamped to [0, T])."""
        tau = np.clip(tau, 0.0, self.duration)
        out = {
            name: np.interp(tau, self.t, getattr(self, name))
            for name in ("angle", "rate", "accel", "z", "vz", "az", "thrust", "torque")
        }
        out["rotor"] = np.stack([np.interp(tau, self.t, self.rotor[:, i]) for i in range(4)], 1)
        return out

    @property
    def altitude_loss(self) -> float:
        """Deepest point of the plan below the start, m."""
        return float(max(0.0, -self.z.min()))


def _inertia(params: QuadrotorParams, axis: str) -> float:
    return params.Ix if axis == "x" else params.Iy


def _double_integral(dt: float, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and position at the cell ends of piecewise-constant accelerations (m cells)."""
    i = np.arange(m)[:, None]
    j = np.arange(m)[None, :]
    vel = np.where(j <= i, dt, 0.0)
    pos = np.where(j < i, dt * dt * (i - j + 0.5), np.where(j == i, 0.5 * dt * dt, 0.0))
    return vel, pos


def _rotation(duration: float, window: float, n_flips: int, k_g: float, span: float):
    """Δ per cell (m,) turning by 2πn within the centred window, smooth, |Δ| ≤ span."""
    from scipy.optimize import lsq_linear

    m = max(round(duration / _CELL), 8)
    dt = duration / m
    centre = 0.5 * duration
    t_mid = (np.arange(m) + 0.5) * dt
    inside = np.flatnonzero(np.abs(t_mid - centre) < 0.5 * window)
    k = inside.size
    vel, pos = _double_integral(dt, k)
    smooth = np.diff(np.eye(k), axis=0) * 3.0
    big = 1e4
    rows = np.vstack(
        [
            big * k_g * pos[-1] / (2 * np.pi * n_flips),
            big * k_g * vel[-1] / (2 * np.pi * n_flips),
            smooth,
            1e-3 * np.eye(k),
        ]
    )
    rhs = np.r_[big, 0.0, np.zeros(k - 1), np.zeros(k)]
    sol = lsq_linear(rows, rhs, bounds=(-span, span), method="bvls", tol=1e-12)
    delta = np.zeros(m)
    delta[inside] = sol.x
    return delta, dt


def _collective(
    delta: np.ndarray,
    dt: float,
    theta: np.ndarray,
    params: QuadrotorParams,
    lo: float,
    hi: float,
    hover: float,
):
    """Σ per cell: back at the start altitude at rest, joining hover, near the climb bump."""
    from scipy.optimize import lsq_linear

    m = delta.size
    k_f = params.kt * params.omega_max**2 / params.mass  # accel per unit Σ (Σ = s_a + s_b)
    gain = 2.0 * k_f * np.cos(theta)  # each pair is two rotors
    vel, pos = _double_integral(dt, m)
    t_end = (np.arange(m) + 1) * dt
    gravity_z = -0.5 * params.g * t_end**2
    gravity_v = -params.g * t_end
    bump = CLIMB * np.sin(np.pi * t_end / (m * dt))
    big = 1e3
    smooth = np.diff(np.eye(m), axis=0) * 0.3
    rows = np.vstack([pos * gain, big * vel[-1] * gain, big * pos[-1] * gain, smooth])
    rhs = np.r_[bump - gravity_z, -big * gravity_v[-1], -big * gravity_z[-1], np.zeros(m - 1)]
    low = 2 * lo + np.abs(delta)
    high = np.maximum(2 * hi - np.abs(delta), low + 1e-12)
    for end in (0, m - 1):  # hover in the first and last cells: thrust joins hover exactly
        low[end], high[end] = 2 * hover - 1e-12, 2 * hover + 1e-12
    sol = lsq_linear(rows, rhs, bounds=(low, high), method="bvls", tol=1e-12)
    return sol.x


def minimum_duration(
    axis: str = "x", n_flips: int = 1, params: QuadrotorParams | None = None
) -> float:
    """The shortest T the rotation part fits in: the bang-bang time with TORQUE_SHARE of the
    margin-limited torque, stretched by 10 % for the smooth start and stop."""
    params = params or QuadrotorParams()
    span = TORQUE_SHARE * ((1 - MARGIN) ** 2 - MARGIN**2)
    torque = 2 * params.kt * params.L * params.omega_max**2 * span
    return 1.1 * 2.0 * float(np.sqrt(2 * np.pi * n_flips * _inertia(params, axis) / torque))


@functools.lru_cache(maxsize=512)
def _plan(duration: float, axis: str, n_flips: int, params: QuadrotorParams) -> FlipPlan:
    lo, hi = MARGIN**2, (1 - MARGIN) ** 2
    hover = (params.hover_omega / params.omega_max) ** 2
    span = TORQUE_SHARE * (hi - lo)
    k_g = 2 * params.kt * params.L * params.omega_max**2 / _inertia(params, axis)
    shortest = minimum_duration(axis, n_flips, params)
    window = min(duration, max(shortest, min(0.5 * duration, ROTATION_CAP)))
    delta, dt = _rotation(duration, window, n_flips, k_g, span)
    # attitude at the cell middles, from the piecewise-constant angular acceleration
    vel, pos = _double_integral(dt, delta.size)
    rate_end = vel @ (k_g * delta)
    angle_end = pos @ (k_g * delta)
    angle_mid = angle_end - rate_end * 0.5 * dt + 0.125 * dt * dt * k_g * delta
    sigma = _collective(delta, dt, angle_mid, params, lo, hi, hover)
    s_a, s_b = 0.5 * (sigma + delta), 0.5 * (sigma - delta)
    return _tabulate(duration, axis, n_flips, params, s_a, s_b, dt)


def _tabulate(
    duration: float,
    axis: str,
    n_flips: int,
    params: QuadrotorParams,
    s_a: np.ndarray,
    s_b: np.ndarray,
    dt: float,
) -> FlipPlan:
    """RK4 of the planar dynamics under the cell controls, sampled every RESOLUTION."""
    m = s_a.size
    sub = max(int(np.ceil(dt / RESOLUTION)), 1)
    h = dt / sub
    k_f = params.kt * params.omega_max**2
    inertia = _inertia(params, axis)
    x = np.zeros(4)  # θ, θ̇, z, v_z
    t_list, x_list = [0.0], [x]

    def deriv(x, a, c):
        f = 2 * k_f * (a + c)
        return np.array(
            [
                x[1],
                2 * k_f * params.L * (a - c) / inertia,
                x[3],
                f * np.cos(x[0]) / params.mass - params.g,
            ]
        )

    for k in range(m):
        for _ in range(sub):
            k1 = deriv(x, s_a[k], s_b[k])
            k2 = deriv(x + 0.5 * h * k1, s_a[k], s_b[k])
            k3 = deriv(x + 0.5 * h * k2, s_a[k], s_b[k])
            k4 = deriv(x + h * k3, s_a[k], s_b[k])
            x = x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
            t_list.append(t_list[-1] + h)
            x_list.append(x)
    t = np.array(t_list)
    xs = np.array(x_list)
    # the control of the cell each sample starts (the last sample keeps the last cell's)
    cell = np.minimum((t / dt + 1e-9).astype(int), m - 1)
    sa, sb = s_a[cell], s_b[cell]
    thrust = 2 * k_f * (sa + sb)
    torque = 2 * k_f * params.L * (sa - sb)
    side_a = (0, 1) if axis == "x" else (1, 2)
    rotor = np.stack([np.sqrt(sa if i in side_a else sb) for i in range(4)], 1)
    return FlipPlan(
        duration=duration,
        axis=axis,
        n_flips=n_flips,
        t=t,
        angle=xs[:, 0],
        rate=xs[:, 1],
        accel=torque / inertia,
        z=xs[:, 2],
        vz=xs[:, 3],
        az=thrust * np.cos(xs[:, 0]) / params.mass - params.g,
        thrust=thrust,
        torque=torque,
        rotor=rotor,
        cell=dt,
        s_a=s_a,
        s_b=s_b,
    )


def plan_flip(
    duration: float, axis: str = "x", n_flips: int = 1, params: QuadrotorParams | None = None
) -> FlipPlan:
    """The planned flip of ``duration`` s about body ``axis`` (cached per process)."""
    params = params or QuadrotorParams()
    if axis not in ("x", "y"):
        raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")
    shortest = minimum_duration(axis, n_flips, params)
    if not np.isfinite(duration) or duration < shortest - 1e-9:
        raise ValueError(
            f"a planned {n_flips}-turn flip about {axis} needs flip_duration >= "
            f"{shortest:.3f} s (rotors within {MARGIN:.0%} of their limits), got {duration!r}"
        )
    return _plan(round(float(duration), 6), axis, int(n_flips), params)


@functools.lru_cache(maxsize=16)
def shortest_at_rest(
    axis: str = "x",
    n_flips: int = 1,
    params: QuadrotorParams | None = None,
    tolerance: float = 0.002,
) -> float:
    """The shortest duration whose plan ends at rest where it started (|v_z| ≤ 0.05 m/s,
    |z| ≤ 0.02 m at T): the planner's counterpart of the physical limits that end at rest."""
    low, high = minimum_duration(axis, n_flips, params), 2.0

    def at_rest(duration: float) -> bool:
        end = plan_flip(duration, axis, n_flips, params).end_error
        return abs(end["vz"]) <= 0.05 and abs(end["z"]) <= 0.02

    if at_rest(low):
        return low
    while high - low > tolerance:
        mid = 0.5 * (low + high)
        low, high = (low, mid) if at_rest(mid) else (mid, high)
    return high
