"""MotorLagObserver: the rotors' lag and the loop's delay, estimated online from measured speeds.

Not in the paper (its rotors follow the command): on the ``"full"`` plant the prediction map
models a first-order motor lag of the nominal τ, and the one-step search inverts it. A true
motor faster than the modelled one is then over-driven and the rotors chatter between their
limits; a slower one is under-driven. So the controller estimates the lag it actually has.

For a first-order motor held at the command c over one period, with the loop delayed by d
periods (measurement and actuator latency together), ``r_k − r_{k−1} = b (c_{k−1−d} −
r_{k−1})``, ``b = 1 − e^{−Ts/τ}``, r = ω/ω_max the measured speed. For each d in
0 … MAX_DELAY the least-squares b over every rotor with exponential forgetting λ is
``b̂_d = N_d / D_d``, ``N_d ← λ N_d + Σ Δr_i (c_i − r_i)``, ``D_d ← λ D_d + Σ (c_i − r_i)²``,
and its residual ``Q − N_d² / D_d`` (``Q ← λ Q + Σ Δr_i²``); the delay with the smallest
residual (by a clear margin, :data:`SWITCH_RATIO`) gives b̂ (kept while D_d is too small to
tell, e.g. in a steady hover). The search
keeps the modelled response b_m; the command sent is the one that gives the true rotors that
response, ``c_sent = r_k + (b_m / b̂) (c − r_k)``, clipped to [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_env import TS
from quad_env.infra.jit import njit as _jit

#: Longest loop delay the observer considers, control periods (40 ms): two steps of
#: measurement and two of actuator latency, the widest robust scenarios'.
MAX_DELAY = 4
#: Entries of a row's estimator state: per delay d, N_d at M_NUM + 2 d and D_d at
#: M_NUM + 2 d + 1; then Q, b̂ and the delay d̂ it was found with.
M_NUM = 0
M_SQUARES = 2 * (MAX_DELAY + 1)
M_RESPONSE = M_SQUARES + 1
M_DELAY = M_SQUARES + 2
M_SIZE = M_SQUARES + 3
#: Relative difference from the modelled response below which b̂ is taken as the modelled one.
RESPONSE_TOLERANCE = 0.01
#: Another delay replaces the current one when its residual is below this share of the
#: current one's.
SWITCH_RATIO = 0.5


@dataclass(frozen=True)
class MotorLagObserver:
    """Forgetting factor and excitation threshold of the online estimate of b."""

    forgetting: float = 0.9
    """λ per step (memory of about 1/(1 − λ) = 10 steps)."""
    min_excitation: float = 2e-3
    """D below which b̂ and d̂ are kept: Σ (c − r)² of speed gaps of about 1–2 % of ω_max
    over the memory. In a steady hover the gaps are at the float32 rounding of the
    observation, and a fit to them is noise."""
    enabled: bool = True
    """False: send the search's command as it is (the modelled lag is trusted, no delay)."""
    compensate_delay: bool = True
    """Decide for the state predicted at the estimated delay (:mod:`delay`)."""

    def settings(self, b_model: float, on: bool) -> np.ndarray:
        """The array the compiled step reads, laid out by the ``LAG_*`` constants."""
        out = np.empty(5)
        out[LAG_ON] = 1.0 if (on and self.enabled) else 0.0
        out[LAG_B_MODEL] = b_model
        out[LAG_FORGETTING] = self.forgetting
        out[LAG_EXCITATION] = self.min_excitation
        out[LAG_COMPENSATE] = 1.0 if self.compensate_delay else 0.0
        return out

    def __post_init__(self) -> None:
        if not (0.0 < self.forgetting < 1.0):
            raise ValueError(f"forgetting must be in (0, 1), got {self.forgetting!r}")
        if not (self.min_excitation > 0.0 and math.isfinite(self.min_excitation)):
            raise ValueError(f"min_excitation must be > 0, got {self.min_excitation!r}")


#: Entries of the settings array the compiled step reads (:meth:`MotorLagObserver.settings`).
LAG_ON, LAG_B_MODEL, LAG_FORGETTING, LAG_EXCITATION, LAG_COMPENSATE = range(5)
N_LAG = 5


def model_response(motor_tau: float) -> float:
    """b_m = 1 − e^{−Ts/τ} of the modelled motor."""
    return 1.0 - math.exp(-TS / motor_tau)


def initial_state(b_model: float) -> np.ndarray:
    """A row's estimator state before any measurement: b̂ = b_m."""
    state = np.zeros(M_SIZE)
    state[M_RESPONSE] = b_model
    return state


@_jit
def update_response(
    state, r_now, r_prev, sent, b_model, forgetting, excitation
):  # pragma: no cover
    """state (M_SIZE,) ← the estimate after measuring r_now (4,); returns b̂.

    ``sent`` (MAX_DELAY + 1, 4) holds the commands sent, the latest first (sent[d] is
    c_{k−1−d}). A b̂ within RESPONSE_TOLERANCE of b_model is b_model: the rotors are the
    modelled ones and the commands go out as found (bit for bit)."""
    squares = 0.0
    for j in range(4):
        squares += (r_now[j] - r_prev[j]) ** 2
    state[M_SQUARES] = forgetting * state[M_SQUARES] + squares
    current = int(state[M_DELAY])
    best, best_residual, current_residual = -1, 0.0, -1.0
    for d in range(MAX_DELAY + 1):
        num = 0.0
        den = 0.0
        for j in range(4):
            gap = sent[d, j] - r_prev[j]
            num += (r_now[j] - r_prev[j]) * gap
            den += gap * gap
        n = M_NUM + 2 * d
        state[n] = forgetting * state[n] + num
        state[n + 1] = forgetting * state[n + 1] + den
        if state[n + 1] > excitation and state[n] > 0.0:
            residual = state[M_SQUARES] - state[n] ** 2 / state[n + 1]
            if d == current:
                current_residual = residual
            if best < 0 or residual < best_residual:
                best, best_residual = d, residual
    if best < 0 or current_residual < 0.0:
        return state[M_RESPONSE]  # too little excitation to tell: keep the estimate
    # hysteresis: another delay must explain the data clearly better (smooth commands make
    # the candidates alike, and their residuals then differ by noise)
    if best_residual < SWITCH_RATIO * current_residual:
        current = best
    state[M_DELAY] = current
    n = M_NUM + 2 * current
    b = min(1.0, max(0.05, state[n] / state[n + 1]))
    state[M_RESPONSE] = b_model if abs(b - b_model) < RESPONSE_TOLERANCE * b_model else b
    return state[M_RESPONSE]


@_jit
def command_for(c, r_now, b_model, b_true):  # pragma: no cover - compiled
    """The speed command (ω/ω_max) that gives true rotors of response b_true the response a
    modelled rotor of b_model has to the command c, clipped to [0, 1]."""
    return min(1.0, max(0.0, r_now + (b_model / b_true) * (c - r_now)))


#: One row of the observer, a named record: the estimator state ``motor`` (M_SIZE,), the
#: rotor speeds last measured ``rotor_prev`` (4,), the commands sent ``sent`` (MAX_DELAY + 1,
#: 4), newest first, and whether the row has measured before ``has_prev``.
LAG_ROW = np.dtype(
    [
        ("motor", np.float64, (M_SIZE,)),
        ("rotor_prev", np.float64, (4,)),
        ("sent", np.float64, (MAX_DELAY + 1, 4)),
        ("has_prev", np.bool_),
    ],
    align=True,
)


@_jit
def update_rows(rows, r_now, settings):  # pragma: no cover - compiled
    """:func:`update_response` with the rotor speeds ``r_now`` (n, 4) for every one of the
    :data:`LAG_ROW` records ``rows`` (n,) that has measured before; ``settings`` laid out by
    ``LAG_*``."""
    b_model = settings[LAG_B_MODEL]
    forgetting, excitation = settings[LAG_FORGETTING], settings[LAG_EXCITATION]
    for i in range(rows.shape[0]):
        row = rows[i]
        if row.has_prev:
            update_response(
                row.motor, r_now[i], row.rotor_prev, row.sent, b_model, forgetting, excitation
            )
