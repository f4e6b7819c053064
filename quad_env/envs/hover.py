"""quad_env/Hover-v1: recover level hover from a random attitude and body rates."""

from __future__ import annotations

from typing import Any

import numpy as np

from quad_env.dynamics import QUAT, RATE, hover_state
from quad_env.env import QuadrotorEnv, env_doc
from quad_env.params import QuadrotorParams
from quad_env.references import PAPER_ALTITUDE, hover_reference
from quad_env.rotations import quat_exp, quat_mul
from quad_env.task import check_number
from quad_env.vector import VectorEntryPoint

#: Columns of a hover episode's task parameters: the altitude set point and heading.
ALTITUDE, YAW = range(2)


class HoverTask:
    """Random initial tilt (≤ max_tilt about a random horizontal axis), heading and rates.

    The reference is level at the initial heading, so the task is tilt and rate recovery;
    task parameters per episode: (altitude, yaw).
    """

    option_keys: tuple[str, ...] = ()
    random = True

    def __init__(self, max_tilt: float, max_rate: float, altitude: float) -> None:
        self.max_tilt = check_number("max_tilt", max_tilt, 0, np.pi, unit="rad")
        self.max_rate = check_number("max_rate", max_rate, 0, 50, unit="rad/s")
        self.altitude = check_number("altitude", altitude, 0, 50, low_open=True, unit="m")

    def sample(
        self, rng: np.random.Generator, n: int, params: QuadrotorParams, options: dict[str, Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        states = np.tile(hover_state(params, self.altitude), (n, 1))
        yaw = rng.uniform(-np.pi, np.pi, size=n)
        heading = np.zeros((n, 3))
        heading[:, 2] = yaw
        direction = rng.uniform(-np.pi, np.pi, size=n)
        tilt = self.max_tilt * np.sqrt(rng.uniform(0.0, 1.0, size=n))
        tilt_vec = np.stack([np.cos(direction), np.sin(direction), np.zeros(n)], 1) * tilt[:, None]
        states[:, QUAT] = quat_mul(quat_exp(tilt_vec), quat_exp(heading))
        states[:, RATE] = rng.uniform(-self.max_rate, self.max_rate, size=(n, 3))
        return states, np.stack([np.full(n, self.altitude), yaw], axis=1)

    def reference(
        self, t: np.ndarray, task_params: np.ndarray, params: QuadrotorParams
    ) -> np.ndarray:
        return hover_reference(t, params, task_params[:, ALTITUDE], task_params[:, YAW])


class HoverEnv(QuadrotorEnv):
    """Recover level hover at the set-point altitude from a random attitude and body rates."""

    horizon = 3.0

    def __init__(
        self,
        *,
        max_tilt: float = np.pi / 6,
        max_rate: float = 1.0,
        altitude: float = PAPER_ALTITUDE,
        **kwargs: Any,
    ) -> None:
        super().__init__(HoverTask(max_tilt, max_rate, altitude), **kwargs)


HoverEnv.__doc__ = env_doc(
    HoverEnv.__doc__ or "",
    description="""
    Each episode starts tilted by up to ``max_tilt`` (uniform over the disc of tilt vectors)
    about a random horizontal axis, at a random heading, spinning at up to ``max_rate`` about
    each body axis. The reference is level at the initial heading with zero rates, the
    altitude set point at 2.5 m: the task is tilt and rate recovery.
""",
    starting_state="""
    Position (0, 0, altitude), velocity zero, rotors at the nominal hover speed, attitude and
    rates random as above (drawn from ``env.np_random``).
""",
    arguments="""
    | keyword | default | meaning |
    |---------|---------|---------|
    | max_tilt | π/6 | largest initial tilt, rad (30°) |
    | max_rate | 1.0 | largest initial magnitude of each Ω_i, rad/s |
    | altitude | 2.5 | altitude set point, m |

    Registered with ``max_episode_steps=300`` (3 s).
""",
    history="""
    * v1: reward re-weighted (see Rewards); nominal vs true vehicle (``randomize``);
      ``info["vehicle"]``; the vector env returns what ``SyncVectorEnv`` returns.
    * v0: initial version.
""",
)

#: ``vector_entry_point`` of the registration.
make_vector = VectorEntryPoint(HoverEnv)
