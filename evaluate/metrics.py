"""The aggregation of episode metrics over episodes: Wilson and bootstrap intervals, verdicts.

The metrics of one episode are :mod:`controllers.episode`'s (re-exported here).
"""

from __future__ import annotations

import numpy as np

from controllers.episode import (  # noqa: F401 - the metrics of one episode, re-exported
    FINAL_ALTITUDE_M,
    FINAL_ATTITUDE_DEG,
    SETTLE_DEG,
    altitude_loss,
    attitude_errors_deg,
    control_effort,
    episode_metrics,
    rms,
    saturation_fraction,
    settling_time,
)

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
        error = item[1].get("rms_error_deg_mean", np.inf)
        return (-item[1]["success_rate"], error if np.isfinite(error) else np.inf)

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
