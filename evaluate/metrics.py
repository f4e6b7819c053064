"""Episode metrics computed from logged arrays, and their aggregation over episodes.

Vocabulary of step responses (python-control): RMS and maximum error, final error, settling
time; plus the altitude loss, the fraction of steps with a rotor at a limit, the control
effort and the controller's decision time. Every function takes plain arrays.
"""

from __future__ import annotations

import numpy as np

from controllers.rollout import Trajectory
from quad_env.envs.flip import flip_completed
from quad_env.rotations import geodesic_angle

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
    err = attitude_errors_deg(tr.state[:, 6:10], tr.q_ref)
    final_err = float(err[-1])
    final_alt = float(abs(tr.state[-1, 2] - tr.z_ref[-1]))
    ok = (not tr.failed) and final_err <= FINAL_ATTITUDE_DEG and final_alt <= FINAL_ALTITUDE_M
    if flip_axis is not None:
        ok = ok and flip_completed(tr.state[:, 6:10], flip_axis, n_flips, FINAL_ATTITUDE_DEG)
    after_2s = err[tr.t > 2.0 - 1e-9]
    return {
        "success": float(ok),
        "failed": float(tr.failed),
        "rms_error_deg": rms(err),
        "rms_error_after_2s_deg": rms(after_2s),
        "max_error_deg": float(err.max()),
        "final_error_deg": final_err,
        "final_altitude_error_m": final_alt,
        "altitude_loss_m": altitude_loss(tr.state[:, 2], tr.z_start),
        "settling_time_s": settling_time(err, tr.t, settle_from),
        "saturation_fraction": saturation_fraction(tr.action),
        "control_effort": control_effort(tr.state[:, 13:17] / tr.omega_max),
        "decision_median_us": float(np.median(tr.decision_us)),
        "decision_max_us": float(np.max(tr.decision_us)),
        "steps": float(len(tr.t)),
    }


#: z of the two-sided 95 % intervals.
Z95 = 1.959963984540054

#: Resamples of the bootstrap intervals (seeded: the same episodes give the same interval).
BOOTSTRAP_RESAMPLES = 2000


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a success rate (Wilson 1927), as (low, high).

    Unlike the normal approximation it stays inside [0, 1] and is not empty at 0/n or n/n.
    """
    if n <= 0:
        return float("nan"), float("nan")
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    low = 0.0 if successes == 0 else max(0.0, centre - half)  # exact ends, not 1 − 1e-16
    high = 1.0 if successes == n else min(1.0, centre + half)
    return float(low), float(high)


def bootstrap_interval(values: np.ndarray, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap 95 % interval of the mean of ``values`` (Efron & Tibshirani)."""
    values = np.asarray(values, dtype=float)
    if values.size < 2:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, values.size, size=(BOOTSTRAP_RESAMPLES, values.size))].mean(1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(low), float(high)


def aggregate(rows: list[dict[str, float]]) -> dict[str, float]:
    """Success rate with its Wilson 95 % interval, and mean ± std with a bootstrap 95 %
    interval (``<metric>_ci_low`` / ``_ci_high``) of every metric over episodes."""
    out: dict[str, float] = {"episodes": float(len(rows))}
    for key in rows[0]:
        values = np.array([r[key] for r in rows], dtype=float)
        finite = values[np.isfinite(values)]
        if key == "success":
            out["success_rate"] = float(values.mean())
            out["success_ci_low"], out["success_ci_high"] = wilson_interval(
                int(values.sum()), values.size
            )
            continue
        nan = float("nan")
        if np.all(np.isnan(values)):  # not defined for this scenario (e.g. no known limit)
            out[f"{key}_mean"] = out[f"{key}_std"] = nan
            out[f"{key}_ci_low"] = out[f"{key}_ci_high"] = nan
        elif finite.size < values.size:  # e.g. an episode that never settled
            out[f"{key}_mean"], out[f"{key}_std"] = float("inf"), nan
            out[f"{key}_ci_low"] = out[f"{key}_ci_high"] = nan
        else:
            out[f"{key}_mean"], out[f"{key}_std"] = float(finite.mean()), float(finite.std())
            out[f"{key}_ci_low"], out[f"{key}_ci_high"] = bootstrap_interval(finite)
    return out


def verdict(by_controller: dict[str, dict[str, float]]) -> str:
    """One line naming the scenario's best controller (success, then RMS error) and whether
    its success rate is significantly above the others' (non-overlapping Wilson intervals);
    among those it is not separable from by success, which have a significantly larger RMS
    attitude error (non-overlapping bootstrap intervals of the mean)."""

    def rank(item: tuple[str, dict[str, float]]) -> tuple[float, float]:
        rms = item[1].get("rms_error_deg_mean", np.inf)
        return (-item[1]["success_rate"], rms if np.isfinite(rms) else np.inf)

    ordered = sorted(by_controller.items(), key=rank)
    best, b = ordered[0]
    above = [c for c, a in ordered[1:] if a["success_ci_high"] < b["success_ci_low"]]
    level = [c for c, a in ordered[1:] if c not in above]
    b_high = b.get("rms_error_deg_ci_high", np.nan)
    finer = [
        c
        for c in level
        if np.isfinite(b_high) and by_controller[c].get("rms_error_deg_ci_low", np.nan) > b_high
    ]
    low, high = b["success_ci_low"], b["success_ci_high"]
    text = f"best {best} ({b['success_rate']:.0%} [{low:.0%}–{high:.0%}])"
    if above:
        text += f"; significantly above {', '.join(above)}"
    if finer:
        text += (
            f"; not separable in success from {', '.join(finer)}, but with a significantly "
            "lower RMS error"
        )
    rest = [c for c in level if c not in finer]
    if rest:
        text += f"; not separable from {', '.join(rest)}"
    return text
