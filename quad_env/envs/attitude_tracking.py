"""quad_env/AttitudeTracking-v1: the paper's test 1, tracking roll, pitch, yaw 0.5 sin(t − i)."""

from __future__ import annotations

from typing import Any

import numpy as np

from quad_env.dynamics import hover_state
from quad_env.env import QuadrotorEnv, env_doc
from quad_env.params import QuadrotorParams
from quad_env.references import PAPER_ALTITUDE, tracking_reference
from quad_env.task import check_number
from quad_env.vector import VectorEntryPoint


class TrackingTask:
    """Attitude references ``y_di = A sin(w t − i)`` (i = 1, 2, 3), altitude held."""

    option_keys: tuple[str, ...] = ()
    random = False

    def __init__(self, amplitude: float, frequency: float, altitude: float) -> None:
        self.amplitude = check_number("amplitude", amplitude, 0, np.pi, unit="rad")
        self.frequency = check_number("frequency", frequency, 0, 100, unit="rad/s")
        self.altitude = check_number("altitude", altitude, 0, 50, low_open=True, unit="m")

    def sample(
        self, rng: np.random.Generator, n: int, params: QuadrotorParams, options: dict[str, Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        return np.tile(hover_state(params, self.altitude), (n, 1)), np.zeros((n, 0))

    def reference(
        self, t: np.ndarray, task_params: np.ndarray, params: QuadrotorParams
    ) -> np.ndarray:
        return tracking_reference(
            t, params, self.amplitude, frequency=self.frequency, altitude=self.altitude
        )


class AttitudeTrackingEnv(QuadrotorEnv):
    """Track the paper's roll-pitch-yaw reference while holding altitude (paper test 1)."""

    horizon = 10.0

    def __init__(
        self,
        *,
        amplitude: float = 0.5,
        frequency: float = 1.0,
        altitude: float = PAPER_ALTITUDE,
        **kwargs: Any,
    ) -> None:
        super().__init__(TrackingTask(amplitude, frequency, altitude), **kwargs)


AttitudeTrackingEnv.__doc__ = env_doc(
    AttitudeTrackingEnv.__doc__ or "",
    description="""
    Section 4 of "A numerical approach for attitude control of a quadrotor": the attitude
    reference is built from Z-Y-X Euler angles ``roll = A sin(w t − 1)``,
    ``pitch = A sin(w t − 2)``, ``yaw = A sin(w t − 3)`` (A = 0.5 rad, w = 1 rad/s), with the
    exact body rates and angular accelerations of that motion as feed-forward; the altitude
    set point is held at 2.5 m.
""",
    starting_state="""
    Level hover at rest at the set-point altitude, rotors at the nominal hover speed. The
    reference starts at roll −0.42, pitch −0.45, yaw −0.07 rad, so the first second is a
    transient.
""",
    arguments="""
    | keyword | default | meaning |
    |---------|---------|---------|
    | amplitude | 0.5 | A, rad |
    | frequency | 1.0 | w, rad/s |
    | altitude | 2.5 | altitude set point, m |

    Registered with ``max_episode_steps=1000`` (10 s).
""",
    history="""
    * v1: reward re-weighted (see Rewards); nominal vs true vehicle (``randomize``);
      ``info["vehicle"]``; the vector env returns what ``SyncVectorEnv`` returns.
    * v0: initial version.
""",
)

#: ``vector_entry_point`` of the registration.
make_vector = VectorEntryPoint(AttitudeTrackingEnv)
