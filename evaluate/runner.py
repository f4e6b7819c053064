"""Running controllers on scenarios: each cell's seeded episodes flown together, in parallel."""

from __future__ import annotations

import multiprocessing as mp
import signal
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np

import controllers
import quad_env  # noqa: F401  (registers the ids)
from controllers.distributed import one_torch_thread
from controllers.rollout import Trajectory, rollout
from evaluate.metrics import episode_metrics
from evaluate.scenarios import SCENARIOS, Scenario
from quad_env import TS, QuadrotorParams
from quad_env.envs.flip import AXIS
from quad_env.planning.planner import InfeasiblePlan, physical_limits, shortest_duration

#: The shipped RL policies (controller name → run folder), found wherever the package is.
SHIPPED = {name: controllers.shipped_path(name) for name in controllers.SHIPPED}


@dataclass(frozen=True)
class Job:
    """One episode: which controller, scenario, seed and plant."""

    controller: str
    scenario: str
    seed: int
    plant: str


@dataclass(frozen=True)
class Cell:
    """Episodes of one (scenario, controller) flown together in one vector env."""

    controller: str
    scenario: str
    seeds: tuple[int, ...]
    plant: str

    def jobs(self) -> list[Job]:
        """Its episodes, in the order of ``seeds``."""
        return [Job(self.controller, self.scenario, s, self.plant) for s in self.seeds]


@dataclass
class Result:
    job: Job
    metrics: dict[str, float]
    trajectory: Trajectory | None
    """Kept for the first episode of each cell only (the figures use it); None otherwise."""


#: Most episodes flown in one batch (a cell of more is split; the duration search is not).
BATCH = 250


def make_cells(
    controllers: list[str], scenarios: list[str], plant: str, episodes: int | None
) -> list[Cell]:
    """The cells of a run: every (scenario, controller), its seeds 0 … N − 1 in batches."""
    out = []
    for s in scenarios:
        sc = SCENARIOS[s]
        n = episodes or sc.episodes
        size = n if sc.search_duration else BATCH
        for c in controllers:
            for lo in range(0, n, size):
                out.append(Cell(c, s, tuple(range(lo, min(n, lo + size))), plant))
    return out


_CACHE: dict[tuple[str, str, Any], Any] = {}


def _controller(name: str, plant: str, scenario: Scenario) -> Any:
    vehicle = scenario.vehicle
    key = (name, plant, vehicle)
    if key not in _CACHE:
        nominal = gym.make(scenario.env_id, plant=plant, params=vehicle)
        kwargs: dict[str, Any] = {"progress": False} if name == "tabulated" else {}
        ctrl = controllers.make(name, nominal, **kwargs)
        ctrl.predict(nominal.reset(seed=0)[0])  # compile / warm up outside the timed steps
        _CACHE[key] = ctrl
    return _CACHE[key]


def run_cell(cell: Cell) -> list[Result]:
    """The cell's episodes (for a duration search, those of the shortest completed duration)."""
    sc = SCENARIOS[cell.scenario]
    if sc.search_duration:
        return shortest_flip(cell, sc)
    return fly(cell, sc)


def fly(cell: Cell, sc: Scenario) -> list[Result]:
    """Every episode of the cell at once; the controller is given the nominal vehicle, the
    env maybe others."""
    env = gym.make_vec(
        sc.env_id,
        num_envs=len(cell.seeds),
        vectorization_mode="vector_entry_point",
        max_episode_steps=sc.episode_steps,
        **{**sc.env_kwargs, "plant": cell.plant},
    )
    ctrl = _controller(cell.controller, cell.plant, sc)
    starts = [sc.initial_state(seed) for seed in cell.seeds]
    states = None if sc.env_start else [s for s in starts if s is not None]
    trajectories = rollout(env, ctrl, cell.seeds, states)
    return [
        Result(job, episode_result(sc, cell.plant, tr), tr if i == 0 else None)
        for i, (job, tr) in enumerate(zip(cell.jobs(), trajectories, strict=True))
    ]


def episode_result(sc: Scenario, plant: str, tr: Trajectory) -> dict[str, float]:
    """The metrics of one episode of scenario ``sc``."""
    axis = sc.flip_axis
    if axis is not None and tr.task_params is not None and sc.draws_axis:
        axis = float(tr.task_params[AXIS])  # the axis this episode drew (x and y by name)
        axis = {0.0: "x", 90.0: "y"}.get(axis, axis)
    metrics = episode_metrics(tr, axis, sc.n_flips, sc.flip_end)
    if sc.flip_duration is not None:
        # the limit is the nominal vehicle's in still air (what the controllers are built
        # for), also where the env draws the true vehicle, a fault or wind
        paper = sc.vehicle == QuadrotorParams()
        axis, turns = axis or "x", sc.n_flips
        # the shared table (an independent computation) where it has the flip, else the planner
        limit = flip_limit(axis, plant, turns) if paper else float("nan")
        if not np.isfinite(limit):
            limit = vehicle_limit(axis, turns, sc.vehicle, plant)
        metrics["flip_duration_s"] = sc.flip_duration
        metrics["limit_s"] = limit
        metrics["duration_over_limit"] = sc.flip_duration / limit
        still = paper and "wind" not in sc.env_kwargs and "randomize" not in sc.env_kwargs
        metrics["limit_altitude_loss_m"] = (
            zero_loss_limit(axis, turns, sc.flip_duration) if still else float("nan")
        )
    return metrics


def _limits_row(axis: str | float, n_flips: int) -> dict:
    if axis not in ("x", "y"):  # the shared table has roll and pitch only
        return {}
    name = ("roll_x" if axis == "x" else "pitch_y") + ("" if n_flips == 1 else f"_{360 * n_flips}")
    return physical_limits().get(name, {})


def flip_limit(axis: str | float, plant: str, n_flips: int = 1) -> float:
    """Shortest physically possible flip of ``n_flips`` turns that ends at rest, s, for the
    paper's vehicle on ``plant`` (NaN where the shared table has no number)."""
    row = _limits_row(axis, n_flips)
    key = "motor_lag_0.02s_end_at_rest_s" if plant == "full" else "instant_rotors_end_at_rest_s"
    return float(row.get(key, float("nan")))


def vehicle_limit(axis: str | float, n_flips: int, vehicle: QuadrotorParams, plant: str) -> float:
    """The shortest flip of that vehicle and axis that ends at rest, s: the planner's
    minimum-time solve rounded up to whole control periods (solved on demand, then cached;
    NaN where the solver finds none)."""
    try:
        return shortest_duration(axis, n_flips, vehicle, plant)
    except InfeasiblePlan:
        return float("nan")


def zero_loss_limit(axis: str | float, n_flips: int, duration: float) -> float:
    """The least altitude loss physics needs for the flip, m: 0 where the shared table shows
    that no altitude need be lost (360° rolls from 0.3607 s on, 720° flips from their
    minimum time on), NaN where it gives no number."""
    if axis == "x" and n_flips == 1:
        return 0.0 if duration >= ZERO_LOSS_FROM else float("nan")
    if _limits_row(axis, n_flips).get("zero_loss_reachable_at_minimum_time"):
        return 0.0
    return float("nan")


#: Roll flips that end at rest need lose no altitude from this duration on (physical limit).
ZERO_LOSS_FROM = physical_limits()["roll_altitude_loss_end_at_rest"][
    "zero_loss_for_duration_at_least_s"
]


def shortest_flip(cell: Cell, sc: Scenario, upper: float = 1.5):
    """Search on the planned flip's duration, in whole control periods (exponential from the
    shortest, then bisection): the shortest one the controller completes on every seed of the
    cell (the episodes of that duration are returned), from the planner's shortest plan
    (:func:`quad_env.planning.planner.shortest_duration`, which ends at rest like the
    physical limit it is compared with) up to ``upper``.
    """
    axis, turns = sc.flip_axis or "x", sc.n_flips
    low = round(shortest_duration(axis, turns, sc.vehicle, cell.plant) / TS)
    high = max(round(upper / TS), low)

    def attempt(steps: int) -> list[Result]:
        # the trial's task on the cell's plant: a duration feasible only there (the ideal
        # plant's shortest flips) is planned there, also for the scenario's own timings
        kwargs = {**sc.env_kwargs, "flip_duration": round(steps * TS, 6), "plant": cell.plant}
        trial = replace(sc, env_kwargs=kwargs, search_duration=False)
        return fly(cell, trial)

    def completed(results: list[Result]) -> bool:
        return all(r.metrics["success"] for r in results)

    best = attempt(high)
    if not completed(best):  # not even the longest: no shortest flip to report
        for r in best:
            for key in ("shortest_flip_s", "flip_duration_s", "duration_over_limit"):
                r.metrics[key] = float("inf")
        return best
    first = attempt(low)
    if completed(first):
        best, high = first, low
    else:
        # exponential search up from the plan's shortest (controllers that complete a flip
        # complete it near there), then bisection of the last bracket
        step = 1
        while low + step < high:
            res = attempt(low + step)
            if completed(res):
                best, high = res, low + step
                break
            low += step
            step *= 2
        while high - low > 1:  # low fails, high completes
            mid = (low + high) // 2
            res = attempt(mid)
            if completed(res):
                best, high = res, mid
            else:
                low = mid
    for r in best:
        r.metrics["shortest_flip_s"] = round(high * TS, 6)
    return best


def quiet_worker() -> None:
    """A pool worker's signals: SIGTERM's default action (the pool ends its workers with it)
    and Ctrl-C ignored. A terminal sends Ctrl-C to the whole process group; only the main
    process turns it into an interrupt (and ends the pool): a worker that died of it would
    leave the pool waiting for its task."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _worker_start() -> None:
    """An episode worker: :func:`quiet_worker`, and one torch thread."""
    quiet_worker()
    one_torch_thread()


class Interrupted(Exception):
    """Ctrl-C during the episodes; ``results`` holds those that finished, in order."""

    def __init__(self, results: list[Result]) -> None:
        super().__init__(f"interrupted after {len(results)} episodes")
        self.results = results


#: Relative cost of one decision, for ordering the cells (the rest count 1).
DECISION_COST = {"tabulated": 10.0}


def cost(cell: Cell) -> float:
    """A rough cost of flying the cell: decisions × the controller's relative cost."""
    sc = SCENARIOS[cell.scenario]
    search = 9 if sc.search_duration else 1
    return len(cell.seeds) * sc.episode_steps * search * DECISION_COST.get(cell.controller, 1.0)


def run_cells(
    cells: list[Cell],
    workers: int = 1,
    progress: Callable[[Iterable[Result], int], Iterable[Result]] | None = None,
    backend: str = "local",
    ray_address: str | None = None,
) -> list[Result]:
    """Every cell's episodes, in the order of the cells; ``workers`` > 1 runs the cells in as
    many processes (the costliest first, so the workers finish together),
    ``backend="ray"`` as Ray tasks (see :mod:`controllers.distributed`).

    A KeyboardInterrupt becomes :class:`Interrupted` with the results finished so far.
    """
    total = sum(len(c.seeds) for c in cells)
    done: dict[int, list[Result]] = {}

    def batches() -> Iterable[tuple[int, list[Result]]]:
        if backend == "ray":
            from controllers.distributed import ray_map

            yield from enumerate(ray_map(run_cell, cells, ray_address))
        elif workers <= 1:
            yield from ((i, run_cell(c)) for i, c in enumerate(cells))
        else:
            order = sorted(range(len(cells)), key=lambda i: -cost(cells[i]))
            with mp.get_context("fork").Pool(workers, initializer=_worker_start) as pool:
                yield from pool.imap_unordered(_indexed, [(i, cells[i]) for i in order])

    def stream() -> Iterable[Result]:
        for i, batch in batches():
            done[i] = batch
            yield from batch

    try:
        for _ in progress(stream(), total) if progress else stream():
            pass
    except KeyboardInterrupt:
        raise Interrupted([r for i in sorted(done) for r in done[i]]) from None
    return [r for i in sorted(done) for r in done[i]]


def _indexed(item: tuple[int, Cell]) -> tuple[int, list[Result]]:
    return item[0], run_cell(item[1])
