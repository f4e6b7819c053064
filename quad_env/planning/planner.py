"""Planned flips: optimal-control plans of n turns about a body axis, cached, tabulated.

A plan is the solution of the flip's optimal-control problem (:mod:`quad_env.planning.flip_ocp`:
direct multiple shooting with CasADi + IPOPT on the nominal vehicle, motor lag included for
the full plant): rotor commands for every control period of the flip, from hover at rest to
rest, level, at the start altitude, rotors within ``MARGIN`` of 0 and ω_max, the body
passing through inverted. The objective is the smallest altitude band max |z − z0|
(``"band"``, the default), the smallest depth below z0 (``"loss"``), or the shortest
duration (``"time"``: :func:`shortest_duration`).

A duration shorter than the default margin allows is still planned, with the largest margin
it leaves (``FlipPlan.margin``), down to the physical limit with rotors back at hover speed;
shorter requests are refused with the shortest feasible duration. Durations are whole numbers
of control periods (the plan's commands are the env's actions, held over each period).

The commands are re-simulated by the env's own physics (:func:`quad_env.sim.dynamics.rk4_step`,
4 RK4 steps per period) and tabulated at every RK4 step: attitude, body rate and angular
acceleration, altitude, vertical velocity and acceleration, thrust and torque, rotor speeds.
So the plan is what the nominal plant does under its commands, open loop.

Plans are cached on disk (``$QUAD_CACHE_DIR`` or ``~/.cache/quad_attitude``, ``plans/``)
under a hash of (vehicle, plant, axis, turns, duration, objective, margin, ``PLAN_VERSION``),
and per process; so is a duration with no plan. Where the cache has no entry the shipped
bank (:data:`BANK_DIR`) is read. A plan is re-simulated and re-checked when first used in a
process; one that fails is solved again. :func:`feasible_durations` tells the durations of a
range that have a plan (known by key, or solved once), so RL training with random durations
never solves one per episode; :func:`plan_bank` plans a range at once; no plan is ever
interpolated between durations. ``python -m quad_env.plan --help`` plans from the command
line.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import hashlib
import json
import warnings
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from quad_env.infra.cache import cache_dir, write_npz
from quad_env.planning.references import axis_degrees, axis_unit
from quad_env.sim import dynamics
from quad_env.sim.dynamics import POS, QUAT, RATE, VEL
from quad_env.sim.params import TS, QuadrotorParams, check_can_hover
from quad_env.sim.plant import PLANTS

#: Rotor commands and speeds stay within [MARGIN, 1 − MARGIN] ω_max when the duration allows.
MARGIN = 0.05
#: The default objective of a plan of given duration.
OBJECTIVE = "band"
#: Bumped whenever a change makes cached plans differ.
PLAN_VERSION = 3
#: RK4 steps per control period of the re-simulation (the env's default).
RESIMULATION_SUBSTEPS = 4
#: A re-simulated plan must end this close to its goal (turns, rad/s, m, m/s).
END_TOLERANCE = {"turns": 1e-4, "rate": 2e-3, "z": 2e-3, "vz": 2e-3, "vh": 1e-2}

LIMITS_FILE = Path(__file__).parent.parent / "data" / "flip_limits.json"
#: The plans shipped with the package (the default mix of the paper's vehicle on both plants,
#: written by ``python -m quad_env.plan --ship-bank``): read when the cache has no entry.
BANK_DIR = Path(__file__).parent.parent / "data" / "plans"


def physical_limits() -> dict:
    """The physical-limit table of the paper's vehicle (see its ``source`` field)."""
    return json.loads(LIMITS_FILE.read_text())


@dataclass(frozen=True)
class FlipPlan:
    """A planned flip, tabulated on ``t`` ∈ [0, T] (relative to the flip start)."""

    duration: float
    axis: float
    """Degrees from body x toward body y."""
    n_flips: int
    plant: str
    objective: str
    margin: float
    """The rotors' distance from 0 and ω_max kept by the plan (fraction of ω_max)."""
    commands: np.ndarray
    """(N, 4) rotor commands ω_cmd/ω_max, one per control period: the env's action is
    ``2 commands − 1``."""
    t: np.ndarray
    q: np.ndarray
    omega: np.ndarray
    domega: np.ndarray
    angle: np.ndarray
    """Unwrapped rotation angle about the axis, rad."""
    rate: np.ndarray
    accel: np.ndarray
    z: np.ndarray
    """Altitude relative to the start, m."""
    vz: np.ndarray
    az: np.ndarray
    vh: np.ndarray
    """Horizontal speed, m/s."""
    thrust: np.ndarray
    torque: np.ndarray
    """(K, 3) body torque of the rotors, N m."""
    rotor: np.ndarray
    """(K, 4) rotor speeds ω_i/ω_max, rotor order of eq. (2)."""
    solve_time: float
    """Seconds IPOPT took to solve the plan (when it was first solved, if from the cache)."""

    @property
    def end_error(self) -> dict[str, float]:
        """How far the plan ends from its goal (turns, rad/s, m, m/s)."""
        return {
            "turns": float(self.angle[-1] / (2 * np.pi) - self.n_flips),
            "rate": float(np.linalg.norm(self.omega[-1])),
            "z": float(self.z[-1]),
            "vz": float(self.vz[-1]),
            "vh": float(self.vh[-1]),
        }

    @property
    def altitude_loss(self) -> float:
        """Deepest point of the plan below the start, m."""
        return float(max(0.0, -self.z.min()))

    @property
    def altitude_band(self) -> float:
        """max |z − z0| over the plan, m."""
        return float(np.abs(self.z).max())

    @property
    def off_plane(self) -> float:
        """Largest angle between the body's rotation and the planar one about the axis, rad
        (rounding for the principal axes)."""
        n = axis_unit(self.axis)
        half = 0.5 * self.angle
        planar = np.concatenate([np.cos(half)[:, None], np.sin(half)[:, None] * n], 1)
        dot = np.abs(np.sum(planar * self.q, axis=1))
        return float(2 * np.arccos(np.clip(dot, -1.0, 1.0)).max())

    @property
    def passes_inverted(self) -> bool:
        """Whether the body z axis points down (within 1°) where the angle crosses π."""
        k = int(np.searchsorted(self.angle, np.pi))
        if not 0 < k < self.angle.size:
            return False
        tau = np.interp(np.pi, self.angle[k - 1 : k + 1], self.t[k - 1 : k + 1])
        q = self.sample(np.array([tau]))["q"][0]
        return bool(1 - 2 * (q[1] ** 2 + q[2] ** 2) < -np.cos(np.radians(1.0)))

    def sample(self, tau: np.ndarray) -> dict[str, np.ndarray]:
        """Every profile at times ``tau`` (n,) after the flip start (clamped to [0, T])."""
        tau = np.clip(np.asarray(tau, dtype=float), 0.0, self.duration)
        out = {
            name: np.interp(tau, self.t, getattr(self, name))
            for name in ("angle", "rate", "accel", "z", "vz", "az", "thrust")
        }
        for name in ("q", "omega", "domega", "torque", "rotor"):
            table = getattr(self, name)
            out[name] = np.stack(
                [np.interp(tau, self.t, table[:, i]) for i in range(table.shape[1])], 1
            )
        out["q"] /= np.linalg.norm(out["q"], axis=1, keepdims=True)
        return out


def simulate(commands: np.ndarray, params: QuadrotorParams, plant: str) -> dict[str, np.ndarray]:
    """The nominal plant from hover at rest under ``commands`` (N, 4) held for a control
    period each: states and the acting rotor speeds at every RK4 step."""
    return simulate_many([commands], params, plant)[0]


def simulate_many(
    commands: list[np.ndarray], params: QuadrotorParams, plant: str
) -> list[dict[str, np.ndarray]]:
    """:func:`simulate` of several command sequences at once, stepped as one batch (the same
    arithmetic per sequence; a shorter one holds its last command past its end, unused)."""
    motor = plant == "full"
    h = TS / RESIMULATION_SUBSTEPS
    lengths = [c.shape[0] for c in commands]
    longest = max(lengths)
    padded = np.stack(
        [np.concatenate([c, np.repeat(c[-1:], longest - c.shape[0], axis=0)]) for c in commands],
        axis=1,
    )  # (N_max, B, 4)

    def acting(now: np.ndarray, omega_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rotor speeds acting (normalised) and the state derivative at ``now``."""
        if not motor:
            now[..., 13:17] = omega_cmd
        return now[..., 13:17] / params.omega_max, dynamics.derivative(
            now, omega_cmd, params, motor
        )

    state = np.tile(dynamics.hover_state(params, 0.0), (len(commands), 1))
    states, rotors, derivs = [state], [], []
    for cmd in padded:
        omega_cmd = cmd * params.omega_max
        for _ in range(RESIMULATION_SUBSTEPS):
            rotor, deriv = acting(state.copy(), omega_cmd)
            rotors.append(rotor)
            derivs.append(deriv)
            state = dynamics.rk4_step(state, omega_cmd, h, params, motor)
            states.append(state)
    all_states, all_rotors, all_derivs = np.array(states), np.array(rotors), np.array(derivs)
    out = []
    for b, c in enumerate(commands):
        end = c.shape[0] * RESIMULATION_SUBSTEPS
        # the last sample keeps the last period's command (after T the controller takes over)
        rotor, deriv = acting(all_states[end, b].copy(), c[-1] * params.omega_max)
        out.append(
            {
                "t": np.arange(end + 1) * h,
                "state": all_states[: end + 1, b],
                "rotor": np.concatenate([all_rotors[:end, b], rotor[None]]),
                "deriv": np.concatenate([all_derivs[:end, b], deriv[None]]),
            }
        )
    return out


def _tabulate(
    request: PlanRequest,
    commands: np.ndarray,
    margin: float,
    solve_time: float,
    sim: dict[str, np.ndarray] | None = None,
) -> FlipPlan:
    """The plan of ``commands`` for ``request``, re-simulated (or from ``sim``, their
    :func:`simulate`)."""
    params, plant, axis = request.params, request.plant, request.axis
    if sim is None:
        sim = simulate(commands, params, plant)
    s, rotor, d = sim["state"], sim["rotor"], sim["deriv"]
    n = axis_unit(axis)
    q = s[:, QUAT]
    angle = np.unwrap(2 * np.arctan2(q[:, 1:4] @ n, q[:, 0]))
    sq = (rotor * params.omega_max) ** 2
    wrench = sq @ dynamics.mixer_matrix(params).T
    return FlipPlan(
        duration=commands.shape[0] * TS,
        axis=axis,
        n_flips=request.n_flips,
        plant=plant,
        objective=request.objective,
        margin=margin,
        commands=commands,
        t=sim["t"],
        q=q,
        omega=s[:, RATE],
        domega=d[:, RATE],
        angle=angle,
        rate=s[:, RATE] @ n,
        accel=d[:, RATE] @ n,
        z=s[:, POS.start + 2],
        vz=s[:, VEL.start + 2],
        az=d[:, VEL.start + 2],
        vh=np.linalg.norm(s[:, VEL][:, :2], axis=1),
        thrust=wrench[:, 0],
        torque=wrench[:, 1:],
        rotor=rotor,
        solve_time=solve_time,
    )


def _ends_well(plan: FlipPlan) -> bool:
    err = plan.end_error
    return all(abs(err[k]) <= tol for k, tol in END_TOLERANCE.items())


def _key(**fields) -> str:
    from quad_env.planning.flip_ocp import LEAD, RATE, SMOOTHING, SUBSTEPS

    settings = {"smoothing": SMOOTHING, "lead": LEAD, "rate": RATE, "substeps": SUBSTEPS}
    fields = {"version": PLAN_VERSION, **settings, **fields}
    text = json.dumps(fields, sort_keys=True, default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _vehicle(params: QuadrotorParams) -> dict:
    return {k: float(v) for k, v in asdict(params).items()}


def _entry(name: str, key: str) -> dict[str, np.ndarray] | None:
    """The entry ``name`` holding ``key``: from the cache, else from the shipped bank."""
    entry = _read(cache_dir() / "plans" / name, key)
    return entry if entry is not None else _read(BANK_DIR / name, key)


def _read(path: Path, key: str) -> dict[str, np.ndarray] | None:
    """The cache entry at ``path`` if it holds ``key``; None if missing or another key; a
    corrupt entry warns and reads as missing."""
    if not path.exists():
        return None
    try:
        with np.load(path) as f:
            return dict(f) if str(f["key"]) == key else None
    except Exception as exc:
        warnings.warn(f"re-planning: cached plan {path} unusable ({exc})", stacklevel=4)
        return None


def _write(path: Path, key: str, arrays: dict[str, np.ndarray]) -> None:
    try:
        write_npz(path, {"key": np.array(key), **arrays})
    except OSError as exc:
        warnings.warn(f"could not write the plan cache {path}: {exc}", stacklevel=4)


class InfeasiblePlan(ValueError):
    """No plan meets the request (IPOPT's status in the message)."""


@dataclass(frozen=True)
class PlanRequest:
    """One plan asked of the planner: a flip of ``n_flips`` turns about body ``axis``
    (degrees from x toward y) lasting ``steps`` control periods, for the nominal vehicle
    ``params`` on ``plant``, by ``objective``. Checked by the public functions; hashable, it
    names the plan in this process and (:meth:`cache_key`) on disk."""

    steps: int
    axis: float
    n_flips: int
    params: QuadrotorParams
    plant: str
    objective: str = OBJECTIVE

    def lasting(self, steps: int) -> PlanRequest:
        """The same flip lasting ``steps`` periods."""
        return dataclasses.replace(self, steps=steps)

    def cache_key(self, margin: float = MARGIN) -> str:
        """The key of its commands in the disk cache and the shipped bank."""
        return _key(
            kind="plan", vehicle=_vehicle(self.params), plant=self.plant,
            axis=round(self.axis, 9), n_flips=self.n_flips, steps=self.steps,
            objective=self.objective, margin=margin,
        )  # fmt: skip


def _shortest_key(axis: float, n_flips: int, params: QuadrotorParams, plant: str) -> str:
    """The cache key of a shortest-duration request."""
    return _key(
        kind="shortest", vehicle=_vehicle(params), plant=plant, axis=round(axis, 9), n=n_flips
    )


def ship_bank(
    requests: Iterable[tuple[str | float, int, Iterable[float]]],
    params: QuadrotorParams,
    plant: str,
    dest: Path = BANK_DIR,
) -> list[Path]:
    """Copy the cache entries of ``requests`` — (axis, n_flips, durations), planned or solved
    now — and of their shortest durations into ``dest`` (the shipped bank); returns them."""
    written = []
    for axis, n_flips, durations in requests:
        angle = _check(axis, n_flips, plant, OBJECTIVE, params)
        feasible_durations(durations, axis, n_flips, params, plant)  # solve what is missing
        names = [f"shortest-{_shortest_key(angle, n_flips, params, plant)}.npz"]
        for d in durations:
            key = PlanRequest(round(d / TS), angle, n_flips, params, plant).cache_key()
            names += [f"flip-{key}.npz", f"noplan-{key}.npz"]
        for name in names:
            source = cache_dir() / "plans" / name
            if not source.is_file():  # already shipped, not in this cache
                continue
            dest.mkdir(parents=True, exist_ok=True)
            with np.load(source) as f:
                arrays = dict(f)
            arrays.pop("solve_time", None)  # the shipped bank says what, not how long
            write_npz(dest / name, arrays, compressed=True)
            written.append(dest / name)
    return written


def ship_cache(dest: Path = BANK_DIR) -> list[Path]:
    """Copy every plan, infeasible duration and shortest duration of the cache that ``dest``
    (the shipped bank) lacks into it; returns them. Run after a command with an empty
    ``QUAD_CACHE_DIR``, it ships exactly what that command solved beyond the bank."""
    written = []
    for source in sorted((cache_dir() / "plans").glob("*.npz")):
        if (dest / source.name).is_file():
            continue
        dest.mkdir(parents=True, exist_ok=True)
        with np.load(source) as f:
            arrays = dict(f)
        arrays.pop("solve_time", None)  # the shipped bank says what, not how long
        write_npz(dest / source.name, arrays, compressed=True)
        written.append(dest / source.name)
    return written


def _solve_commands(
    request: PlanRequest, margin: float = MARGIN, use_cache: bool = True
) -> tuple[np.ndarray, float, float]:
    """Commands of the plan, the margin they keep and the solve time (cached on disk, and
    so is a duration the solver finds no plan for)."""
    steps, axis, n_flips = request.steps, request.axis, request.n_flips
    params, plant, objective = request.params, request.plant, request.objective
    key = request.cache_key(margin)
    path = cache_dir() / "plans" / f"flip-{key}.npz"
    if use_cache:
        none = _entry(f"noplan-{key}.npz", key)
        if none is not None:  # the solver found none: not tried again
            raise InfeasiblePlan(str(none["infeasible"]))
        entry = _entry(path.name, key)
        if entry is not None:
            return entry["commands"], float(entry["margin"]), float(entry.get("solve_time", 0.0))
    from quad_env.planning import flip_ocp

    try:
        motor = plant == "full"
        angle = np.radians(axis)
        duration = steps * TS
        sol = flip_ocp.solve(params, motor, angle, n_flips, objective, margin, duration)
        solve_time = sol.solve_time
        used = margin
        if not sol.success:  # too short for the margin: keep the largest margin the duration has
            reserve = flip_ocp.solve(params, motor, angle, n_flips, "reserve", margin, duration)
            solve_time += reserve.solve_time
            found = -reserve.objective
            if not reserve.success or found < 0.0:
                raise InfeasiblePlan(f"no {duration:g} s plan: IPOPT {reserve.status}")
            used = max(0.0, 0.999 * found)
            sol = flip_ocp.solve(params, motor, angle, n_flips, objective, used, duration)
            solve_time += sol.solve_time
            if not sol.success:
                raise InfeasiblePlan(f"no {duration:g} s plan at margin {used:.4f}: {sol.status}")
        arrays = {
            "commands": sol.commands,
            "margin": np.array(used),
            "solve_time": np.array(solve_time),
        }
        _write(path, key, arrays)
        return sol.commands, used, solve_time
    except InfeasiblePlan as exc:
        _write(path.with_name(f"noplan-{key}.npz"), key, {"infeasible": np.array(str(exc))})
        raise


def _known(name: str) -> bool:
    """Whether the cache or the shipped bank holds an entry of that name (its name is its
    key's hash; the content is checked when it is read)."""
    return (cache_dir() / "plans" / name).is_file() or (BANK_DIR / name).is_file()


def _check(
    axis: str | float, n_flips: int, plant: str, objective: str, params: QuadrotorParams | None
) -> float:
    """The request's axis in degrees; ``ValueError`` for a request no plan can answer (a bad
    axis, count, plant or objective, or a vehicle that cannot hover) before anything is solved."""
    from quad_env.planning.flip_ocp import OBJECTIVES

    check_can_hover(params or QuadrotorParams(), "the plan's vehicle")
    angle = axis_degrees(axis)
    if isinstance(n_flips, bool) or not isinstance(n_flips, (int, np.integer)) or n_flips < 1:
        raise ValueError(f"n_flips must be an integer >= 1, got {n_flips!r}")
    if plant not in PLANTS:
        raise ValueError(f"plant must be one of {list(PLANTS)}, got {plant!r}")
    if objective not in OBJECTIVES[:3]:
        raise ValueError(f"objective must be one of {list(OBJECTIVES[:3])}, got {objective!r}")
    return angle


@functools.lru_cache(maxsize=64)
def _shortest(axis: float, n_flips: int, params: QuadrotorParams, plant: str) -> float:
    from quad_env.planning import flip_ocp

    key = _shortest_key(axis, n_flips, params, plant)
    path = cache_dir() / "plans" / f"shortest-{key}.npz"
    entry = _entry(path.name, key)
    if entry is not None:
        return float(entry["duration"])
    motor = plant == "full"
    sol = flip_ocp.solve(
        params, motor, np.radians(axis), n_flips, "time", 0.0, intervals=100 * n_flips
    )
    if not sol.success:
        raise InfeasiblePlan(f"no {n_flips}-turn flip about {axis:g}°: IPOPT {sol.status}")
    steps = int(np.ceil(sol.duration / TS - 1e-6))
    for _ in range(5):  # the first whole number of periods that keeps a margin ≥ 0
        res = flip_ocp.solve(
            params, motor, np.radians(axis), n_flips, "reserve", MARGIN, steps * TS
        )
        if res.success and -res.objective >= 0.0:
            break
        steps += 1
    else:
        raise InfeasiblePlan(
            f"no {n_flips}-turn flip about {axis:g}° within 5 periods of the minimum time "
            f"{sol.duration:.3f} s (IPOPT {res.status})"
        )
    _write(path, key, {"duration": np.array(steps * TS)})
    return steps * TS


def shortest_duration(
    axis: str | float = "x",
    n_flips: int = 1,
    params: QuadrotorParams | None = None,
    plant: str = "full",
) -> float:
    """The shortest duration a plan can have, s: the minimum-time flip that ends at rest,
    level, at the start altitude and with the rotors at hover speed, over the whole rotor
    range, rounded up to whole control periods. (Solved once per vehicle, then cached.)"""
    angle = _check(axis, n_flips, plant, OBJECTIVE, params)
    return _shortest(angle, int(n_flips), params or QuadrotorParams(), plant)


#: The plans of this process, newest last, at most :data:`PLANS_KEPT` (a bank is planned once).
_PLANS: collections.OrderedDict[PlanRequest, FlipPlan] = collections.OrderedDict()
PLANS_KEPT = 1024


#: Plans this process found infeasible: request → the reason (not solved again).
_INFEASIBLE: dict[PlanRequest, str] = {}


def clear_plans() -> None:
    """Forget the plans of this process, and its infeasible ones (the disk cache stays)."""
    _PLANS.clear()
    _INFEASIBLE.clear()


def _remember(key: PlanRequest, plan: FlipPlan) -> FlipPlan:
    _PLANS[key] = plan
    _PLANS.move_to_end(key)
    while len(_PLANS) > PLANS_KEPT:
        _PLANS.popitem(last=False)
    return plan


def _plan(key: PlanRequest) -> FlipPlan:
    cached = _PLANS.get(key)
    if cached is not None:
        _PLANS.move_to_end(key)
        return cached
    if key in _INFEASIBLE:
        raise InfeasiblePlan(_INFEASIBLE[key])
    try:
        return _remember(key, _solve_plan(key))
    except InfeasiblePlan as exc:
        _INFEASIBLE[key] = str(exc)
        raise


def _solve_plan(request: PlanRequest) -> FlipPlan:
    """The checked plan (commands from the disk cache, else solved)."""
    if request.objective == "time":
        r = request
        steps = round(_shortest(r.axis, r.n_flips, r.params, r.plant) / TS)
        request = dataclasses.replace(request, steps=steps, objective=OBJECTIVE)
    for use_cache in (True, False):  # a cached plan that fails the check is never trusted
        commands, margin, solve_time = _solve_commands(request, MARGIN, use_cache)
        plan = _tabulate(request, commands, margin, solve_time)
        if _ends_well(plan):
            return plan
    raise InfeasiblePlan(
        f"the {request.steps * TS:g} s plan does not end at rest when re-simulated: "
        f"{plan.end_error}"
    )


def _plan_many(requests: list[PlanRequest], progress: bool) -> None:
    """Plans of several durations of one flip not yet in this process, their commands
    re-simulated as one batch (:func:`simulate_many`); a plan that fails the check is left to
    :func:`_plan`."""
    from tqdm.auto import tqdm

    todo = [r for r in requests if r not in _PLANS and r not in _INFEASIBLE]
    if len(todo) < 2 or todo[0].objective == "time":
        return
    solved, kept = [], []
    for r in tqdm(todo, desc="planning flips", unit="plan", disable=not progress, leave=False):
        try:
            solved.append(_solve_commands(r))
            kept.append(r)
        except InfeasiblePlan as exc:
            _INFEASIBLE[r] = str(exc)
    if not kept:
        return
    sims = simulate_many([c for c, _, _ in solved], kept[0].params, kept[0].plant)
    for r, (commands, margin, solve_time), sim in zip(kept, solved, sims, strict=True):
        plan = _tabulate(r, commands, margin, solve_time, sim)
        if _ends_well(plan):
            _remember(r, plan)


def plan_flip(
    duration: float,
    axis: str | float = "x",
    n_flips: int = 1,
    params: QuadrotorParams | None = None,
    plant: str = "full",
    objective: str = OBJECTIVE,
) -> FlipPlan:
    """The planned flip of ``duration`` s (a whole number of control periods) about body
    ``axis`` ("x", "y", or degrees from x toward y) for the nominal vehicle ``params`` on
    ``plant``; ``objective="time"`` plans the shortest one (``duration`` is then ignored)."""
    angle = _check(axis, n_flips, plant, objective, params)
    params = params or QuadrotorParams()
    if objective == "time":
        return _plan(PlanRequest(0, angle, int(n_flips), params, plant, objective))
    steps = _checked_steps(duration, axis, angle, int(n_flips), params, plant)
    return _plan(PlanRequest(steps, angle, int(n_flips), params, plant, objective))


def _checked_steps(
    duration: float, axis: str | float, angle: float, n_flips: int, params: QuadrotorParams,
    plant: str,
) -> int:  # fmt: skip
    """``duration`` in control periods, refused unless whole and at least the shortest plan."""
    if not np.isfinite(duration):
        raise ValueError(f"flip_duration must be finite, got {duration!r}")
    steps = round(float(duration) / TS)
    if abs(steps * TS - duration) > 1e-9:
        nearest = max(steps, 1) * TS  # the nearest whole number of periods, at least one
        raise ValueError(
            f"a planned flip lasts a whole number of control periods ({TS} s): got "
            f"flip_duration={duration!r}, use {nearest:.2f}"
        )
    shortest = _shortest(angle, n_flips, params, plant)
    if steps * TS < shortest - 1e-9:
        raise ValueError(
            f"a planned {n_flips}-turn flip about {axis!r} needs flip_duration >= "
            f"{shortest:.2f} s on the {plant} plant (the shortest that ends at rest within "
            f"the rotor limits), got {duration!r}"
        )
    return steps


def plans_for(
    requests: Iterable[tuple[float, int, float]], params: QuadrotorParams, plant: str
) -> dict[tuple[float, int, float], FlipPlan]:
    """The plans of ``(axis in degrees, n_flips, duration)`` requests (checked as by
    :func:`plan_flip`); those this process has not flown yet are re-simulated together, one
    batch per axis and turns, as a batch of episodes first meets them."""
    requests = list(dict.fromkeys(requests))
    groups: dict[tuple[float, int], list[PlanRequest]] = {}
    for degrees, turns, duration in requests:
        key = PlanRequest(round(duration / TS), degrees, turns, params, plant)
        if key not in _PLANS and key not in _INFEASIBLE:
            groups.setdefault((degrees, turns), []).append(key)
    for group in groups.values():
        _plan_many(group, progress=False)
    return {r: plan_flip(r[2], r[0], r[1], params, plant) for r in requests}


def plan_bank(
    durations: Iterable[float],
    axis: str | float = "x",
    n_flips: int = 1,
    params: QuadrotorParams | None = None,
    plant: str = "full",
    objective: str = OBJECTIVE,
    progress: bool = True,
    skip_infeasible: bool = False,
) -> dict[float, FlipPlan]:
    """The plans of ``durations`` (whole numbers of control periods), solved once and
    cached (on disk and in this process), with a progress bar; with ``skip_infeasible`` a
    duration the solver finds no plan for is left out of the result instead of raising
    :class:`InfeasiblePlan`."""
    from tqdm.auto import tqdm

    wanted = [round(float(d), 6) for d in durations]
    angle = _check(axis, n_flips, plant, objective, params)
    vehicle = params or QuadrotorParams()
    if objective != "time":
        shortest = _shortest(angle, int(n_flips), vehicle, plant)
        grid = [
            round(d / TS)
            for d in wanted
            if np.isfinite(d) and d >= shortest - 1e-9 and abs(round(d / TS) * TS - d) <= 1e-9
        ]
        flip = PlanRequest(0, angle, int(n_flips), vehicle, plant, objective)
        _plan_many([flip.lasting(steps) for steps in grid], progress)
    out = {}
    for d in tqdm(wanted, desc="planning flips", unit="plan", disable=not progress, leave=False):
        try:
            out[d] = plan_flip(d, axis, n_flips, params, plant, objective)
        except InfeasiblePlan:
            if not skip_infeasible:
                raise
    return out


def feasible_durations(
    durations: Iterable[float],
    axis: str | float = "x",
    n_flips: int = 1,
    params: QuadrotorParams | None = None,
    plant: str = "full",
    progress: bool = True,
) -> list[float]:
    """Those of ``durations`` (whole numbers of control periods, from the shortest plan on)
    the solver finds a plan for: known by key from the cache or the shipped bank, solved (and
    cached) where unknown. Nothing is re-simulated here: each plan is re-simulated and checked
    when it is first flown (:func:`plan_flip`), so a known bank costs no solve and no
    simulation up front."""
    from tqdm.auto import tqdm

    angle = _check(axis, n_flips, plant, OBJECTIVE, params)
    vehicle = params or QuadrotorParams()
    found: dict[float, bool] = {}
    unknown = []
    for d in (round(float(d), 6) for d in durations):
        steps = _checked_steps(d, axis, angle, int(n_flips), vehicle, plant)
        request = PlanRequest(steps, angle, int(n_flips), vehicle, plant)
        key = request.cache_key()
        if _known(f"flip-{key}.npz"):
            found[d] = True
        elif _known(f"noplan-{key}.npz"):
            found[d] = False
        else:
            found[d] = False
            unknown.append((d, request))
    # the progress bar only for what must be solved (a known bank shows none)
    for d, request in tqdm(
        unknown, desc="planning flips", unit="plan", disable=not (progress and unknown), leave=False
    ):
        try:
            _solve_commands(request)
        except InfeasiblePlan:
            continue
        found[d] = True
    return [d for d, ok in found.items() if ok]


def grid_durations(low: float, high: float, step: float = TS) -> np.ndarray:
    """Durations from ``low`` to ``high`` (whole numbers of control periods), ``step`` s apart
    (a whole number of periods), s."""
    every = round(step / TS)
    if every < 1 or abs(every * TS - step) > 1e-9:
        raise ValueError(f"a duration step is a whole number of {TS} s periods, got {step!r}")
    first, last = int(np.ceil(low / TS - 1e-9)), int(np.floor(high / TS + 1e-9))
    return np.arange(first, last + 1, every) * TS
