"""The reward of every task: its weights, the order of its terms, and its documented equation."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from quad_env.infra.checks import check_number, coerce_config

#: Reward terms in the order the kernel writes them; the env names them ``reward_<name>``.
REWARD_TERMS = ("alive", "attitude", "rate", "altitude", "smoothness", "crash")
#: The info keys of the terms (``info["reward_<term>"]``).
REWARD_KEYS = tuple("reward_" + name for name in REWARD_TERMS)

#: Index of each weight in :meth:`RewardWeights.as_array` (the layout the kernel reads).
W_ALIVE, W_ATTITUDE, W_RATE, W_RATE_SCALE, W_ALTITUDE, W_ALTITUDE_SCALE, W_SMOOTH, W_CRASH = range(
    8
)


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward (see :data:`REWARD_DOC`); every field finite and ≥ 0.

    The defaults make the reward of a step that does not end the episode lie in [0, 1]
    (``alive`` equals the sum of the four other weights, each term being at most its
    weight), so no policy gains by ending an episode early; and they weigh attitude tracking
    above altitude holding, so that flipping with the paper's reference (which must lose
    altitude) beats hovering through the flip (tested over many seeds in
    ``tests/test_rewards.py``).
    """

    alive: float = 1.0
    """w_alive: paid every step."""
    attitude: float = 0.6
    """w_q: weight of √(θ/π), θ the geodesic attitude error."""
    rate: float = 0.25
    """w_Ω: weight of the saturated body-rate error."""
    rate_scale: float = 5.0
    """Ω_s, rad/s: rate error at which its term saturates."""
    altitude: float = 0.1
    """w_z: weight of the saturated altitude error."""
    altitude_scale: float = 2.0
    """z_s, m: altitude error at which its term saturates."""
    smoothness: float = 0.05
    """w_u: weight of ||a_k − a_{k−1}||²/16 (at most 1: actions lie in [−1, 1])."""
    crash: float = 100.0
    """w_crash: paid once when the episode ends crashed, diverged or lost_track."""

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            low_open = name in ("rate_scale", "altitude_scale")
            value = check_number(f"RewardWeights.{name}", value, 0.0, low_open=low_open)
            object.__setattr__(self, name, value)

    @classmethod
    def coerce(cls, value: Any) -> RewardWeights:
        """``None`` (the defaults), a :class:`RewardWeights`, or a dict of its fields."""
        return coerce_config(cls, value, "reward_weights", "{'crash': 50.0}") or cls()

    def as_array(self) -> np.ndarray:
        """The weights in the order of the ``W_*`` indices."""
        arr = np.array(
            [
                self.alive,
                self.attitude,
                self.rate,
                self.rate_scale,
                self.altitude,
                self.altitude_scale,
                self.smoothness,
                self.crash,
            ]
        )
        assert arr.shape == (W_CRASH + 1,)
        return arr


REWARD_DOC = """
    ``r = w_alive − w_q √(θ/π) − w_Ω min(‖Ω − Ω_r‖/Ω_s, 1) − w_z min(|z − z_r|/z_s, 1)
    − w_u ‖a_k − a_{k−1}‖²/16 − w_crash 1[crashed ∨ diverged ∨ lost_track]``

    θ is the geodesic angle between the attitude q and the reference q_r, Ω and Ω_r the body
    rates and their reference, z and z_r the altitude and its set point, a_k the clipped
    action (a_{−1} is the hover action). Defaults (``quad_env.RewardWeights``): w_alive = 1,
    w_q = 0.6, w_Ω = 0.25, Ω_s = 5 rad/s, w_z = 0.1, z_s = 2 m, w_u = 0.05, w_crash = 100.
    With them a step that does not end the episode earns between 0 and 1, attitude tracking
    outweighs altitude holding, and doing the task earns clearly more than hovering,
    crashing or tumbling. Each term is in ``info["reward_alive" | "reward_attitude" |
    "reward_rate" | "reward_altitude" | "reward_smoothness" | "reward_crash"]``, and they add
    up to r exactly.
"""
