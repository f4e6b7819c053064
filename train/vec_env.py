"""An SB3 ``VecEnv`` over the native batched env: n envs cost one NumPy/numba step, not n."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

import quad_env  # registers the ids
from controllers import given as given_vehicle
from controllers.history import RATES, History, input_bounds
from train.privileged import critic_input_bounds, features


class QuadVecEnv(VecEnv):
    """Stable-Baselines3 view of ``gym.make_vec(env_id, num_envs, "vector_entry_point")``.

    Episodes restart in the same step (SB3's convention): the last observation of an episode
    is in ``infos[i]["terminal_observation"]`` and a time-limit end is flagged by
    ``infos[i]["TimeLimit.truncated"]``. ``hidden``: observation entries zeroed (the policy
    never sees them); ``history``: the policy's input is the observation followed by its last
    ``history`` actions and readings of ``fields`` (:mod:`controllers.history`; the gyro by
    default); ``given`` (a spread, or None): then the vehicle given
    (:mod:`controllers.given`), each episode its true vehicle with each entry moved by a
    uniform draw in [−given, given]; ``privileged``: then
    :data:`train.privileged.FEATURES` of the episode's true vehicle, air and latency, for an
    asymmetric critic (the actor of :func:`train.privileged.policy_class` never reads them).
    """

    def __init__(
        self,
        env_id: str,
        num_envs: int,
        seed: int | None = None,
        hidden: Sequence[int] = (),
        history: int = 0,
        privileged: bool = False,
        fields: tuple[str, ...] = RATES,
        given: float | None = None,
        **env_kwargs: Any,
    ) -> None:
        self.venv = gym.make_vec(
            env_id,
            num_envs=num_envs,
            vectorization_mode="vector_entry_point",
            autoreset_mode="SameStep",
            **env_kwargs,
        )
        self.history = History(history, num_envs, fields)
        space = self.venv.single_observation_space
        self.given = given_vehicle.check_spread(given)
        nominal = self.venv.unwrapped.pipeline.config.params  # type: ignore[attr-defined]
        # a policy given its vehicle sees the feed-forward in the paper's vehicle's units
        self._scale = given_vehicle.feedforward_scale(nominal) if self.given is not None else None
        self._told = np.zeros((num_envs, given_vehicle.DIM))  # the vehicle given now
        self._told_rng = np.random.default_rng(None if seed is None else [seed, 7])
        if history or self.given is not None:
            low, high = input_bounds(history, fields, self.given is not None)
            space = gym.spaces.Box(low, high, dtype=np.float32)
        self.privileged = bool(privileged)
        self._extra: np.ndarray | None = None  # the critic's entries of the inputs last returned
        if self.privileged:
            assert isinstance(space, gym.spaces.Box)
            space = gym.spaces.Box(*critic_input_bounds(space.low, space.high), dtype=np.float32)
        super().__init__(num_envs, space, self.venv.single_action_space)
        self._seed = seed
        self._actions = np.zeros((num_envs, 4))
        self._obs = np.zeros((num_envs, quad_env.OBS_DIM))
        self.hidden = list(hidden)
        """Observation entries zeroed (the policy never sees them)."""
        self.observations = np.zeros((num_envs, quad_env.OBS_DIM), dtype=np.float32)
        """The envs' observations now, whole (nothing hidden, no history): what a
        controller beside the policy, such as a distillation teacher, reads."""

    def reset(self) -> np.ndarray:
        obs, _ = self.venv.reset(seed=self._seed)
        self.observations = obs.copy()
        self._seed = None  # later resets continue the random stream
        self._obs = np.array(self._hide(obs), dtype=np.float64)
        self.history.start(self._obs)
        self._tell(np.arange(self.num_envs))
        return self._inputs(self.history.inputs(self._obs))

    def _tell(self, rows: np.ndarray) -> None:
        """Draw the vehicle given to the episodes of ``rows`` (which have just begun)."""
        if self.given is None or not len(rows):
            return
        vehicles = self.venv.unwrapped.vehicles  # type: ignore[attr-defined]
        error = self._told_rng.uniform(-self.given, self.given, (len(rows), given_vehicle.DIM))
        self._told[rows] = given_vehicle.describe([vehicles[i] for i in rows]) + error

    def _inputs(self, inputs: np.ndarray, extra: np.ndarray | None = None) -> np.ndarray:
        """The policy's inputs (then the vehicle given), followed with ``privileged`` by the
        critic's extra entries (``extra``, else those of now, kept for the episodes that end
        at the next step)."""
        if self.given is not None:
            inputs = np.hstack([inputs, self._told.astype(np.float32)])
        if not self.privileged:
            return inputs
        if extra is None:
            extra = self._extra = features(self.venv.unwrapped)
        return np.hstack([inputs, extra])

    def _hide(self, obs: np.ndarray) -> np.ndarray:
        if self._scale is not None:
            obs = obs * self._scale
        if self.hidden:
            obs = obs.copy()
            obs[..., self.hidden] = 0.0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 4)

    def step_wait(self):
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        self.history.push(self._obs, self._actions)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        final = np.array(self._obs, dtype=np.float64)  # rows that did not end: unused
        for i in np.flatnonzero(dones):
            final[i] = self._hide(np.asarray(info["final_obs"][i], dtype=np.float64))
        final = self._inputs(self.history.inputs(final), self._extra)  # (their episode's)
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = final[i]
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            infos[i]["crashed"] = bool(info["final_info"]["crashed"][i])
        self.observations = obs.copy()  # (the env may reuse its buffer)
        self._obs = np.array(self._hide(obs), dtype=np.float64)
        self.history.start(self._obs, dones)
        self._tell(np.flatnonzero(dones))
        return (
            self._inputs(self.history.inputs(self._obs)),
            rewards.astype(np.float32),
            dones,
            infos,
        )

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        self._seed = seed
        return [seed] * self.num_envs

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        values = self.venv.unwrapped.get_attr(attr_name)  # type: ignore[attr-defined]
        return [values[i] for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.venv.unwrapped, attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        result = getattr(self.venv.unwrapped, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def _get_indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)
