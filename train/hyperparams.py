"""Default hyperparameters per task and algorithm (the table ``python -m train`` starts from)."""

from __future__ import annotations

from typing import Any

_PPO_FLIP: dict[str, Any] = {
    "n_steps": 256,
    "batch_size": 1024,
    "n_epochs": 8,
    "learning_rate": 3e-4,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "max_grad_norm": 0.5,
    "policy_kwargs": {"net_arch": [128, 128], "log_std_init": -1.0},
}
_SAC_FLIP: dict[str, Any] = {
    "buffer_size": 300_000,
    "batch_size": 256,
    "learning_rate": 3e-4,
    "gamma": 0.99,
    "tau": 0.01,
    "train_freq": 1,
    "gradient_steps": 1,
    "learning_starts": 5_000,
    "policy_kwargs": {"net_arch": [128, 128]},
}

#: The task mix (trained with 32 envs): a wider network for many tasks, fewer epochs per
#: rollout (updates were over half the time of a flip training).
_PPO_MIX: dict[str, Any] = _PPO_FLIP | {"batch_size": 2048, "n_epochs": 5}
_PPO_MIX["policy_kwargs"] = {"net_arch": [256, 256], "log_std_init": -1.0}
#: ... and for SAC 2 gradient steps per step of all envs (one update per 16 transitions).
_SAC_MIX: dict[str, Any] = _SAC_FLIP | {"buffer_size": 1_000_000, "batch_size": 512}
_SAC_MIX |= {"gradient_steps": 2, "policy_kwargs": {"net_arch": [256, 256]}}

#: task id → algorithm → keyword arguments of the SB3 algorithm.
HYPERPARAMS: dict[str, dict[str, dict[str, Any]]] = {
    "quad_env/Flip-v1": {"ppo": _PPO_FLIP, "sac": _SAC_FLIP},
    "quad_env/AttitudeTracking-v1": {"ppo": _PPO_FLIP, "sac": _SAC_FLIP},
    "quad_env/Hover-v1": {"ppo": _PPO_FLIP, "sac": _SAC_FLIP},
    "quad_env/TaskMix-v1": {"ppo": _PPO_MIX, "sac": _SAC_MIX},
}
