"""What every exported controller's C shares: constants as literals, the delay predictor's
constants and state, the header's layout."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from controllers.estimation.latency import MIN_TAU, DelayPredictor
from controllers.estimation.motor_lag import (
    MAX_DELAY,
    RESPONSE_TOLERANCE,
    SWITCH_RATIO,
    MotorLagObserver,
)
from quad_env import OBS, TS, QuadrotorParams

SOURCE_DIR = Path(__file__).with_name("c")
#: The shared part of every source: the observation, the motor-lag and delay observer.
COMMON = SOURCE_DIR / "common.c"
#: The delay predictor every controller but the tabulated one acts through.
PREDICTOR = SOURCE_DIR / "predictor.c"


def literal(x: float) -> str:
    """A C literal of the float x, exactly as Python prints it (17 significant digits)."""
    x = float(x)
    if not np.isfinite(x):
        raise ValueError(f"cannot export the non-finite constant {x!r}")
    text = repr(x)
    return text if ("." in text or "e" in text) else text + ".0"


def array(prefix: str, values: np.ndarray) -> str:
    """A C initialiser of ``values`` (any shape) as {...} of PREFIX_real literals, one row
    per line (continued: it may stand in a macro)."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        return "{" + ", ".join(f"({prefix}_real){literal(v)}" for v in values) + "}"
    return "{" + ", \\\n    ".join(array(prefix, row) for row in values) + "}"


def observer_constants(observer: MotorLagObserver, b_model: float) -> dict[str, float]:
    """The sample period, the observation's scales and the motor-lag observer's constants
    (what :file:`common.c` reads), by name (without the prefix)."""
    out = {
        "TS": TS, "B_MODEL": b_model, "FORGETTING": observer.forgetting,
        "EXCITATION": observer.min_excitation, "RESPONSE_TOLERANCE": RESPONSE_TOLERANCE,
        "SWITCH_RATIO": SWITCH_RATIO,
    }  # fmt: skip
    for name in OBS.names:
        out[f"S_{name.upper()}"] = float(OBS.field(name).scale)
    return out


def predictor_constants(params: QuadrotorParams, latency: DelayPredictor) -> dict[str, float]:
    """The vehicle's and the delay predictor's constants, by name (without the prefix)."""
    p = params
    out = observer_constants(latency.observer, latency.b_model)
    out.update({
        "MASS": p.mass, "IX": p.Ix, "IY": p.Iy, "IZ": p.Iz, "L": p.L, "KT": p.kt, "KC": p.kc,
        "OMEGA_MAX": p.omega_max, "G": p.g, "DRAG_XY": p.drag_xy, "DRAG_Z": p.drag_z,
        "ROTOR_DRAG_XY": p.rotor_drag_xy, "ROTOR_DRAG_Z": p.rotor_drag_z,
        "MAX_THRUST": p.max_thrust, "B_TARGET": latency.b_target, "HOVER_RATIO": latency.hover,
        "MIN_TAU": MIN_TAU,
    })  # fmt: skip
    return out


def predictor_flags(latency: DelayPredictor) -> dict[str, int]:
    """The delay predictor's switches, as the header's integer defines."""
    obs = latency.observer
    return {
        "OBSERVER": int(obs.enabled),
        "COMPENSATE_DELAY": int(obs.compensate_delay),
        "SLOW_FASTER": int(latency.slow_faster),
    }


def header(
    prefix: str,
    title: str,
    real: str,
    defines: dict[str, int],
    constants: dict[str, float],
    arrays: dict[str, str],
    state: list[str],
) -> str:
    """The header: the API, the state struct (the observer's fields and ``state``), the
    ``defines`` (integers: ``OBSERVER`` and ``COMPENSATE_DELAY`` among them), the
    ``constants`` and the initialisers ``arrays``."""
    p = prefix
    lines = [
        f"/* {p}: {title}, portable C99.",
        " * Written by `python -m controllers.export`; see its manifest.json. */",
        f"#ifndef {p.upper()}_H",
        f"#define {p.upper()}_H",
        "",
        f"typedef {real} {p}_real;",
        f"#define {p}_DOUBLE {1 if real == 'double' else 0}",
        f"#define {p}_OBS_DIM {OBS.dim}",
        f"#define {p}_MAX_DELAY {MAX_DELAY}",
    ]
    lines += [f"#define {p}_{key} {value}" for key, value in defines.items()]
    lines += [f"#define {p}_F_{name.upper()} {OBS.slices[name].start}" for name in OBS.names]
    lines += [
        f"#define {p}_{key} (({p}_real){literal(float(value))})" for key, value in constants.items()
    ]
    lines += [f"#define {p}_{key} {value}" for key, value in arrays.items()]
    lines += [
        "",
        "/* Everything a decision carries to the next: the motor-lag observer's sums and the",
        " * commands in flight, and the controller's own. Set by reset() before the first",
        " * decision. */",
        "typedef struct {",
        f"    {p}_real num[{MAX_DELAY + 1}], den[{MAX_DELAY + 1}], squares, response;",
        f"    {p}_real rotor_prev[4], sent[{MAX_DELAY + 1}][4];",
        "    int delay, has_prev;",
        *(f"    {field}" for field in state),
        f"}} {p}_state;",
        "",
        "/* A new episode (every field of the state to its initial value). */",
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


def source(prefix: str, *parts: Path | str) -> str:
    """The C source: the shared part, then each of ``parts`` (a file, or generated text), its
    names prefixed."""
    texts = [COMMON.read_text()] + [p.read_text() if isinstance(p, Path) else p for p in parts]
    return "\n".join(texts).replace("PREFIX", prefix)
