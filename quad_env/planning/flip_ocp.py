"""The flip's optimal-control problem: direct multiple shooting of eq. (1) with CasADi + IPOPT.

The transcription (one shooting node per control period, or per T/N when the duration is free):

- **State** ``x = [h, v_h, z, v_z, φ, φ̇, r(4), w(2)]``: the rotation about the body axis
  ``n = (cos a, sin a, 0)`` by the *unwrapped* angle φ (so the attitude is
  ``q = (cos φ/2, sin φ/2 n)`` exactly, and "n full turns" is the constraint φ(T) = 2πn),
  the motion in the vertical plane across the axis (h along ``p = e_z × n``, z up), and the
  rotor speeds as ratios ``r = ω/ω_max``, and the integrated off-axis torque residuals w
  (below). As φ goes from 0 to 2πn continuously the body
  passes through inverted (φ = π: q = (0, n)); a coning motion, which also integrates to a
  full turn of rate, cannot be represented.
- **Dynamics**: the plant's eq. (1) restricted to that plane: thrust ``kt Σω²`` along
  ``b_z = cos φ e_z − sin φ p``, frame and rotor drag of the nominal vehicle in still air
  (``d_xy`` across the body, ``d_z`` along b_z), ``J_n φ̈ = Γ·n`` with ``J_n = nᵀJn``, the
  first-order motor lag on the full plant and rotors at the commanded speed on the ideal one;
  RK4 over each interval (``SUBSTEPS`` steps). The plan is then re-simulated by the env's own
  3-D physics (:func:`quad_env.sim.dynamics.rk4_step`, 4 steps per control period) and tabulated
  from that, so a plan is what the plant does under its commands.
- **Planar rotation** needs the rotors to give exactly the torque ``J n φ̈ − (Jn × n) φ̇²``,
  i.e. ``Γ·p = J_np φ̈`` and ``Γ_z = J_np φ̇²`` with ``J_np = (I_y − I_x) cos a sin a``. For
  the principal axes (x: roll, y: pitch) J_np = 0 and both hold at every node: the rotors
  pair up and the 3-D re-simulation stays in the plane to rounding. For another axis the
  residuals w integrate to zero over every interval (no off-axis angular momentum gained
  per period; :attr:`quad_env.planning.planner.FlipPlan.off_plane` is the angle left off the plane).
- **Controls**: the rotor commands ``u ∈ [margin, 1 − margin]⁴`` (ratios of ω_max), held over
  each interval (zero-order hold, the env's action).
- **Start**: hover at rest (rotors at the hover speed). **End**: at rest and level — v = 0,
  φ̇ = 0, φ = 2πn (q = (±1, 0, 0, 0), zero yaw), the start altitude, and the rotors back at the hover
  speed (so the plan joins hover without a jump). :class:`EndConditions` relaxes the last two
  for the physical-limit problems of ``shared/limits/flip_limits.md`` (altitude free, rotors
  only torque-free at T).
- **Objectives**: ``"time"`` (T free, minimised), ``"band"`` (smallest max |z − z0| for the
  given T) and ``"loss"`` (smallest depth below z0 for the given T); the last two add
  ``SMOOTHING`` × (Σ‖u_{k+1} − u_k‖² + ``LEAD`` Σ‖u − r‖²) on the full plant: the commands
  do not chatter where the optimum is flat, and do not lead the rotor speeds by more than
  the duration needs (u − r = τ ṙ: a plan whose commands run far ahead of slow motors is
  one a controller that does not model the lag cannot follow), plus ``RATE`` × the mean
  square turn rate over a constant-rate turn's (the turn spreads over the flip instead of a
  short burst of rate that a slow attitude loop overshoots);
  ``"reserve"`` (the largest margin m ≤ ``margin`` of every rotor command and speed from 0
  and ω_max for the given T: how much authority a plan shorter than the default margin
  allows can keep for feedback).

The initial guess is the minimum-jerk planar rotation at hover thrust.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from quad_env.sim.dynamics import mixer_matrix
from quad_env.sim.params import TS, QuadrotorParams

#: RK4 steps per interval in the OCP (the re-simulation takes the env's 4).
SUBSTEPS = 2
#: Weight of the command smoothing Σ‖Δu‖² in the altitude objectives (m per unit²).
SMOOTHING = 1e-2
#: Weight of the lead Σ‖u − r‖² (= τ² Σ‖ṙ‖²: commands the motors lag far behind), relative
#: to the smoothing.
LEAD = 100.0
#: Weight of the mean square turn rate (over a constant-rate turn's), relative to the
#: smoothing: a turn spread over the flip is one a slow attitude loop can follow.
RATE = 10.0
OBJECTIVES = ("band", "loss", "time", "reserve")

#: Columns of the OCP state.
NX = 12
H, VH, Z, VZ, PHI, DPHI = range(6)
_R = slice(6, 10)
#: Integrated off-axis torque residuals (for an axis other than x or y).
_W = slice(10, 12)


@dataclass(frozen=True)
class EndConditions:
    """What "ends at rest" demands beyond v = 0, Ω = 0 and level at zero yaw."""

    altitude: bool = True
    """Back at the start altitude."""
    hover_rotors: bool = True
    """Rotors at the hover speed at T (else only torque-free: yaw, roll and pitch torque 0)."""


@dataclass(frozen=True)
class Solution:
    """What IPOPT returned: commands per interval, states per node, and how it went."""

    commands: np.ndarray
    """(N, 4) rotor command ratios u = ω_cmd/ω_max."""
    states: np.ndarray
    """(N + 1, NX) OCP states at the nodes."""
    duration: float
    success: bool
    status: str
    iterations: int
    solve_time: float
    objective: float


def axis_vector(angle: float) -> np.ndarray:
    """The unit flip axis ``(cos a, sin a, 0)`` in the body x–y plane."""
    return np.array([np.cos(angle), np.sin(angle), 0.0])


@dataclass(frozen=True)
class PlanarTorque:
    """The torque of eq. (2) split along the flip axis n, across it (p) and about z."""

    along: np.ndarray
    """Row of M: Γ·n per rotor ω²."""
    across: np.ndarray
    """Γ·p per rotor ω²."""
    yaw: np.ndarray
    """Γ_z per rotor ω²."""
    j_n: float
    """nᵀ J n, kg m²."""
    j_np: float
    """pᵀ J n = (I_y − I_x) cos a sin a, kg m²."""

    @classmethod
    def of(cls, params: QuadrotorParams, angle: float) -> PlanarTorque:
        n = axis_vector(angle)
        p = np.array([-n[1], n[0], 0.0])
        torque = mixer_matrix(params)[1:]
        jn = params.inertia * n
        j_np = float(p @ jn)
        if abs(j_np) < 1e-12 * params.Iz:  # a principal axis up to rounding of cos and sin
            j_np = 0.0
        return cls(n @ torque, p @ torque, torque[2], float(n @ jn), j_np)


def _model(params: QuadrotorParams, motor: bool, split: PlanarTorque):
    """CasADi function ``f(x, u) -> ẋ`` of the planar OCP state."""
    import casadi as ca

    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", 4)
    ratio = x[_R] if motor else u
    omega = ratio * params.omega_max
    sq = omega**2
    thrust = params.kt * ca.sum1(sq)
    phi_ddot = ca.dot(ca.DM(split.along), sq) / split.j_n
    c, s = ca.cos(x[PHI]), ca.sin(x[PHI])
    rotor_sum = ca.sum1(omega)
    d_xy = params.drag_xy + params.rotor_drag_xy * rotor_sum
    d_z = params.drag_z + params.rotor_drag_z * rotor_sum
    # body axes in the (h, z) plane: b_z = (−sin φ, cos φ), b_p = (cos φ, sin φ)
    v_p = c * x[VH] + s * x[VZ]
    v_z = -s * x[VH] + c * x[VZ]
    a_h = (-s * thrust - d_xy * v_p * c + d_z * v_z * s) / params.mass
    a_z = (c * thrust - d_xy * v_p * s - d_z * v_z * c) / params.mass - params.g
    r_dot = (u - x[_R]) / params.motor_tau if motor else ca.SX.zeros(4)
    along = ca.dot(ca.DM(split.along), sq)
    unit = params.kt * params.L * params.omega_max**2
    across = (ca.dot(ca.DM(split.across), sq) - split.j_np / split.j_n * along) / unit
    yaw = (ca.dot(ca.DM(split.yaw), sq) - split.j_np * x[DPHI] ** 2) / unit
    dx = ca.vertcat(x[VH], a_h, x[VZ], a_z, x[DPHI], phi_ddot, r_dot, across, yaw)
    return ca.Function("f", [x, u], [dx])


def _interval(params: QuadrotorParams, motor: bool, split: PlanarTorque):
    """CasADi function ``F(x, u, dt) -> x(t + dt)``: SUBSTEPS RK4 steps, input held."""
    import casadi as ca

    f = _model(params, motor, split)
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", 4)
    dt = ca.SX.sym("dt")
    h = dt / SUBSTEPS
    y = ca.vertcat(x[:6], u, x[_W]) if not motor else x
    for _ in range(SUBSTEPS):
        k1 = f(y, u)
        k2 = f(y + 0.5 * h * k1, u)
        k3 = f(y + 0.5 * h * k2, u)
        k4 = f(y + h * k3, u)
        y = y + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("F", [x, u, dt], [y])


def initial_guess(
    params: QuadrotorParams, n_flips: int, n: int, duration: float, start_angle: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-jerk rotation at hover from ``start_angle`` to 2πn: states (n + 1, NX) and
    commands (n, 4)."""
    tau = np.linspace(0.0, 1.0, n + 1)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2 / duration
    turn = 2 * np.pi * n_flips - start_angle
    x = np.zeros((n + 1, NX))
    x[:, PHI] = start_angle + turn * s
    x[:, DPHI] = turn * ds
    hover = params.hover_omega / params.omega_max
    x[:, _R] = hover
    return x, np.full((n, 4), hover)


def solve(
    params: QuadrotorParams,
    motor: bool,
    axis_angle: float,
    n_flips: int,
    objective: str,
    margin: float,
    duration: float | None = None,
    intervals: int | None = None,
    end: EndConditions | None = None,
    max_iter: int = 1000,
    start_angle: float = 0.0,
) -> Solution:
    """Solve one flip OCP (from rest at ``start_angle`` about the axis, 0 = level hover;
    π = hanging inverted, the recovery of ``benchmarks/recovery_floor.py``).

    ``objective="time"`` leaves T free (``intervals`` nodes of T/N each, default 100) and
    minimises it; the others fix ``duration`` on the control grid, one interval per control
    period (``duration`` must be a whole number of periods). Infeasible requests come back
    with ``success=False`` (IPOPT's status in ``status``). For ``"reserve"`` the margin found
    is ``objective`` negated (negative: infeasible even with the full rotor range).
    """
    import casadi as ca

    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {list(OBJECTIVES)}, got {objective!r}")
    end = end or EndConditions()
    split = PlanarTorque.of(params, axis_angle)
    free_time = objective == "time"
    if free_time:
        n = intervals or 100
        guess_t = 0.6 * n_flips**0.6
    else:
        if duration is None:
            raise ValueError(f"objective {objective!r} needs a duration")
        n = round(duration / TS)
        if n < 2 or abs(n * TS - duration) > 1e-9:
            raise ValueError(
                f"a planned flip lasts a whole number of control periods ({TS} s), got {duration!r}"
            )
        guess_t = duration
    F = _interval(params, motor, split).map(n)
    X = ca.MX.sym("X", NX, n + 1)
    U = ca.MX.sym("U", 4, n)
    extra = ca.MX.sym("e", 1)  # T for "time", the band or depth for the altitude objectives
    dt = extra / n if free_time else TS
    hover = params.hover_omega / params.omega_max
    scale = params.omega_max**2

    g, lbg, ubg = [], [], []

    def add(expr, lo, hi) -> None:
        g.append(ca.vec(expr))
        size = int(np.prod(expr.shape))
        lbg.extend(np.broadcast_to(lo, (size,)).tolist())
        ubg.extend(np.broadcast_to(hi, (size,)).tolist())

    add(X[:, 1:] - F(X[:, :-1], U, ca.repmat(dt, 1, n)), 0.0, 0.0)
    # planar rotation: the rotors (states on the full plant, commands on the ideal one) give
    # Γ·p = J_np Γ·n / J_n and Γ_z = J_np φ̇² (N m / ω_max², well scaled)
    if split.j_np == 0.0:  # x or y: at every node, so the rotors pair up exactly
        rotors, rates = (X[_R, 1:-1], X[DPHI, 1:-1]) if motor else (U, X[DPHI, :-1])
        sq = rotors**2 * scale
        along = ca.mtimes(ca.DM(split.along).T, sq)
        across = ca.mtimes(ca.DM(split.across).T, sq) - split.j_np / split.j_n * along
        yaw = ca.mtimes(ca.DM(split.yaw).T, sq) - split.j_np * rates**2
        add(across / scale, 0.0, 0.0)
        add(yaw / scale, 0.0, 0.0)
    else:  # the off-axis torque residual integrates to zero over every interval
        add(X[_W, 1:], 0.0, 0.0)
    last = X[:, -1]
    add(last[[VH, VZ, DPHI]], 0.0, 0.0)  # at rest
    add(last[PHI] - 2 * np.pi * n_flips, 0.0, 0.0)  # n turns, level, zero yaw
    if end.altitude:
        add(last[Z], 0.0, 0.0)
    if motor:
        if end.hover_rotors:
            add(last[_R] - hover, 0.0, 0.0)
        else:
            add(ca.mtimes(ca.DM(mixer_matrix(params)[1:]), last[_R] ** 2), 0.0, 0.0)

    z = X[Z, :]
    smooth = ca.sumsqr(U[:, 1:] - U[:, :-1])
    if motor:  # the lead each command needs over the rotor speed: τ ṙ
        smooth = smooth + LEAD * ca.sumsqr(U - X[_R, :-1])
    if not free_time and RATE:  # mean square rate over that of a constant-rate turn
        mean_rate = 2 * np.pi * n_flips / duration  # type: ignore[operator]
        smooth = smooth + RATE * ca.sumsqr(X[DPHI, :] / mean_rate) / (n + 1)
    if objective == "time":
        cost = extra
    elif objective == "band":
        add(extra - z, 0.0, np.inf)
        add(extra + z, 0.0, np.inf)
        cost = extra + SMOOTHING * smooth
    elif objective == "loss":
        add(extra + z, 0.0, np.inf)
        cost = extra + SMOOTHING * smooth
    else:  # reserve: the margin itself is the variable
        add(U - extra, 0.0, np.inf)
        add(1.0 - extra - U, 0.0, np.inf)
        add(X[_R, 1:] - extra, 0.0, np.inf)
        add(1.0 - extra - X[_R, 1:], 0.0, np.inf)
        cost = -extra

    x0_guess, u_guess = initial_guess(params, n_flips, n, guess_t, start_angle)
    start = np.zeros(NX)
    start[PHI] = start_angle
    start[_R] = hover
    lbx_x = np.full((n + 1, NX), -np.inf)
    ubx_x = np.full((n + 1, NX), np.inf)
    lbx_x[0] = ubx_x[0] = start
    box = 0.0 if objective == "reserve" else margin
    lbx_x[1:, _R] = box - 1e-9
    ubx_x[1:, _R] = 1.0 - box + 1e-9
    lbx_u = np.full((n, 4), box)
    ubx_u = np.full((n, 4), 1.0 - box)
    if free_time:
        lbx_e, ubx_e, e0 = [0.05], [10.0], [guess_t]
    elif objective == "reserve":
        lbx_e, ubx_e, e0 = [-0.5], [margin], [0.0]
    else:
        lbx_e, ubx_e, e0 = [0.0], [np.inf], [0.05]
    # CasADi vec() is column-major: node by node for X (n+1, NX) and U (n, 4)
    w_sym = ca.vertcat(ca.vec(X), ca.vec(U), extra)
    lbx = np.concatenate([lbx_x.ravel(), lbx_u.ravel(), lbx_e])
    ubx = np.concatenate([ubx_x.ravel(), ubx_u.ravel(), ubx_e])
    w0 = np.concatenate([x0_guess.ravel(), u_guess.ravel(), e0])
    nlp = {"x": w_sym, "f": cost, "g": ca.vertcat(*g)}
    options: dict[str, Any] = {
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",  # no banner
        "ipopt.max_iter": max_iter,
        "ipopt.tol": 1e-7,
        "ipopt.acceptable_tol": 1e-6,
        "ipopt.mu_strategy": "adaptive",
        "print_time": False,
        "expand": True,
    }
    solver = ca.nlpsol("flip", "ipopt", nlp, options)
    began = time.perf_counter()
    out = solver(x0=w0, lbx=lbx, ubx=ubx, lbg=np.array(lbg), ubg=np.array(ubg))
    elapsed = time.perf_counter() - began
    stats = solver.stats()
    w_opt = np.asarray(out["x"]).ravel()
    nx_all = NX * (n + 1)
    states = w_opt[:nx_all].reshape(n + 1, NX)
    commands = w_opt[nx_all : nx_all + 4 * n].reshape(n, 4)
    value = float(w_opt[-1])
    status = str(stats.get("return_status", ""))
    return Solution(
        commands=np.clip(commands, 0.0, 1.0),
        states=states,
        duration=value if free_time else float(duration),  # type: ignore[arg-type]
        success=bool(stats.get("success", False)),
        status=status,
        iterations=int(stats.get("iter_count", -1)),
        solve_time=elapsed,
        objective=float(out["f"]),
    )
