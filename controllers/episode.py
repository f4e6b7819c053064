"""The metrics of one closed-loop episode (a rollout's :class:`Trajectory`), success included.

Vocabulary of step responses (python-control): RMS and maximum error, final error, settling
time; plus the altitude loss, the fraction of steps with a rotor at a limit, the control
effort and the controller's decision time. Every function takes plain arrays. Training
(``train``) and the comparison (``evaluate``) judge an episode by the same rule here.
"""

from __future__ import annotations

import numpy as np

from controllers.rollout import Trajectory
from quad_env.envs.flip import flip_completed
from quad_env.sim.dynamics import POS, QUAT, ROTORS
from quad_env.sim.rotations import geodesic_angle

#: The altitude column of the plant state.
Z = POS.start + 2

#: Success: final attitude error and altitude error at most these.
FINAL_ATTITUDE_DEG = 5.0
FINAL_ALTITUDE_M = 0.5
#: Settling: the attitude error stays below this from the settling time on.
SETTLE_DEG = 2.0


def attitude_errors_deg(q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Geodesic angle between attitudes and references (T, 4) → (T,), degrees."""
    return np.degrees(geodesic_angle(q, q_ref))


def rms(x: np.ndarray) -> float:
    """Root mean square."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def altitude_loss(z: np.ndarray, z_start: float) -> float:
    """Deepest point below the starting altitude, m (0 if it never went below)."""
    return float(max(0.0, z_start - np.min(z)))


def settling_time(
    errors_deg: np.ndarray, t: np.ndarray, start: float = 0.0, tolerance_deg: float = SETTLE_DEG
) -> float:
    """Time from ``start`` after which the error stays below ``tolerance_deg``, s.

    0 if it never left the band after ``start``; inf ("never settled") if it is outside at
    the end, or if the episode ended (a crash) before ``start``.
    """
    t = np.asarray(t)
    if t.size == 0 or t[-1] < start - 1e-9:
        return float("inf")
    after = t >= start - 1e-9
    outside = np.flatnonzero(after & (np.asarray(errors_deg) >= tolerance_deg))
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == len(t) - 1:
        return float("inf")
    return float(t[last + 1] - start)


def saturation_fraction(actions: np.ndarray, threshold: float = 0.999) -> float:
    """Fraction of steps with at least one rotor command at a limit (|a| ≥ threshold)."""
    return float(np.mean(np.any(np.abs(actions) >= threshold, axis=1)))


def control_effort(rotor_ratio: np.ndarray) -> float:
    """Mean nominal collective thrust T = Σ (ω_i/ω_max)² (paper Fig. 11), per step."""
    return float(np.mean(np.sum(np.asarray(rotor_ratio) ** 2, axis=1)))


def episode_metrics(
    tr: Trajectory, flip_axis: str | float | None, n_flips: int, settle_from: float
) -> dict[str, float]:
    """Every metric of one episode (numbers; success as 0/1)."""
    err = attitude_errors_deg(tr.state[:, QUAT], tr.q_ref)
    final_err = float(err[-1])
    final_alt = float(abs(tr.state[-1, Z] - tr.z_ref[-1]))
    ok = (not tr.failed) and final_err <= FINAL_ATTITUDE_DEG and final_alt <= FINAL_ALTITUDE_M
    if flip_axis is not None:
        ok = ok and flip_completed(tr.state[:, QUAT], flip_axis, n_flips, FINAL_ATTITUDE_DEG)
    after_2s = err[tr.t > 2.0 - 1e-9]
    return {
        "success": float(ok),
        "failed": float(tr.failed),
        "rms_error_deg": rms(err),
        "rms_error_after_2s_deg": rms(after_2s),
        "max_error_deg": float(err.max()),
        "final_error_deg": final_err,
        "final_altitude_error_m": final_alt,
        "altitude_loss_m": altitude_loss(tr.state[:, Z], tr.z_start),
        "settling_time_s": settling_time(err, tr.t, settle_from),
        "saturation_fraction": saturation_fraction(tr.action),
        "control_effort": control_effort(tr.state[:, ROTORS] / tr.omega_max),
        "decision_median_us": float(np.median(tr.decision_us)),
        "decision_max_us": float(np.max(tr.decision_us)),
        "steps": float(len(tr.t)),
    }
