"""Rotation helpers against closed forms and their defining properties (hypothesis)."""

import math

import numba
import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from quad_env import QuadrotorParams
from quad_env import rotations as rot
from quad_env.sim import _kernel
from quad_env.sim.observation import OBS, REF_DIM
from quad_env.sim.reward import RewardWeights

R_Q = _kernel.R_Q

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


@numba.njit(cache=False, error_model="numpy")
def _kernel_angles(s, c):
    out = np.empty(s.size)
    for i in range(s.size):
        out[i] = _kernel.rotation_angle(s[i], c[i])
    return out


@given(st.integers(0, 2**32 - 1))
def test_the_kernels_rotation_angle_is_libm_atan2_within_2_ulp(seed):
    """The env's attitude error angle, 2 atan2(s, c) by a branch-free rational atan, against
    libm's atan2 (correctly rounded to within 1 ulp) over every range of its reduction:
    angles from 1e-300 rad to pi, quaternion parts scaled off the unit sphere."""
    rng = np.random.default_rng(seed)
    half = np.concatenate(
        [
            rng.uniform(0.0, np.pi / 2, 2000),
            np.geomspace(1e-300, 1e-2, 200),
            np.pi / 2 - np.geomspace(1e-16, 1e-2, 200),
            np.arctan([0.66, 2.41421356237309504880]) + rng.uniform(-1e-9, 1e-9, (200, 2)),
        ],
        axis=None,
    )
    scale = rng.uniform(0.5, 2.0, half.size)
    s, c = np.sin(half) * scale, np.cos(half) * scale
    expected = np.array([2.0 * math.atan2(a, b) for a, b in zip(s, c, strict=True)])
    got = _kernel_angles(s, c)
    assert np.all(np.abs(got - expected) <= 2 * np.spacing(expected))


def test_the_kernels_rotation_angle_at_its_edges():
    s = np.array([0.0, 0.0, 1.0, 1.0, 1e-310, np.nan, 1.0])
    c = np.array([0.0, 1.0, 0.0, 1.0, 1.0, 1.0, np.nan])
    got = _kernel_angles(s, c)
    assert got[:5].tolist() == [0.0, 0.0, math.pi, math.pi / 2, 2e-310]
    assert np.isnan(got[5:]).all()


def test_the_batch_observation_has_the_rotation_error_of_each_row():
    """The batched observation (rotation errors computed a chunk of rows at a time) gives
    each row the scalar ``rotation_error`` of its state and reference, bit for bit (the
    sensors' path recomputes it one row at a time)."""
    rng = np.random.default_rng(3)
    n = 150  # more than two chunks, the last one partial
    states = np.zeros((n, 17))
    states[:, 6:10] = rng.normal(size=(n, 4))
    states[:, 6:10] /= np.linalg.norm(states[:, 6:10], axis=1, keepdims=True)
    states[:, 2] = 5.0
    states[:7, 6:10] = [1.0, 0.0, 0.0, 0.0]  # zero error against the identity references
    refs = np.zeros((n, REF_DIM))
    refs[:, R_Q] = 1.0
    refs[7:, R_Q : R_Q + 4] = rng.normal(size=(n - 7, 4))
    refs[7:, R_Q : R_Q + 4] /= np.linalg.norm(refs[7:, R_Q : R_Q + 4], axis=1, keepdims=True)
    weights = RewardWeights().as_array()
    limits = np.array([100.0, 30.0, 100.0, 0.0, np.inf])
    settings = _kernel.step_settings(0.01, 1, True, 0.0, weights, limits)
    obs = np.zeros((n, OBS.dim), np.float32)
    batch = _kernel.Batch(
        state=states, cmd=np.zeros((n, 4)), last_action=np.zeros((n, 4)),
        params=QuadrotorParams().as_array()[None], noise=np.zeros((n, 3)),
        wind=np.zeros((0, 1, 3)), ext=np.zeros((0, 6)),
        obs=obs, terms=np.zeros((7, n)),
        flags=np.zeros((3, n), np.bool_),
    )  # fmt: skip
    rows = np.arange(n)[::-1].copy()  # the rows given in another order
    _kernel.observe_rows(batch, rows, refs[::-1].copy(), settings)
    where = OBS.slices["rot_err"]
    inv, low, high = (a[where] for a in (_kernel.OBS_INV_SCALE, _kernel.OBS_LOW, _kernel.OBS_HIGH))
    for i in range(n):
        ex, ey, ez, _ = _scalar_error(refs[i, R_Q : R_Q + 4], states[i, 6:10])
        expected = np.clip(np.array([ex, ey, ez]) * inv, low, high).astype(np.float32)
        assert np.array_equal(obs[i, where], expected), i
    assert np.all(obs[:7, where] == 0.0)


@numba.njit(cache=False, error_model="numpy")
def _scalar_error(r, q):
    return _kernel.rotation_error(r[0], r[1], r[2], r[3], q[0], q[1], q[2], q[3])
