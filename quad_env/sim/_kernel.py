"""numba twin of :mod:`quad_env.sim.dynamics` plus the fused observation/reward kernel of the envs.

Loops over the batch, compiled once and cached on disk; the integration and the rotation
errors work on chunks of rows laid out component-major, so that their loops vectorise.
``integrate`` must agree with :func:`quad_env.sim.dynamics.integrate` to rounding (a test checks
it); ``observe`` writes the observation in the order of :data:`quad_env.sim.observation.OBS`.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba.core import types
from numba.experimental import structref

from quad_env.infra.jit import njit as _jit
from quad_env.infra.jit import njit_inline as _jit_inline
from quad_env.sim.dynamics import POS, QUAT, RATE, ROTORS, STATE_DIM, VEL
from quad_env.sim.observation import OBS, OBS_DIM, REF_DIM, REF_LAYOUT
from quad_env.sim.params import FAULT_FIELDS, PARAM_FIELDS
from quad_env.sim.reward import (
    REWARD_TERMS,
    W_ALIVE,
    W_ALTITUDE,
    W_ALTITUDE_SCALE,
    W_ATTITUDE,
    W_CRASH,
    W_RATE,
    W_RATE_SCALE,
    W_SMOOTH,
)

# -- the contracts at the compiled boundary, named once and asserted here ------------------
# plant state (n, 17): p, v, q (w first), Ω, rotor speeds
S_P, S_V, S_Q, S_W, S_ROTOR = POS.start, VEL.start, QUAT.start, RATE.start, ROTORS.start
assert STATE_DIM == S_ROTOR + 4
# parameter rows (n, 14) in the order of PARAM_FIELDS, or (n, 20) with FAULT_FIELDS after them
_P = {name: i for i, name in enumerate(PARAM_FIELDS + FAULT_FIELDS)}
N_PARAMS = len(PARAM_FIELDS)
P_ETA, P_COM_X, P_COM_Y = _P["efficiency_1"], _P["com_x"], _P["com_y"]
P_MASS, P_IX, P_IY, P_IZ, P_L = _P["mass"], _P["Ix"], _P["Iy"], _P["Iz"], _P["L"]
P_KT, P_KC, P_OMEGA_MAX, P_G = _P["kt"], _P["kc"], _P["omega_max"], _P["g"]
P_TAU, P_DRAG_XY, P_DRAG_Z = _P["motor_tau"], _P["drag_xy"], _P["drag_z"]
P_ROTOR_DRAG_XY, P_ROTOR_DRAG_Z = _P["rotor_drag_xy"], _P["rotor_drag_z"]
# reference vectors (n, REF_DIM)
R_Q = REF_LAYOUT.slices["q_ref"].start
R_OMEGA = REF_LAYOUT.slices["omega_ref"].start
R_Z = REF_LAYOUT.slices["z_ref"].start
# observation blocks written by observe(): the plant part, then the reference as it is
O_Q, O_OMEGA, O_POS, O_VEL, O_ROTOR, O_ROT_ERR, O_REF = (
    OBS.slices[name].start for name in ("q", "omega", "pos", "vel", "rotor", "rot_err", "q_ref")
)
assert OBS.dim == O_REF + REF_DIM and OBS.names.index("q_ref") == 6
# limits (5,): |Ω| max, |v| max, |p_i| max, ground z, largest attitude error
L_RATE, L_SPEED, L_POSITION, L_GROUND, L_ATTITUDE = range(5)
N_LIMITS = 5
# failure flags (3, n): a row per flag
F_CRASHED, F_DIVERGED, F_LOST = range(3)
N_FLAGS = 3
# reward terms (7, n): a row per term in the order of REWARD_TERMS, then their sum
T_ALIVE, T_ATTITUDE, T_RATE, T_ALTITUDE, T_SMOOTH, T_CRASH = range(len(REWARD_TERMS))
T_TOTAL = len(REWARD_TERMS)
# rows of the per-chunk coefficient block C of integrate()
C_INV_M, C_IX, C_IY, C_IZ, C_INV_IX, C_INV_IY, C_INV_IZ, C_KTL, C_KT, C_KC, C_G = range(11)
C_INV_TAU, C_DRAG_XY, C_DRAG_Z, C_ROTOR_DRAG_XY, C_ROTOR_DRAG_Z = 11, 12, 13, 14, 15
C_ETA, C_COM_X, C_COM_Y = 16, 20, 21  # rotor efficiencies (4 rows), centre-of-mass offset
N_C = 22
# external wrench rows (n, 6): a world force, then a body torque
E_FORCE, E_TORQUE = 0, 3
N_E = 6

#: The fixed settings of a batch's steps, one record: control period ``dt`` (s), RK4
#: ``substeps`` per period, whether the rotors lag (``motor``), the centre-of-pressure height
#: ``arm`` (m) of the wind's torque, the reward ``weights`` (``W_*``) and the episode
#: ``limits`` (``L_*``).
SETTINGS = np.dtype(
    [
        ("dt", np.float64),
        ("substeps", np.int64),
        ("motor", np.bool_),
        ("arm", np.float64),
        ("weights", np.float64, (W_CRASH + 1,)),
        ("limits", np.float64, (N_LIMITS,)),
        ("hover", np.float64),
    ],
    align=True,
)


def step_settings(
    dt: float,
    substeps: int,
    motor: bool,
    arm: float = 0.0,
    weights: np.ndarray | None = None,
    limits: np.ndarray | None = None,
    hover: float = 0.0,
) -> np.ndarray:
    """One :data:`SETTINGS` record (an array of one): the integration's period, substeps, motor
    lag and wind torque arm; the reward weights and episode limits (zeros when not given: an
    integration alone does not read them); the action a reset leaves as the last one."""
    out = np.zeros(1, dtype=SETTINGS)
    out["dt"], out["substeps"], out["motor"], out["arm"] = dt, substeps, motor, arm
    out["hover"] = hover
    if weights is not None:
        out["weights"] = weights
    if limits is not None:
        out["limits"] = limits
    return out


#: The arrays of a batch of n vehicles that a step reads and writes (:class:`Batch`): plant
#: states (n, 17), rotor commands (n, 4), the last clipped actions (n, 4), vehicle parameter
#: rows (n or 1, 14 or 20), gyro noise (n, 3), the air (:class:`Air`'s ``wind`` and ``ext``),
#: and the outputs: observations (n, OBS_DIM) float32, reward terms (7, n), failure flags (3, n).
BATCH_FIELDS = (
    "state", "cmd", "last_action", "params", "noise", "wind", "ext", "obs", "terms", "flags",
)  # fmt: skip


@structref.register
class BatchType(types.StructRef):
    """The numba type of :class:`Batch`."""

    def preprocess_fields(self, fields):  # type: ignore[no-untyped-def]
        return tuple((name, types.unliteral(t)) for name, t in fields)


class Batch(structref.StructRefProxy):  # type: ignore[misc]
    """The arrays of :data:`BATCH_FIELDS`, by name, as one argument of the compiled step (its
    fields are read and written in compiled code; the owner keeps the arrays themselves)."""

    def __new__(cls, **arrays: np.ndarray) -> Batch:
        missing = set(BATCH_FIELDS) ^ set(arrays)
        if missing:
            raise TypeError(f"Batch needs exactly the arrays {BATCH_FIELDS}; not {sorted(missing)}")
        return _new_batch(*(arrays[f] for f in BATCH_FIELDS))  # type: ignore[no-any-return]


structref.define_proxy(Batch, BatchType, list(BATCH_FIELDS))


@_jit
def _new_batch(
    state, cmd, last_action, params, noise, wind, ext, obs, terms, flags
):  # pragma: no cover
    """:class:`Batch`'s constructor, compiled once and cached (the fields in their order)."""
    return Batch(state, cmd, last_action, params, noise, wind, ext, obs, terms, flags)


@structref.register
class AirType(types.StructRef):
    """The numba type of :class:`Air`."""

    def preprocess_fields(self, fields):  # type: ignore[no-untyped-def]
        return tuple((name, types.unliteral(t)) for name, t in fields)


class Air(structref.StructRefProxy):  # type: ignore[misc]
    """The air a step meets: ``wind`` (n, substeps, 3) world air velocity held over each RK4
    step and ``ext`` (n, 6) world force and body torque (rows ``E_*``) held over the period,
    or both with 0 rows (:func:`still_air`)."""

    def __new__(cls, wind: np.ndarray, ext: np.ndarray) -> Air:
        return _new_air(wind, ext)  # type: ignore[no-any-return]


structref.define_proxy(Air, AirType, ["wind", "ext"])


@_jit
def _new_air(wind, ext):  # pragma: no cover
    """:class:`Air`'s constructor, compiled once and cached."""
    return Air(wind, ext)


#: Still air and no external wrench: the arrays (:func:`still_air`: as one :class:`Air`).
STILL_AIR_ARRAYS = (np.zeros((0, 1, 3)), np.zeros((0, N_E)))


@lru_cache(maxsize=1)
def still_air() -> Air:
    """Still air and no external wrench, as one :class:`Air` (made on first use: importing
    the kernel loads no compiled code)."""
    return Air(*STILL_AIR_ARRAYS)


#: The rows argument of :func:`_observe` that stands for every row of the batch.
EVERY_ROW = np.zeros(0, dtype=np.int64)

#: Envs integrated together, laid out component-major so the loops over envs vectorise.
CHUNK = 64

# Per-entry observation scale and bounds: globals, so numba compiles them in as constants.
OBS_INV_SCALE = 1.0 / OBS.scale
OBS_LOW = OBS.low.astype(np.float64)
OBS_HIGH = OBS.high.astype(np.float64)


@_jit_inline
def _rhs(X, U, C, W, E, arm, m, out, disturbed, rotor_drag, faulty):  # pragma: no cover
    """d/dt of the chunk X (17, m) under rotor commands U (4, m): eq. (1)-(2), motor lag.

    Drag acts on the body-frame air velocity with D = diag(d_xy, d_xy, d_z) + (Σ ω_i)
    diag(k_d, k_d, k_z) (the rotor part only when ``rotor_drag``). Only when ``disturbed``
    (``disturbed`` and ``rotor_drag`` are literals at every call, so each variant compiles
    without what it does not use) the air moves with W (3, m) (world wind), the external
    wrench E (6, m) is added and the drag acts at (0, 0, ``arm``) in the body frame. Only when
    ``faulty`` rotor j gives the fraction C[C_ETA + j] of its thrust and torque and the
    thrust acts about the centre of mass at (C[C_COM_X], C[C_COM_Y], 0).
    """
    for i in range(m):
        w1 = X[S_ROTOR, i]
        w2 = X[S_ROTOR + 1, i]
        w3 = X[S_ROTOR + 2, i]
        w4 = X[S_ROTOR + 3, i]
        s1 = w1 * w1
        s2 = w2 * w2
        s3 = w3 * w3
        s4 = w4 * w4
        if faulty:
            s1 *= C[C_ETA, i]
            s2 *= C[C_ETA + 1, i]
            s3 *= C[C_ETA + 2, i]
            s4 *= C[C_ETA + 3, i]
        f = C[C_KT, i] * (s1 + s2 + s3 + s4)
        gx = C[C_KTL, i] * (s1 + s2 - s3 - s4)
        gy = C[C_KTL, i] * (-s1 + s2 + s3 - s4)
        gz = C[C_KC, i] * (-s1 + s2 - s3 + s4)
        if faulty:
            gx -= C[C_COM_Y, i] * f
            gy += C[C_COM_X, i] * f
        d_xy = C[C_DRAG_XY, i]
        d_z = C[C_DRAG_Z, i]
        if rotor_drag:
            spin = w1 + w2 + w3 + w4
            d_xy += C[C_ROTOR_DRAG_XY, i] * spin
            d_z += C[C_ROTOR_DRAG_Z, i] * spin
        qw = X[S_Q, i]
        qx = X[S_Q + 1, i]
        qy = X[S_Q + 2, i]
        qz = X[S_Q + 3, i]
        wx = X[S_W, i]
        wy = X[S_W + 1, i]
        wz = X[S_W + 2, i]
        vx = X[S_V, i]
        vy = X[S_V + 1, i]
        vz = X[S_V + 2, i]
        ax = vx
        ay = vy
        az = vz
        if disturbed:
            ax -= W[0, i]
            ay -= W[1, i]
            az -= W[2, i]
        r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
        r01 = 2.0 * (qx * qy - qw * qz)
        r02 = 2.0 * (qx * qz + qw * qy)
        r10 = 2.0 * (qx * qy + qw * qz)
        r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
        r12 = 2.0 * (qy * qz - qw * qx)
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
        bx = d_xy * (r00 * ax + r10 * ay + r20 * az)
        by = d_xy * (r01 * ax + r11 * ay + r21 * az)
        bz = d_z * (r02 * ax + r12 * ay + r22 * az)
        fx = f * r02 - (r00 * bx + r01 * by + r02 * bz)
        fy = f * r12 - (r10 * bx + r11 * by + r12 * bz)
        fz = f * r22 - (r20 * bx + r21 * by + r22 * bz)
        hx = C[C_IX, i] * wx
        hy = C[C_IY, i] * wy
        hz = C[C_IZ, i] * wz
        if disturbed:
            fx += E[E_FORCE, i]
            fy += E[E_FORCE + 1, i]
            fz += E[E_FORCE + 2, i]
            gx += E[E_TORQUE, i] + arm * by  # r_cp × F_drag, F_drag = −b
            gy += E[E_TORQUE + 1, i] - arm * bx
            gz += E[E_TORQUE + 2, i]
        out[S_P, i] = vx
        out[S_P + 1, i] = vy
        out[S_P + 2, i] = vz
        out[S_V, i] = fx * C[C_INV_M, i]
        out[S_V + 1, i] = fy * C[C_INV_M, i]
        out[S_V + 2, i] = fz * C[C_INV_M, i] - C[C_G, i]
        out[S_Q, i] = 0.5 * (-qx * wx - qy * wy - qz * wz)
        out[S_Q + 1, i] = 0.5 * (qw * wx + qy * wz - qz * wy)
        out[S_Q + 2, i] = 0.5 * (qw * wy - qx * wz + qz * wx)
        out[S_Q + 3, i] = 0.5 * (qw * wz + qx * wy - qy * wx)
        out[S_W, i] = ((hy * wz - hz * wy) + gx) * C[C_INV_IX, i]
        out[S_W + 1, i] = ((hz * wx - hx * wz) + gy) * C[C_INV_IY, i]
        out[S_W + 2, i] = ((hx * wy - hy * wx) + gz) * C[C_INV_IZ, i]
        for j in range(4):
            out[S_ROTOR + j, i] = (U[j, i] - X[S_ROTOR + j, i]) * C[C_INV_TAU, i]


@_jit_inline
def _rk4(X, T, K, A, U, C, W, E, arm, m, h, n_steps, wind, start, disturbed, rotor_drag, faulty):
    """``n_steps`` RK4 steps of length h of the chunk X in place, q renormalised after each;
    when ``disturbed`` and there is wind (rows in ``wind``), the air of step k is
    ``wind[start + i, k]`` (still air: W stays zero)."""
    for k in range(n_steps):
        if disturbed and wind.shape[0] > 0:
            for i in range(m):
                for j in range(3):
                    W[j, i] = wind[start + i, k, j]
        _rhs(X, U, C, W, E, arm, m, K, disturbed, rotor_drag, faulty)  # k1
        for j in range(STATE_DIM):
            for i in range(m):
                A[j, i] = K[j, i]
                T[j, i] = X[j, i] + 0.5 * h * K[j, i]
        _rhs(T, U, C, W, E, arm, m, K, disturbed, rotor_drag, faulty)  # k2
        for j in range(STATE_DIM):
            for i in range(m):
                A[j, i] += 2.0 * K[j, i]
                T[j, i] = X[j, i] + 0.5 * h * K[j, i]
        _rhs(T, U, C, W, E, arm, m, K, disturbed, rotor_drag, faulty)  # k3
        for j in range(STATE_DIM):
            for i in range(m):
                A[j, i] += 2.0 * K[j, i]
                T[j, i] = X[j, i] + h * K[j, i]
        _rhs(T, U, C, W, E, arm, m, K, disturbed, rotor_drag, faulty)  # k4
        for j in range(STATE_DIM):
            for i in range(m):
                X[j, i] = X[j, i] + (h / 6.0) * (A[j, i] + K[j, i])
        for i in range(m):
            norm = math.sqrt(
                X[S_Q, i] * X[S_Q, i]
                + X[S_Q + 1, i] * X[S_Q + 1, i]
                + X[S_Q + 2, i] * X[S_Q + 2, i]
                + X[S_Q + 3, i] * X[S_Q + 3, i]
            )
            for j in range(4):
                X[S_Q + j, i] /= norm


@_jit_inline
def _coefficients(C, i, params, r, motor, faulty):  # pragma: no cover - compiled
    """Column i of the coefficient block C from the vehicle row ``params[r]``."""
    tau = params[r, P_TAU]
    lagged = motor and tau > 0.0
    C[C_INV_M, i] = 1.0 / params[r, P_MASS]
    C[C_IX, i] = params[r, P_IX]
    C[C_IY, i] = params[r, P_IY]
    C[C_IZ, i] = params[r, P_IZ]
    C[C_INV_IX, i] = 1.0 / params[r, P_IX]
    C[C_INV_IY, i] = 1.0 / params[r, P_IY]
    C[C_INV_IZ, i] = 1.0 / params[r, P_IZ]
    C[C_KTL, i] = params[r, P_KT] * params[r, P_L]
    C[C_KT, i] = params[r, P_KT]
    C[C_KC, i] = params[r, P_KC]
    C[C_G, i] = params[r, P_G]
    C[C_INV_TAU, i] = 1.0 / tau if lagged else 0.0
    C[C_DRAG_XY, i] = params[r, P_DRAG_XY]
    C[C_DRAG_Z, i] = params[r, P_DRAG_Z]
    C[C_ROTOR_DRAG_XY, i] = params[r, P_ROTOR_DRAG_XY]
    C[C_ROTOR_DRAG_Z, i] = params[r, P_ROTOR_DRAG_Z]
    if faulty:
        for j in range(4):
            C[C_ETA + j, i] = params[r, P_ETA + j]
        C[C_COM_X, i] = params[r, P_COM_X]
        C[C_COM_Y, i] = params[r, P_COM_Y]


@_jit
def integrate(states, cmds, params, settings, air):  # pragma: no cover
    """In place: advance every state (n, 17) by the period of ``settings`` (one
    :data:`SETTINGS` record) in the :data:`Air` ``air``, as :func:`_integrate`."""
    _integrate(states, cmds, params, settings, air.wind, air.ext)


@_jit
def _integrate(states, cmds, params, settings, wind, ext):  # pragma: no cover
    """In place: advance every state (n, 17) by the period of ``settings`` (one
    :data:`SETTINGS` record: ``dt``, RK4 ``substeps``, ``motor`` lag, wind torque ``arm``)
    in the wind (n, substeps, 3) and external wrench (n, 6) of an :class:`Air`.

    ``cmds`` (n, 4) rotor-speed commands in rad/s; ``params`` (n, P) or (1, P), P the 14
    PARAM_FIELDS or the 20 with the FAULT_FIELDS (the faulty variant of the RHS). Envs are
    processed in chunks of CHUNK laid out component-major, so the loops over envs vectorise.
    Rotors without lag (ideal plant or τ = 0) are set to the command and get a zero derivative,
    so the thrust always comes from the rotor entries of the state. In still air and without
    wrench (both with 0 rows) the plain kernel runs; otherwise the drag acts at
    (0, 0, ``arm``) m in the body frame.
    """
    cfg = settings[0]
    dt, substeps, motor, arm = cfg.dt, cfg.substeps, cfg.motor, cfg.arm
    n = states.shape[0]
    h = dt / substeps
    faulty = params.shape[1] > N_PARAMS
    # the general variant (wind, wrench, rotor drag, faults: compiled once) where any of wind,
    # wrench or fault is on; its fault branch is a runtime test, not one more variant
    disturbed = wind.shape[0] > 0 or ext.shape[0] > 0 or faulty
    X = np.empty((STATE_DIM, CHUNK))
    T = np.empty((STATE_DIM, CHUNK))
    K = np.empty((STATE_DIM, CHUNK))
    A = np.empty((STATE_DIM, CHUNK))
    U = np.empty((4, CHUNK))
    C = np.empty((N_C, CHUNK))
    # the air and wrench of a chunk; in still air never read (ext stands in, unallocated)
    W = np.zeros((3, CHUNK)) if disturbed else ext
    E = np.zeros((N_E, CHUNK)) if disturbed else ext
    shared = params.shape[0] == 1
    if shared:  # one vehicle: its coefficients once, in every column a chunk uses
        for i in range(min(CHUNK, n)):
            _coefficients(C, i, params, 0, motor, faulty)
    for start in range(0, n, CHUNK):
        m = min(CHUNK, n - start)
        for i in range(m):
            g = start + i
            r = 0 if shared else g
            if not shared:
                _coefficients(C, i, params, r, motor, faulty)
            lagged = motor and params[r, P_TAU] > 0.0
            for j in range(STATE_DIM):
                X[j, i] = states[g, j]
            for j in range(4):
                U[j, i] = cmds[g, j]
                if not lagged:
                    X[S_ROTOR + j, i] = cmds[g, j]
        rotor_drag = False
        for i in range(m):
            if C[C_ROTOR_DRAG_XY, i] != 0.0 or C[C_ROTOR_DRAG_Z, i] != 0.0:
                rotor_drag = True
        if disturbed:
            if ext.shape[0] > 0:  # (no wrench: E stays zero)
                for i in range(m):
                    for j in range(N_E):
                        E[j, i] = ext[start + i, j]
            _rk4(X, T, K, A, U, C, W, E, arm, m, h, substeps, wind, start, True, True, faulty)
        elif rotor_drag:
            _rk4(X, T, K, A, U, C, W, E, arm, m, h, substeps, wind, start, False, True, False)
        else:  # the paper's vehicle in still air
            _rk4(X, T, K, A, U, C, W, E, arm, m, h, substeps, wind, start, False, False, False)
        for i in range(m):
            for j in range(STATE_DIM):
                states[start + i, j] = X[j, i]


# Moshier's rational approximation of atan for |u| <= 0.66 (Cephes; S. L. Moshier, "Methods and
# Programs for Mathematical Functions", 1989): atan(u) = u + u z P(z)/Q(z), z = u^2.
_ATAN_P = (
    -8.750608600031904122785e-1,
    -1.615753718733365076637e1,
    -7.500855792314704667340e1,
    -1.228866684490136173410e2,
    -6.485021904942025371773e1,
)
_ATAN_Q = (
    2.485846490142306297962e1,
    1.650270098316988542046e2,
    4.328810604912902668951e2,
    4.853903996359136964868e2,
    1.945506571482613964425e2,
)
_PI_2_LOW = 6.123233995736765886130e-17  # pi/2 - float(pi/2)
_TAN_3PI_8 = 2.41421356237309504880


@_jit_inline
def rotation_angle(s, c):  # pragma: no cover - compiled
    """2 atan2(s, c) for s, c >= 0 (the angle of a unit quaternion with |w| = c and
    ||vec|| = s), within 2 ulp of the exact value; NaN in, NaN out.

    Branch-free (every case computed, one selected), so a loop over rows vectorises, which
    libm's atan2 does not let it do.
    """
    p0, p1, p2, p3, p4 = _ATAN_P
    q0, q1, q2, q3, q4 = _ATAN_Q
    t = s / c
    t = 0.0 if s == 0.0 else t
    high = t > _TAN_3PI_8
    middle = t > 0.66
    u = -1.0 / t if high else ((t - 1.0) / (t + 1.0) if middle else t)
    base = math.pi / 2 if high else (math.pi / 4 if middle else 0.0)
    low = _PI_2_LOW if high else (0.5 * _PI_2_LOW if middle else 0.0)
    z = u * u
    num = (((p0 * z + p1) * z + p2) * z + p3) * z + p4
    den = ((((z + q0) * z + q1) * z + q2) * z + q3) * z + q4
    return 2.0 * (base + ((u * (z * num / den) + u) + low))


@_jit_inline
def _error_vector(dw, dx, dy, dz):  # pragma: no cover - compiled
    """The rotation vector (3) and angle of the quaternion d = (dw, dx, dy, dz), the short
    way round."""
    sign = -1.0 if dw < 0.0 else 1.0
    dw, dx, dy, dz = sign * dw, sign * dx, sign * dy, sign * dz
    vn = math.sqrt(dx * dx + dy * dy + dz * dz)
    angle = rotation_angle(vn, dw)
    k = angle / vn
    k = k if vn > 1e-12 else 2.0
    return k * dx, k * dy, k * dz, angle


@_jit_inline
def _error_quaternion(rw, rx, ry, rz, qw, qx, qy, qz):  # pragma: no cover - compiled
    """d = r* ⊗ q."""
    ax, ay, az = -rx, -ry, -rz
    dw = rw * qw - ax * qx - ay * qy - az * qz
    dx = rw * qx + ax * qw + ay * qz - az * qy
    dy = rw * qy - ax * qz + ay * qw + az * qx
    dz = rw * qz + ax * qy - ay * qx + az * qw
    return dw, dx, dy, dz


@_jit_inline
def rotation_error(rw, rx, ry, rz, qw, qx, qy, qz):  # pragma: no cover - compiled
    """The rotation vector of d = r* ⊗ q (the short way round) and its angle, rad:
    the attitude error of q from the reference r."""
    dw, dx, dy, dz = _error_quaternion(rw, rx, ry, rz, qw, qx, qy, qz)
    return _error_vector(dw, dx, dy, dz)


@_jit_inline
def _chunk_errors(states, refs, rows, start, m, d):  # pragma: no cover - compiled
    """:func:`rotation_error` of the m rows from ``start`` of :func:`_observe`'s loop, into
    d (8, CHUNK): the quaternion d = r* ⊗ q in 0–3 (one row at a time, reading the
    row-major states), then the rotation vector and angle in 4–7 (one pass over the chunk,
    which vectorises)."""
    every = rows.shape[0] == 0
    for c in range(m):
        k = start + c
        i = k if every else rows[k]
        dw, dx, dy, dz = _error_quaternion(
            refs[k, R_Q], refs[k, R_Q + 1], refs[k, R_Q + 2], refs[k, R_Q + 3],
            states[i, S_Q], states[i, S_Q + 1], states[i, S_Q + 2], states[i, S_Q + 3],
        )  # fmt: skip
        d[0, c], d[1, c], d[2, c], d[3, c] = dw, dx, dy, dz
    qw, qx, qy, qz, ex, ey, ez, angle = d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]
    for c in range(m):
        ex[c], ey[c], ez[c], angle[c] = _error_vector(qw[c], qx[c], qy[c], qz[c])


@_jit_inline
def _put(obs, j, value):  # pragma: no cover - compiled
    """obs[j] = value / scale, clipped to the bounds; a non-finite value is written as 0."""
    x = value * OBS_INV_SCALE[j]
    if not math.isfinite(x):
        x = 0.0
    obs[j] = min(max(x, OBS_LOW[j]), OBS_HIGH[j])


@_jit_inline
def _put_row(obs, raw):  # pragma: no cover - compiled
    """obs[j] = raw[j] / scale for every entry, clipped to the bounds; a non-finite value is
    written as 0 (one branch-free pass, which vectorises, redone entry by entry only when an
    entry is not finite)."""
    finite = True
    for j in range(OBS_DIM):
        x = raw[j] * OBS_INV_SCALE[j]
        finite &= abs(x) < math.inf
        obs[j] = min(max(x, OBS_LOW[j]), OBS_HIGH[j])
    if not finite:
        for j in range(OBS_DIM):
            _put(obs, j, raw[j])


@_jit
def observe_rows(batch, rows, refs, settings):  # pragma: no cover - compiled
    """Observation, reward terms and failure flags of the rows ``rows`` (m,) of the
    :class:`Batch` at their references ``refs`` (m, REF_DIM), as :func:`_observe` (the
    smoothness term 0: ``batch.last_action`` stands for the action)."""
    if rows.shape[0] > 0:
        _observe(batch, rows, refs, batch.last_action, settings)


@_jit
def restart_rows(batch, rows, states, refs, settings):  # pragma: no cover - compiled
    """New episodes in the rows ``rows`` (m,) of the :class:`Batch`: their states ``states``
    (m, 17), the last action ``settings.hover`` on every rotor, then their observation,
    reward terms and flags at the references ``refs`` (m, REF_DIM), as :func:`observe_rows`."""
    if rows.shape[0] == 0:
        return
    state, last_action, hover = batch.state, batch.last_action, settings[0].hover
    for k in range(rows.shape[0]):
        i = rows[k]
        for j in range(STATE_DIM):
            state[i, j] = states[k, j]
        for j in range(4):
            last_action[i, j] = hover
    _observe(batch, rows, refs, last_action, settings)


@_jit
def _observe(batch, rows, refs, action, settings):  # pragma: no cover - compiled
    """Observation, reward terms and failure flags of the rows ``rows`` (m,) of the
    :class:`Batch` (:data:`EVERY_ROW`: all n) after a step with ``action`` (n, 4) (its
    smoothness term against ``batch.last_action``).

    ``refs`` (m, REF_DIM) the rows' physical reference vectors; ``batch.noise`` (n, 3) gyro
    noise added to the observed Ω; ``settings`` one :data:`SETTINGS` record (its weights
    indexed by ``W_*``, :mod:`quad_env.sim.reward`, its limits by ``L_*``). Writes the rows of
    ``batch.obs`` (n, OBS_DIM) float32 in the layout of ``OBS``, ``batch.terms`` (7, n), a row
    per ``T_*`` (the terms of REWARD_TERMS, then their sum), ``batch.flags`` (3, n), a row per
    ``F_*``.
    """
    states, noise, params, prev_action = batch.state, batch.noise, batch.params, batch.last_action
    obs_out, terms_out, flags_out = batch.obs, batch.terms, batch.flags
    weights = settings[0].weights.copy()
    limits = settings[0].limits.copy()
    o = np.empty(OBS_DIM)  # one row's observation in physical units, then scaled and clipped
    every = rows.shape[0] == 0
    m = states.shape[0] if every else rows.shape[0]
    errors = np.empty((8, min(CHUNK, m)))  # the rotation errors of a chunk (_chunk_errors)
    for k in range(m):
        c = k % CHUNK
        if c == 0:
            _chunk_errors(states, refs, rows, k, min(CHUNK, m - k), errors)
        i = k if every else rows[k]
        s = states[i]
        r = refs[k]
        total = 0.0  # finite iff every entry is (inf − inf and NaN propagate)
        for j in range(STATE_DIM):
            total += s[j] * 0.0
        finite = total == 0.0
        rate_sq = s[S_W] * s[S_W] + s[S_W + 1] * s[S_W + 1] + s[S_W + 2] * s[S_W + 2]
        vel_sq = s[S_V] * s[S_V] + s[S_V + 1] * s[S_V + 1] + s[S_V + 2] * s[S_V + 2]
        p_max = limits[L_POSITION]
        diverged = (
            (not finite)
            or rate_sq > limits[L_RATE] * limits[L_RATE]
            or vel_sq > limits[L_SPEED] * limits[L_SPEED]
            or abs(s[S_P]) > p_max
            or abs(s[S_P + 1]) > p_max
            or abs(s[S_P + 2]) > p_max
        )
        crashed = finite and s[S_P + 2] <= limits[L_GROUND]
        flags_out[F_CRASHED, i] = crashed
        flags_out[F_DIVERGED, i] = diverged
        omega_max = params[0, P_OMEGA_MAX] if params.shape[0] == 1 else params[i, P_OMEGA_MAX]
        for j in range(4):
            o[O_Q + j] = s[S_Q + j]
            o[O_ROTOR + j] = s[S_ROTOR + j] / omega_max
        for j in range(3):
            o[O_OMEGA + j] = s[S_W + j] + noise[i, j]
            o[O_POS + j] = s[S_P + j]
            o[O_VEL + j] = s[S_V + j]
        ex, ey, ez, angle = errors[4, c], errors[5, c], errors[6, c], errors[7, c]
        o[O_ROT_ERR] = ex
        o[O_ROT_ERR + 1] = ey
        o[O_ROT_ERR + 2] = ez
        for j in range(REF_DIM):
            o[O_REF + j] = r[j]
        _put_row(obs_out[i], o)
        # reward terms
        if not finite:
            angle = math.pi
        ex = s[S_W] - r[R_OMEGA]
        ey = s[S_W + 1] - r[R_OMEGA + 1]
        ez = s[S_W + 2] - r[R_OMEGA + 2]
        rate_err = math.sqrt(ex * ex + ey * ey + ez * ez)
        if not math.isfinite(rate_err):
            rate_err = math.inf
        z_err = abs(s[S_P + 2] - r[R_Z])
        if not math.isfinite(z_err):
            z_err = math.inf
        du = 0.0
        for j in range(4):
            d = action[i, j] - prev_action[i, j]
            du += d * d
        terms_out[T_ALIVE, i] = weights[W_ALIVE]
        terms_out[T_ATTITUDE, i] = -weights[W_ATTITUDE] * math.sqrt(angle / math.pi)
        terms_out[T_RATE, i] = -weights[W_RATE] * min(rate_err / weights[W_RATE_SCALE], 1.0)
        terms_out[T_ALTITUDE, i] = -weights[W_ALTITUDE] * min(
            z_err / weights[W_ALTITUDE_SCALE], 1.0
        )
        terms_out[T_SMOOTH, i] = -weights[W_SMOOTH] * du / 16.0
        lost = angle > limits[L_ATTITUDE]
        flags_out[F_LOST, i] = lost
        terms_out[T_CRASH, i] = -weights[W_CRASH] if (crashed or diverged or lost) else 0.0
        total = 0.0  # the reward: the terms added in order, as sum() does
        for j in range(T_TOTAL):
            total += terms_out[j, i]
        terms_out[T_TOTAL, i] = total


@_jit
def table_rows(table, k):  # pragma: no cover - compiled
    """The rows ``k`` (m,) of ``table`` (steps, d) as a new (m, d) array, and whether every
    k lay in the table (if not, the array is not complete: do not use it)."""
    m, d, steps = k.shape[0], table.shape[1], table.shape[0]
    out = np.empty((m, d))
    for i in range(m):
        step = k[i]
        if step < 0 or step >= steps:
            return out, False
        for j in range(d):
            out[i, j] = table[step, j]
    return out, True


@_jit
def step_outcome(terms, flags, k, limit, restarting):  # pragma: no cover - compiled
    """What a vector env's step returns besides the observation: the rewards (n,)
    (``terms[T_TOTAL]``), terminated (crashed, diverged or lost), truncated (``k >= limit``;
    never for a negative limit), their union ``done`` and whether any row is done. Rows
    where ``restarting`` (n, or empty: none) is True report 0 and False."""
    n = k.shape[0]
    reward = np.empty(n)
    terminated = np.empty(n, dtype=np.bool_)
    truncated = np.empty(n, dtype=np.bool_)
    done = np.empty(n, dtype=np.bool_)
    some = restarting.shape[0] > 0
    any_done = False
    for i in range(n):
        term = flags[F_CRASHED, i] or flags[F_DIVERGED, i] or flags[F_LOST, i]
        trunc = limit >= 0 and k[i] >= limit
        r = terms[T_TOTAL, i]
        if some and restarting[i]:
            r, term, trunc = 0.0, False, False
        reward[i] = r
        terminated[i] = term
        truncated[i] = trunc
        done[i] = term or trunc
        any_done |= term or trunc
    return reward, terminated, truncated, done, any_done


@_jit
def set_params(batch, params):  # pragma: no cover - compiled
    """The :class:`Batch` simulates the vehicle rows ``params`` from now on."""
    batch.params = params


@_jit
def env_step(actions, batch, refs, settings):  # pragma: no cover - compiled
    """One control step of the n envs of the :class:`Batch`: check, clip and map the actions
    (n, 4), integrate in the batch's air, observe at the references ``refs`` (n, REF_DIM).

    ``settings`` one :data:`SETTINGS` record (of :func:`_integrate` and :func:`_observe`).
    Returns False, changing nothing, if any action entry is NaN or infinite. Otherwise
    ``batch.last_action`` holds the clipped actions afterwards (the smoothness term compares
    against its previous content) and ``batch.cmd`` the rotor-speed commands ω_max (a + 1)/2.
    """
    params, cmds, last_action = batch.params, batch.cmd, batch.last_action
    n = actions.shape[0]
    for i in range(n):
        for j in range(4):
            if not math.isfinite(actions[i, j]):
                return False
    clipped = np.empty((n, 4))
    shared = params.shape[0] == 1
    for i in range(n):
        omega_max = params[0, P_OMEGA_MAX] if shared else params[i, P_OMEGA_MAX]
        for j in range(4):
            a = min(max(actions[i, j], -1.0), 1.0)
            clipped[i, j] = a
            cmds[i, j] = omega_max * (a + 1.0) * 0.5
    _integrate(batch.state, cmds, params, settings, batch.wind, batch.ext)
    _observe(batch, EVERY_ROW, refs, clipped, settings)
    for i in range(n):
        for j in range(4):
            last_action[i, j] = clipped[i, j]
    return True
