"""The geometric and PID controllers as portable C: the header of one vehicle's constants."""

from __future__ import annotations

from controllers.classical import ClassicalController
from controllers.export import cgen
from controllers.geometric import GeometricController
from controllers.pid import PIDController

SOURCES = (cgen.COMMON, cgen.PREDICTOR, cgen.SOURCE_DIR / "classical.c")


def constants(ctrl: ClassicalController) -> dict[str, float]:
    """Every constant the C source reads, by name (without the prefix)."""
    p, alt = ctrl.params, ctrl.altitude
    out = cgen.predictor_constants(p, ctrl.latency)
    out.update(
        ALPHA_X=ctrl.braking.alpha[0], ALPHA_Y=ctrl.braking.alpha[1],
        ALPHA_Z=ctrl.braking.alpha[2], ALPHA_MIN=ctrl.braking.alpha.min(),
        BRAKE_DELAY=ctrl.braking.delay,
        ALT_W=alt.natural_frequency, ALT_ZETA=alt.damping, ALT_COS_MIN=alt.cos_min,
        ALT_F_MIN=alt.f_min_ratio * p.mass * p.g, ALT_INTEGRAL=alt.integral,
        ALT_INTEGRAL_LIMIT=alt.integral_limit, ALT_BAND=alt.integral_band,
    )  # fmt: skip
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
    return out


def header(prefix: str, ctrl: ClassicalController, real: str) -> str:
    """The header: the API, the state struct and every constant."""
    law = isinstance(ctrl, GeometricController)
    return cgen.header(
        prefix,
        f"the {'geometric' if law else 'pid'} attitude controller of quad-attitude for one vehicle",
        real,
        {**cgen.predictor_flags(ctrl.latency), "LAW_GEOMETRIC": int(law)},
        constants(ctrl),
        {"MIXER_INVERSE": cgen.array(prefix, ctrl.mixer.inverse)},
        [
            f"{prefix}_real z_integral, rate_integral[3], last_rate[3];",
            "int saturated, has_last_rate;",
        ],
    )


def source(prefix: str) -> str:
    """The C source, its names prefixed."""
    return cgen.source(prefix, *SOURCES[1:])
