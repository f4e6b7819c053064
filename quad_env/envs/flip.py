"""quad_env/Flip-v0: the paper's test 2, hover at 2.5 m and n full turns about body x or y."""

from __future__ import annotations

from typing import Any

import numpy as np

from quad_env.core import COMMON_DOC, QuadrotorEnv
from quad_env.dynamics import hover_state
from quad_env.params import QuadrotorParams
from quad_env.references import FLIP_AXES, PAPER_ALTITUDE, flip_reference

#: Time given after the flip to settle, s (sets the registered episode length with the defaults).
SETTLE_TIME = 1.5


class FlipTask:
    """A smooth 2π·n rotation of the reference about one body axis, altitude held.

    Task parameters per episode: (axis index, n_flips, flip_start, flip_duration, altitude).
    """

    option_keys: tuple[str, ...] = ("axis", "n_flips", "flip_start", "flip_duration")

    def __init__(
        self, axis: str, n_flips: int, flip_start: float, flip_duration: float, altitude: float
    ) -> None:
        self.defaults = self.check(axis, n_flips, flip_start, flip_duration, altitude)

    @staticmethod
    def check(
        axis: str, n_flips: int, flip_start: float, flip_duration: float, altitude: float
    ) -> np.ndarray:
        """Validated task parameters as a row (5,)."""
        if axis not in FLIP_AXES:
            raise ValueError(f"axis must be one of {sorted(FLIP_AXES)}, got {axis!r}")
        if isinstance(n_flips, bool) or not isinstance(n_flips, (int, np.integer)) or n_flips < 1:
            raise ValueError(f"n_flips must be an integer >= 1, got {n_flips!r}")
        if not np.isfinite(flip_duration) or not 0.05 <= flip_duration <= 20:
            raise ValueError(f"flip_duration must be in [0.05, 20] s, got {flip_duration!r}")
        if not np.isfinite(flip_start) or not 0 <= flip_start <= 60:
            raise ValueError(f"flip_start must be in [0, 60] s, got {flip_start!r}")
        if not np.isfinite(altitude) or not 0 < altitude <= 50:
            raise ValueError(f"altitude must be in (0, 50] m, got {altitude!r}")
        return np.array(
            [FLIP_AXES[axis], n_flips, flip_start, flip_duration, altitude], dtype=float
        )

    def sample(
        self, rng: np.random.Generator, n: int, params: QuadrotorParams, options: dict[str, Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        row = self.defaults
        if options:
            names = {v: k for k, v in FLIP_AXES.items()}
            current = {
                "axis": names[int(row[0])],
                "n_flips": int(row[1]),
                "flip_start": row[2],
                "flip_duration": row[3],
                "altitude": row[4],
            }
            current.update(options)
            row = self.check(**current)
        states = np.tile(hover_state(params, row[4]), (n, 1))
        return states, np.tile(row, (n, 1))

    def reference(
        self, t: np.ndarray, task_params: np.ndarray, params: QuadrotorParams
    ) -> np.ndarray:
        tp = task_params
        return flip_reference(
            t,
            params,
            axis=tp[:, 0].astype(int),
            n_flips=tp[:, 1],
            flip_start=tp[:, 2],
            flip_duration=tp[:, 3],
            altitude=tp[:, 4],
        )


class FlipEnv(QuadrotorEnv):
    """Hover, then flip: ``n_flips`` full turns of the reference about body x or y (paper test 2).

    ## Description

    The paper's second test: "a single flip about the x-axis. The pitch and yaw angle are
    driven to zeros while the roll angle was tracking a rotating trajectory", with the
    altitude held at 2.5 m. The reference angle is ``θ(t) = 2π n s((t − t0)/T)`` with the
    minimum-jerk profile ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵``, so the desired rate and angular
    acceleration (in the observation as feed-forward) start and end at zero. The peak desired
    rate is 1.875 · 2π n / T (11.8 rad/s for the default 1 s flip). The altitude set point
    stays fixed (the paper's reference); no thrust feed-forward is given.

    A flip is complete when the body z axis has passed through inverted and come back level:
    the integrated rate alone can be fooled by coning.

    ## Starting State

    Level hover at rest at the altitude set point, rotors at the hover speed.

    ## Arguments (this task)

    | keyword | default | meaning |
    |---------|---------|---------|
    | axis | "x" | body axis of the rotation, "x" (roll) or "y" (pitch) |
    | n_flips | 1 | number of full turns |
    | flip_duration | 1.0 | T, s, time for all n turns |
    | flip_start | 0.5 | t0, s |
    | altitude | 2.5 | altitude set point, m |

    ``reset(options=...)`` accepts ``axis``, ``n_flips``, ``flip_start`` and ``flip_duration``
    for one episode. Registered with ``max_episode_steps=300`` (3 s: 0.5 s hover, 1 s flip,
    1.5 s to settle); a longer flip needs a longer limit (``gym.make(..., max_episode_steps=N)``).

    ## Version History

    * v0: initial version.
    """

    def __init__(
        self,
        *,
        axis: str = "x",
        n_flips: int = 1,
        flip_duration: float = 1.0,
        flip_start: float = 0.5,
        altitude: float = PAPER_ALTITUDE,
        **kwargs: Any,
    ) -> None:
        task = FlipTask(axis, n_flips, flip_start, flip_duration, altitude)
        self.horizon = flip_start + flip_duration + SETTLE_TIME
        super().__init__(task, **kwargs)


FlipEnv.__doc__ = (FlipEnv.__doc__ or "") + COMMON_DOC
