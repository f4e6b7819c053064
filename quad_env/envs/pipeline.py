"""The one step pipeline of n quadrotors: episode draws, references, sensors, disturbances, plant.

Both Gymnasium faces are views of a :class:`Pipeline`: :class:`quad_env.envs.base.QuadrotorEnv` is
a batch of one and :class:`quad_env.envs.vector.QuadrotorVectorEnv` a batch of ``num_envs``. The
pipeline owns every array it steps; each env adds only its API (checks, info, autoreset).
Each row draws from its own generator (the env passes them in, indexed by row), so a row of
the batch sees what a single env with the same seed sees.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from quad_env.disturbances.batch import Disturbances
from quad_env.disturbances.faults import FAULT_KEYS, FaultModel, faulty_rows
from quad_env.disturbances.kicks import KickModel
from quad_env.disturbances.randomization import VEHICLE_KEYS, vehicle_info, vehicle_row
from quad_env.disturbances.wind import WindModel
from quad_env.envs.config import PlantConfig
from quad_env.envs.task import Task, check_state
from quad_env.sim import _kernel
from quad_env.sim.observation import REF_DIM
from quad_env.sim.params import TS, QuadrotorParams
from quad_env.sim.plant import PlantBatch
from quad_env.sim.reward import RewardWeights
from quad_env.sim.sensors import SensorModel, Sensors

#: Reference entries (rows × steps) computed at a time past the tabulated horizon, so that
#: memory stays bounded however long an episode runs (1000 steps for a single env).
REFERENCE_CHUNK = 1000
#: Positions kept per row for rendering the recent path.
TRAIL = 300


@dataclass(frozen=True)
class Episodes:
    """The draws that start one episode in each of n rows (the same for one env or many)."""

    states: np.ndarray
    """Initial plant states (n, 17)."""
    task_params: np.ndarray
    """The task's parameters of each episode (n, k)."""
    vehicles: tuple[QuadrotorParams, ...]
    """The true vehicle of each row (the nominal one without ``randomize``)."""
    gyro_noise_std: np.ndarray
    """Std of each row's gyro noise, rad/s (n,)."""

    def info(self, j: int) -> dict[str, float]:
        """``info["vehicle"]`` of row j's reset."""
        return vehicle_info(self.vehicles[j], float(self.gyro_noise_std[j]))

    def info_table(self) -> np.ndarray:
        """Every row's :meth:`info` values, one column per row in the order of
        ``VEHICLE_KEYS`` (len(VEHICLE_KEYS), n)."""
        n = len(self.vehicles)
        std = self.gyro_noise_std
        if all(v is self.vehicles[0] for v in self.vehicles) and bool(np.all(std == std[0])):
            row = vehicle_row(self.vehicles[0], float(std[0]))
            return np.repeat(row[:, None], n, axis=1)
        table = np.empty((len(VEHICLE_KEYS), n))
        for j, (v, s) in enumerate(zip(self.vehicles, std.tolist(), strict=True)):
            table[:, j] = vehicle_row(v, s)
        return table


def draw_episodes(
    rngs: Sequence[np.random.Generator],
    task: Task,
    config: PlantConfig,
    options: dict[str, Any],
    states: np.ndarray | None = None,
) -> Episodes:
    """One episode per generator, drawn in batch: each generator gives the task's draws, then
    the true vehicle's, in a fixed order.

    ``options`` are checked reset options without ``"state"``; ``states`` (n, 17), checked,
    replace the sampled initial states.
    """
    n = len(rngs)
    drawn, task_params = task.sample(rngs, config.params, options)
    std = np.full(n, config.gyro_noise_std)
    vehicles: tuple[QuadrotorParams, ...] = (config.params,) * n
    if config.randomize is not None:
        pairs = [config.randomize.draw(rng, config.params, config.gyro_noise_std) for rng in rngs]
        vehicles = tuple(v for v, _ in pairs)
        std = np.array([s for _, s in pairs])
    return Episodes(drawn if states is None else states, task_params, vehicles, std)


class Pipeline:
    """n quadrotors on one task: plant, sensors, disturbances, references and step counters.

    :meth:`reset_rows` starts episodes in some rows, :meth:`step` advances every row by one
    control step (the env decides which rows' results count). ``max_steps`` (the time limit,
    None: none) lengthens the tabulated reference to cover it.
    """

    def __init__(
        self,
        n: int,
        task: Task,
        config: PlantConfig,
        weights: RewardWeights,
        max_attitude_error: float | None,
        sensors: SensorModel | None,
        wind: WindModel | None,
        kicks: KickModel | None,
        horizon: float,
        render: bool = False,
        faults: FaultModel | None = None,
    ) -> None:
        self.n = n
        self.task = task
        self.config = config
        self.horizon = horizon
        self.max_steps: int | None = None
        self.disturbances = Disturbances(n, wind, kicks, config.physics_substeps)
        self.plant = PlantBatch(n, config, weights, max_attitude_error, self.disturbances)
        self.sensors = Sensors(n, sensors, config.params.hover_action)
        self.k = np.zeros(n, dtype=np.int64)
        """Control steps since each row's reset."""
        self.task_params = np.zeros((n, 0))
        """Each row's task parameters (n, k)."""
        self.refs = np.zeros((n, REF_DIM))
        """Each row's reference now (replaced, never written in place, once it was handed out
        by :meth:`hand_out_refs`; for a batch of one a view of the reference table: copy it
        before handing it out)."""
        self._refs_own = False  # refs is this step's own array, not yet handed out
        self.vehicles: list[QuadrotorParams] = [config.params] * n
        self.vehicle_table = np.zeros((len(VEHICLE_KEYS), n))
        """``info["vehicle"]`` of every row, a column each (replaced at every reset)."""
        self._nominal_table = False  # every row holds the nominal vehicle (and stays so)
        #: The reference does not change with time (one tabulated step serves every step).
        self.steady = bool(getattr(task, "steady", False))
        self._shared_table: np.ndarray | None = None  # (steps, REF_DIM) while rows agree
        self._shared_row = np.zeros(0)
        self._shared_bytes = b""
        self._tables: np.ndarray | None = None  # (n, steps, REF_DIM) once rows differ
        self._extra: tuple[int, np.ndarray] | None = None  # a chunk past the table (shared)
        self._render = render
        self.trails: list[list[np.ndarray]] = [[] for _ in range(n)]
        self.faults = faults if faults is not None and faults.active else None
        """The faults drawn per episode (None: none)."""
        self.fault_table = np.zeros((len(FAULT_KEYS), n))
        """``info["fault"]`` of every row, a column each (replaced at every reset)."""
        self._vehicle_rows = np.repeat(config.params.as_array()[None], n, axis=0)

    # -- references -------------------------------------------------------------------------
    def table_steps(self) -> int:
        """Steps of reference tabulated per episode: the horizon or the time limit, + 2."""
        if self.steady:
            return 1
        steps = round(self.horizon / TS) + 2
        if self.max_steps is not None:
            steps = max(steps, self.max_steps + 2)
        return steps

    def _tabulate(self, idx: np.ndarray, new: np.ndarray) -> None:
        """Keep one reference table for all rows while their task parameters agree, and one
        per row once they differ (until a reset of every row); ``idx`` are the rows whose
        parameters just changed, to ``new`` (one row each)."""
        tp, steps = self.task_params, self.table_steps()
        every = idx.size == self.n
        shared = self._shared_table
        width = self._shared_row.size
        if shared is not None and shared.shape[0] == steps and new.shape[1] == width:
            # the same bytes are the same values (the converse can fail, e.g. -0.0 and 0.0:
            # those take the comparison below)
            if np.ascontiguousarray(new, float).tobytes() == self._shared_bytes * idx.size:
                return  # the new episodes have the shared table's parameters
            if bool(np.all(new == self._shared_row)):
                return
        per_row = self._tables is not None and self._tables.shape[1] == steps
        if (shared is not None or every or not per_row) and (
            tp.shape[1] == 0 or bool(np.all(tp == tp[:1]))
        ):
            self._shared_row = tp[0].copy()
            self._shared_bytes = self._shared_row.tobytes()
            self._shared_table = self.task.reference(
                np.arange(steps) * TS, np.repeat(tp[:1], steps, axis=0), self.config.params
            )
            self._extra = None
            return
        if shared is not None:
            self._shared_table = None
            idx = np.arange(self.n)  # every row needs its own table now
        if not per_row:
            self._tables = np.zeros((self.n, steps, REF_DIM))
            idx = np.arange(self.n)
        assert self._tables is not None
        if steps == 1:
            self._tables[idx, 0] = self.task.reference(
                np.zeros(idx.size), tp[idx], self.config.params
            )
            return
        t = np.tile(np.arange(steps) * TS, idx.size)
        table = self.task.reference(t, np.repeat(tp[idx], steps, axis=0), self.config.params)
        self._tables[idx] = table.reshape(idx.size, steps, REF_DIM)

    def _first_references(self, idx: np.ndarray) -> np.ndarray:
        """The references of the rows ``idx`` at step 0 (a new array), once tabulated."""
        table = self._shared_table
        if table is not None:
            return table[:1].repeat(idx.size, axis=0)
        return self.references(np.zeros(idx.size, dtype=np.int64), idx)

    def references(self, k: np.ndarray, idx: np.ndarray | None = None) -> np.ndarray:
        """Reference vectors (a new array) at steps ``k`` of the rows ``idx`` (all if None)."""
        table = self._shared_table
        if k.size == 1:  # one row (a batch of one, a single reset): no reduction
            row = self._shared_row_at(int(k[0]))
            if row is not None:
                return row.copy()
        if self.steady:  # one step per table: every row's reference now
            if table is None and self._tables is not None:
                return self._tables[:, 0].copy() if idx is None else self._tables[idx, 0]
            k = np.zeros_like(k)
        if table is not None:
            rows, within = _kernel.table_rows(table, k)
            return rows if within else self._chunk(k)
        if self._tables is not None and int(k.max()) < self._tables.shape[1]:
            return self._tables[np.arange(self.n) if idx is None else idx, k]
        tp = self.task_params if idx is None else self.task_params[idx]
        return self.task.reference(k * TS, tp, self.config.params)

    def _shared_row_at(self, k: int) -> np.ndarray | None:
        """The shared table's reference at step k as a (1, REF_DIM) view, or None when rows
        have their own tables or k lies past the shared one."""
        table = self._shared_table
        step = 0 if self.steady else k
        if table is None or step >= table.shape[0]:
            return None
        return table[step : step + 1]

    def _chunk(self, k: np.ndarray) -> np.ndarray:
        """Past the shared table: the shared reference a chunk of steps at a time (only the
        latest chunk kept, so memory stays bounded however long an episode runs)."""
        size = self._shared_table.shape[0]  # type: ignore[union-attr]
        length = max(1, REFERENCE_CHUNK // self.n)
        if k.size != 1 or length == 1:
            tp = np.repeat(self._shared_row[None], k.size, axis=0)
            return self.task.reference(k * TS, tp, self.config.params)
        start = int(k[0]) - (int(k[0]) - size) % length
        if self._extra is None or self._extra[0] != start:
            t = np.arange(start, start + length) * TS
            tp = np.repeat(self._shared_row[None], length, axis=0)
            self._extra = (start, self.task.reference(t, tp, self.config.params))
        return self._extra[1][k - start]

    @property
    def per_row(self) -> bool:
        """Whether :meth:`step` reads its ``rows`` (noise, latency, disturbances or trails are
        advanced only there); if not, any rows will do."""
        return not self.sensors.idle or self.disturbances.active or self._render

    def hand_out_refs(self) -> np.ndarray:
        """The references now, to go into an info: the array is not written in place again."""
        self._refs_own = False
        return self.refs

    # -- resets and steps -------------------------------------------------------------------
    def draw(
        self,
        rngs: list[np.random.Generator],
        idx: np.ndarray,
        options: dict[str, Any],
    ) -> Episodes:
        """The episodes of rows ``idx`` (checked ``options``, ``"state"`` (17,) or one per row
        of the whole batch, (n, 17)), drawn from their generators."""
        opts = dict(options)
        states = None
        if "state" in opts:
            rows = None if self.n == 1 else self.n  # one env: a state is (17,)
            states = check_state(opts.pop("state"), self.config.params, rows)[idx]
        return draw_episodes([rngs[i] for i in idx.tolist()], self.task, self.config, opts, states)

    def reset_rows(
        self, rngs: list[np.random.Generator], idx: np.ndarray, episodes: Episodes
    ) -> None:
        """Start ``episodes`` in rows ``idx``: state, vehicle, references, sensors, wind and
        kicks, and their first observation."""
        plant, sensors = self.plant, self.sensors
        tp = episodes.task_params
        if self.task_params.shape[1] != tp.shape[1]:
            self.task_params = np.zeros((self.n, tp.shape[1]))
        self.task_params[idx] = tp
        if self.config.randomize is not None:
            plant.set_vehicle(idx, list(episodes.vehicles))
        if self.config.randomize is not None or not self._nominal_table:
            table = self.vehicle_table.copy()  # replaced: earlier infos may hold views of it
            table[:, idx] = episodes.info_table()
            self.vehicle_table = table
            self._nominal_table = self.config.randomize is None and idx.size == self.n
            for j, i in enumerate(idx.tolist()):
                self.vehicles[i] = episodes.vehicles[j]
        self.k[idx] = 0
        self._tabulate(idx, tp)
        refs = self._first_references(idx)
        sensors.restart(idx, episodes.gyro_noise_std, rngs)
        plant.noise[idx] = 0.0
        sensors.rate_noise(rngs, plant.noise, idx, walk=False)
        plant.restart(idx, episodes.states, refs)
        sensors.observe(rngs, plant.obs, idx, reset=True)
        self.disturbances.restart(rngs, idx)
        if self.faults is not None:  # drawn last: the draws before them do not shift
            steps = self.max_steps if self.max_steps is not None else round(self.horizon / TS)
            drawn = self.faults.draw([rngs[i] for i in idx.tolist()], episodes.vehicles, steps * TS)
            table = self.fault_table.copy()  # replaced: earlier infos may hold views of it
            table[:, idx] = drawn
            self.fault_table = table
            self._vehicle_rows[idx] = [v.as_array() for v in episodes.vehicles]
            self._apply_faults()  # at t = 0 they change nothing the reset observed
        if not self._refs_own:  # the last info may hold the old array (or it is the table)
            self.refs = self.refs.copy()
            self._refs_own = True
        self.refs[idx] = refs
        if self._render:
            for i in idx.tolist():
                self.trails[i] = [plant.state[i, :3].copy()]

    def _apply_faults(self) -> None:
        """The plant's rows of the true vehicles under their faults at each row's time now."""
        self.plant.params = faulty_rows(self._vehicle_rows, self.fault_table, self.k * TS)

    def step(self, rngs: list[np.random.Generator], actions: np.ndarray, rows: np.ndarray) -> bool:
        """One control step of every row, ``actions`` (n, 4); noise, latency and disturbances
        advance in ``rows`` only (the others' results are discarded by the env). False, with
        nothing changed and nothing drawn, if an action is not finite."""
        sensors, disturbances = self.sensors, self.disturbances
        if not (sensors.idle and not disturbances.active) and not np.isfinite(actions).all():
            return False  # refused before anything random advances
        if self.n == 1:  # a batch of one (the single env): no array arithmetic on the counter
            one = int(self.k[0]) + 1
            refs = self._shared_row_at(one)  # a view: who hands it out copies it
            if refs is None:
                refs = self.references(np.array([one]))
        else:
            k_next = self.k + 1
            refs = self.references(k_next)
        if self.faults is not None:
            self._apply_faults()
        applied = actions
        if not sensors.idle:
            sensors.rate_noise(rngs, self.plant.noise, rows, walk=True)
            applied = sensors.delayed_actions(actions, rows)
        if disturbances.active:
            disturbances.step(rngs, rows)
        if not self.plant.step(applied, refs):
            return False  # the kernel refused it (no noise or disturbance was drawn)
        if not sensors.idle:
            sensors.observe(rngs, self.plant.obs, rows, reset=False)
        if self.n == 1:
            self.k[0] = one
        else:
            self.k = k_next
        self.refs = refs
        self._refs_own = self.n > 1  # (a new array; one row is a view of the table)
        if self._render:
            for i in rows.tolist():
                trail = self.trails[i]
                trail.append(self.plant.state[i, :3].copy())
                del trail[:-TRAIL]
        return True
