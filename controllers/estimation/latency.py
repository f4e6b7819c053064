"""DelayPredictor: the classical controllers' view of the state their command will meet.

The same estimate as the tabulated controller's (:mod:`controllers.estimation.motor_lag`):
the rotors' response b and the loop's delay d (measurement and actuator latency together,
0 … MAX_DELAY periods) from the measured rotor speeds and the commands sent. With d > 0 the
observation is replaced by the one predicted d steps ahead: the nominal vehicle, with
rotors of the estimated time constant τ̂ = −Ts / ln(1 − b̂), integrated by RK4 (the env's
compiled twin of :func:`quad_env.sim.dynamics.integrate`) under the commands still in flight,
and the reference advanced by its own rates and accelerations. With d = 0 (the estimate
when there is no latency) the observation passes unchanged, so the controllers' nominal
behaviour is theirs. The commands sent are shaped by the same estimate so that the rotors
respond as those the controller's gains were tuned for (:meth:`DelayPredictor.send`).
"""

from __future__ import annotations

import numpy as np

from controllers.estimation.motor_lag import (
    LAG_ROW,
    M_DELAY,
    M_RESPONSE,
    MotorLagObserver,
    initial_state,
    model_response,
    update_rows,
)
from quad_env import OBS, TS, QuadrotorParams, dynamics
from quad_env.sim.dynamics import POS, QUAT, RATE, ROTORS, VEL
from quad_env.sim.params import PARAM_FIELDS
from quad_env.sim.plant import integrate
from quad_env.sim.rotations import quat_conj, quat_exp, quat_log, quat_mul

_TAU = PARAM_FIELDS.index("motor_tau")
#: The attributes of a DelayPredictor that are views of its rows' fields.
_VIEWS = ("states", "rotor_prev", "sent", "has_prev")
#: Smallest rotor time constant the prediction integrates, s (1/8 of a control period).
MIN_TAU = TS / 8


class DelayPredictor:
    """Per-row estimate of the rotors' lag and the loop delay; observations predicted ahead."""

    def __init__(
        self,
        params: QuadrotorParams,
        observer: MotorLagObserver | None = None,
        slow_faster: bool = False,
        target_tau: float | None = None,
    ) -> None:
        self.params = params
        self.observer = observer or MotorLagObserver()
        self.slow_faster = slow_faster
        tau = params.motor_tau if params.motor_tau > 0 else 0.02
        self.b_model = model_response(tau)
        if target_tau is not None and not (target_tau >= 0.0 and np.isfinite(target_tau)):
            raise ValueError(
                f"target_tau must be a time constant >= 0 s (0: the command reached in one "
                f"period), got {target_tau!r}"
            )
        if target_tau is None:
            self.b_target = self.b_model
        else:  # τ_t = 0: b_t = 1, the shaped rotors reach the command within one period
            self.b_target = model_response(target_tau) if target_tau > 0.0 else 1.0
        self.hover = params.hover_omega / params.omega_max
        self._settings_of: MotorLagObserver | None = None  # the observer _settings are of
        self._settings = np.zeros(0)
        self.allocate(1)

    def allocate(self, n: int) -> None:
        self.n = n
        self.rows = np.zeros(n, dtype=LAG_ROW)
        """Each row's estimate (:data:`motor_lag.LAG_ROW`); ``states``, ``rotor_prev``,
        ``sent`` and ``has_prev`` are views of its fields."""
        self._bind()
        self.states[:] = initial_state(self.b_model)
        self.sent[:] = self.hover

    def _bind(self) -> None:
        self.states = self.rows["motor"]
        self.rotor_prev = self.rows["rotor_prev"]
        self.sent = self.rows["sent"]
        self.has_prev = self.rows["has_prev"]

    def __getstate__(self) -> dict:
        """The attributes without the views of ``rows`` (a copy or a pickle would make them
        arrays of their own; they are bound again to the copy's ``rows``)."""
        state = self.__dict__.copy()
        for view in _VIEWS:
            state.pop(view, None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    def reset_rows(self, rows: np.ndarray) -> None:
        self.states[rows] = initial_state(self.b_model)
        self.sent[rows] = self.hover
        self.has_prev[rows] = False

    @property
    def delay(self) -> np.ndarray:
        """Each row's estimated loop delay, control periods (n,)."""
        return self.states[:, M_DELAY].astype(int)

    @property
    def response(self) -> np.ndarray:
        """Each row's estimated rotor response b̂ = 1 − e^{−Ts/τ} (n,)."""
        return self.states[:, M_RESPONSE]

    def observe(self, batch: np.ndarray) -> np.ndarray:
        """Update the estimates with ``batch`` (n, obs_dim); the observations the controller
        should act on (predicted where a delay was found)."""
        rotor = OBS.get(batch, "rotor")
        if self.observer.enabled:
            if self._settings_of is not self.observer:
                self._settings = self.observer.settings(self.b_model, True)
                self._settings_of = self.observer
            update_rows(self.rows, rotor, self._settings)
        self.rotor_prev[:] = rotor
        self.has_prev[:] = True
        self.sent[:, 1:] = self.sent[:, :-1].copy()  # entry d: the command of d steps ago
        delay = self.delay if (self.observer.enabled and self.observer.compensate_delay) else None
        if delay is None or not delay.any():
            return batch
        out = np.array(batch, dtype=np.float64)
        rows = np.flatnonzero(delay > 0)
        out[rows] = self._ahead(out[rows], delay[rows], self.sent[rows], self.response[rows])
        return out

    def send(self, actions: np.ndarray, seen: np.ndarray) -> np.ndarray:
        """The actions to send for the controller's ``actions`` (n, 4) in [-1, 1], decided on
        the observations ``seen`` (those :meth:`observe` returned), then recorded.

        Each command is shaped so that rotors of the estimated response b̂ respond as rotors of
        the target response b_t would (the nominal rotors' unless ``target_tau`` was given;
        ``target_tau=0`` gives b_t = 1, the lag inverted so that the command is reached within
        one period):
        ``c_sent = r + (b_t / b̂) (c − r)``, r the measured speed, clipped to [0, 1] — by the
        closed form of the first-order lag the rotors then reach ``r + b_t (c − r)`` after one
        period. Rotors slower than the target are sped up; faster ones (the ideal plant's
        follow the command at once) are left as they are, unless ``slow_faster``: then their
        commands are eased too (for a policy that learnt the nominal lag and overdrives faster
        rotors). Nothing is shaped while the observer is disabled."""
        c = np.clip((np.asarray(actions, dtype=float) + 1.0) / 2.0, 0.0, 1.0)
        ratio = self.b_target / self.response
        if not self.slow_faster:
            ratio = np.maximum(1.0, ratio)
        if self.observer.enabled and np.any(ratio != 1.0):
            r = OBS.get(seen, "rotor")
            c = np.clip(r + ratio[:, None] * (c - r), 0.0, 1.0)
        self.sent[:, 0] = c
        return (2.0 * c - 1.0).astype(np.float32)

    def _ahead(
        self, obs: np.ndarray, delay: np.ndarray, sent: np.ndarray, response: np.ndarray
    ) -> np.ndarray:
        p = self.params
        n = obs.shape[0]
        state = np.zeros((n, dynamics.STATE_DIM))
        state[:, POS] = OBS.get(obs, "pos")
        state[:, VEL] = OBS.get(obs, "vel")
        state[:, QUAT] = OBS.get(obs, "q")
        state[:, RATE] = OBS.get(obs, "omega")
        state[:, ROTORS] = OBS.get(obs, "rotor") * p.omega_max
        vehicle = np.tile(p.as_array(), (n, 1))
        # rotors faster than RK4 can follow at h = TS/2 (the ideal plant's: b̂ = 1) are
        # given τ̂ >= TS/8 (within e^-8 of the command after a period) and RK4 steps of at
        # most τ̂ each, where an RK4 step of more than 2.8 τ̂ diverges
        tau = np.maximum(-TS / np.log1p(-np.clip(response, 1e-6, 1 - 1e-9)), MIN_TAU)
        vehicle[:, _TAU] = tau
        # each row with its own substeps, so that its prediction does not depend on the rows
        # it is batched with (the rows of one count integrated together)
        substeps = np.maximum(2, np.ceil(TS / tau - 1e-9)).astype(np.int64)
        for s in range(int(delay.max())):
            go = delay > s
            cmd = sent[np.arange(n), np.maximum(delay - s, 0)] * p.omega_max
            for count in np.unique(substeps[go]):
                rows = np.flatnonzero(go & (substeps == count))
                moved = state[rows]  # the env's compiled RK4 (equal to dynamics.integrate)
                integrate(moved, cmd[rows], vehicle[rows], TS, int(count), True)
                state[rows] = moved
        t = (delay * TS)[:, None]
        rate_ref, accel_ref = OBS.get(obs, "omega_ref"), OBS.get(obs, "domega_ref")
        q_ref = quat_mul(OBS.get(obs, "q_ref"), quat_exp(rate_ref * t + 0.5 * accel_ref * t**2))
        z_ref = OBS.get(obs, "z_ref")
        vz_ref = OBS.get(obs, "vz_ref")
        az_ref = OBS.get(obs, "az_ref")
        fields = {
            "pos": state[:, POS],
            "vel": state[:, VEL],
            "q": state[:, QUAT],
            "omega": state[:, RATE],
            "rotor": state[:, ROTORS] / p.omega_max,
            "rot_err": quat_log(quat_mul(quat_conj(q_ref), state[:, QUAT])),
            "q_ref": q_ref,
            "omega_ref": rate_ref + accel_ref * t,
            "z_ref": z_ref + vz_ref * t + 0.5 * az_ref * t**2,
            "vz_ref": vz_ref + az_ref * t,
        }
        for name, value in fields.items():
            obs[:, OBS.slices[name]] = value / OBS.field(name).scale
        return obs
