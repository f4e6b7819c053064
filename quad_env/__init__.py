"""Quadrotor attitude-control Gymnasium environments: the plant of the paper, eq. (1)-(2).

``import quad_env`` registers ``quad_env/AttitudeTracking-v1``, ``quad_env/Flip-v1``,
``quad_env/Hover-v1`` and ``quad_env/TaskMix-v1`` (single envs through ``gym.make``, batched
ones through ``gym.make_vec(..., vectorization_mode="vector_entry_point")``).
"""

from __future__ import annotations

from pathlib import Path

from quad_env.infra.jit import drop_stale_cache
from quad_env.infra.moved import MovedModules

drop_stale_cache(Path(__file__).parent)  # before the kernel is compiled or loaded

import gymnasium as gym  # noqa: E402

from quad_env.disturbances.family import VehicleFamily  # noqa: E402
from quad_env.disturbances.kicks import KickModel  # noqa: E402
from quad_env.disturbances.randomization import VehicleMix, VehicleRandomization  # noqa: E402
from quad_env.disturbances.wind import WindModel  # noqa: E402
from quad_env.envs.attitude_tracking import AttitudeTrackingEnv  # noqa: E402
from quad_env.envs.base import QuadrotorEnv  # noqa: E402
from quad_env.envs.config import PlantConfig  # noqa: E402
from quad_env.envs.flip import FlipEnv  # noqa: E402
from quad_env.envs.hover import HoverEnv  # noqa: E402
from quad_env.envs.mix import TaskMixEnv  # noqa: E402
from quad_env.envs.vector import QuadrotorVectorEnv, VectorEntryPoint  # noqa: E402
from quad_env.sim.observation import LAYOUT_VERSION, OBS, OBS_DIM, REF_DIM, REF_LAYOUT  # noqa: E402
from quad_env.sim.params import TS, QuadrotorParams  # noqa: E402
from quad_env.sim.plant import PLANTS  # noqa: E402
from quad_env.sim.reward import REWARD_TERMS, RewardWeights  # noqa: E402
from quad_env.sim.sensors import SensorModel  # noqa: E402

#: The module paths of the flat layout before the subpackages, and where each lives now:
#: ``import quad_env.rotations`` and ``from quad_env import dynamics`` keep working.
MOVED_MODULES: dict[str, str] = {
    "params": "sim.params",
    "rotations": "sim.rotations",
    "dynamics": "sim.dynamics",
    "observation": "sim.observation",
    "reward": "sim.reward",
    "prng": "sim.prng",
    "sensors": "sim.sensors",
    "plant": "sim.plant",
    "_kernel": "sim._kernel",
    "wind": "disturbances.wind",
    "randomization": "disturbances.randomization",
    "references": "planning.references",
    "flip_ocp": "planning.flip_ocp",
    "planner": "planning.planner",
    "env": "envs.base",
    "vector": "envs.vector",
    "task": "envs.task",
    "render": "envs.render",
    "cache": "infra.cache",
    "owned": "infra.owned",
    "jit": "infra.jit",
}


__getattr__ = MovedModules("quad_env", MOVED_MODULES).install()

__version__ = "0.3.0"

#: id → (env class, max_episode_steps)
ENV_IDS: dict[str, tuple[type[QuadrotorEnv], int]] = {
    "quad_env/AttitudeTracking-v1": (AttitudeTrackingEnv, 1000),
    "quad_env/Flip-v1": (FlipEnv, 300),
    "quad_env/Hover-v1": (HoverEnv, 300),
    "quad_env/TaskMix-v1": (TaskMixEnv, 350),
}


def register_envs() -> None:
    """Register every id (idempotent); also the ``gymnasium.envs`` entry point.

    Entry points are ``"module:name"`` strings, so every spec serialises
    (``gym.spec(id).to_json()``).
    """
    for env_id, (cls, steps) in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=f"{cls.__module__}:{cls.__name__}",
            vector_entry_point=f"{cls.__module__}:make_vector",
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
    "REWARD_TERMS",
    "TS",
    "AttitudeTrackingEnv",
    "FlipEnv",
    "HoverEnv",
    "KickModel",
    "PlantConfig",
    "QuadrotorEnv",
    "QuadrotorParams",
    "QuadrotorVectorEnv",
    "RewardWeights",
    "SensorModel",
    "TaskMixEnv",
    "VectorEntryPoint",
    "VehicleFamily",
    "VehicleMix",
    "VehicleRandomization",
    "WindModel",
    "register_envs",
]
