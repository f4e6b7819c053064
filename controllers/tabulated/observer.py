"""Observer/Sensors (Figure 3): the outputs x_s the tabulated controller reads from an observation.

The compiled step reads observation fields by name: :data:`FIELDS` lists them, ``FIELD_*`` is
each one's number in that list, and :func:`field_offsets` gives their offsets in the flat
observation (from :data:`quad_env.OBS`, so a reordered layout cannot be misread). The measured
outputs ``x_s`` are one array laid out by the ``X_*`` constants below.
"""

from __future__ import annotations

import numpy as np

from quad_env import OBS
from quad_env.infra.jit import njit as _jit
from quad_env.infra.jit import njit_inline as _jit_inline

#: The observation fields the compiled step reads.
FIELDS = (
    "q",
    "omega",
    "vel",
    "pos",
    "rotor",
    "rot_err",
    "q_ref",
    "omega_ref",
    "domega_ref",
    "z_ref",
    "vz_ref",
    "az_ref",
    "thrust_ref",
)
FIELD_Q, FIELD_OMEGA, FIELD_VEL, FIELD_POS, FIELD_ROTOR, FIELD_ROT_ERR = range(6)
(
    FIELD_Q_REF,
    FIELD_OMEGA_REF,
    FIELD_DOMEGA_REF,
    FIELD_Z_REF,
    FIELD_VZ_REF,
    FIELD_AZ_REF,
    FIELD_THRUST_REF,
) = range(6, 13)
assert FIELDS[FIELD_ROT_ERR] == "rot_err" and FIELDS[FIELD_THRUST_REF] == "thrust_ref"

#: x_s, the measured outputs: Ω_k (3, rad/s), v_z (m/s), R_k(9) = cos(tilt), ω_k/ω_max (4).
X_RATE, X_VZ, X_TILT, X_ROTOR = 0, 3, 4, 5
X_SIZE = 9


def field_offsets() -> np.ndarray:
    """Offset of each of :data:`FIELDS` in the flat observation (int64, for the kernels)."""
    return np.array([OBS.slices[f].start for f in FIELDS], dtype=np.int64)


@_jit_inline
def field(obs, idx, scale, f, j):  # pragma: no cover - compiled
    """Entry j of observation field f (a ``FIELD_*`` number), in physical units."""
    return obs[idx[f] + j] * scale[idx[f] + j]


@_jit
def observe_outputs(obs, idx, scale, xs):  # pragma: no cover - compiled
    """xs (X_SIZE,) ← the measured outputs of the observation; returns the altitude z, m."""
    qx = field(obs, idx, scale, FIELD_Q, 1)
    qy = field(obs, idx, scale, FIELD_Q, 2)
    for j in range(3):
        xs[X_RATE + j] = field(obs, idx, scale, FIELD_OMEGA, j)
    xs[X_VZ] = field(obs, idx, scale, FIELD_VEL, 2)
    xs[X_TILT] = 1.0 - 2.0 * (qx * qx + qy * qy)
    for j in range(4):
        xs[X_ROTOR + j] = field(obs, idx, scale, FIELD_ROTOR, j)
    return field(obs, idx, scale, FIELD_POS, 2)
