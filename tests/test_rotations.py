"""Rotation helpers against closed forms and their defining properties (hypothesis)."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from quad_env import rotations as rot

finite = st.floats(-3.0, 3.0, allow_nan=False)
vec3 = arrays(np.float64, 3, elements=finite)
quat = arrays(np.float64, 4, elements=st.floats(-1, 1)).filter(lambda q: np.linalg.norm(q) > 0.1)


def unit(q):
    return q / np.linalg.norm(q)


@given(vec3, vec3)
def test_hat_is_the_cross_product_and_vee_inverts_it(a, b):
    np.testing.assert_allclose(rot.hat(a) @ b, np.cross(a, b), atol=1e-12)
    np.testing.assert_array_equal(rot.vee(rot.hat(a)), a)


@given(quat)
def test_quaternion_matrix_is_a_rotation_and_round_trips(q):
    q = unit(q)
    m = rot.quat_to_matrix(q)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(m) > 0.999
    back = rot.matrix_to_quat(m)
    np.testing.assert_allclose(back * np.sign(back @ q), q, atol=1e-9)


@given(quat, vec3)
def test_matrix_rotates_like_the_quaternion_sandwich(q, v):
    q = unit(q)
    sandwich = rot.quat_mul(rot.quat_mul(q, np.r_[0.0, v]), rot.quat_conj(q))[1:]
    np.testing.assert_allclose(rot.quat_to_matrix(q) @ v, sandwich, atol=1e-12)


@given(vec3)
def test_exponential_map_is_rodrigues_and_log_inverts_it(w):
    theta = np.linalg.norm(w)
    k = rot.hat(w / theta) if theta > 0 else np.zeros((3, 3))
    rodrigues = np.eye(3) + np.sin(theta) * k + (1 - np.cos(theta)) * k @ k
    np.testing.assert_allclose(rot.so3_exp(w), rodrigues, atol=1e-12)
    if theta < np.pi - 1e-6:
        np.testing.assert_allclose(rot.quat_log(rot.quat_exp(w)), w, atol=1e-9)


def test_exponential_map_of_tiny_rotation():
    w = np.array([1e-10, -2e-10, 3e-10])
    np.testing.assert_allclose(rot.quat_exp(w)[1:], w / 2, rtol=1e-12)
    np.testing.assert_allclose(rot.quat_log(rot.quat_exp(w)), w, rtol=1e-9)


@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_rpy_is_z_y_x_and_round_trips(roll, pitch, yaw):
    def rx(a):
        return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])

    def ry(a):
        return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    def rz(a):
        return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])

    q = rot.rpy_to_quat(np.array([roll, pitch, yaw]))
    np.testing.assert_allclose(rot.quat_to_matrix(q), rz(yaw) @ ry(pitch) @ rx(roll), atol=1e-12)
    np.testing.assert_allclose(rot.quat_to_rpy(q), [roll, pitch, yaw], atol=1e-7)


@given(quat, quat)
def test_geodesic_angle_matches_trace_formula(q1, q2):
    q1, q2 = unit(q1), unit(q2)
    r = rot.quat_to_matrix(q1).T @ rot.quat_to_matrix(q2)
    expected = np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))
    assert abs(rot.geodesic_angle(q1, q2) - expected) < 1e-6
    assert abs(rot.geodesic_angle(q1, -q1)) < 1e-12  # q and −q are one attitude


def test_geodesic_angle_small_angles_are_accurate():
    q = rot.quat_exp(np.array([1e-9, 0, 0]))
    assert abs(rot.geodesic_angle(np.array([1.0, 0, 0, 0]), q) - 1e-9) < 1e-18


def test_body_z_axis_is_third_column():
    q = unit(np.array([0.3, -0.2, 0.8, 0.1]))
    np.testing.assert_allclose(rot.body_z_axis(q), rot.quat_to_matrix(q)[:, 2], atol=1e-15)


@given(
    st.integers(0, 2**32 - 1),
    st.sampled_from([(), (1,), (5,), (2, 3)]),
    st.sampled_from([1e-12, 1e-6, 1.0, 10.0]),
)
def test_exp_and_product_are_the_textbook_formulas_bit_for_bit(seed, shape, scale):
    """quat_exp and quat_mul write into one array instead of stacking: the same numbers as
    the formulas stacked (np.linalg.norm for the angle), signs of zero included."""
    g = np.random.default_rng(seed)
    v = g.normal(size=(*shape, 3)) * scale
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    small = angle < 1e-8
    k = np.where(small, 0.5 - angle**2 / 48.0, np.sin(0.5 * angle) / np.where(small, 1.0, angle))
    want = np.concatenate([np.cos(0.5 * angle), k * v], axis=-1)
    got = rot.quat_exp(v)
    assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))
    p, q = g.normal(size=(*shape, 4)), g.normal(size=(4,))
    pw, px, py, pz = (p[..., i] for i in range(4))
    qw, qx, qy, qz = q
    want = np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )
    assert np.array_equal(rot.quat_mul(p, q), want)
