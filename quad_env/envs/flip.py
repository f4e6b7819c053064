"""quad_env/Flip-v1: the paper's test 2, hover at 2.5 m and n full turns about body x or y."""

from __future__ import annotations

import logging
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from quad_env.envs.base import QuadrotorEnv, env_doc
from quad_env.envs.vector import VectorEntryPoint
from quad_env.infra.checks import check_number, check_range
from quad_env.planning.planner import (
    InfeasiblePlan,
    feasible_durations,
    grid_durations,
    plan_bank,
    plans_for,
)
from quad_env.planning.references import (
    FLIP_AXES,
    PAPER_ALTITUDE,
    axis_degrees,
    axis_unit,
    flip_reference,
    pack_reference,
)
from quad_env.sim.dynamics import hover_state
from quad_env.sim.params import TS, QuadrotorParams, coerce_params
from quad_env.sim.plant import RATE_LIMIT
from quad_env.sim.rotations import body_z_axis, quat_to_matrix

#: Flip references: the paper's (altitude set point held) or planned
#: (:mod:`quad_env.planning.planner`).
REFERENCES = ("paper", "planned")
#: How a range of flip durations is drawn (``FlipTask(draw=)``): uniformly in the duration, or
#: in the mean rate 2πn/T.
DURATION_DRAWS = ("duration", "rate")

#: Time given after the flip to settle, s (sets the registered episode length with the defaults).
SETTLE_TIME = 1.5

#: Peak of the minimum-jerk rate profile over its mean: max s'(τ) = 15/8.
PEAK_RATE_FACTOR = 1.875


#: Columns of a flip episode's task parameters, in order.
TASK_PARAMS = ("axis", "n_flips", "flip_start", "flip_duration", "altitude")
AXIS, N_FLIPS, FLIP_START, FLIP_DURATION, ALTITUDE = range(len(TASK_PARAMS))


def _rows(row: np.ndarray, n: int) -> np.ndarray:
    """n copies of ``row`` (k,) as a fresh (n, k) array."""
    return row[None].repeat(n, axis=0)


class FlipTask:
    """A smooth 2π·n rotation of the reference about one body axis, altitude held.

    Task parameters per episode: (axis in degrees from body x toward body y, n_flips,
    flip_start, flip_duration, altitude).
    ``axis="random"`` (x or y) or a tuple of axis choices (e.g. ``(0, 45, …, 315)`` degrees),
    a ``(low, high)`` flip_duration or a tuple of n_flips choices draw that parameter per
    episode from the env's random generator (for training on a task mix). ``draw`` says how a
    duration range is drawn: ``"duration"``, uniformly in the duration; ``"rate"``, uniformly in
    the flip's mean rate 2πn/T (density ∝ 1/T², so a mix sees its fast, near-limit flips as
    often as its slow ones per unit of rate).
    """

    option_keys: tuple[str, ...] = ("axis", "n_flips", "flip_start", "flip_duration")

    def __init__(
        self,
        axis: str | float | Sequence[str | float],
        n_flips: int | tuple[int, ...],
        flip_start: float,
        flip_duration: float | tuple[float, float],
        altitude: float,
        reference: str = "paper",
        plant: str = "full",
        params: QuadrotorParams | None = None,
        duration_step: float = TS,
        warn_infeasible: bool = True,
        draw: str = "duration",
    ) -> None:
        if reference not in REFERENCES:
            raise ValueError(f"reference must be one of {list(REFERENCES)}, got {reference!r}")
        if draw not in DURATION_DRAWS:
            raise ValueError(
                f"draw must be one of {list(DURATION_DRAWS)} (how a flip_duration range is "
                f"drawn), got {draw!r}"
            )
        self.draw = draw
        duration_step = check_number("duration_step", duration_step, TS, 20, unit="s")
        self.kind = reference
        self.plant = plant
        if isinstance(axis, (tuple, list)):
            if not axis:
                raise ValueError("axis as choices needs at least one axis, e.g. (0, 45, 90)")
            self.axis_choices = list(axis)
        else:
            self.axis_choices = sorted(FLIP_AXES) if axis == "random" else [axis]
        self.flip_choices = list(n_flips) if isinstance(n_flips, (tuple, list)) else [n_flips]
        self.duration_range = check_range("flip_duration", flip_duration, 0.05, 20, unit="s")
        if not self.flip_choices:
            raise ValueError("n_flips needs at least one value")
        for ax in self.axis_choices:
            for n in self.flip_choices:
                for d in self.duration_range:
                    self.check(ax, n, flip_start, d, altitude)
        if reference == "planned":
            if abs(round(flip_start / TS) * TS - flip_start) > 1e-9:
                raise ValueError(
                    "a planned flip starts on a control step: flip_start must be a whole "
                    f"number of {TS} s periods, got {flip_start!r}"
                )
            low, high = self.duration_range
            durations = grid_durations(low, high, duration_step) if low < high else np.array([low])
            if durations.size == 0:
                raise ValueError(f"no whole number of {TS} s periods in {self.duration_range}")
            keep = np.ones(durations.size, dtype=bool)
            for ax in self.axis_choices:
                for n in self.flip_choices:
                    # fails early (with the shortest duration possible). One duration is
                    # planned and checked now; a range is known by key (cache or shipped
                    # bank) or solved, once for every duration it can draw, leaving out those
                    # the solver finds no plan for; each is re-simulated when first flown
                    if durations.size == 1:
                        found = list(plan_bank(durations, ax, n, params, plant, progress=False))
                    else:
                        found = feasible_durations(durations, ax, n, params, plant)
                    keep &= np.isin(np.round(durations, 6), found)
            if not keep.any():
                raise InfeasiblePlan(f"no planned flip of any duration in {self.duration_range}")
            if not keep.all():
                left_out = (
                    f"no plan for the flip durations {np.round(durations[~keep], 2).tolist()} s "
                    f"(axis {axis!r}, n_flips {n_flips!r}); they are left out of the draw"
                )
                if warn_infeasible:
                    warnings.warn(left_out, stacklevel=3)
                else:
                    logging.getLogger(__name__).info(left_out)
            self.duration_grid = durations[keep]
        self.flip_start, self.altitude = flip_start, altitude
        self._starts: dict[QuadrotorParams, np.ndarray] = {}
        fixed = len(self.axis_choices) == len(self.flip_choices) == 1
        low, high = self.duration_range
        self._fixed = (
            self.check(self.axis_choices[0], self.flip_choices[0], flip_start, low, altitude)
            if fixed and low == high
            else None
        )
        self.random = self._fixed is None

    @property
    def longest(self) -> float:
        """Latest end of a flip, s."""
        return self.flip_start + self.duration_range[1]

    @staticmethod
    def check(
        axis: str | float, n_flips: int, flip_start: float, flip_duration: float, altitude: float
    ) -> np.ndarray:
        """Validated task parameters as a row (5,)."""
        try:
            degrees = axis_degrees(axis)
        except ValueError as exc:
            raise ValueError(f"{exc} (or 'random' at construction)") from None
        if isinstance(n_flips, bool) or not isinstance(n_flips, (int, np.integer)) or n_flips < 1:
            raise ValueError(f"n_flips must be an integer >= 1, got {n_flips!r}")
        flip_duration = check_number("flip_duration", flip_duration, 0.05, 20, unit="s")
        flip_start = check_number("flip_start", flip_start, 0, 60, unit="s")
        altitude = check_number("altitude", altitude, 0, 50, low_open=True, unit="m")
        peak = PEAK_RATE_FACTOR * 2 * np.pi * n_flips / flip_duration
        if peak >= RATE_LIMIT:
            most = int(RATE_LIMIT * flip_duration / (PEAK_RATE_FACTOR * 2 * np.pi))
            raise ValueError(
                f"n_flips={n_flips} in flip_duration={flip_duration:g} s asks for a peak rate of "
                f"{peak:.4g} rad/s, at or above the {RATE_LIMIT:g} rad/s at which an episode ends "
                f"as diverged; use at most {most} turns in {flip_duration:g} s or a longer "
                "flip_duration"
            )
        return np.array([degrees, n_flips, flip_start, flip_duration, altitude], dtype=float)

    def sample(
        self, rngs: Sequence[np.random.Generator], params: QuadrotorParams, options: dict[str, Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        n = len(rngs)
        low, high = self.duration_range
        fixed = len(self.axis_choices) == len(self.flip_choices) == 1 and low == high
        if fixed and not options:  # nothing to draw: the row validated at construction
            row = (
                self.check(
                    self.axis_choices[0], self.flip_choices[0], self.flip_start, low, self.altitude
                )
                if self._fixed is None
                else self._fixed
            )
            self._fixed = row
            return _rows(self._start(params), n), _rows(row, n)
        rows = np.empty((n, len(TASK_PARAMS)))
        for i, rng in enumerate(rngs):  # drawn only where a parameter is random

            def pick(choices: list, rng: np.random.Generator = rng) -> Any:
                return choices[int(rng.integers(len(choices)))] if len(choices) > 1 else choices[0]

            drawn: dict[str, Any] = {
                "axis": pick(self.axis_choices),
                "n_flips": pick(self.flip_choices),
                "flip_start": self.flip_start,
                "flip_duration": self._draw_duration(rng) if low < high else low,
                "altitude": self.altitude,
            }
            rows[i] = self.check(**{**drawn, **options})
        return _rows(self._start(params), n), rows

    def episode_end(self, task_params: np.ndarray) -> float:
        """When the reference stops moving (the flip's end), s, for a row of task parameters."""
        row = np.asarray(task_params).reshape(-1)
        return float(row[FLIP_START] + row[FLIP_DURATION])

    def _draw_duration(self, rng: np.random.Generator) -> float:
        """Uniform on [low, high]; for planned flips, uniform on the durations planned in
        advance (every ``duration_step`` from low). With ``draw="rate"``, uniform in 1/T
        instead: T = 1/U(1/high, 1/low), and each planned duration T_i with probability
        ∝ 1/T_i² (the same density over the grid's equal steps)."""
        low, high = self.duration_range
        if self.kind == "planned":
            grid = self.duration_grid
            if self.draw == "rate":
                weights = grid**-2.0
                return float(grid[int(rng.choice(grid.size, p=weights / weights.sum()))])
            return float(grid[int(rng.integers(grid.size))])
        if self.draw == "rate":
            return float(1.0 / rng.uniform(1.0 / high, 1.0 / low))
        return float(rng.uniform(low, high))

    def _start(self, params: QuadrotorParams) -> np.ndarray:
        """Level hover at the set point of the vehicle ``params`` (cached: params are frozen)."""
        state = self._starts.get(params)
        if state is None:
            state = self._starts[params] = hover_state(params, self.altitude)
        return state

    def reference(
        self, t: np.ndarray, task_params: np.ndarray, params: QuadrotorParams
    ) -> np.ndarray:
        tp = task_params
        if self.kind == "paper":
            return flip_reference(
                t,
                params,
                axis=tp[:, AXIS],
                n_flips=tp[:, N_FLIPS],
                flip_start=tp[:, FLIP_START],
                flip_duration=tp[:, FLIP_DURATION],
                altitude=tp[:, ALTITUDE],
            )
        return planned_reference(t, tp, params, self.plant)


def planned_reference(
    t: np.ndarray, task_params: np.ndarray, params: QuadrotorParams, plant: str = "full"
) -> np.ndarray:
    """References of :func:`quad_env.planning.planner.plan_flip` for ``plant``: hover, the plan,
    hover again.

    The thrust feed-forward is m g in hover and the plan's thrust during the flip.
    """
    n = t.shape[0]
    q = np.zeros((n, 4))
    q[:, 0] = 1.0
    omega, domega = np.zeros((n, 3)), np.zeros((n, 3))
    z = task_params[:, ALTITUDE].copy()
    vz, az = np.zeros(n), np.zeros(n)
    thrust = np.full(n, params.mass * params.g)
    keys = task_params[:, [AXIS, N_FLIPS, FLIP_DURATION]]
    flights = []
    for key in np.unique(keys, axis=0):
        rows = np.flatnonzero(np.all(keys == key, axis=1))
        request = (float(key[0]), int(key[1]), float(key[2]))
        tau = t[rows] - task_params[rows, FLIP_START]
        during = rows[(tau >= 0.0) & (tau <= request[2])]
        if during.size:
            flights.append((request, during))
    plans = plans_for((request for request, _ in flights), params, plant)
    for request, during in flights:
        plan = plans[request]
        p = plan.sample(t[during] - task_params[during, FLIP_START])
        q[during], omega[during], domega[during] = p["q"], p["omega"], p["domega"]
        z[during] += p["z"]
        vz[during], az[during], thrust[during] = p["vz"], p["az"], p["thrust"]
    return pack_reference(q, omega, domega, params, z, vz, az, thrust)


class FlipEnv(QuadrotorEnv):
    """Hover, then ``n_flips`` full turns of the reference about body x or y (paper test 2)."""

    def __init__(
        self,
        *,
        axis: str | float | Sequence[str | float] = "x",
        n_flips: int | tuple[int, ...] = 1,
        flip_duration: float | tuple[float, float] = 1.0,
        flip_start: float = 0.5,
        altitude: float = PAPER_ALTITUDE,
        reference: str = "paper",
        duration_step: float = TS,
        **kwargs: Any,
    ) -> None:
        task = FlipTask(
            axis,
            n_flips,
            flip_start,
            flip_duration,
            altitude,
            reference,
            kwargs.get("plant", "full"),
            coerce_params(kwargs.get("params")),
            duration_step,
        )
        self.horizon = task.longest + SETTLE_TIME
        super().__init__(task, **kwargs)

    def check_time_limit(self, max_episode_steps: int | None) -> None:
        task: FlipTask = self.task  # type: ignore[assignment]
        if max_episode_steps is not None and task.longest > max_episode_steps * TS + 1e-9:
            need = int(np.ceil((task.longest + SETTLE_TIME) / TS))
            raise ValueError(
                f"the flip ends at flip_start + flip_duration = {task.longest:g} s, after the "
                f"episode's time limit of {max_episode_steps * TS:g} s (max_episode_steps="
                f"{max_episode_steps}); pass max_episode_steps >= {need} (the flip and "
                f"{SETTLE_TIME:g} s to settle)"
            )


FlipEnv.__doc__ = env_doc(
    FlipEnv.__doc__ or "",
    description="""
    The paper's second test: "a single flip about the x-axis. The pitch and yaw angle are
    driven to zeros while the roll angle was tracking a rotating trajectory", with the
    altitude held at 2.5 m. The reference angle is ``θ(t) = 2π n s((t − t0)/T)`` with the
    minimum-jerk profile ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵``, so the desired rate and angular
    acceleration (in the observation as feed-forward) start and end at zero. The peak desired
    rate is 1.875 · 2π n / T (11.8 rad/s for the default 1 s flip) and must stay below the
    100 rad/s at which an episode ends as diverged. The altitude set point stays fixed (the
    paper's reference), so following the flip costs altitude; no thrust feed-forward is given.

    ``reference="planned"`` follows instead the manoeuvre of ``quad_env.planning.planner.plan_flip``
    — the optimal-control plan of the nominal vehicle on the env's plant (smallest altitude
    band, ends at rest and level where it started, rotors within 5 % of their limits when the
    duration allows) — with its own attitude, rates, angular acceleration, altitude,
    vertical velocity and acceleration, thrust and torque feed-forward. Its ``flip_start``
    and ``flip_duration`` are whole numbers of control periods; a duration range draws from
    those and is planned once, in advance, for every duration in it (cached on disk).

    A flip is complete when the body z axis has passed through inverted and come back level
    (``quad_env.envs.flip.flip_completed``): the integrated rate alone can be fooled by coning.
""",
    starting_state="""
    Level hover at rest at the altitude set point, rotors at the nominal vehicle's hover speed.
""",
    arguments="""
    | keyword | default | meaning |
    |---------|---------|---------|
    | axis | "x" | "x" (roll), "y" (pitch), degrees from body x toward y, "random" (x or y), |
    |      |     | or a tuple of those, one drawn per episode (e.g. every 45°: any axis) |
    | n_flips | 1 | number of full turns (a tuple: drawn per episode from it) |
    | flip_duration | 1.0 | T, s, time for all n turns (a (low, high) tuple: uniform) |
    | flip_start | 0.5 | t0, s |
    | altitude | 2.5 | altitude set point, m |
    | reference | "paper" | "paper" or "planned" (see Description) |
    | duration_step | 0.01 | planned, with a duration range: durations this far apart, s |

    ``reset(options=...)`` accepts ``axis``, ``n_flips``, ``flip_start`` and ``flip_duration``
    for one episode. Registered with ``max_episode_steps=300`` (3 s: 0.5 s hover, 1 s flip,
    1.5 s to settle); a longer flip needs a longer limit (``gym.make(..., max_episode_steps=N)``;
    the vector env refuses a limit that cuts the flip off).
""",
    history="""
    * v1: reward re-weighted so flipping beats hovering (√(θ/π) attitude term, see Rewards);
      ``params`` is the nominal vehicle and ``randomize`` draws the true one; ``info["vehicle"]``;
      the vector env returns what ``SyncVectorEnv`` returns.
    * v0: initial version.
""",
)

#: ``vector_entry_point`` of the registration.
make_vector = VectorEntryPoint(FlipEnv)


def flip_turns(quats: np.ndarray, axis: str | float = "x") -> float:
    """Full turns made about the flip axis (``"x"``, ``"y"`` or degrees from x toward y,
    fixed in the world at its start attitude), from an attitude trajectory (T, 4).

    The body axis perpendicular to the flip axis in the body x–y plane (body y for a roll,
    −x for a pitch) is followed in the plane of the rotation and its angle unwrapped; a
    coning motion that only integrates to 2π in body rates does not count.
    """
    n = axis_unit(axis_degrees(axis))
    across = np.array([-n[1], n[0], 0.0])
    rot = quat_to_matrix(np.asarray(quats, dtype=float))
    followed = rot @ across  # (T, 3): the body's across axis in the world
    ang = np.arctan2(followed[:, 2], followed @ across)
    turned = np.unwrap(ang)
    return float((turned[-1] - turned[0]) / (2 * np.pi))


def flip_completed(
    quats: np.ndarray,
    axis: str | float = "x",
    n_flips: int = 1,
    final_tolerance_deg: float = 5.0,
) -> bool:
    """Whether the trajectory made ``n_flips`` turns about ``axis`` (±¼), went through
    inverted, and ended with its thrust axis within ``final_tolerance_deg`` of vertical."""
    quats = np.asarray(quats, dtype=float)
    inverted = body_z_axis(quats)[:, 2].min() < -0.9
    turns = flip_turns(quats, axis)
    tilt = np.degrees(np.arccos(np.clip(body_z_axis(quats[-1])[2], -1, 1)))
    return bool(inverted and abs(turns - n_flips) < 0.25 and tilt <= final_tolerance_deg)
