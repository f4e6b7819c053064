"""Metric functions against hand-made trajectories with known answers."""

import numpy as np
import pytest

from controllers.rollout import Trajectory
from evaluate import metrics
from evaluate.metrics import episode_metrics
from quad_env import QuadrotorParams, dynamics, rotations

P = QuadrotorParams()


def hover_trajectory(n=300, tilt_deg=0.0, dip=0.0, failed=False):
    t = np.arange(1, n + 1) * 0.01
    state = np.tile(dynamics.hover_state(P), (n, 1))
    q = rotations.quat_exp(np.array([np.radians(tilt_deg), 0.0, 0.0]))
    state[:, 6:10] = q
    state[:, 2] = 2.5 - dip * np.sin(np.pi * t / t[-1])  # dips by `dip` half way, back at the end
    ref = np.tile([1.0, 0, 0, 0], (n, 1))
    action = np.full((n, 4), P.hover_action)
    return Trajectory(
        t, state, ref, np.full(n, 2.5), action, np.full(n, 20.0), failed, 2.5, P.omega_max
    )


def test_constant_3_degree_error_has_rms_and_max_3():
    m = episode_metrics(hover_trajectory(tilt_deg=3.0), None, 0, 0.0)
    assert m["rms_error_deg"] == pytest.approx(3.0, abs=1e-9)
    assert m["max_error_deg"] == pytest.approx(3.0, abs=1e-9)
    assert m["final_error_deg"] == pytest.approx(3.0, abs=1e-9)
    assert m["success"] == 1.0  # 3° < 5° at the end, altitude on the set point
    assert m["settling_time_s"] == float("inf")  # never inside the 2° band


def test_a_dip_of_04_m_is_an_altitude_loss_of_04_m():
    m = episode_metrics(hover_trajectory(dip=0.4), None, 0, 0.0)
    assert m["altitude_loss_m"] == pytest.approx(0.4, abs=1e-4)
    assert metrics.altitude_loss(np.array([2.5, 2.7, 2.6]), 2.5) == 0.0


def test_a_crash_is_a_failure():
    m = episode_metrics(hover_trajectory(failed=True), None, 0, 0.0)
    assert m["success"] == 0.0 and m["failed"] == 1.0


def test_no_flip_is_no_success_on_a_flip_scenario():
    m = episode_metrics(hover_trajectory(), "x", 1, 1.5)
    assert m["success"] == 0.0


def test_settling_time_counts_from_the_start_time():
    t = np.arange(100) * 0.01
    err = np.where(t < 0.42, 10.0, 0.5)
    assert metrics.settling_time(err, t, start=0.2) == pytest.approx(0.22)
    assert metrics.settling_time(np.zeros(100), t) == 0.0
    # an episode that ended (crashed) before the reference stopped never settled
    assert metrics.settling_time(np.zeros(30), t[:30], start=0.5) == float("inf")


def test_saturation_effort_and_rms():
    a = np.zeros((10, 4))
    a[:3, 1] = 1.0
    assert metrics.saturation_fraction(a) == pytest.approx(0.3)
    assert metrics.control_effort(np.full((5, 4), 0.5)) == pytest.approx(1.0)
    assert metrics.rms(np.array([3.0, -3.0, 3.0])) == pytest.approx(3.0)


def test_aggregate_gives_success_rate_mean_and_std():
    rows = [{"success": 1.0, "x": 1.0}, {"success": 0.0, "x": 3.0}]
    agg = metrics.aggregate(rows)
    assert agg["success_rate"] == 0.5 and agg["x_mean"] == 2.0 and agg["x_std"] == 1.0


def test_wilson_interval_matches_its_published_values():
    # Wilson (1927) score interval, 95 %: 5/10 → [0.2366, 0.7634], 0/10 → [0, 0.2775]
    # (the values tabulated by Newcombe 1998, method 3)
    lo, hi = metrics.wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=5e-5) and hi == pytest.approx(0.7634, abs=5e-5)
    lo, hi = metrics.wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=5e-5)
    lo, hi = metrics.wilson_interval(10, 10)
    assert hi == 1.0 and lo == pytest.approx(0.7225, abs=5e-5)


def test_bootstrap_interval_of_a_mean_is_about_1_96_standard_errors_wide():
    x = np.random.default_rng(0).normal(3.0, 2.0, size=400)
    lo, hi = metrics.bootstrap_interval(x)
    half = 1.959964 * x.std() / np.sqrt(x.size)  # the normal-theory interval
    assert lo < x.mean() < hi
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.1)
    assert metrics.bootstrap_interval(x) == (lo, hi)  # seeded


def test_verdict_names_the_best_and_what_is_significant():
    def cell(k, n, rms):
        lo, hi = metrics.wilson_interval(k, n)
        return {"success_rate": k / n, "success_ci_low": lo, "success_ci_high": hi,
                "rms_error_deg_mean": rms}  # fmt: skip

    line = metrics.verdict(
        {"a": cell(100, 100, 1.0), "b": cell(90, 100, 0.5), "c": cell(10, 100, 0.1)}
    )
    assert line.startswith("best a (100% [96%–100%])")
    assert "significantly above b, c" in line
    line = metrics.verdict({"a": cell(9, 10, 1.0), "b": cell(8, 10, 0.5)})
    assert "not separable from b" in line
    # equal success: a lower RMS error whose interval clears the other's is named
    tight = {**cell(100, 100, 1.0), "rms_error_deg_ci_low": 0.9, "rms_error_deg_ci_high": 1.1}
    wide = {**cell(100, 100, 2.0), "rms_error_deg_ci_low": 1.5, "rms_error_deg_ci_high": 2.5}
    near = {**cell(100, 100, 1.05), "rms_error_deg_ci_low": 1.0, "rms_error_deg_ci_high": 1.2}
    line = metrics.verdict({"a": tight, "b": wide, "c": near})
    assert "not separable in success from b, but with a significantly lower RMS error" in line
    assert "not separable from c" in line
