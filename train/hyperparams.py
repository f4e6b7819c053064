"""Default hyperparameters per task and algorithm (the table ``python -m train`` starts from)."""

from __future__ import annotations

from dataclasses import dataclass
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
#: rollout (so that the updates do not take most of the training time).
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


#: Hyperparameters that may be a schedule over training instead of a number.
SCHEDULED = ("learning_rate", "clip_range")


@dataclass(frozen=True)
class Linear:
    """A value that falls linearly from ``start`` at the first step to 0 at the last (SB3
    passes the fraction of training left, 1 → 0); written ``"lin_<start>"`` in JSON, as
    rl-zoo3 does."""

    start: float

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.start


#: The valid range of the numeric hyperparameters: (low, high, low allowed, whole number).
BOUNDS: dict[str, tuple[float, float, bool, bool]] = {
    "learning_rate": (0.0, 1.0, True, False),  # 0: the weights stay (a fine-tune's check)
    "gamma": (0.0, 1.0, False, False),
    "gae_lambda": (0.0, 1.0, True, False),
    "clip_range": (0.0, 10.0, False, False),
    "ent_coef": (0.0, 10.0, True, False),
    "vf_coef": (0.0, 100.0, True, False),
    "max_grad_norm": (0.0, 1e6, False, False),
    "tau": (0.0, 1.0, False, False),
    "n_steps": (2, 1e7, True, True),
    "batch_size": (2, 1e7, True, True),
    "n_epochs": (1, 1e4, True, True),
    "buffer_size": (1, 1e9, True, True),
    "learning_starts": (0, 1e9, True, True),
    "train_freq": (1, 1e6, True, True),
    "gradient_steps": (1, 1e4, True, True),
}


def check_bounds(key: str, value: Any) -> None:
    """``ValueError`` when ``value`` is no number in :data:`BOUNDS`' range for ``key``."""
    low, high, inclusive, whole = BOUNDS[key]
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    ok = number and (value >= low if inclusive else value > low) and value <= high
    ok = ok and (not whole or float(value).is_integer())
    if not ok:
        kind = "a whole number" if whole else "a number"
        bracket = "[" if inclusive else "("
        raise ValueError(
            f"hyperparameter {key}={value!r}: give {kind} in {bracket}{low:g}, {high:g}]"
        )


def resolve(hyper: dict[str, Any]) -> dict[str, Any]:
    """The keyword arguments of the SB3 algorithm for ``hyper`` (the JSON form, as the run's
    config and metadata store it): each ``"lin_<x>"`` of :data:`SCHEDULED` becomes
    :class:`Linear`; a string anywhere else, or one that is not ``lin_`` and a positive
    number, is refused, and so is a number outside its range (:data:`BOUNDS`)."""
    out = dict(hyper)
    for key, value in hyper.items():
        if key in BOUNDS and not isinstance(value, str):
            check_bounds(key, value)
            if BOUNDS[key][3]:
                out[key] = int(value)
        if not isinstance(value, str) or key == "policy":
            continue
        number = value[4:] if value.startswith("lin_") else ""
        try:
            start = float(number)
        except ValueError:
            start = float("nan")
        if key not in SCHEDULED or not start > 0 or start == float("inf"):
            raise ValueError(
                f"hyperparameter {key}={value!r}: give a number, or for {' / '.join(SCHEDULED)} "
                '"lin_<start>" (a linear fall from start to 0), e.g. "lin_3e-4"'
            )
        out[key] = Linear(start)
    return out
