"""An asymmetric actor–critic: a critic that also sees the true vehicle, faults, air, latency."""

from __future__ import annotations

from typing import Any

import numpy as np

from controllers.given import FIELDS as GIVEN_FIELDS
from quad_env.sim.params import FAULT_FIELDS, NO_FAULT, PARAM_FIELDS

#: The vehicle's fields the critic sees, each as log(true / nominal): what the policy must
#: infer from the motion it causes (those a policy may be given, :mod:`controllers.given`).
SCALED = GIVEN_FIELDS
#: Everything the critic sees beyond the policy's input, in order: the fields of
#: :data:`SCALED`, each rotor's thrust efficiency less 1 (a weak rotor), the centre of mass's
#: offset over the arm length (a payload), the air velocity (m/s over 5), the gyro noise's
#: std (rad/s over 0.02) and the measurement and action latencies (control steps).
FEATURES = (
    *(f"log_{name}" for name in SCALED),
    *(f"efficiency_{k}" for k in range(1, 5)),
    "com_x",
    "com_y",
    "wind_x",
    "wind_y",
    "wind_z",
    "gyro_noise_std",
    "observation_delay",
    "action_delay",
)
DIM = len(FEATURES)
_COLUMNS = [PARAM_FIELDS.index(name) for name in SCALED]
#: The columns of :data:`FEATURES`, and of a parameter row's fault fields (after PARAM_FIELDS).
_COL = {name: i for i, name in enumerate(FEATURES)}
_ROW = {name: len(PARAM_FIELDS) + i for i, name in enumerate(FAULT_FIELDS)}


def _span(first: str, count: int, columns: dict[str, int] = _COL) -> slice:
    """The ``count`` columns from the one named ``first`` on."""
    return slice(columns[first], columns[first] + count)


def features(vector_env: Any) -> np.ndarray:
    """What :data:`FEATURES` names, for every sub-env of a
    :class:`quad_env.envs.vector.QuadrotorVectorEnv` now (n, :data:`DIM`), float64."""
    pipe = vector_env.pipeline
    n = pipe.n
    rows = np.broadcast_to(pipe.plant.params, (n, pipe.plant.params.shape[1]))
    if rows.shape[1] == len(PARAM_FIELDS):  # no fault columns: an intact vehicle
        rows = np.hstack([rows, np.broadcast_to(NO_FAULT, (n, len(NO_FAULT)))])
    nominal = pipe.config.params.as_array()
    out = np.empty((n, DIM))
    out[:, _span("log_mass", len(SCALED))] = np.log(
        np.maximum(rows[:, _COLUMNS], 1e-12) / nominal[_COLUMNS]
    )
    out[:, _span("efficiency_1", 4)] = rows[:, _span("efficiency_1", 4, _ROW)] - 1.0
    out[:, _span("com_x", 2)] = rows[:, _span("com_x", 2, _ROW)] / nominal[PARAM_FIELDS.index("L")]
    out[:, _span("wind_x", 3)] = pipe.disturbances.air_velocity() / 5.0
    out[:, _COL["gyro_noise_std"]] = pipe.vehicle_table[-1] / 0.02
    out[:, _COL["observation_delay"]] = pipe.sensors.obs_delay
    out[:, _COL["action_delay"]] = pipe.sensors.act_delay
    return out


def critic_input_bounds(low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the critic's input: the policy's, then :data:`FEATURES` unbounded."""
    inf = np.full(DIM, np.inf, dtype=np.float32)
    return np.concatenate([low, -inf]), np.concatenate([high, inf])


def policy_class() -> type:
    """:class:`PrivilegedCriticPolicy`, made on first use (SB3 and torch are imported then)."""
    global _POLICY
    if _POLICY is None:
        _POLICY = _make_policy()
    return _POLICY


_POLICY: type | None = None


def _make_policy() -> type:
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class ActorView(BaseFeaturesExtractor):
        """The policy's input alone: the critic's extra entries set to zero."""

        def __init__(self, observation_space: Any, actor_dim: int) -> None:
            super().__init__(observation_space, int(observation_space.shape[0]))
            self.mask: torch.Tensor
            mask = torch.zeros(int(observation_space.shape[0]))
            mask[:actor_dim] = 1.0
            self.register_buffer("mask", mask)

        def forward(self, observations: torch.Tensor) -> torch.Tensor:
            return observations * self.mask

    class PrivilegedCriticPolicy(ActorCriticPolicy):
        """SB3's MLP actor–critic whose actor reads the first ``actor_dim`` inputs only (the
        policy's input) and whose critic reads them all (:data:`FEATURES` after them)."""

        def __init__(self, *args: Any, actor_dim: int, **kwargs: Any) -> None:
            kwargs["share_features_extractor"] = False
            super().__init__(*args, **kwargs)
            self.actor_dim = int(actor_dim)
            view = ActorView(self.observation_space, self.actor_dim)
            self.features_extractor = self.pi_features_extractor = view

        def _get_constructor_parameters(self) -> dict[str, Any]:
            return {**super()._get_constructor_parameters(), "actor_dim": self.actor_dim}

    return PrivilegedCriticPolicy


def actor_weights(state: dict[str, Any], actor_dim: int) -> dict[str, Any]:
    """A :class:`PrivilegedCriticPolicy`'s weights as SB3's ``MlpPolicy`` of the policy's
    input holds them: the first layer of each network cut to the first ``actor_dim`` inputs.
    The actor acts exactly as before (its extra inputs were always zero); the critic loses
    what it saw beyond the policy's input, so it is for acting, not for further training."""
    out = {}
    for key, value in state.items():
        if key.endswith("features_extractor.mask"):
            continue
        first = key in ("mlp_extractor.policy_net.0.weight", "mlp_extractor.value_net.0.weight")
        out[key] = value[:, :actor_dim].clone() if first else value
    return out


def save_actor(model: Any, file: Any, exclude: list[str] | None = None) -> None:
    """``model`` (SB3 PPO with a :class:`PrivilegedCriticPolicy`) saved at ``file`` as PPO
    with SB3's ``MlpPolicy`` over the policy's input (:func:`actor_weights`): what ``sb3:``
    loads, evaluates and exports. The model itself is left as it was, and so is the random
    stream of its training (a snapshot changes nothing of the run)."""
    import gymnasium as gym
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy

    dim = model.policy.actor_dim
    space = model.observation_space
    actor_space = gym.spaces.Box(space.low[:dim], space.high[:dim], dtype=np.float32)
    kwargs = {k: v for k, v in model.policy_kwargs.items() if k != "actor_dim"}
    kwargs.pop("share_features_extractor", None)
    with torch.random.fork_rng():  # (its initial weights, overwritten, draw nothing of the run's)
        plain = ActorCriticPolicy(actor_space, model.action_space, model.lr_schedule, **kwargs)
    plain.load_state_dict(actor_weights(model.policy.state_dict(), dim))
    kept = model.policy, model.observation_space, model.policy_class, model.policy_kwargs
    try:
        model.policy, model.observation_space = plain, actor_space
        model.policy_class, model.policy_kwargs = ActorCriticPolicy, kwargs
        model.save(file, exclude=exclude)
    finally:
        model.policy, model.observation_space, model.policy_class, model.policy_kwargs = kept
