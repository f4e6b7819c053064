"""The geometric and PID controllers as portable C: the header of one vehicle's constants."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from controllers.classical import ClassicalController
from controllers.estimation.latency import MIN_TAU
from controllers.estimation.motor_lag import (
    MAX_DELAY,
    RESPONSE_TOLERANCE,
    SWITCH_RATIO,
)
from controllers.geometric import GeometricController
from controllers.pid import PIDController
from quad_env import OBS, TS

SOURCE = Path(__file__).with_name("c") / "classical.c"


def literal(x: float) -> str:
    """A C literal of the float x, exactly as Python prints it (17 significant digits)."""
    x = float(x)
    if not np.isfinite(x):
        raise ValueError(f"cannot export the non-finite constant {x!r}")
    text = repr(x)
    return text if ("." in text or "e" in text) else text + ".0"


def constants(ctrl: ClassicalController) -> dict[str, float | int | str]:
    """Every constant the C source reads, by name (without the prefix)."""
    p = ctrl.params
    lat = ctrl.latency
    alt = ctrl.altitude
    obs = lat.observer
    out: dict[str, float | int | str] = {
        "TS": TS,
        "MASS": p.mass, "IX": p.Ix, "IY": p.Iy, "IZ": p.Iz, "L": p.L, "KT": p.kt, "KC": p.kc,
        "OMEGA_MAX": p.omega_max, "G": p.g, "DRAG_XY": p.drag_xy, "DRAG_Z": p.drag_z,
        "ROTOR_DRAG_XY": p.rotor_drag_xy, "ROTOR_DRAG_Z": p.rotor_drag_z,
        "MAX_THRUST": p.max_thrust,
        "B_MODEL": lat.b_model, "B_TARGET": lat.b_target, "HOVER_RATIO": lat.hover,
        "MIN_TAU": MIN_TAU, "FORGETTING": obs.forgetting, "EXCITATION": obs.min_excitation,
        "RESPONSE_TOLERANCE": RESPONSE_TOLERANCE, "SWITCH_RATIO": SWITCH_RATIO,
        "ALPHA_X": ctrl.braking.alpha[0], "ALPHA_Y": ctrl.braking.alpha[1],
        "ALPHA_Z": ctrl.braking.alpha[2], "ALPHA_MIN": ctrl.braking.alpha.min(),
        "BRAKE_DELAY": ctrl.braking.delay,
        "ALT_W": alt.natural_frequency, "ALT_ZETA": alt.damping, "ALT_COS_MIN": alt.cos_min,
        "ALT_F_MIN": alt.f_min_ratio * p.mass * p.g, "ALT_INTEGRAL": alt.integral,
        "ALT_INTEGRAL_LIMIT": alt.integral_limit, "ALT_BAND": alt.integral_band,
    }  # fmt: skip
    if isinstance(ctrl, GeometricController):
        if ctrl.error_function != "log":
            raise ValueError("only the default error_function='log' is exported")
        out.update(OMEGA_N=ctrl.gains.omega_n, DAMPING=ctrl.gains.damping)
    elif isinstance(ctrl, PIDController):
        g = ctrl.gains
        out.update(
            K_P=g.k_p, K_Q=g.k_q, K_I=g.k_i, K_D=g.derivative,
            PID_INTEGRAL_LIMIT=g.integral_limit, PID_BAND=g.integral_band,
        )  # fmt: skip
    else:
        raise TypeError(f"cannot export a {type(ctrl).__name__}: geometric or pid")
    for name in OBS.names:
        out[f"S_{name.upper()}"] = float(OBS.field(name).scale)
    return out


def header(prefix: str, ctrl: ClassicalController, real: str) -> str:
    """The header: the API, the state struct and every constant."""
    p = prefix
    law = 1 if isinstance(ctrl, GeometricController) else 0
    lines = [
        f"/* {p}: the {'geometric' if law else 'pid'} attitude controller of quad-attitude for "
        "one vehicle, portable C99.",
        " * Written by `python -m controllers.export`; see its manifest.json. */",
        f"#ifndef {p.upper()}_H",
        f"#define {p.upper()}_H",
        "",
        f"typedef {real} {p}_real;",
        f"#define {p}_DOUBLE {1 if real == 'double' else 0}",
        f"#define {p}_OBS_DIM {OBS.dim}",
        f"#define {p}_MAX_DELAY {MAX_DELAY}",
        f"#define {p}_LAW_GEOMETRIC {law}",
        f"#define {p}_OBSERVER {1 if ctrl.latency.observer.enabled else 0}",
        f"#define {p}_COMPENSATE_DELAY {1 if ctrl.latency.observer.compensate_delay else 0}",
    ]
    for name in OBS.names:
        lines.append(f"#define {p}_F_{name.upper()} {OBS.slices[name].start}")
    for key, value in constants(ctrl).items():
        lines.append(f"#define {p}_{key} (({p}_real){literal(float(value))})")
    inverse = ctrl.mixer.inverse
    cells = [", ".join(f"({p}_real){literal(v)}" for v in row) for row in inverse]
    rows = ", ".join("{" + row + "}" for row in cells)
    lines += [
        f"#define {p}_MIXER_INVERSE {{{rows}}}",
        "",
        "/* Everything a decision carries to the next: the observer's sums, the commands in",
        " * flight, the integrators. Set by reset() before the first decision. */",
        "typedef struct {",
        f"    {p}_real num[{MAX_DELAY + 1}], den[{MAX_DELAY + 1}], squares, response;",
        f"    {p}_real rotor_prev[4], sent[{MAX_DELAY + 1}][4];",
        f"    {p}_real z_integral, rate_integral[3], last_rate[3];",
        "    int delay, has_prev, saturated, has_last_rate;",
        f"}} {p}_state;",
        "",
        "/* A new episode (every row of the state to its initial value). */",
        f"void {p}_reset({p}_state *state);",
        "/* One decision: the env's observation (its layout, manifest.json) → the rotor",
        " * commands a = 2 ω/ω_max − 1 in [-1, 1]. */",
        f"void {p}_decide(const {p}_real observation[{p}_OBS_DIM], {p}_state *state,",
        f"                {p}_real action[4]);",
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def source(prefix: str) -> str:
    """The C source, its names prefixed."""
    return SOURCE.read_text().replace("PREFIX", prefix)
