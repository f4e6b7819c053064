"""MPCController: a nonlinear model-predictive baseline (multiple shooting, CasADi + IPOPT).

What researchers compare one-step controllers against. Every control period it solves, for
the observed state, over a horizon of H steps of Ts (``horizon`` seconds, default 0.3 s):

``min Σ_{k=1..H} w_R ‖2 vec(q_r,k* ⊗ q_k)‖² + w_Ω ‖Ω_k − Ω_r,k‖² + w_z (z_k − z_r,k)²
+ w_v (v_z,k − v_z,r,k)² + Σ_{k=0..H−1} w_Δ ‖u_k − u_{k−1}‖²``

subject to ``x_{k+1} = F(x_k, u_k)`` (multiple shooting: every node's state is a variable) and
the rotor box ``0 ≤ u_k ≤ 1`` as hard bounds, u = ω_c/ω_max the env's command. The model F is
the nominal vehicle's attitude and vertical dynamics (eq. 1 with eq. 2's forces, the state
x = [q (4), Ω (3), z, v_z, ω/ω_max (4)]), the motor lag on the ``"full"`` plant (first order,
τ = ``motor_tau``; on the ``"ideal"`` plant the rotors follow the command and ω is not a
state), integrated by RK4 (``substeps`` per Ts). Drag is not modelled (neither does the
tabulated map).

It takes the same observation as every controller: the state, and the reference at the
current instant with its feed-forward (Ω_r, Ω̇_r, v_z,r, a_z,r). The reference over the horizon
is that instant's extrapolated at constant acceleration, ``q_r,k = q_r ⊗ exp(Ω_r t_k +
½ Ω̇_r t_k²)`` in the desired body frame and ``z_r,k = z_r + v_z,r t_k + ½ a_z,r t_k²`` — no
controller is shown the future of the reference.

Each solve is warm-started from the previous solution shifted by one step (its states and
commands; the multipliers restart), so after the first decision IPOPT starts near the
solution. IPOPT's iterations are capped (``max_iterations``); a solve that stops at the cap
still returns its current iterate's first command, which satisfies the rotor box. Every
decision solves a nonlinear program: an evaluation baseline, not an embedded controller
(its decision time: ``benchmarks/mpc_controller.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.base import BatchController
from quad_env import OBS, PLANTS, TS, QuadrotorParams
from quad_env.sim.dynamics import mixer_matrix
from quad_env.sim.rotations import quat_exp, quat_mul

#: Positions in the model state.
MPC_Q, MPC_RATE, MPC_Z, MPC_VZ, MPC_ROTOR = slice(0, 4), slice(4, 7), 7, 8, slice(9, 13)


@dataclass(frozen=True)
class MPCWeights:
    """Weights of the stage cost: w_R on the attitude error angle² (2 vec(q_r* ⊗ q) ≈ the
    rotation vector), w_Ω on the body-rate error² ((rad/s)²), w_z on the altitude error² (m²),
    w_v on the vertical-speed error² ((m/s)²) and w_Δ on each rotor command's change between
    steps (command²)."""

    attitude: float = 400.0  # w_R
    rate: float = 1.0  # w_Ω
    altitude: float = 50.0  # w_z
    vertical_speed: float = 5.0  # w_v
    command_change: float = 1.0  # w_Δ

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"MPCWeights.{name} must be a finite number >= 0, got {value!r}")


class MPCController(BatchController):
    """Nonlinear MPC by multiple shooting (protocol: reset/predict).

    | name | default | meaning |
    |------|---------|---------|
    | params | QuadrotorParams() | the nominal vehicle of the model |
    | plant | "full" | "full" models the motor lag, "ideal" rotors that follow the command |
    | horizon | 0.3 | prediction horizon, s (rounded to whole periods, ≥ 2) |
    | weights | MPCWeights() | the stage-cost weights |
    | substeps | 1 | RK4 steps per Ts in the model |
    | max_iterations | 50 | IPOPT iteration cap per decision |
    """

    stateful = True  # the warm starts and the previous command

    def __init__(
        self,
        *,
        params: QuadrotorParams | None = None,
        plant: str = "full",
        horizon: float = 0.3,
        weights: MPCWeights | None = None,
        substeps: int = 1,
        max_iterations: int = 50,
    ) -> None:
        if plant not in PLANTS:
            raise ValueError(f"unknown plant {plant!r}; valid plants: {list(PLANTS)}")
        if not (np.isfinite(horizon) and horizon >= 2 * TS):
            raise ValueError(
                f"horizon must be at least 2 control periods ({2 * TS} s), got {horizon!r}"
            )
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        if not (isinstance(max_iterations, int) and max_iterations >= 1):
            raise ValueError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
        self.params = params or QuadrotorParams()
        self.plant = plant
        self.motor = plant == "full" and self.params.motor_tau > 0
        self.steps = round(horizon / TS)
        self.weights = weights or MPCWeights()
        self.substeps = substeps
        self.max_iterations = max_iterations
        self.nx = 13 if self.motor else 9
        self.hover = self.params.hover_omega / self.params.omega_max
        self._solver, self._shapes = self._build()
        self.last_diagnostics: dict[str, Any] = {}
        self._allocate(1)

    # -- the problem ------------------------------------------------------------------------
    def model(self):
        """CasADi function ``F(x, u) -> x(t + Ts)`` of the model (RK4, ``substeps``)."""
        import casadi as ca

        p = self.params
        m_mix = ca.DM(mixer_matrix(p))
        inertia = ca.DM(p.inertia)
        x = ca.SX.sym("x", self.nx)
        u = ca.SX.sym("u", 4)

        def f(y):
            q, rate = y[MPC_Q], y[MPC_RATE]
            r = y[MPC_ROTOR] if self.motor else u
            wrench = ca.mtimes(m_mix, (p.omega_max * r) ** 2)
            j_rate = inertia * rate
            rate_dot = (ca.cross(j_rate, rate) + wrench[1:]) / inertia
            w, v = q[0], q[1:]
            q_dot = 0.5 * ca.vertcat(-ca.dot(v, rate), w * rate + ca.cross(v, rate))
            r33 = 1 - 2 * (q[1] ** 2 + q[2] ** 2)
            vz_dot = wrench[0] * r33 / p.mass - p.g
            parts = [q_dot, rate_dot, y[MPC_VZ], vz_dot]
            if self.motor:
                parts.append((u - y[MPC_ROTOR]) / p.motor_tau)
            return ca.vertcat(*parts)

        h = TS / self.substeps
        y = x
        for _ in range(self.substeps):
            k1 = f(y)
            k2 = f(y + 0.5 * h * k1)
            k3 = f(y + 0.5 * h * k2)
            k4 = f(y + h * k3)
            y = y + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function("F", [x, u], [y])

    def _build(self):
        import casadi as ca

        n, nx, wt = self.steps, self.nx, self.weights
        step = self.model()
        xs = ca.SX.sym("X", nx, n + 1)
        us = ca.SX.sym("U", 4, n)
        x0 = ca.SX.sym("x0", nx)
        q_r = ca.SX.sym("q_r", 4, n + 1)
        rate_r = ca.SX.sym("rate_r", 3, n + 1)
        z_r = ca.SX.sym("z_r", 2, n + 1)  # z and v_z
        u_prev = ca.SX.sym("u_prev", 4)
        cost = 0
        constraints = [xs[:, 0] - x0]
        last = u_prev
        for k in range(n):
            constraints.append(xs[:, k + 1] - step(xs[:, k], us[:, k]))
            cost += wt.command_change * ca.sumsqr(us[:, k] - last)
            last = us[:, k]
            x, qr = xs[:, k + 1], q_r[:, k + 1]
            q = x[MPC_Q]
            # vec(q_r* ⊗ q), doubled: the rotation vector of the error for small errors
            err = 2 * (qr[0] * q[1:] - q[0] * qr[1:] - ca.cross(qr[1:], q[1:]))
            cost += wt.attitude * ca.sumsqr(err)
            cost += wt.rate * ca.sumsqr(x[MPC_RATE] - rate_r[:, k + 1])
            cost += wt.altitude * (x[MPC_Z] - z_r[0, k + 1]) ** 2
            cost += wt.vertical_speed * (x[MPC_VZ] - z_r[1, k + 1]) ** 2
        variables = ca.vertcat(ca.vec(xs), ca.vec(us))
        parameters = ca.vertcat(x0, ca.vec(q_r), ca.vec(rate_r), ca.vec(z_r), u_prev)
        nlp = {"x": variables, "p": parameters, "f": cost, "g": ca.vertcat(*constraints)}
        options = {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "ipopt.max_iter": self.max_iterations,
            "ipopt.tol": 1e-6,
            "ipopt.acceptable_tol": 1e-4,
            "ipopt.acceptable_iter": 2,
            "ipopt.warm_start_init_point": "yes",
            "ipopt.mu_init": 1e-3,
        }
        solver = ca.nlpsol("mpc", "ipopt", nlp, options)
        n_states = nx * (n + 1)
        lbx = np.r_[np.full(n_states, -np.inf), np.zeros(4 * n)]
        ubx = np.r_[np.full(n_states, np.inf), np.ones(4 * n)]
        return solver, {"n_states": n_states, "lbx": lbx, "ubx": ubx, "ng": nx * (n + 1)}

    # -- per-row state ----------------------------------------------------------------------
    def _allocate(self, n: int) -> None:
        self._guess: list[np.ndarray | None] = [None] * n
        self._u_prev = np.full((n, 4), self.hover)
        self._n = n

    def reset(self) -> None:
        """Start of an episode: forget the warm starts and the previous command."""
        super().reset()
        self._allocate(self._n)

    def prepare(self, n: int) -> None:
        if n != self._n:
            self._allocate(n)

    def reset_rows(self, rows: np.ndarray) -> None:
        for i in np.flatnonzero(rows):
            self._guess[i] = None
            self._u_prev[i] = self.hover

    # -- one decision -----------------------------------------------------------------------
    def horizon_reference(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The observed reference extrapolated over the horizon: q_r (4, H+1), Ω_r (3, H+1),
        [z_r, v_z,r] (2, H+1)."""
        t = TS * np.arange(self.steps + 1)
        q_ref = OBS.get(obs, "q_ref")
        rate = OBS.get(obs, "omega_ref")
        accel = OBS.get(obs, "domega_ref")
        turn = rate[None] * t[:, None] + 0.5 * accel[None] * t[:, None] ** 2
        q_r = quat_mul(np.broadcast_to(q_ref, (t.size, 4)), quat_exp(turn))
        rate_r = rate[None] + accel[None] * t[:, None]
        z, vz, az = (float(OBS.get(obs, f)[0]) for f in ("z_ref", "vz_ref", "az_ref"))
        z_r = np.stack([z + vz * t + 0.5 * az * t**2, vz + az * t])
        return q_r.T, rate_r.T, z_r

    def initial_state(self, obs: np.ndarray) -> np.ndarray:
        """The model state of an observation."""
        x = np.empty(self.nx)
        x[MPC_Q] = OBS.get(obs, "q")
        x[MPC_RATE] = OBS.get(obs, "omega")
        x[MPC_Z] = OBS.get(obs, "pos")[2]
        x[MPC_VZ] = OBS.get(obs, "vel")[2]
        if self.motor:
            x[MPC_ROTOR] = OBS.get(obs, "rotor")
        return x

    def _decide(self, i: int, obs: np.ndarray) -> np.ndarray:
        n, nx = self.steps, self.nx
        x0 = self.initial_state(obs)
        q_r, rate_r, z_r = self.horizon_reference(obs)
        params = np.r_[x0, q_r.T.ravel(), rate_r.T.ravel(), z_r.T.ravel(), self._u_prev[i]]
        guess = self._guess[i]
        if guess is None:
            u0 = np.full((4, n), self.hover)
            states = np.tile(x0[:, None], (1, n + 1))
            guess = np.r_[states.T.ravel(), u0.T.ravel()]
        shapes = self._shapes
        sol = self._solver(
            x0=guess, p=params, lbx=shapes["lbx"], ubx=shapes["ubx"], lbg=0.0, ubg=0.0
        )
        stats = self._solver.stats()
        z = np.asarray(sol["x"]).ravel()
        states = z[: shapes["n_states"]].reshape(n + 1, nx)
        commands = np.clip(z[shapes["n_states"] :].reshape(n, 4), 0.0, 1.0)
        # warm start of the next decision: everything shifted by one step
        shifted_x = np.r_[states[1:], states[-1:]]
        shifted_u = np.r_[commands[1:], commands[-1:]]
        self._guess[i] = np.r_[shifted_x.ravel(), shifted_u.ravel()]
        self._u_prev[i] = commands[0]
        self.last_diagnostics = {
            "iterations": int(stats.get("iter_count", -1)),
            "success": bool(stats.get("success", False)),
            "status": str(stats.get("return_status", "")),
        }
        return 2.0 * commands[0] - 1.0

    def act(self, batch: np.ndarray, deterministic: bool) -> np.ndarray:
        return np.stack([self._decide(i, batch[i]) for i in range(batch.shape[0])])


def make_mpc(env: Any = None, **kwargs: Any) -> MPCController:
    """``controllers.make("mpc", env)``: model and plant read from the env."""
    from controllers import build, with_env_model

    return build(MPCController, **with_env_model(env, kwargs))


__all__ = ["MPCController", "MPCWeights", "make_mpc"]
