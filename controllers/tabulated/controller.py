"""TabulatedController: the closed loop of the paper's Figure 3 on observations only.

Every step (one compiled call per observation, nothing integrated online):

1. *Observer/Sensors* (:mod:`observer`): Ω_k, v_z, R_k(9), the measured rotor speeds and the
   attitude error e_k (``rot_err``) are read from the observation by name.
2. *Adaptation* (:mod:`error_adaptation`, eq. 10): the error of the last prediction,
   ``ε_k = p(x_{k−1}, u_{k−1}) − y_k``, is low-pass filtered. Beyond the paper, on the
   ``"full"`` plant the rotors' lag and the loop's delay are estimated from the measured rotor
   speeds (:mod:`motor_lag`) and, when there is a delay, the decision is made for the state
   predicted at that delay through the map (:mod:`delay`).
3. *Trajectory* (:mod:`internal_reference`, eq. 7): the targets ``y^g_{k+1} = [Ω^g, v_z^g]``.
4. *Search U* (:mod:`simplex_search`, eq. 9): ``u_k = argmin ||W (y^g − (P_y p(x_k, u) − ε̄))||``
   over u = (ω/ω_max)² ∈ [0, 1]⁴ by walking simplices from the previous input.
5. *Prediction M* (:mod:`prediction_map`): the map is read at the chosen input and kept for the
   next adaptation step. The command sent is the one that gives the estimated rotors the
   modelled rotors' response (:func:`motor_lag.command_for`).

The output weights W weigh Ω in rad/s against v_z in m/s. With the paper's references the
vertical target cannot be met while the vehicle is inverted, and a light v_z weight (1) lets
the search keep the torque; when the task gives a planned manoeuvre (a thrust feed-forward),
its vertical profile is reachable and v_z is weighed by what one step can change (20: the
rotors move Ω by up to about 3.5 rad/s in 10 ms but v_z by only about 0.2 m/s).

Defaults per plant. The ``"ideal"`` plant (rotors follow the command at once) uses the paper's
time constants 1/30, 1/50 and 1/2 s. The ``"full"`` plant lags 0.02 s behind each command: the
prediction models that lag (a motor table gives the mean ω² over the step from the measured
and commanded speeds; the lag of the true rotors is estimated online and the commands sent
corrected for it, :mod:`motor_lag`), and the reference time constants are 1/15 s (attitude)
and 1/25 s (rate),
because with the paper's values the one-step horizon, which cannot see the lag carry on into
later steps, makes the loop oscillate.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from controllers.base import BatchController
from controllers.estimation.motor_lag import (
    LAG_B_MODEL,
    LAG_COMPENSATE,
    LAG_EXCITATION,
    LAG_FORGETTING,
    LAG_ON,
    M_DELAY,
    M_SIZE,
    MAX_DELAY,
    N_LAG,
    MotorLagObserver,
    command_for,
    initial_state,
    model_response,
    update_response,
)
from controllers.tabulated.context import split
from controllers.tabulated.delay import predict_ahead
from controllers.tabulated.error_adaptation import ErrorAdaptation, adapt
from controllers.tabulated.internal_reference import InternalReference, reference_targets
from controllers.tabulated.observer import (
    FIELD_THRUST_REF,
    X_ROTOR,
    X_SIZE,
    X_VZ,
    field,
    field_offsets,
    observe_outputs,
)
from controllers.tabulated.outputs import evaluate, map_model, unpack
from controllers.tabulated.prediction_map import STORAGES, GridSpec, PredictionMap
from controllers.tabulated.simplex_search import DIAGNOSTICS, SimplexSearch, diagnostics, search
from quad_env import OBS, PLANTS, QuadrotorParams
from quad_env.infra.jit import njit as _jit

#: Reference time constants per plant (see the module docstring).
DEFAULT_REFERENCE = {
    "ideal": InternalReference(1.0 / 30.0, 1.0 / 50.0, 1.0 / 2.0),
    "full": InternalReference(1.0 / 15.0, 1.0 / 25.0, 1.0 / 2.0),
}


#: One row's controller state between decisions, a named record per row of the batch: the
#: measured outputs ``xs`` (:mod:`observer`), the adaptation ε̄ ``eps``, the output weights,
#: the previous input ``u`` and prediction ``pred``, whether there is one (``has_prev``), the
#: motor-lag observer's state ``motor`` (:mod:`motor_lag`), the rotor speeds last measured,
#: the commands sent in the last MAX_DELAY + 1 steps (newest first) and the last search's
#: diagnostics ``diag`` (:func:`simplex_search.diagnostics`).
ROW_STATE = np.dtype(
    [
        ("xs", np.float64, (X_SIZE,)),
        ("eps", np.float64, (4,)),
        ("weight", np.float64, (4,)),
        ("u", np.float64, (4,)),
        ("pred", np.float64, (4,)),
        ("has_prev", np.bool_),
        ("motor", np.float64, (M_SIZE,)),
        ("rotor_prev", np.float64, (4,)),
        ("sent", np.float64, (MAX_DELAY + 1, 4)),
        ("diag", np.float64, (DIAGNOSTICS,)),
    ],
    align=True,
)


def settings_dtype(n_fields: int, obs_dim: int) -> np.dtype:
    """The record of a controller's fixed settings: the observation's field offsets and
    scales, the internal reference's decays and altitude gains, α, the search's divisions
    and limits, the vertical weights (tracking, planned) and the motor observer's settings."""
    return np.dtype(
        [
            ("idx", np.int64, (n_fields,)),
            ("scale", np.float64, (obs_dim,)),
            ("decays", np.float64, (3,)),
            ("altitude_gains", np.float64, (2,)),
            ("alpha", np.float64),
            ("divisions", np.int64),
            ("limits", np.int64, (3,)),
            ("vertical_weights", np.float64, (2,)),
            ("motor", np.float64, (N_LAG,)),
        ],
        align=True,
    )


@_jit
def decide_batch(model, settings, rows, batch, actions):  # pragma: no cover - compiled
    """One step of Figure 3 for every row of ``batch`` (n, obs_dim), in one compiled loop.

    ``model``: the packed prediction map (:attr:`context.PackedModel.buffer`, read only);
    ``settings``: one record of :func:`settings_dtype`; ``rows``: one :data:`ROW_STATE`
    record per row, read and updated in place; ``actions`` (n, 4) written. The motor settings
    (``LAG_*``) off: the commands go out as found and no delay is estimated.
    """
    reals, ints = split(model)
    diag = np.empty(DIAGNOSTICS)
    cfg = settings[0]
    idx = cfg.idx.copy()
    scale = cfg.scale.copy()
    decays = cfg.decays.copy()
    alt = cfg.altitude_gains.copy()
    limits = cfg.limits.copy()
    motor_args = cfg.motor.copy()
    alpha = cfg.alpha
    n_div = cfg.divisions
    xs = np.empty(X_SIZE)
    eps = np.empty(4)
    weight = np.empty(4)
    ctx = unpack(reals, ints, xs, eps, weight)
    u_prev = np.empty(4)
    p_prev = np.empty(4)
    motor = np.empty(M_SIZE)
    rotor_prev = np.empty(4)
    sent = np.empty((MAX_DELAY + 1, 4))
    target = np.empty(4)
    u = np.empty(4)
    pred = np.empty(4)
    measured = np.empty(4)
    first = np.empty(4)
    ahead = np.empty(batch.shape[1])
    on = motor_args[LAG_ON] > 0.0
    b_model = motor_args[LAG_B_MODEL]
    for i in range(batch.shape[0]):
        row = rows[i]
        xs[:] = row.xs
        eps[:] = row.eps
        weight[:] = row.weight
        u_prev[:] = row.u
        p_prev[:] = row.pred
        motor[:] = row.motor
        rotor_prev[:] = row.rotor_prev
        sent[:, :] = row.sent
        has_prev = row.has_prev
        obs = batch[i]
        # a planned manoeuvre (thrust feed-forward given) makes its vertical target reachable
        vertical = cfg.vertical_weights[1 if field(obs, idx, scale, FIELD_THRUST_REF, 0) > 0 else 0]
        weight[3] = vertical
        z = observe_outputs(obs, idx, scale, xs)
        for j in range(4):
            measured[j] = xs[X_ROTOR + j]
        b_true = b_model
        if has_prev and on:
            b_true = update_response(
                motor,
                measured,
                rotor_prev,
                sent,
                b_model,
                motor_args[LAG_FORGETTING],
                motor_args[LAG_EXCITATION],
            )
        for d in range(MAX_DELAY, 0, -1):  # the commands of d steps ago at entry d
            for j in range(4):
                sent[d, j] = sent[d - 1, j]
        delay = int(motor[M_DELAY]) if on and motor_args[LAG_COMPENSATE] > 0.0 else 0
        if has_prev:
            adapt(eps, p_prev, xs[: X_VZ + 1], alpha)  # measured [Ω, v_z]
        seen = obs
        if delay > 0:  # decide for the state the command will meet (delay.py)
            ahead[:] = obs
            z = predict_ahead(ctx, ahead, idx, scale, z, sent, delay, b_model, b_true, first)
            seen = ahead
        reference_targets(seen, idx, scale, xs, z, decays, alt, weight, target)
        search(ctx, u_prev, target, n_div, limits, u, diag)
        evaluate(ctx, u, pred)  # Prediction M at the chosen input, kept for the adaptation
        for j in range(4):
            if delay > 0:  # the next measurement shows the first step of the commands in flight
                row.pred[j] = first[j] + eps[j]
            else:
                row.pred[j] = pred[j] / weight[j] + eps[j]
            row.u[j] = u[j]
            c = math.sqrt(max(u[j], 0.0))
            if on:  # at the rotor speed the command meets
                c = command_for(c, xs[X_ROTOR + j], b_model, b_true)
            row.rotor_prev[j] = measured[j]
            sent[0, j] = c
            actions[i, j] = 2.0 * c - 1.0
        row.has_prev = True
        row.xs[:] = xs
        row.eps[:] = eps
        row.weight[:] = weight
        row.motor[:] = motor
        row.sent[:, :] = sent
        row.diag[:] = diag


class TabulatedController(BatchController):
    """The paper's tabulated one-step prediction-map controller (protocol: reset/predict).

    Arguments (all keyword):

    | name | default | meaning |
    |------|---------|---------|
    | params | QuadrotorParams() | the model the map is built from |
    | plant | "full" | which plant the defaults are for ("full" models the motor lag) |
    | reference | per plant | :class:`InternalReference` time constants |
    | adaptation | α = 0.1 | :class:`ErrorAdaptation` |
    | search | SimplexSearch() | :class:`SimplexSearch`: divisions, map-read and jump limits |
    | grid | GridSpec() | prediction-map grid |
    | model_motor | plant == "full" | model the rotor lag in the prediction |
    | motor_observer | MotorLagObserver() | online estimate of the rotors' lag (full plant) |
    | output_weights | (1, 1, 1, 1) | W on (Ω_x, Ω_y, Ω_z in rad/s, v_z in m/s) |
    | planned_vertical_weight | 20 | W on v_z while the task gives a thrust feed-forward |
    | storage | "float64" | the map's values as "float64", "float32" or "int16" tables hold them |
    | cache_dir | None | prediction-map cache folder (default ``$QUAD_CACHE_DIR``) |
    """

    stateful = True

    def __init__(
        self,
        *,
        params: QuadrotorParams | None = None,
        plant: str = "full",
        reference: InternalReference | None = None,
        adaptation: ErrorAdaptation | None = None,
        search: SimplexSearch | None = None,
        grid: GridSpec | None = None,
        model_motor: bool | None = None,
        motor_observer: MotorLagObserver | None = None,
        output_weights: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0),
        planned_vertical_weight: float = 20.0,
        storage: str = "float64",
        cache_dir: str | None = None,
        progress: bool = True,
    ) -> None:
        if plant not in PLANTS:
            raise ValueError(f"unknown plant {plant!r}; valid plants: {list(PLANTS)}")
        self.params = params or QuadrotorParams()
        self.plant = plant
        self.reference = reference or DEFAULT_REFERENCE[plant]
        self.adaptation = adaptation or ErrorAdaptation()
        self.search = search or SimplexSearch()
        self._limits = self.search.limits()
        self.model_motor = (plant == "full") if model_motor is None else bool(model_motor)
        weights = np.asarray(output_weights, dtype=float)
        if weights.shape != (4,) or not np.all(np.isfinite(weights)) or np.any(weights <= 0):
            raise ValueError("output_weights must be 4 positive numbers (Ω_x, Ω_y, Ω_z, v_z)")
        tau = self.params.motor_tau if self.model_motor and self.params.motor_tau > 0 else None
        self.motor_observer = motor_observer or MotorLagObserver()
        observe = tau is not None
        self._b_model = model_response(tau) if tau is not None else 1.0
        self._motor_args = self.motor_observer.settings(self._b_model, observe)
        if storage not in STORAGES:
            raise ValueError(f"storage must be one of {list(STORAGES)}, got {storage!r}")
        self.map = PredictionMap.load_or_build(self.params, grid, tau, cache_dir, progress)
        if storage != "float64":
            self.map = self.map.stored_as(storage)
        if not (np.isfinite(planned_vertical_weight) and planned_vertical_weight > 0):
            raise ValueError("planned_vertical_weight must be a positive number")
        self._weights = weights.copy()
        self._model = map_model(self.map)
        idx = field_offsets()
        settings = np.zeros(1, dtype=settings_dtype(idx.size, OBS.dim))
        settings["idx"] = idx
        settings["scale"] = OBS.scale
        settings["decays"] = self.reference.decays()
        settings["altitude_gains"] = self.reference.altitude_gains()
        settings["alpha"] = self.adaptation.alpha
        settings["divisions"] = self.search.divisions
        settings["limits"] = self._limits
        settings["vertical_weights"] = (weights[3], planned_vertical_weight)
        settings["motor"] = self._motor_args
        self._settings = settings
        self._n = 0
        self._last = 0  # the row of the last decision
        self.reset()

    def _allocate(self, n: int) -> None:
        self._n = n
        state = np.zeros(n, dtype=ROW_STATE)
        state["weight"] = self._weights
        self._state = state
        self.reset_rows(np.arange(n))

    def reset(self) -> None:
        """Start of an episode: forget the previous input, prediction and adaptation."""
        super().reset()
        self._allocate(max(self._n, 1))

    def reset_rows(self, rows: np.ndarray) -> None:
        p = self.params
        state = self._state
        state["u"][rows] = (p.hover_omega / p.omega_max) ** 2
        state["eps"][rows] = 0.0
        state["has_prev"][rows] = False
        state["motor"][rows] = initial_state(self._b_model)
        # the env's commands before the first decision are hover (its action-delay buffer too)
        state["sent"][rows] = p.hover_omega / p.omega_max

    @property
    def row_state(self) -> np.ndarray:
        """A copy of every row's controller state (:data:`ROW_STATE` records)."""
        return self._state.copy()

    def decide_row(self, i: int, obs: np.ndarray, action: np.ndarray, diag: np.ndarray) -> None:
        """The compiled Figure 3 step for row i of the batch: action (4,), diagnostics (5,)."""
        out = np.empty((1, 4))
        self._decide(np.asarray(obs, dtype=float)[None], slice(i, i + 1), out)
        action[:] = out[0]
        diag[:] = self._state[i]["diag"]

    def _decide(self, batch: np.ndarray, rows: slice | None, actions: np.ndarray) -> None:
        """decide_batch for the rows ``rows`` of the state (None: all of them)."""
        state = self._state if rows is None else self._state[rows]  # a view: updated in place
        decide_batch(self._model.buffer, self._settings, state, batch, actions)
        if batch.shape[0]:
            self._last = batch.shape[0] - 1 if rows is None else rows.start + batch.shape[0] - 1

    def prepare(self, n: int) -> None:
        if n != self._n:
            self._allocate(n)

    def act(self, batch: np.ndarray, deterministic: bool) -> np.ndarray:
        actions = np.empty((batch.shape[0], 4))
        self._decide(batch, None, actions)
        return actions.astype(np.float32)

    @property
    def last_diagnostics(self) -> dict[str, Any]:
        """The search's diagnostics of the last decision (of the batch's last row)."""
        return diagnostics(self._state[min(self._last, self._n - 1)]["diag"])


def make_tabulated(env: Any = None, **kwargs: Any) -> TabulatedController:
    """``controllers.make("tabulated", env)``: model and plant defaults read from the env."""
    from controllers import build, with_env_model

    return build(TabulatedController, **with_env_model(env, kwargs))


__all__ = [
    "DEFAULT_REFERENCE",
    "GridSpec",
    "TabulatedController",
    "make_tabulated",
]
