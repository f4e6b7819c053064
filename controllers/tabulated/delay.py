"""Loop-delay compensation: the state the new command will meet, predicted through the map.

Not in the paper. With d periods of measurement and actuator latency (d estimated by
:mod:`motor_lag`), a command chosen at step k acts from step k + d on, while the d commands
chosen before it are still to act. Like a Smith predictor, the controller then decides for
the state it predicts at k + d rather than the one it measured: starting from the measured
outputs, it applies the map (with the error correction ε̄) to the commands in flight, one
step at a time, and advances what the observation says with them — the body rates and v_z
from the map, the rotor speeds by the modelled lag, the altitude, the attitude error by
``e ← e + Ts (Ω̄ − Ω_r)`` (the rotation vector's rate for small errors) and the reference by
its own rates and accelerations. The tilt cosine R(9) is kept (it changes little over the
few steps of a delay). The first predicted step is what the next measurement should
show, so it is also the prediction the error adaptation (eq. 10) compares with.
"""

from __future__ import annotations

import numpy as np

from controllers.tabulated.observer import (
    FIELD_AZ_REF,
    FIELD_DOMEGA_REF,
    FIELD_OMEGA,
    FIELD_OMEGA_REF,
    FIELD_POS,
    FIELD_ROT_ERR,
    FIELD_ROTOR,
    FIELD_VEL,
    FIELD_VZ_REF,
    FIELD_Z_REF,
    X_RATE,
    X_ROTOR,
    X_VZ,
    field,
)
from controllers.tabulated.prediction_map import map_outputs
from quad_env import TS
from quad_env.infra.jit import njit as _jit


@_jit
def _put(obs, idx, scale, f, j, value):  # pragma: no cover - compiled
    obs[idx[f] + j] = value / scale[idx[f] + j]


@_jit
def predict_ahead(
    ctx, obs, idx, scale, z, in_flight, delay, b_model, b_true, first
):  # pragma: no cover
    """Advance ``obs`` (a copy, rewritten in place) and ``ctx.xs`` by ``delay`` steps of the
    commands ``in_flight`` (MAX_DELAY + 1, 4) (the speed ratios sent; entry d is the command
    of d steps ago), with rotors of the estimated response b_true; ``first`` (4,) ← the
    first step's [Ω, v_z]. Returns z.

    The map models rotors of response b_model: it is read at the command that gives them the
    estimated rotors' step, ``r + (b_true / b_model) (c − r)``."""
    xs = ctx.xs
    weight = ctx.weight
    u = np.empty(4)
    out = np.empty(4)
    for s in range(delay):
        c = in_flight[delay - s]
        for j in range(4):
            r = xs[X_ROTOR + j]
            equivalent = min(1.0, max(0.0, r + (b_true / b_model) * (c[j] - r)))
            u[j] = equivalent * equivalent
        map_outputs(ctx, u, out)
        for j in range(3):
            rate_now = xs[X_RATE + j]
            rate_next = out[j] / weight[j]
            rate_ref = field(obs, idx, scale, FIELD_OMEGA_REF, j)
            accel_ref = field(obs, idx, scale, FIELD_DOMEGA_REF, j)
            err = field(obs, idx, scale, FIELD_ROT_ERR, j)
            err += TS * (0.5 * (rate_now + rate_next) - rate_ref - 0.5 * TS * accel_ref)
            _put(obs, idx, scale, FIELD_ROT_ERR, j, err)
            _put(obs, idx, scale, FIELD_OMEGA_REF, j, rate_ref + TS * accel_ref)
            _put(obs, idx, scale, FIELD_OMEGA, j, rate_next)
            xs[X_RATE + j] = rate_next
        vz_next = out[3] / weight[3]
        z += 0.5 * TS * (xs[X_VZ] + vz_next)
        xs[X_VZ] = vz_next
        _put(obs, idx, scale, FIELD_VEL, 2, vz_next)
        _put(obs, idx, scale, FIELD_POS, 2, z)
        vz_ref = field(obs, idx, scale, FIELD_VZ_REF, 0)
        az_ref = field(obs, idx, scale, FIELD_AZ_REF, 0)
        z_ref = field(obs, idx, scale, FIELD_Z_REF, 0)
        _put(obs, idx, scale, FIELD_Z_REF, 0, z_ref + TS * vz_ref + 0.5 * TS * TS * az_ref)
        _put(obs, idx, scale, FIELD_VZ_REF, 0, vz_ref + TS * az_ref)
        for j in range(4):  # the rotors, at the estimated response
            r = xs[X_ROTOR + j] + b_true * (c[j] - xs[X_ROTOR + j])
            xs[X_ROTOR + j] = r
            _put(obs, idx, scale, FIELD_ROTOR, j, r)
        if s == 0:
            for j in range(3):
                first[j] = xs[X_RATE + j]
            first[3] = vz_next
    return z
