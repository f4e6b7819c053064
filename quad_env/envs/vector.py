"""A native batched vector env: N quadrotors stepped by one compiled kernel call per step.

It returns what ``gym.make_vec(id, N, vectorization_mode="sync")`` returns for the same seeds,
options and actions — observations, rewards, flags and the info dicts with their ``_key``
masks — in every autoreset mode of Gymnasium 1.x, because each sub-env keeps its own random
generator (seeded as Gymnasium seeds sub-envs) and draws its episodes and noise through the
same pipeline as the single env (:class:`quad_env.envs.pipeline.Pipeline`, a batch of n).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from quad_env.disturbances.faults import FAULT_KEYS
from quad_env.disturbances.randomization import VEHICLE_KEYS
from quad_env.envs.base import QuadrotorEnv, late_message, late_rows
from quad_env.envs.task import check_options
from quad_env.sim import _kernel
from quad_env.sim.observation import REF_LAYOUT
from quad_env.sim.params import TS
from quad_env.sim.reward import REWARD_KEYS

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
        self.pipeline = self.single_env.make_pipeline(n, render=render_mode is not None)
        """The batch of ``num_envs`` this env steps (plant, sensors, disturbances, references)."""
        self.pipeline.max_steps = self.max_episode_steps
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._seeds: list[int | None] = [None] * n
        self._vehicle_group: dict[str, np.ndarray] | None = None  # views of it, made once
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._any_ended = False  # whether any of _autoreset is True
        self._all = np.arange(n)  # the rows of a step when no row's noise or air is drawn
        self._all.flags.writeable = False
        self._started = False
        self._user_attrs: dict[str, list[Any]] = {}

    # -- per-sub-env attributes ---------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """A copy of every plant state, (num_envs, 17)."""
        return self.pipeline.plant.state.copy()

    @property
    def wind(self) -> np.ndarray:
        """Each sub-env's world air velocity now (the last RK4 step's), m/s, (N, 3)."""
        return self.pipeline.disturbances.air_velocity()

    @property
    def vehicles(self) -> tuple:
        """The true vehicle of each sub-env's episode."""
        return tuple(self.pipeline.vehicles)

    @property
    def task_params(self) -> np.ndarray:
        """A copy of each sub-env's task parameters this episode, (num_envs, k)."""
        return self.pipeline.task_params.copy()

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
            return tuple(self.pipeline.plant.state.copy())
        if name == "vehicle":
            return tuple(self.pipeline.vehicles)
        if name == "wind":
            return tuple(self.pipeline.disturbances.air_velocity())
        if name == "time":
            return tuple(float(k * TS) for k in self.pipeline.k)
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

    # -- resets -----------------------------------------------------------------------------
    def _reset_rows(
        self, idx: np.ndarray, seeds: list[int | None] | None, options: dict[str, Any]
    ) -> None:
        """Fresh episodes for the sub-envs ``idx``, drawn in one batch, observation written."""
        opts = check_options(options, self.task.option_keys) if options else {}
        if seeds is not None or not self._started:  # (once started, every generator exists)
            for i in idx.tolist():
                if seeds is not None and seeds[i] is not None:
                    self._rngs[i], self._seeds[i] = seeding.np_random(seeds[i])
                else:
                    self._rng(i)
        rngs: list[np.random.Generator] = self._rngs  # type: ignore[assignment]
        pipe = self.pipeline
        episodes = pipe.draw(rngs, idx, opts)
        if opts:  # options can move a flip past the time limit
            late = late_rows(self.task, episodes.task_params, self.max_episode_steps)
            if late:
                which = f"sub-env(s) {[int(idx[i]) for i in late]}"
                raise ValueError(late_message(which, self.max_episode_steps or 0))
        pipe.reset_rows(rngs, idx, episodes)
        self._vehicle_group = None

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
            self.pipeline.plant.flags[:] = False
        else:
            rows = self._check_mask(mask)
        idx = np.flatnonzero(rows)
        self._reset_rows(idx, seeds, opts)
        self._autoreset[idx] = False
        self._any_ended = bool(self._autoreset.any())
        self._started = True
        info = self._info(rows, mask is None, None)
        return self.pipeline.plant.obs.copy(), info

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
        any_ended = self._any_ended
        if any_ended and mode is AutoresetMode.DISABLED:
            raise ResetNeeded(
                f"sub-env(s) {np.flatnonzero(ended).tolist()} have ended; reset them "
                "with reset(options={'reset_mask': mask}) before stepping (autoreset is disabled)"
            )
        restart = any_ended and mode is AutoresetMode.NEXT_STEP
        every = np.ones(n, dtype=np.bool_)
        stepping = ~ended if restart else every
        restarting = np.flatnonzero(ended) if restart else None
        pipe = self.pipeline
        # every generator exists once every sub-env was reset
        rngs: list[np.random.Generator] = self._rngs  # type: ignore[assignment]
        rows = np.flatnonzero(stepping) if pipe.per_row else self._all
        # the actions of the restarting sub-envs are ignored, as SyncVectorEnv ignores them:
        # their rows are stepped, then started afresh; only a non-finite one needs replacing
        if not pipe.step(rngs, a, rows):
            if restarting is not None:
                a = a.copy()
                a[restarting] = 0.0
            if restarting is None or not pipe.step(rngs, a, rows):
                self._refuse(a)
        plant = pipe.plant
        limit = -1 if self.max_episode_steps is None else self.max_episode_steps
        rewards, terminated, truncated, done, any_done = _kernel.step_outcome(
            plant.terms, plant.flags, pipe.k, limit, ended if restart else _NO_ROWS
        )
        if restarting is not None:
            self._reset_rows(restarting, None, {})
            info = self._info(every, True, stepping)
        elif mode is AutoresetMode.SAME_STEP and any_done:
            final_obs = np.full(n, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = plant.obs[i].copy()
            final_info = self._info(done, False, done)
            self._reset_rows(np.flatnonzero(done), None, {})
            info = self._info(every, True, ~done)
            info["final_obs"], info["_final_obs"] = final_obs, done.copy()
            info["final_info"], info["_final_info"] = final_info, done.copy()
        else:
            info = self._info(every, True, every)
        self._autoreset = done
        self._any_ended = any_done
        return plant.obs.copy(), rewards, terminated, truncated, info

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
        (``pipeline.refs``, ``pipeline.vehicle_table`` and the group of views and mask made of it
        once per reset), and the keys of one group share one mask.
        The whole layout is written once below; partial groups then zero what is outside them.
        """
        pipe = self.pipeline
        plant = pipe.plant
        refs = pipe.hand_out_refs() if every and pipe.n > 1 else pipe.refs.copy()  # (1: a view)
        cols = refs.copy()  # one copy, then a disjoint block of its columns per field
        flags = plant.flags.copy()
        terms = plant.terms.copy()
        if every:  # one group per episode start: the same views and mask until a reset
            if self._vehicle_group is None:
                table, whole = pipe.vehicle_table, np.ones(self.num_envs, dtype=np.bool_)
                self._vehicle_group = {
                    **dict(zip(VEHICLE_KEYS, table, strict=True)),
                    **dict.fromkeys(_VEHICLE_MASKS, whole),
                }
            group = dict(self._vehicle_group)
        else:
            vehicle = pipe.vehicle_table.copy()
            group = {
                **dict(zip(VEHICLE_KEYS, vehicle, strict=True)),
                **dict.fromkeys(_VEHICLE_MASKS, rows),
            }
        state, t = plant.state.copy(), pipe.k * TS
        m = rows
        info: dict[str, Any] = {
            "state": state,
            "_state": m,
            "reference": {
                "q": cols[:, _REF_Q],
                "_q": m,
                "omega": cols[:, _REF_OMEGA],
                "_omega": m,
                "domega": cols[:, _REF_DOMEGA],
                "_domega": m,
                "z": cols[:, _REF_Z],
                "_z": m,
                "vz": cols[:, _REF_VZ],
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
        if pipe.faults is not None:  # the table is replaced at every reset, never written
            faults = pipe.fault_table if every else pipe.fault_table.copy()
            if not every:
                faults[:, ~rows] = 0.0
            info["fault"] = {
                **dict(zip(FAULT_KEYS, faults, strict=True)),
                **dict.fromkeys(_FAULT_MASKS, m),
            }
            info["_fault"] = m
        for j, (key, mask) in enumerate(_REWARD_MASKS):
            info[key], info[mask] = terms[j], m
        if not every:  # absent entries read 0 in Gymnasium's batched info
            outside = ~rows
            state[outside], t[outside], refs[outside] = 0.0, 0.0, 0.0
            cols[outside], flags[:, outside], vehicle[:, outside] = 0.0, False, 0.0
        if stepped is None:
            terms[:] = 0.0
        elif not (every and stepped is rows):
            terms[:, ~stepped] = 0.0
        return info

    def render(self) -> tuple[np.ndarray, ...] | None:  # type: ignore[override]
        """One RGB frame per sub-env (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        from quad_env.envs.render import draw_frame

        pipe = self.pipeline
        return tuple(
            draw_frame(
                pipe.plant.state[i],
                pipe.refs[i, _REF["q_ref"]],
                np.array(pipe.trails[i]),
                self.config.params.L,
            )
            for i in range(self.num_envs)
        )


_NO_ROWS = np.zeros(0, dtype=np.bool_)  # step_outcome's "no sub-env restarts"
_VEHICLE_MASKS = tuple("_" + key for key in VEHICLE_KEYS)
_FAULT_MASKS = tuple("_" + key for key in FAULT_KEYS)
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
