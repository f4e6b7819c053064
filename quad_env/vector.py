"""A native batched vector env: N quadrotors stepped by one compiled kernel call per step."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from quad_env import _kernel
from quad_env.core import PlantBatch, QuadrotorEnv, check_options, check_state
from quad_env.observation import REF_DIM
from quad_env.params import TS

_AUTORESET = {m.value: m for m in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)}


class QuadrotorVectorEnv(VectorEnv):
    """``num_envs`` copies of a task env on the same dynamics, stepped as one batch.

    Made by ``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point", **kwargs)``
    with the same keyword arguments as the single env (``render_mode`` excepted). Episodes end
    per env (termination as in the single env, truncation at ``max_episode_steps``) and restart
    by themselves: ``autoreset_mode="NextStep"`` (Gymnasium's default: the step after the end
    returns the reset observation, reward 0, and ignores that env's action) or ``"SameStep"``
    (the reset observation is returned at once, the last one in ``info["final_obs"]``).
    ``info`` holds arrays over envs: ``state`` (N, 17), ``reference`` (N, REF_DIM), ``t``,
    ``crashed``, ``diverged`` and the ``reward_*`` terms.
    """

    def __init__(
        self,
        env_class: type[QuadrotorEnv],
        num_envs: int,
        *,
        max_episode_steps: int | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        if (
            isinstance(num_envs, bool)
            or not isinstance(num_envs, (int, np.integer))
            or num_envs < 1
        ):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if kwargs.get("render_mode") is not None:
            raise ValueError("the vector env does not render; use the single env (gym.make)")
        mode = autoreset_mode.value if isinstance(autoreset_mode, AutoresetMode) else autoreset_mode
        if mode not in _AUTORESET:
            raise ValueError(f"autoreset_mode must be one of {sorted(_AUTORESET)}, got {mode!r}")
        self.single_env = env_class(**kwargs)  # validates every keyword argument
        self.task = self.single_env.task
        self.config = self.single_env.config
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.metadata = {"autoreset_mode": _AUTORESET[mode]}
        self.render_mode = None
        self.single_action_space = self.single_env.action_space
        self.single_observation_space = self.single_env.observation_space
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        n = self.num_envs
        self._plant = PlantBatch(
            n, self.config, self.single_env.reward_weights, self.single_env.max_attitude_error
        )
        self._k = np.zeros(n, dtype=np.int64)
        self._task_params = np.zeros((n, 0))
        self._refs = np.zeros((n, REF_DIM))
        self._shared_table: np.ndarray | None = None
        self._autoreset = np.zeros(n, dtype=np.bool_)

    @property
    def state(self) -> np.ndarray:
        """A copy of every plant state, (num_envs, 17)."""
        return self._plant.state.copy()

    # -- references -------------------------------------------------------------------------
    def _update_sharing(self) -> None:
        tp = self._task_params
        same = tp.shape[1] == 0 or bool(np.all(tp == tp[:1]))
        if not same:
            self._shared_table = None
        elif self._shared_table is None:
            steps = round(self.single_env.horizon / TS) + 2
            if self.max_episode_steps is not None:
                steps = max(steps, self.max_episode_steps + 2)
            t = np.arange(steps) * TS
            self._shared_table = self.task.reference(
                t, np.repeat(tp[:1], steps, axis=0), self.config.params
            )

    def _references(self, k: np.ndarray, idx: np.ndarray | None = None) -> np.ndarray:
        """Reference vectors at steps k of the envs idx (all envs when None)."""
        table = self._shared_table
        if table is not None and int(k.max()) < table.shape[0]:
            return table[k]
        tp = self._task_params if idx is None else self._task_params[idx]
        return self.task.reference(k * TS, tp, self.config.params)

    # -- resets -----------------------------------------------------------------------------
    def _reset_rows(self, rows: np.ndarray, options: dict[str, Any]) -> None:
        """Fresh episodes for the envs in ``rows`` (bool mask), observation written."""
        idx = np.flatnonzero(rows)
        if idx.size == 0:
            return
        user_state = options.pop("state", None)
        states, tp = self.task.sample(self.np_random, idx.size, self.config.params, options)
        if user_state is not None:
            states = check_state(user_state, self.config.params, self.num_envs)[idx]
        if self._task_params.shape[1] != tp.shape[1]:
            self._task_params = np.zeros((self.num_envs, tp.shape[1]))
        self._plant.state[idx] = states
        self._task_params[idx] = tp
        self._k[idx] = 0
        self._plant.last_action[idx] = self.config.params.hover_action
        self._update_sharing()
        refs = self._references(self._k[idx], idx)
        self._draw_noise()
        self._plant.observe(refs, idx)
        self._refs[idx] = refs

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        opts = check_options(options, self.task.option_keys)
        self._task_params = np.zeros((self.num_envs, 0))
        self._shared_table = None
        self._reset_rows(np.ones(self.num_envs, dtype=np.bool_), opts)
        self._autoreset[:] = False
        self._plant.flags[:] = False
        return self._plant.obs.copy(), self._info()

    # -- stepping ---------------------------------------------------------------------------
    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 4):
            raise ValueError(
                f"actions must have shape ({self.num_envs}, 4) (one row per env, one value in "
                f"[-1, 1] per rotor), got shape {a.shape}"
            )
        refs = self._references(self._k + 1)
        self._draw_noise()
        ok = self._plant.step(a, refs)
        if not ok:
            bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1)).tolist()
            raise ValueError(
                f"actions of env(s) {bad} contain NaN or inf; no state changed. "
                "Pass finite values in [-1, 1]."
            )
        self._k += 1
        self._refs = refs
        rewards = self._plant.terms[:, -1].copy()
        terminated = np.asarray(self._plant.flags.any(axis=1), dtype=np.bool_)
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, dtype=np.bool_)
        else:
            truncated = (self._k >= self.max_episode_steps) & ~terminated
        mode = self.metadata["autoreset_mode"]
        if mode is AutoresetMode.NEXT_STEP:
            restart = self._autoreset
            if restart.any():
                self._reset_rows(restart, {})
                rewards[restart] = 0.0
                terminated[restart] = False
                truncated[restart] = False
                self._plant.terms[restart] = 0.0
                self._plant.flags[restart] = False
            info = self._info()
            self._autoreset = terminated | truncated
            return self._plant.obs.copy(), rewards, terminated, truncated, info
        info = self._info()
        done = terminated | truncated
        if done.any():
            final_obs = np.empty(self.num_envs, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = self._plant.obs[i].copy()
            info["final_obs"] = final_obs
            info["_final_obs"] = done.copy()
            info["final_info"] = {k: v.copy() for k, v in info.items() if not k.startswith("_")}
            info["_final_info"] = done.copy()
            self._reset_rows(done, {})
        return self._plant.obs.copy(), rewards, terminated, truncated, info

    def _draw_noise(self) -> None:
        if self.config.gyro_noise_std > 0.0:
            self._plant.noise[:] = self.np_random.normal(
                0.0, self.config.gyro_noise_std, size=(self.num_envs, 3)
            )

    def _info(self) -> dict[str, Any]:
        flags = self._plant.flags.copy()
        terms = self._plant.terms.copy()
        info: dict[str, Any] = {
            "state": self._plant.state.copy(),
            "reference": self._refs.copy(),
            "t": self._k * TS,
            "crashed": flags[:, 0],
            "diverged": flags[:, 1],
            "lost_track": flags[:, 2],
        }
        for j, name in enumerate(_kernel.REWARD_TERMS):
            info["reward_" + name] = terms[:, j]
        mask = np.ones(self.num_envs, dtype=np.bool_)
        for key in list(info):
            info["_" + key] = mask
        return info


@dataclass(frozen=True)
class VectorEntryPoint:
    """The ``vector_entry_point`` of a registration (a picklable callable)."""

    env_class: type[QuadrotorEnv]

    def __call__(self, num_envs: int = 1, **kwargs: Any) -> QuadrotorVectorEnv:
        return QuadrotorVectorEnv(self.env_class, num_envs, **kwargs)
