"""A native batched vector env: N quadrotors stepped by one compiled kernel call per step.

It returns what ``gym.make_vec(id, N, vectorization_mode="sync")`` returns for the same seeds,
options and actions — observations, rewards, flags and the info dicts with their ``_key``
masks — in every autoreset mode of Gymnasium 1.x, because each sub-env keeps its own random
generator (seeded as Gymnasium seeds sub-envs) and draws its episodes and noise through the
same code as the single env (:func:`quad_env.env.draw_episode`, :class:`GyroNoise`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from quad_env import _kernel
from quad_env.disturbances import Disturbances
from quad_env.env import Episode, QuadrotorEnv, draw_episode, late_message, late_rows
from quad_env.observation import REF_DIM, REF_LAYOUT
from quad_env.params import TS
from quad_env.plant import PlantBatch
from quad_env.randomization import VEHICLE_KEYS
from quad_env.reward import REWARD_KEYS
from quad_env.sensors import Sensors
from quad_env.task import check_options, check_state

_MODES = {m.value: m for m in AutoresetMode}
_REF = REF_LAYOUT.slices
#: Attributes get_attr reads per sub-env (the rest are the same for all).
_ROW_ATTRS = ("state", "vehicle", "wind", "time", "np_random", "np_random_seed")


def check_max_episode_steps(value: Any) -> int | None:
    """``None`` or -1 (no limit, as in ``gym.make``) or an integer ≥ 1; else ``ValueError``."""
    if value is None or (isinstance(value, (int, np.integer)) and value == -1):
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(
            f"max_episode_steps must be an integer >= 1, or -1/None for no time limit, "
            f"got {value!r}"
        )
    return int(value)


class QuadrotorVectorEnv(VectorEnv):
    """``num_envs`` copies of a task env on the same dynamics, stepped as one batch.

    Made by ``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point", **kwargs)``
    with the keyword arguments of the single env, ``max_episode_steps`` (-1 or None: no
    limit) and ``autoreset_mode`` (``"NextStep"``, Gymnasium's default, ``"SameStep"`` or
    ``"Disabled"``). ``reset(seed=...)`` takes an int (sub-env i gets seed + i), a list of
    seeds or None, and ``options={"reset_mask": mask}`` resets some sub-envs only;
    ``options["state"]`` may also be one state per sub-env (N, 17). With ``randomize`` each
    sub-env draws its own true vehicle. ``render_mode="rgb_array"`` renders every sub-env.
    """

    def __init__(
        self,
        env_class: type[QuadrotorEnv],
        num_envs: int,
        *,
        max_episode_steps: int | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        if (
            isinstance(num_envs, bool)
            or not isinstance(num_envs, (int, np.integer))
            or num_envs < 1
        ):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        mode = autoreset_mode.value if isinstance(autoreset_mode, AutoresetMode) else autoreset_mode
        if mode not in _MODES:
            raise ValueError(f"autoreset_mode must be one of {sorted(_MODES)}, got {mode!r}")
        self.max_episode_steps = check_max_episode_steps(max_episode_steps)
        self.single_env = env_class(render_mode=render_mode, **kwargs)  # validates the kwargs
        self.single_env.check_time_limit(self.max_episode_steps)
        self.task = self.single_env.task
        self.config = self.single_env.config
        self.num_envs = n = int(num_envs)
        self.autoreset_mode = _MODES[mode]
        self.metadata = {**self.single_env.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = render_mode
        self.single_action_space = self.single_env.action_space
        self.single_observation_space = self.single_env.observation_space
        self.action_space = batch_space(self.single_action_space, n)
        self.observation_space = batch_space(self.single_observation_space, n)
        self._plant = PlantBatch(
            n, self.config, self.single_env.reward_weights, self.single_env.max_attitude_error
        )
        self._sensors = Sensors(n, self.single_env.sensor_model, self.config.params.hover_action)
        self._disturb = Disturbances(
            n, self.single_env.wind_model, self.single_env.kick_model, self.config.physics_substeps
        )
        self._disturb.attach(self._plant)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._seeds: list[int | None] = [None] * n
        self._vehicles = [self.config.params] * n
        self._vehicle_table = np.zeros((len(VEHICLE_KEYS), n))  # info["vehicle"], per column
        self._vehicle_group: dict[str, np.ndarray] | None = None  # views of it, made once
        self._k = np.zeros(n, dtype=np.int64)
        self._task_params = np.zeros((n, 0))
        self._refs = np.zeros((n, REF_DIM))
        self._shared_table: np.ndarray | None = None
        self._shared_row = np.zeros(0)
        self._tables: np.ndarray | None = None  # (n, steps, REF_DIM) once rows differ
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._started = False
        self._user_attrs: dict[str, list[Any]] = {}
        self._trails: list[list[np.ndarray]] = [[] for _ in range(n)]

    # -- per-sub-env attributes ---------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """A copy of every plant state, (num_envs, 17)."""
        return self._plant.state.copy()

    @property
    def wind(self) -> np.ndarray:
        """Each sub-env's world air velocity now (the last RK4 step's), m/s, (N, 3)."""
        return self._disturb.air_velocity()

    @property
    def vehicles(self) -> tuple:
        """The true vehicle of each sub-env's episode."""
        return tuple(self._vehicles)

    def _rng(self, i: int) -> np.random.Generator:
        if self._rngs[i] is None:  # as gym.Env.np_random: seeded from entropy on first use
            self._rngs[i], self._seeds[i] = seeding.np_random()
        return self._rngs[i]  # type: ignore[return-value]

    @property  # type: ignore[misc]
    def np_random(self) -> tuple[np.random.Generator, ...]:  # type: ignore[override]
        """The random generator of each sub-env."""
        return tuple(self._rng(i) for i in range(self.num_envs))

    @property
    def np_random_seed(self) -> tuple[int | None, ...]:  # type: ignore[override]
        """The seed of each sub-env's generator."""
        self.np_random  # noqa: B018 - creates unseeded generators as gym.Env does
        return tuple(self._seeds)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """``name`` of every sub-env (called with the arguments when it is a method)."""
        values = self.get_attr(name)
        return tuple(v(*args, **kwargs) if callable(v) else v for v in values)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """Attribute ``name`` of every sub-env, as ``SyncVectorEnv.get_attr``."""
        n = self.num_envs
        if name in self._user_attrs:
            return tuple(self._user_attrs[name])
        if name == "state":
            return tuple(self._plant.state.copy())
        if name == "vehicle":
            return tuple(self._vehicles)
        if name == "wind":
            return tuple(self._disturb.air_velocity())
        if name == "time":
            return tuple(float(k * TS) for k in self._k)
        if name in ("np_random", "np_random_seed"):
            return getattr(self, name)
        if not hasattr(self.single_env, name):
            raise AttributeError(f"the sub-envs have no attribute {name!r}")
        return tuple(getattr(self.single_env, name) for _ in range(n))

    def set_attr(self, name: str, values: Any) -> None:
        """Set a user attribute on every sub-env (one value, or a list/tuple of num_envs).

        The envs' own attributes are fixed at construction (the batch is compiled from them):
        make a new env with the keyword argument instead.
        """
        if hasattr(self.single_env, name) or name in _ROW_ATTRS:
            raise ValueError(
                f"{name!r} is an attribute of the env, fixed when the batch was built; "
                "make a new vector env with the keyword argument you want"
            )
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(
                f"set_attr({name!r}, ...) needs one value or {self.num_envs} values, "
                f"got {len(values)}"
            )
        self._user_attrs[name] = list(values)

    # -- references -------------------------------------------------------------------------
    def _update_sharing(self, idx: np.ndarray) -> None:
        """Keep one reference table for all sub-envs while their task parameters agree, and
        one per sub-env once they differ.

        ``idx`` are the sub-envs whose parameters just changed: while a table is shared only
        they need comparing with it, and only their own tables need computing.
        """
        tp = self._task_params
        if self._shared_table is not None:
            if tp.shape[1] == 0 or bool(np.all(tp[idx] == self._shared_row)):
                return
            self._shared_table = None
            idx = np.arange(self.num_envs)  # every sub-env needs its own table now
        elif tp.shape[1] == 0 or bool(np.all(tp == tp[:1])):
            steps = self._table_steps()
            self._shared_row = tp[0].copy()
            self._shared_table = self.task.reference(
                np.arange(steps) * TS, np.repeat(tp[:1], steps, axis=0), self.config.params
            )
            return
        steps = self._table_steps()
        if self._tables is None or self._tables.shape[1] != steps:
            self._tables = np.zeros((self.num_envs, steps, REF_DIM))
        t = np.tile(np.arange(steps) * TS, idx.size)
        table = self.task.reference(t, np.repeat(tp[idx], steps, axis=0), self.config.params)
        self._tables[idx] = table.reshape(idx.size, steps, REF_DIM)

    def _table_steps(self) -> int:
        """Steps of reference tabulated per episode: the horizon or the time limit, + 2."""
        steps = round(self.single_env.horizon / TS) + 2
        if self.max_episode_steps is not None:
            steps = max(steps, self.max_episode_steps + 2)
        return steps

    def _references(self, k: np.ndarray, idx: np.ndarray | None = None) -> np.ndarray:
        """Reference vectors at steps k of the envs idx (all envs when None)."""
        table = self._shared_table
        if table is not None:
            if int(k.max()) < table.shape[0]:
                return table[k]
        elif self._tables is not None and int(k.max()) < self._tables.shape[1]:
            return self._tables[np.arange(self.num_envs) if idx is None else idx, k]
        tp = self._task_params if idx is None else self._task_params[idx]
        return self.task.reference(k * TS, tp, self.config.params)

    # -- resets -----------------------------------------------------------------------------
    def _reset_rows(
        self, idx: np.ndarray, seeds: list[int | None] | None, options: dict[str, Any]
    ) -> list[Episode]:
        """Fresh episodes for the sub-envs ``idx``, observation written; their draws."""
        opts = check_options(options, self.task.option_keys) if options else {}
        states = None
        if "state" in opts:
            states = check_state(opts.pop("state"), self.config.params, self.num_envs)
        episodes: list[Episode] = []
        alike = not (opts or states is not None or self.task.random or self.config.randomize)
        for i in idx:
            if seeds is not None and seeds[i] is not None:
                self._rngs[i], self._seeds[i] = seeding.np_random(seeds[i])
            if alike and episodes:  # nothing is drawn: every new episode is the first one
                self._rng(i)
                episodes.append(episodes[0])
                continue
            row_opts = opts if states is None else {**opts, "state": states[i]}
            episodes.append(draw_episode(self._rng(i), self.task, self.config, row_opts))
        tp = np.array([ep.task_params for ep in episodes])
        if opts:  # options can move a flip past the time limit
            late = late_rows(self.task, tp, self.max_episode_steps)
            if late:
                which = f"sub-env(s) {[int(idx[i]) for i in late]}"
                raise ValueError(late_message(which, self.max_episode_steps or 0))
        if self._task_params.shape[1] != tp.shape[1]:
            self._task_params = np.zeros((self.num_envs, tp.shape[1]))
        self._plant.state[idx] = np.array([ep.state for ep in episodes])
        self._task_params[idx] = tp
        if self.config.randomize is not None:
            self._plant.set_vehicle(idx, [ep.vehicle for ep in episodes])
        table = self._vehicle_table.copy()  # replaced: earlier infos hold views of it
        for i, ep in zip(idx, episodes, strict=True):
            self._vehicles[i] = ep.vehicle
            table[:, i] = ep.info_row()
        self._vehicle_table = table
        self._vehicle_group = None
        self._k[idx] = 0
        self._plant.last_action[idx] = self.config.params.hover_action
        self._update_sharing(idx)
        refs = self._references(self._k[idx], idx)
        self._sensors.restart(idx, np.array([ep.gyro_noise_std for ep in episodes]), self._rngs)
        self._plant.noise[idx] = 0.0
        self._sensors.rate_noise(self._rngs, self._plant.noise, idx, walk=False)
        self._plant.observe(refs, idx)
        self._sensors.observe(self._rngs, self._plant.obs, idx, reset=True)
        self._disturb.restart(self._rngs, idx)
        self._refs = self._refs.copy()  # the last info may hold the old array
        self._refs[idx] = refs
        if self.render_mode is not None:
            for i in idx:
                self._trails[i] = [self._plant.state[i, :3].copy()]
        return episodes

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        elif isinstance(seed, (list, tuple)):
            if len(seed) != n:
                raise ValueError(
                    f"If seeds are passed as a list the length must match num_envs={n} but got "
                    f"length={len(seed)}."
                )
            seeds = list(seed)
        else:
            raise ValueError(f"seed must be an int, a list of {n} ints/None, or None; got {seed!r}")
        opts = dict(options or {})
        mask = opts.pop("reset_mask", None)
        if mask is None:
            rows = np.ones(n, dtype=np.bool_)
            self._shared_table = None
            self._task_params = np.zeros((n, 0))
            self._plant.flags[:] = False
        else:
            rows = self._check_mask(mask)
        idx = np.flatnonzero(rows)
        self._reset_rows(idx, seeds, opts)
        self._autoreset[idx] = False
        self._started = True
        info = self._info(rows, mask is None, None)
        return self._plant.obs.copy(), info

    def _check_mask(self, mask: Any) -> np.ndarray:
        n = self.num_envs
        if not isinstance(mask, np.ndarray):
            raise TypeError(f"`options['reset_mask']` must be a numpy array, got {type(mask)}")
        if mask.shape != (n,):
            raise ValueError(f"`options['reset_mask']` must have shape `({n},)`, got {mask.shape}")
        if mask.dtype != np.bool_:
            raise TypeError(f"`options['reset_mask']` must have `dtype=np.bool_`, got {mask.dtype}")
        if not mask.any():
            raise ValueError(
                "`options['reset_mask']` must contain a boolean array with at least one True "
                f"value, got reset_mask={mask}"
            )
        if not self._started and not mask.all():
            raise ResetNeeded("reset every sub-env once (reset() without reset_mask) first")
        return mask.copy()

    # -- stepping ---------------------------------------------------------------------------
    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        n = self.num_envs
        if not self._started:
            raise ResetNeeded("call reset() before step(): no episode has started")
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (n, 4):
            raise ValueError(
                f"actions must have shape ({n}, 4) (one row per env, one value in "
                f"[-1, 1] per rotor), got shape {a.shape}"
            )
        mode = self.autoreset_mode
        ended = self._autoreset
        any_ended = bool(ended.any())
        if any_ended and mode is AutoresetMode.DISABLED:
            raise ResetNeeded(
                f"sub-env(s) {np.flatnonzero(ended).tolist()} have ended; reset them "
                "with reset(options={'reset_mask': mask}) before stepping (autoreset is disabled)"
            )
        restart = any_ended and mode is AutoresetMode.NEXT_STEP
        every = np.ones(n, dtype=np.bool_)
        stepping = ~ended if restart else every
        if restart:
            a = a.copy()
            a[ended] = 0.0  # their actions are ignored, as SyncVectorEnv ignores them
        sensors = self._sensors
        # refused before anything random (noise, wind, kicks) advances; with none of them the
        # kernel refuses them and changes no state
        if not ((sensors.idle and not self._disturb.active) or np.isfinite(a).all()):
            self._refuse(a)
        k_next = self._k + 1
        refs = self._references(k_next)
        applied = a
        if not sensors.idle:
            rows = np.flatnonzero(stepping)
            sensors.rate_noise(self._rngs, self._plant.noise, rows, walk=True)
            applied = sensors.delayed_actions(a, rows)
        if self._disturb.active:
            self._disturb.step(self._rngs, np.flatnonzero(stepping))
        if not self._plant.step(applied, refs):
            self._refuse(a)
        if not sensors.idle:
            sensors.observe(self._rngs, self._plant.obs, rows, reset=False)
        self._k = k_next
        self._refs = refs
        if self.render_mode is not None:
            for i in np.flatnonzero(stepping):
                self._trails[i].append(self._plant.state[i, :3].copy())
                del self._trails[i][:-300]
        rewards = self._plant.terms[:, _kernel.T_TOTAL].copy()
        flags = self._plant.flags
        terminated = flags[:, _kernel.F_CRASHED] | flags[:, _kernel.F_DIVERGED]
        terminated |= flags[:, _kernel.F_LOST]
        if self.max_episode_steps is None:
            truncated = np.zeros(n, dtype=np.bool_)
        else:
            truncated = self._k >= self.max_episode_steps
        done = terminated | truncated
        if restart:
            rewards[ended] = 0.0
            terminated[ended] = False
            truncated[ended] = False
            done[ended] = False
            self._reset_rows(np.flatnonzero(ended), None, {})
            info = self._info(every, True, stepping)
        elif mode is AutoresetMode.SAME_STEP and done.any():
            final_obs = np.full(n, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = self._plant.obs[i].copy()
            final_info = self._info(done, False, done)
            self._reset_rows(np.flatnonzero(done), None, {})
            info = self._info(every, True, ~done)
            info["final_obs"], info["_final_obs"] = final_obs, done.copy()
            info["final_info"], info["_final_info"] = final_info, done.copy()
        else:
            info = self._info(every, True, every)
        self._autoreset = done
        return self._plant.obs.copy(), rewards, terminated, truncated, info

    @staticmethod
    def _refuse(actions: np.ndarray) -> None:
        bad = np.flatnonzero(~np.all(np.isfinite(actions), axis=1)).tolist()
        raise ValueError(
            f"actions of env(s) {bad} contain NaN or inf; no state changed. "
            "Pass finite values in [-1, 1]."
        )

    # -- info, as SyncVectorEnv builds it from the sub-envs' info dicts ------------------------
    def _info(self, rows: np.ndarray, every: bool, stepped: np.ndarray | None) -> dict[str, Any]:
        """The info SyncVectorEnv would return: the sub-envs ``rows`` (all if ``every``)
        report every entry (a step's and a reset's have the same keys, read after any reset):
        those ``stepped`` the reward terms of their step (the others, just reset, zeros) and
        each the vehicle of its episode.

        Every array is fresh or replaced, never written in place, once it went into an info
        (``self._refs``, ``self._vehicle_table`` and the group of views and mask made of it
        once per reset), and the keys of one group share one mask.
        The whole layout is written once below; partial groups then zero what is outside them.
        """
        plant = self._plant
        refs = self._refs if every else self._refs.copy()
        cols = refs.T.copy()  # one transposing copy, then a disjoint block of it per field
        flags = plant.flags.T.copy()
        terms = plant.terms.T.copy()
        if every:  # one group per episode start: the same views and mask until a reset
            if self._vehicle_group is None:
                table, whole = self._vehicle_table, np.ones(self.num_envs, dtype=np.bool_)
                self._vehicle_group = {
                    **dict(zip(VEHICLE_KEYS, table, strict=True)),
                    **dict.fromkeys(_VEHICLE_MASKS, whole),
                }
            group = dict(self._vehicle_group)
        else:
            vehicle = self._vehicle_table.copy()
            group = {
                **dict(zip(VEHICLE_KEYS, vehicle, strict=True)),
                **dict.fromkeys(_VEHICLE_MASKS, rows),
            }
        state, t = plant.state.copy(), self._k * TS
        m = rows
        info: dict[str, Any] = {
            "state": state,
            "_state": m,
            "reference": {
                "q": cols[_REF_Q].T,
                "_q": m,
                "omega": cols[_REF_OMEGA].T,
                "_omega": m,
                "domega": cols[_REF_DOMEGA].T,
                "_domega": m,
                "z": cols[_REF_Z],
                "_z": m,
                "vz": cols[_REF_VZ],
                "_vz": m,
                "vector": refs,
                "_vector": m,
            },
            "_reference": m,
            "t": t,
            "_t": m,
            "crashed": flags[_F0],
            "_crashed": m,
            "diverged": flags[_F1],
            "_diverged": m,
            "lost_track": flags[_F2],
            "_lost_track": m,
            "vehicle": group,
            "_vehicle": m,
        }
        for j, (key, mask) in enumerate(_REWARD_MASKS):
            info[key], info[mask] = terms[j], m
        if not every:  # absent entries read 0 in Gymnasium's batched info
            outside = ~rows
            state[outside], t[outside], refs[outside] = 0.0, 0.0, 0.0
            cols[:, outside], flags[:, outside], vehicle[:, outside] = 0.0, False, 0.0
        if stepped is None:
            terms[:] = 0.0
        elif not (every and stepped is rows):
            terms[:, ~stepped] = 0.0
        return info

    def render(self) -> tuple[np.ndarray, ...] | None:  # type: ignore[override]
        """One RGB frame per sub-env (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        from quad_env.render import draw_frame

        return tuple(
            draw_frame(
                self._plant.state[i],
                self._refs[i, _REF["q_ref"]],
                np.array(self._trails[i]),
                self.config.params.L,
            )
            for i in range(self.num_envs)
        )


_VEHICLE_MASKS = tuple("_" + key for key in VEHICLE_KEYS)
_REWARD_MASKS = tuple((key, "_" + key) for key in REWARD_KEYS)
_F0, _F1, _F2 = _kernel.F_CRASHED, _kernel.F_DIVERGED, _kernel.F_LOST
_REF_Q, _REF_OMEGA, _REF_DOMEGA = _REF["q_ref"], _REF["omega_ref"], _REF["domega_ref"]
_REF_Z, _REF_VZ = _REF["z_ref"].start, _REF["vz_ref"].start


@dataclass(frozen=True)
class VectorEntryPoint:
    """A callable that builds the vector env of one env class (importable by name)."""

    env_class: type[QuadrotorEnv]

    def __call__(self, num_envs: int = 1, **kwargs: Any) -> QuadrotorVectorEnv:
        return QuadrotorVectorEnv(self.env_class, num_envs, **kwargs)
