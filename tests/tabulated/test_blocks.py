"""The compiled blocks of Figure 3 against closed forms: the observer and the internal reference."""

import numpy as np
import pytest

from controllers.tabulated.internal_reference import InternalReference, reference_targets
from controllers.tabulated.observer import (
    X_RATE,
    X_ROTOR,
    X_SIZE,
    X_TILT,
    X_VZ,
    field_offsets,
    observe_outputs,
)
from quad_env import OBS, TS, rotations


def test_observe_outputs_reads_the_fields_by_name():
    q = rotations.quat_exp(np.array([0.3, -0.2, 0.5]))
    obs = OBS.pack(
        q=q,
        omega=np.array([1.0, -2.0, 3.0]),
        vel=np.array([0.1, 0.2, -0.7]),
        pos=np.array([4.0, 5.0, 2.25]),
        rotor=np.array([0.1, 0.2, 0.3, 0.4]),
    ).astype(np.float64)
    xs = np.zeros(X_SIZE)
    z = observe_outputs(obs, field_offsets(), OBS.scale, xs)
    tilt = rotations.quat_to_matrix(q)[2, 2]  # R(9), closed form from the quaternion
    np.testing.assert_allclose(xs[X_RATE : X_RATE + 3], [1.0, -2.0, 3.0], rtol=1e-6)
    assert xs[X_VZ] == pytest.approx(-0.7, rel=1e-6) and z == pytest.approx(2.25, rel=1e-6)
    assert xs[X_TILT] == pytest.approx(tilt, abs=1e-6)
    np.testing.assert_allclose(xs[X_ROTOR : X_ROTOR + 4], [0.1, 0.2, 0.3, 0.4], rtol=1e-6)


@pytest.mark.parametrize(
    ("err", "rate_ref", "seen"),
    [
        # no attitude error: the reference rates are seen as they are
        ((0.0, 0.0, 0.0), (1.0, -0.5, 2.0), (1.0, -0.5, 2.0)),
        # an error of 0.3 rad about z turns a reference rate about x by −0.3 about z
        ((0.0, 0.0, 0.3), (1.0, 0.0, 0.0), (np.cos(0.3), -np.sin(0.3), 0.0)),
    ],
)
def test_reference_targets_are_eq_7_with_the_set_points_of_the_docstring(err, rate_ref, seen):
    ref = InternalReference(1 / 15, 1 / 25, 1 / 2)
    accel_ref = np.array([10.0, -20.0, 5.0])
    obs = OBS.pack(
        rot_err=np.array(err),
        omega_ref=np.array(rate_ref),
        domega_ref=accel_ref,
        z_ref=np.array([2.5]),
        vz_ref=np.array([0.4]),
        az_ref=np.array([1.5]),
    ).astype(np.float64)
    xs = np.zeros(X_SIZE)
    xs[X_RATE : X_RATE + 3] = [0.5, 0.1, -0.2]
    xs[X_VZ] = -0.3
    z, weight, target = 2.0, np.array([1.0, 2.0, 3.0, 20.0]), np.zeros(4)
    decays, gains = ref.decays(), ref.altitude_gains()
    reference_targets(obs, field_offsets(), OBS.scale, xs, z, decays, gains, weight, target)
    # closed form (float32 observation: 1e-6)
    seen = np.array(seen)
    accel_seen = accel_ref if np.allclose(err, 0) else np.array(
        [np.cos(0.3) * 10.0 - np.sin(0.3) * 20.0, -np.sin(0.3) * 10.0 - np.cos(0.3) * 20.0, 5.0]
    )  # fmt: skip
    rate_c = seen - (1 - np.exp(-TS * 15)) * np.array(err) / TS
    rate_g = np.exp(-TS * 25) * (xs[:3] - rate_c) + rate_c + TS * accel_seen
    v_c = 0.4 + ref.k_z * (2.5 - z) + ref.k_v * (0.4 - xs[X_VZ])
    v_g = np.exp(-TS * 2) * (xs[X_VZ] - v_c) + v_c + TS * 1.5
    np.testing.assert_allclose(target, weight * np.r_[rate_g, v_g], rtol=1e-5, atol=1e-6)
