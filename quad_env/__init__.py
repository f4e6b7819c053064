"""Quadrotor attitude-control Gymnasium environments: the plant of the paper, eq. (1)-(2).

``import quad_env`` registers ``quad_env/AttitudeTracking-v0``, ``quad_env/Flip-v0`` and
``quad_env/Hover-v0`` (single envs through ``gym.make``, batched ones through
``gym.make_vec(..., vectorization_mode="vector_entry_point")``).
"""

from __future__ import annotations

import gymnasium as gym

from quad_env.core import PLANTS, PlantConfig, QuadrotorEnv, RewardWeights
from quad_env.envs.attitude_tracking import AttitudeTrackingEnv
from quad_env.envs.flip import FlipEnv
from quad_env.envs.hover import HoverEnv
from quad_env.observation import LAYOUT_VERSION, OBS, OBS_DIM, REF_DIM, REF_LAYOUT
from quad_env.params import TS, QuadrotorParams
from quad_env.vector import QuadrotorVectorEnv, VectorEntryPoint

__version__ = "0.1.0"

#: id → (env class, max_episode_steps)
ENV_IDS: dict[str, tuple[type[QuadrotorEnv], int]] = {
    "quad_env/AttitudeTracking-v0": (AttitudeTrackingEnv, 1000),
    "quad_env/Flip-v0": (FlipEnv, 300),
    "quad_env/Hover-v0": (HoverEnv, 300),
}


def register_envs() -> None:
    """Register every id (idempotent); also the ``gymnasium.envs`` entry point."""
    for env_id, (cls, steps) in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=f"{cls.__module__}:{cls.__name__}",
            vector_entry_point=VectorEntryPoint(cls),
            max_episode_steps=steps,
        )


register_envs()

__all__ = [
    "ENV_IDS",
    "LAYOUT_VERSION",
    "OBS",
    "OBS_DIM",
    "PLANTS",
    "REF_DIM",
    "REF_LAYOUT",
    "TS",
    "AttitudeTrackingEnv",
    "FlipEnv",
    "HoverEnv",
    "PlantConfig",
    "QuadrotorEnv",
    "QuadrotorParams",
    "QuadrotorVectorEnv",
    "RewardWeights",
    "VectorEntryPoint",
    "register_envs",
]
