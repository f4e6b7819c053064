"""quad_env/TaskMix-v1: each episode one task of a weighted mix of tracking, recovery and flips."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from quad_env.envs.attitude_tracking import TrackingTask
from quad_env.envs.base import QuadrotorEnv, env_doc
from quad_env.envs.flip import DURATION_DRAWS, SETTLE_TIME, FlipTask
from quad_env.envs.hover import HoverTask
from quad_env.envs.task import Task, standard_uniforms, uniform
from quad_env.envs.vector import VectorEntryPoint
from quad_env.infra.checks import check_number, check_range
from quad_env.planning.planner import shortest_duration
from quad_env.planning.references import PAPER_ALTITUDE
from quad_env.sim.dynamics import POS
from quad_env.sim.observation import REF_DIM, REF_LAYOUT
from quad_env.sim.params import TS, QuadrotorParams, coerce_params

#: Start of every flip of the mix, s (as in Flip-v1).
FLIP_START = 0.5
#: Longest flip of the mix, s.
LONGEST_FLIP = 1.5

#: Columns of the altitude in the plant state and in the reference vector.
Z, Z_REF = POS.start + 2, REF_LAYOUT.slices["z_ref"].start

#: The default mix: task name → probability of an episode (they add up to 1).
DEFAULT_WEIGHTS: dict[str, float] = {
    "tracking": 0.15,
    "paper-tracking": 0.05,
    "hover": 0.05,
    "recovery": 0.10,
    "paper-flip": 0.15,
    "paper-double-flip": 0.05,
    "planned-roll": 0.20,
    "planned-pitch": 0.10,
    "planned-double-roll": 0.10,
    "planned-double-pitch": 0.05,
}

#: Tasks outside the default mix (weight 0 unless ``weights`` names them): any-axis flips
#: and recovery from attitudes uniform on SO(3), along a reference or from a level one.
EXTRA_TASKS = ("planned-any-axis", "recovery-any", "tumble")
#: Every task of the mix, drawn or not by default.
TASKS = (*DEFAULT_WEIGHTS, *EXTRA_TASKS)
#: Axes of the any-axis flips, degrees from body x toward body y (every 45°).
ANY_AXIS = tuple(float(a) for a in range(0, 360, 45))

#: The tasks that plan nothing (``weights`` of these only: an env built in a moment).
UNPLANNED = tuple(name for name in TASKS if not name.startswith("planned"))

#: What each task of the mix is (the env's page lists it).
TASK_DOCS: dict[str, str] = {
    "tracking": "random sines: per axis A ∈ [0, 0.7] rad and φ ∈ [0, 2π), w ∈ [0.5, 2] rad/s",
    "paper-tracking": "paper test 1: roll, pitch, yaw 0.5 sin(t − i)",
    "hover": "level hover from up to 60° of tilt and 1 rad/s per axis",
    "recovery": "from any attitude (inverted included) and up to 3 rad/s per axis, the "
    "reference turning it level in 0.3–1 s",
    "paper-flip": "one turn about x or y along the paper's reference in 0.5–1.5 s",
    "paper-double-flip": "two turns about x or y along the paper's reference in 1–1.5 s",
    "planned-roll": "one planned roll, from the shortest plan the vehicle allows to 1.5 s",
    "planned-pitch": "one planned pitch, from the shortest plan to 1.5 s",
    "planned-double-roll": "two planned rolls, from the shortest plan to 1.5 s",
    "planned-double-pitch": "two planned pitches, from the shortest plan to 1.5 s",
    "planned-any-axis": "one planned flip about an axis drawn every 45° in the body x–y plane, "
    "from the slowest axis's shortest plan to 1.5 s",
    "recovery-any": "from an attitude uniform on SO(3) and up to 10 rad/s per axis, the "
    "reference turning it level in 0.3–1 s",
    "tumble": "from an attitude uniform on SO(3) and up to 10 rad/s per axis, the reference "
    "level from the start",
}


def shortest_planned(
    axes: Sequence[str | float], turns: int, params: QuadrotorParams, plant: str
) -> float:
    """The shortest duration a planned task of the mix draws, s: the shortest plan of its
    slowest axis (every axis flies every drawn duration)."""
    return max(shortest_duration(a, turns, params, plant) for a in axes)


def default_tasks(
    names: list[str],
    altitude: float,
    params: QuadrotorParams,
    plant: str,
    duration_step: float = TS,
    duration_draw: str = "duration",
) -> dict[str, Task]:
    """The tasks ``names`` of the default mix for the nominal vehicle ``params``, their flip
    durations drawn as ``duration_draw`` says (:class:`quad_env.envs.flip.FlipTask`'s
    ``draw``)."""

    def planned(axis: str | tuple[float, ...], turns: int) -> FlipTask:
        low = shortest_planned(axis if isinstance(axis, tuple) else (axis,), turns, params, plant)
        # the mix documents that a duration without a plan is left out: no warning for it
        return FlipTask(
            axis, turns, FLIP_START, (low, LONGEST_FLIP), altitude, "planned", plant, params,
            duration_step, warn_infeasible=False, draw=duration_draw,
        )  # fmt: skip

    builders: dict[str, Callable[[], Task]] = {
        "tracking": lambda: TrackingTask((0.0, 0.7), (0.5, 2.0), altitude, "random"),
        "paper-tracking": lambda: TrackingTask(0.5, 1.0, altitude),
        "hover": lambda: HoverTask(np.pi / 3, 1.0, altitude),
        "recovery": lambda: HoverTask(np.pi, 3.0, altitude, recovery_time=(0.3, 1.0)),
        "paper-flip": lambda: FlipTask(
            "random",
            1,
            FLIP_START,
            (0.5, LONGEST_FLIP),
            altitude,
            "paper",
            plant,
            params,
            draw=duration_draw,
        ),
        "paper-double-flip": lambda: FlipTask(
            "random",
            2,
            FLIP_START,
            (1.0, LONGEST_FLIP),
            altitude,
            "paper",
            plant,
            params,
            draw=duration_draw,
        ),
        "planned-roll": lambda: planned("x", 1),
        "planned-pitch": lambda: planned("y", 1),
        "planned-double-roll": lambda: planned("x", 2),
        "planned-double-pitch": lambda: planned("y", 2),
        "planned-any-axis": lambda: planned(ANY_AXIS, 1),
        "recovery-any": lambda: HoverTask(
            np.pi, 10.0, altitude, recovery_time=(0.3, 1.0), attitude="uniform"
        ),
        "tumble": lambda: HoverTask(np.pi, 10.0, altitude, attitude="uniform"),
    }
    return {name: builders[name]() for name in names}


def check_weights(weights: Any) -> dict[str, float]:
    """``weights`` (None: :data:`DEFAULT_WEIGHTS`) as task name → probability, normalised."""
    if weights is None:
        return dict(DEFAULT_WEIGHTS)
    if not isinstance(weights, dict) or not weights:
        raise ValueError(
            "weights must be a non-empty dict of task name → weight, e.g. "
            f"{{'planned-roll': 1.0, 'tracking': 1.0}}; tasks: {list(TASKS)}"
        )
    unknown = sorted(set(weights) - set(TASKS))
    if unknown:
        raise ValueError(f"unknown task(s) {unknown} in weights; tasks: {list(TASKS)}")
    checked = {k: check_number(f"weights[{k!r}]", v, 0.0) for k, v in weights.items()}
    total = sum(checked.values())
    if total <= 0.0:
        raise ValueError(f"weights must not all be zero, got {weights!r}")
    return {k: v / total for k, v in checked.items() if v > 0.0}


class MixTask:
    """Each episode one of several tasks, drawn with the given probabilities.

    Task parameters per episode: the index of the task in :attr:`names`, then that task's
    own parameters (zero-padded to the widest), then, with a ``lift`` range, how far above
    the tasks' own altitude the episode flies, m. ``reset(options={"task": name})`` picks it.

    A lift moves the start and the reference's altitude up by the same height: the plant
    does not depend on altitude (but for the ground), so the episode is the task's, higher.
    """

    option_keys: tuple[str, ...] = ("task",)
    random = True

    def __init__(
        self,
        tasks: dict[str, Task],
        weights: dict[str, float],
        params: QuadrotorParams,
        lift: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        self.names = list(tasks)
        self.tasks = [tasks[name] for name in self.names]
        self.probabilities = np.array([weights[name] for name in self.names], dtype=float)
        self.probabilities /= self.probabilities.sum()
        self._cdf = self.probabilities.cumsum()
        self._cdf /= self._cdf[-1]
        probe = np.random.default_rng(0)
        self.widths = [t.sample([probe], params, {})[1].shape[1] for t in self.tasks]
        self.width = 1 + max(self.widths)
        self.lift = lift
        if lift[1] > lift[0]:  # the lift's column, after the widest task's
            self.width += 1

    def sample(
        self, rngs: Sequence[np.random.Generator], params: QuadrotorParams, options: dict[str, Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        n = len(rngs)
        opts = dict(options)
        if "task" in opts:
            name = opts.pop("task")
            if name not in self.names:
                raise ValueError(f"options['task'] must be one of {self.names}, got {name!r}")
            kinds = np.full(n, self.names.index(name))
        else:  # what rng.choice(len(names), p=probabilities) draws, one uniform each
            kinds = self._cdf.searchsorted(standard_uniforms(rngs, 1)[:, 0], side="right")
        states, rows = np.empty((n, 17)), np.zeros((n, self.width))
        for k in np.unique(kinds).tolist():  # each task's episodes in one batch
            which = np.flatnonzero(kinds == k)
            state, tp = self.tasks[k].sample([rngs[i] for i in which.tolist()], params, opts)
            states[which], rows[which, 0], rows[which, 1 : 1 + tp.shape[1]] = state, k, tp
        if self.lift[1] > self.lift[0]:
            rows[:, -1] = uniform(*self.lift, standard_uniforms(rngs, 1)[:, 0])
            states[:, Z] += rows[:, -1]
        return states, rows

    def episode_end(self, task_params: np.ndarray) -> float:
        """When the episode's task stops its reference moving, s (0 for one that never
        does: tracking and hover are done by the time limit)."""
        _, task, own = self.split(np.asarray(task_params).reshape(-1))
        end = getattr(task, "episode_end", None)
        return float(end(own)) if end is not None else 0.0

    def split(self, row: np.ndarray) -> tuple[str, Task, np.ndarray]:
        """The task name, the task and its own parameters of one episode's row."""
        k = int(row[0])
        return self.names[k], self.tasks[k], np.asarray(row[1 : 1 + self.widths[k]])

    def reference(
        self, t: np.ndarray, task_params: np.ndarray, params: QuadrotorParams
    ) -> np.ndarray:
        out = np.empty((t.shape[0], REF_DIM))
        kinds = task_params[:, 0].astype(int)
        for k in np.unique(kinds):
            rows = np.flatnonzero(kinds == k)
            own = task_params[rows, 1 : 1 + self.widths[k]]
            out[rows] = self.tasks[k].reference(t[rows], own, params)
        if self.lift[1] > self.lift[0]:
            out[:, Z_REF] += task_params[:, -1]
        return out


class TaskMixEnv(QuadrotorEnv):
    """Each episode one task of a weighted mix: tracking, recovery, paper and planned flips."""

    horizon = FLIP_START + LONGEST_FLIP + SETTLE_TIME

    def __init__(
        self,
        *,
        weights: dict[str, float] | None = None,
        altitude: float | tuple[float, float] = PAPER_ALTITUDE,
        duration_step: float = TS,
        duration_draw: str = "duration",
        **kwargs: Any,
    ) -> None:
        chosen = check_weights(weights)
        if duration_draw not in DURATION_DRAWS:  # also for a mix without flips
            raise ValueError(
                f"duration_draw must be one of {list(DURATION_DRAWS)} (how flip durations are "
                f"drawn), got {duration_draw!r}"
            )
        low, high = check_range("altitude", altitude, 0, 50, unit="m")
        if low <= 0.0:
            raise ValueError(f"altitude must be above the ground (> 0 m), got {altitude!r}")
        params = coerce_params(kwargs.get("params"))
        plant = kwargs.get("plant", "full")
        tasks = default_tasks(list(chosen), low, params, plant, duration_step, duration_draw)
        super().__init__(MixTask(tasks, chosen, params, (0.0, high - low)), **kwargs)

    def check_time_limit(self, max_episode_steps: int | None) -> None:
        end = FLIP_START + LONGEST_FLIP
        if max_episode_steps is not None and end > max_episode_steps * TS + 1e-9:
            need = int(np.ceil((end + SETTLE_TIME) / TS))
            raise ValueError(
                f"the mix's longest flip ends at {end:g} s, after the episode's time limit of "
                f"{max_episode_steps * TS:g} s; pass max_episode_steps >= {need}"
            )


_TASK_TABLE = "\n".join(
    f"    | {name} | {DEFAULT_WEIGHTS.get(name, 0.0):g} | {doc} |"
    for name, doc in TASK_DOCS.items()
)

TaskMixEnv.__doc__ = env_doc(
    TaskMixEnv.__doc__ or "",
    description=f"""
    For training one policy on everything the evaluation tests. Each episode draws a task
    from the mix (``weights``, default below), then that task draws its own episode; the
    observation and reward are those of every task, so a policy cannot tell the tasks apart
    but by their references. Flips start at 0.5 s; planned flips are planned for the nominal
    vehicle ``params`` on the env's plant, once for every duration (cached on disk).

    | task | default weight | what |
    |------|---------------:|------|
{_TASK_TABLE}
""",
    starting_state="""
    That of the drawn task: level hover at the set point (tracking, flips), or tilted and
    spinning (hover, recovery).
""",
    arguments="""
    | keyword | default | meaning |
    |---------|---------|---------|
    | weights | None | task name → weight (normalised; None: the default mix) |
    | altitude | 2.5 | altitude set point, m (a (low, high) tuple: drawn per episode) |
    | duration_step | 0.01 | planned flips: the durations planned and drawn lie this far apart, s |
    | duration_draw | "duration" | flips: durations drawn uniformly, or ("rate") in the mean rate |

    ``duration_draw="rate"`` draws a flip's duration T uniformly in its mean rate 2πn/T
    (density ∝ 1/T²), so a policy trained on the mix meets the fast flips near the vehicle's
    limit as often per unit of rate as the slow ones (with the defaults, the shortest planned
    roll 13 times as often as the 1.5 s one).

    A task left out of ``weights`` or at 0 is never drawn. An ``altitude`` range flies each
    episode's task at an altitude drawn uniformly in it: start and reference move up
    together, the task is the same. A state given to ``reset(options={"state": s})`` is
    flown as given while the reference is still lifted by the drawn height: to start from a
    given state, use a single altitude. The planned flips of the paper's
    vehicle ship with the package (``quad_env.planning.planner.BANK_DIR``); for another
    nominal vehicle the first env plans every planned duration (about 380 with the defaults),
    then cached on disk. A duration the solver finds no plan for is left out of the draw.

    ``reset(options={"task": name})`` flies that task. ``env.unwrapped.task.split(row)``
    names the task of an episode's task-parameter row. Registered with
    ``max_episode_steps=350`` (3.5 s: 0.5 s hover, a flip of up to 1.5 s, 1.5 s to settle).
""",
    history="""
    * v1: initial version.
""",
)

#: ``vector_entry_point`` of the registration.
make_vector = VectorEntryPoint(TaskMixEnv)
