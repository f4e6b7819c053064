"""numba twin of :mod:`quad_env.dynamics` plus the fused observation/reward kernel of the envs.

Scalar loops over the batch, compiled once and cached on disk. ``integrate`` must agree with
:func:`quad_env.dynamics.integrate` to rounding (a test checks it); ``observe`` writes the
observation in the order of :data:`quad_env.observation.OBS`.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from quad_env.observation import OBS, REF_DIM

# The observation blocks observe() writes, in order: the plant part, then the reference as is.
_PLANT_ORDER = ("q", "omega", "pos", "vel", "rotor", "rot_err")
assert OBS.names[: len(_PLANT_ORDER)] == _PLANT_ORDER
assert OBS.slices["q_ref"].start == 20 and OBS.dim == 20 + REF_DIM

# Reward terms in the order of observe()'s output; the env names them reward_<name>.
REWARD_TERMS = ("alive", "attitude", "rate", "altitude", "smoothness", "crash")

_jit = nb.njit(cache=True, nogil=True, error_model="numpy")
_jit_inline = nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")


CHUNK = 64


@_jit_inline
def _rhs(X, U, C, m, out):  # pragma: no cover - compiled
    # C rows: 1/m, Ix, Iy, Iz, 1/Ix, 1/Iy, 1/Iz, kt L, kt, kc, g, 1/τ (0: no lag), drag_xy, drag_z
    for i in range(m):
        w1 = X[13, i]
        w2 = X[14, i]
        w3 = X[15, i]
        w4 = X[16, i]
        s1 = w1 * w1
        s2 = w2 * w2
        s3 = w3 * w3
        s4 = w4 * w4
        f = C[8, i] * (s1 + s2 + s3 + s4)
        gx = C[7, i] * (s1 + s2 - s3 - s4)
        gy = C[7, i] * (-s1 + s2 + s3 - s4)
        gz = C[9, i] * (-s1 + s2 - s3 + s4)
        qw = X[6, i]
        qx = X[7, i]
        qy = X[8, i]
        qz = X[9, i]
        wx = X[10, i]
        wy = X[11, i]
        wz = X[12, i]
        vx = X[3, i]
        vy = X[4, i]
        vz = X[5, i]
        r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
        r01 = 2.0 * (qx * qy - qw * qz)
        r02 = 2.0 * (qx * qz + qw * qy)
        r10 = 2.0 * (qx * qy + qw * qz)
        r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
        r12 = 2.0 * (qy * qz - qw * qx)
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
        bx = C[12, i] * (r00 * vx + r10 * vy + r20 * vz)
        by = C[12, i] * (r01 * vx + r11 * vy + r21 * vz)
        bz = C[13, i] * (r02 * vx + r12 * vy + r22 * vz)
        out[0, i] = vx
        out[1, i] = vy
        out[2, i] = vz
        out[3, i] = (f * r02 - (r00 * bx + r01 * by + r02 * bz)) * C[0, i]
        out[4, i] = (f * r12 - (r10 * bx + r11 * by + r12 * bz)) * C[0, i]
        out[5, i] = (f * r22 - (r20 * bx + r21 * by + r22 * bz)) * C[0, i] - C[10, i]
        out[6, i] = 0.5 * (-qx * wx - qy * wy - qz * wz)
        out[7, i] = 0.5 * (qw * wx + qy * wz - qz * wy)
        out[8, i] = 0.5 * (qw * wy - qx * wz + qz * wx)
        out[9, i] = 0.5 * (qw * wz + qx * wy - qy * wx)
        hx = C[1, i] * wx
        hy = C[2, i] * wy
        hz = C[3, i] * wz
        out[10, i] = ((hy * wz - hz * wy) + gx) * C[4, i]
        out[11, i] = ((hz * wx - hx * wz) + gy) * C[5, i]
        out[12, i] = ((hx * wy - hy * wx) + gz) * C[6, i]
        out[13, i] = (U[0, i] - w1) * C[11, i]
        out[14, i] = (U[1, i] - w2) * C[11, i]
        out[15, i] = (U[2, i] - w3) * C[11, i]
        out[16, i] = (U[3, i] - w4) * C[11, i]


@_jit
def integrate(states, cmds, params, dt, substeps, motor):  # pragma: no cover - compiled
    """In place: advance every state (n, 17) by dt with ``substeps`` RK4 steps.

    ``cmds`` (n, 4) rotor-speed commands in rad/s; ``params`` (n, 12) or (1, 12). Envs are
    processed in chunks of CHUNKUNK laid out component-major, so the loops over envs vectorise.
    Rotors without lag (ideal plant or τ = 0) are set to the command and get a zero derivative,
    so the thrust always comes from the rotor entries of the state.
    """
    n = states.shape[0]
    h = dt / substeps
    X = np.empty((17, CHUNK))
    T = np.empty((17, CHUNK))
    K = np.empty((17, CHUNK))
    A = np.empty((17, CHUNK))
    U = np.empty((4, CHUNK))
    C = np.empty((14, CHUNK))
    shared = params.shape[0] == 1
    for start in range(0, n, CHUNK):
        m = min(CHUNK, n - start)
        for i in range(m):
            g = start + i
            r = 0 if shared else g
            tau = params[r, 9]
            lagged = motor and tau > 0.0
            C[0, i] = 1.0 / params[r, 0]
            C[1, i] = params[r, 1]
            C[2, i] = params[r, 2]
            C[3, i] = params[r, 3]
            C[4, i] = 1.0 / params[r, 1]
            C[5, i] = 1.0 / params[r, 2]
            C[6, i] = 1.0 / params[r, 3]
            C[7, i] = params[r, 5] * params[r, 4]
            C[8, i] = params[r, 5]
            C[9, i] = params[r, 6]
            C[10, i] = params[r, 8]
            C[11, i] = 1.0 / tau if lagged else 0.0
            C[12, i] = params[r, 10]
            C[13, i] = params[r, 11]
            for j in range(17):
                X[j, i] = states[g, j]
            for j in range(4):
                U[j, i] = cmds[g, j]
                if not lagged:
                    X[13 + j, i] = cmds[g, j]
        for _ in range(substeps):
            _rhs(X, U, C, m, K)  # k1
            for j in range(17):
                for i in range(m):
                    A[j, i] = K[j, i]
                    T[j, i] = X[j, i] + 0.5 * h * K[j, i]
            _rhs(T, U, C, m, K)  # k2
            for j in range(17):
                for i in range(m):
                    A[j, i] += 2.0 * K[j, i]
                    T[j, i] = X[j, i] + 0.5 * h * K[j, i]
            _rhs(T, U, C, m, K)  # k3
            for j in range(17):
                for i in range(m):
                    A[j, i] += 2.0 * K[j, i]
                    T[j, i] = X[j, i] + h * K[j, i]
            _rhs(T, U, C, m, K)  # k4
            for j in range(17):
                for i in range(m):
                    X[j, i] = X[j, i] + (h / 6.0) * (A[j, i] + K[j, i])
            for i in range(m):
                norm = math.sqrt(
                    X[6, i] * X[6, i] + X[7, i] * X[7, i] + X[8, i] * X[8, i] + X[9, i] * X[9, i]
                )
                X[6, i] /= norm
                X[7, i] /= norm
                X[8, i] /= norm
                X[9, i] /= norm
        for i in range(m):
            for j in range(17):
                states[start + i, j] = X[j, i]


@_jit_inline
def _put(obs, j, value, inv_scale, low, high):  # pragma: no cover - compiled
    x = value * inv_scale[j]
    if not math.isfinite(x):
        x = 0.0
    obs[j] = min(max(x, low[j]), high[j])


@_jit
def observe(
    states,
    refs,
    noise,
    action,
    prev_action,
    params,
    weights,
    limits,
    inv_scale,
    low,
    high,
    obs_out,
    terms_out,
    flags_out,
):  # pragma: no cover - compiled
    """Observation, reward terms and failure flags of every env after a step.

    ``refs`` (n, REF_DIM) physical reference vectors; ``noise`` (n, 3) gyro noise added to the
    observed Ω; ``weights`` (w_alive, w_att, w_rate, rate_scale, w_z, z_scale, w_u, w_crash);
    ``limits`` (|Ω| max, |v| max, |p| max, ground z, largest attitude error). Writes ``obs_out``
    (n, OBS_DIM) float32, ``terms_out`` (n, 7): the terms in the order of REWARD_TERMS, then
    their sum, and ``flags_out`` (n, 3): crashed, diverged, lost_track (attitude error above
    its limit).
    """
    n = states.shape[0]
    for i in range(n):
        s = states[i]
        r = refs[i]
        o = obs_out[i]
        finite = True
        for j in range(17):
            if not math.isfinite(s[j]):
                finite = False
        rate_sq = s[10] * s[10] + s[11] * s[11] + s[12] * s[12]
        vel_sq = s[3] * s[3] + s[4] * s[4] + s[5] * s[5]
        diverged = (
            (not finite)
            or rate_sq > limits[0] * limits[0]
            or vel_sq > limits[1] * limits[1]
            or abs(s[0]) > limits[2]
            or abs(s[1]) > limits[2]
            or abs(s[2]) > limits[2]
        )
        crashed = finite and s[2] <= limits[3]
        flags_out[i, 0] = crashed
        flags_out[i, 1] = diverged
        omega_max = params[0, 7] if params.shape[0] == 1 else params[i, 7]
        # plant part: q, omega (+ noise), pos, vel, rotor ratios
        for j in range(4):
            _put(o, j, s[6 + j], inv_scale, low, high)
        for j in range(3):
            _put(o, 4 + j, s[10 + j] + noise[i, j], inv_scale, low, high)
            _put(o, 7 + j, s[j], inv_scale, low, high)
            _put(o, 10 + j, s[3 + j], inv_scale, low, high)
        for j in range(4):
            _put(o, 13 + j, s[13 + j] / omega_max, inv_scale, low, high)
        # attitude error d = q_ref* ⊗ q and its rotation vector (short way round)
        aw, ax, ay, az = r[0], -r[1], -r[2], -r[3]
        bw, bx, by, bz = s[6], s[7], s[8], s[9]
        dw = aw * bw - ax * bx - ay * by - az * bz
        dx = aw * bx + ax * bw + ay * bz - az * by
        dy = aw * by - ax * bz + ay * bw + az * bx
        dz = aw * bz + ax * by - ay * bx + az * bw
        if dw < 0.0:
            dw, dx, dy, dz = -dw, -dx, -dy, -dz
        vn = math.sqrt(dx * dx + dy * dy + dz * dz)
        angle = 2.0 * math.atan2(vn, dw)
        k = angle / vn if vn > 1e-12 else 2.0
        _put(o, 17, k * dx, inv_scale, low, high)
        _put(o, 18, k * dy, inv_scale, low, high)
        _put(o, 19, k * dz, inv_scale, low, high)
        for j in range(r.shape[0]):
            _put(o, 20 + j, r[j], inv_scale, low, high)
        # reward terms
        if not finite:
            angle = math.pi
        ex = s[10] - r[4]
        ey = s[11] - r[5]
        ez = s[12] - r[6]
        rate_err = math.sqrt(ex * ex + ey * ey + ez * ez)
        if not math.isfinite(rate_err):
            rate_err = math.inf
        z_err = abs(s[2] - r[13])
        if not math.isfinite(z_err):
            z_err = math.inf
        du = 0.0
        for j in range(4):
            d = action[i, j] - prev_action[i, j]
            du += d * d
        terms_out[i, 0] = weights[0]
        terms_out[i, 1] = -weights[1] * angle / math.pi
        terms_out[i, 2] = -weights[2] * min(rate_err / weights[3], 1.0)
        terms_out[i, 3] = -weights[4] * min(z_err / weights[5], 1.0)
        terms_out[i, 4] = -weights[6] * du / 16.0
        lost = angle > limits[4]
        flags_out[i, 2] = lost
        terms_out[i, 5] = -weights[7] if (crashed or diverged or lost) else 0.0
        total = 0.0  # the reward: the terms added in order, as sum() does
        for j in range(6):
            total += terms_out[i, j]
        terms_out[i, 6] = total


@_jit
def env_step(
    actions,
    last_action,
    cmds,
    states,
    params,
    dt,
    substeps,
    motor,
    refs,
    noise,
    weights,
    limits,
    inv_scale,
    low,
    high,
    obs_out,
    terms_out,
    flags_out,
):  # pragma: no cover - compiled
    """One control step of n envs: check, clip and map the actions, integrate, observe.

    Returns False, changing nothing, if any action entry is NaN or infinite. Otherwise
    ``last_action`` (n, 4) holds the clipped actions afterwards (the smoothness term compares
    against its previous content) and ``cmds`` the rotor-speed commands ω_max (a + 1)/2.
    """
    n = actions.shape[0]
    for i in range(n):
        for j in range(4):
            if not math.isfinite(actions[i, j]):
                return False
    clipped = np.empty((n, 4))
    shared = params.shape[0] == 1
    for i in range(n):
        omega_max = params[0, 7] if shared else params[i, 7]
        for j in range(4):
            a = min(max(actions[i, j], -1.0), 1.0)
            clipped[i, j] = a
            cmds[i, j] = omega_max * (a + 1.0) * 0.5
    integrate(states, cmds, params, dt, substeps, motor)
    observe(
        states,
        refs,
        noise,
        clipped,
        last_action,
        params,
        weights,
        limits,
        inv_scale,
        low,
        high,
        obs_out,
        terms_out,
        flags_out,
    )
    for i in range(n):
        for j in range(4):
            last_action[i, j] = clipped[i, j]
    return True


OBS_INV_SCALE = 1.0 / OBS.scale
OBS_LOW = OBS.low.astype(np.float64)
OBS_HIGH = OBS.high.astype(np.float64)
