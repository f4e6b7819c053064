"""Reference generators: rates and accelerations are the exact derivatives of the attitude."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from quad_env import REF_LAYOUT, QuadrotorParams
from quad_env import references as refs
from quad_env import rotations as rot

P = QuadrotorParams()
S = REF_LAYOUT.slices


def body_rate_by_differences(t, fn, h=1e-5):
    """Ω = 2 vec(q* ⊗ q̇) with q̇ by central differences."""
    qp = fn(t + h)[:, S["q_ref"]]
    qm = fn(t - h)[:, S["q_ref"]]
    q = fn(t)[:, S["q_ref"]]
    qdot = (qp - qm) / (2 * h)
    return 2 * rot.quat_mul(rot.quat_conj(q), qdot)[:, 1:]


def test_tracking_reference_is_the_papers_rpy_with_exact_derivatives():
    t = np.linspace(0, 10, 41)

    def fn(tt):
        return refs.tracking_reference(tt, P)

    r = fn(t)
    rpy = rot.quat_to_rpy(r[:, S["q_ref"]])
    np.testing.assert_allclose(rpy, 0.5 * np.sin(t[:, None] - np.array([1, 2, 3])), atol=1e-12)
    np.testing.assert_allclose(r[:, S["omega_ref"]], body_rate_by_differences(t, fn), atol=1e-8)
    h = 1e-5
    domega = (fn(t + h)[:, S["omega_ref"]] - fn(t - h)[:, S["omega_ref"]]) / (2 * h)
    np.testing.assert_allclose(r[:, S["domega_ref"]], domega, atol=1e-8)
    np.testing.assert_array_equal(r[:, S["z_ref"]], 2.5)


@pytest.mark.parametrize("axis", ["x", "y"])
@pytest.mark.parametrize("n_flips", [1, 2])
def test_flip_reference_turns_n_times_smoothly(axis, n_flips):
    def fn(tt):
        return refs.flip_reference(tt, P, axis=axis, n_flips=n_flips, flip_duration=0.8)

    t = np.linspace(0, 2.0, 2001)
    r = fn(t)
    i = "xy".index(axis)
    rate = r[:, S["omega_ref"]]
    assert np.trapezoid(rate[:, i], t) == pytest.approx(2 * np.pi * n_flips, rel=1e-5)
    np.testing.assert_allclose(np.delete(rate, i, axis=1), 0.0)
    tt = t[1:-1]
    np.testing.assert_allclose(r[1:-1, S["omega_ref"]], body_rate_by_differences(tt, fn), atol=1e-6)
    # level before and after, rates and accelerations zero at both ends
    for k in (0, -1):
        np.testing.assert_allclose(np.abs(r[k, S["q_ref"]]), [1, 0, 0, 0], atol=1e-12)
        np.testing.assert_allclose(r[k, S["omega_ref"]], 0.0, atol=1e-12)
        np.testing.assert_allclose(r[k, S["domega_ref"]], 0.0, atol=1e-12)
    # the body z axis of the reference passes through inverted
    z_axis = rot.body_z_axis(r[:, S["q_ref"]])
    assert z_axis[:, 2].min() == pytest.approx(-1.0, abs=1e-3)  # on the 1 ms grid
    assert rate[:, i].max() == pytest.approx(1.875 * 2 * np.pi * n_flips / 0.8, rel=1e-3)


def test_torque_feed_forward_is_euler_equation():
    t = np.linspace(0, 10, 11)
    r = refs.tracking_reference(t, P)
    w, dw = r[:, S["omega_ref"]], r[:, S["domega_ref"]]
    inertia = np.array([P.Ix, P.Iy, P.Iz])
    expected = inertia * dw + np.cross(w, inertia * w)
    np.testing.assert_allclose(r[:, S["torque_ref"]], expected, atol=1e-15)


def test_hover_reference_is_level_at_heading():
    r = refs.hover_reference(np.zeros(3), P, 2.0, np.array([0.0, 1.0, -2.0]))
    np.testing.assert_allclose(rot.quat_to_rpy(r[:, S["q_ref"]])[:, 2], [0.0, 1.0, -2.0])
    np.testing.assert_allclose(r[:, S["z_ref"]], 2.0)


@given(yaw=st.floats(-np.pi, np.pi), altitude=st.floats(0.1, 50.0), n=st.integers(1, 5))
def test_the_hover_set_point_is_the_packed_reference_of_a_level_attitude(yaw, altitude, n):
    """hover_reference writes its vector directly: the same numbers, bit for bit, as
    pack_reference of the level attitude at that heading with zero rates."""
    half = np.full(n, 0.5 * yaw)
    q = np.zeros((n, 4))
    q[:, 0], q[:, 3] = np.cos(half), np.sin(half)
    zeros = np.zeros((n, 3))
    want = refs.pack_reference(q, zeros, zeros, P, altitude)
    got = refs.hover_reference(np.zeros(n), P, altitude, np.full(n, yaw))
    assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))
