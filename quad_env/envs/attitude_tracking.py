"""quad_env/AttitudeTracking-v1: paper test 1 (roll, pitch, yaw 0.5 sin(t − i)) or random sines."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from quad_env.envs.base import QuadrotorEnv, env_doc
from quad_env.envs.task import standard_uniforms, uniform
from quad_env.envs.vector import VectorEntryPoint
from quad_env.infra.checks import check_number, check_range
from quad_env.planning.references import PAPER_ALTITUDE, tracking_reference
from quad_env.sim.dynamics import hover_state
from quad_env.sim.params import QuadrotorParams

#: The paper's phases of roll, pitch and yaw: ``y_di = A sin(w t − i)``, i = 1, 2, 3.
PAPER_PHASES = (1.0, 2.0, 3.0)
#: Columns of a random tracking episode's task parameters (none when nothing is random).
TASK_PARAMS = ("amp_roll", "amp_pitch", "amp_yaw", "frequency", "ph_roll", "ph_pitch", "ph_yaw")
#: Columns of the task parameters: the three amplitudes, the frequency, the three phases.
AMPLITUDES, FREQUENCY, PHASES = slice(0, 3), 3, slice(4, 7)


class TrackingTask:
    """Attitude references ``y_di = A_i sin(w t − φ_i)`` (roll, pitch, yaw), altitude held.

    With numbers and ``phases="paper"`` every episode is the paper's test 1 (φ_i = i, no task
    parameters). A ``(low, high)`` amplitude or frequency draws it per episode (the amplitude
    per axis), and ``phases="random"`` draws each φ_i uniform on [0, 2π): random sine
    references, task parameters (A_roll, A_pitch, A_yaw, w, φ_roll, φ_pitch, φ_yaw).
    """

    option_keys: tuple[str, ...] = ()

    def __init__(
        self,
        amplitude: float | tuple[float, float],
        frequency: float | tuple[float, float],
        altitude: float,
        phases: str = "paper",
    ) -> None:
        if phases not in ("paper", "random"):
            raise ValueError(f"phases must be 'paper' or 'random', got {phases!r}")
        self.amplitude = check_range("amplitude", amplitude, 0, np.pi, unit="rad")
        self.frequency = check_range("frequency", frequency, 0, 100, unit="rad/s")
        self.altitude = check_number("altitude", altitude, 0, 50, low_open=True, unit="m")
        self.phases = phases
        ranges = (self.amplitude, self.frequency)
        self.random = phases == "random" or any(lo < hi for lo, hi in ranges)

    def sample(
        self, rngs: Sequence[np.random.Generator], params: QuadrotorParams, options: dict[str, Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        n = len(rngs)
        states = hover_state(params, self.altitude)[None].repeat(n, axis=0)
        if not self.random:
            return states, np.zeros((n, 0))
        # per episode, in this order: three amplitudes, the frequency (, three phases)
        u = standard_uniforms(rngs, 7 if self.phases == "random" else 4)
        rows = np.empty((n, len(TASK_PARAMS)))
        rows[:, AMPLITUDES] = uniform(*self.amplitude, u[:, 0:3])
        rows[:, FREQUENCY] = uniform(*self.frequency, u[:, 3])
        if self.phases == "random":
            rows[:, PHASES] = uniform(0.0, 2 * np.pi, u[:, 4:7])
        else:
            rows[:, PHASES] = PAPER_PHASES
        return states, rows

    def reference(
        self, t: np.ndarray, task_params: np.ndarray, params: QuadrotorParams
    ) -> np.ndarray:
        if task_params.shape[1] == 0:
            return tracking_reference(
                t,
                params,
                self.amplitude[0],
                frequency=self.frequency[0],
                altitude=self.altitude,
            )
        tp = task_params
        return tracking_reference(
            t,
            params,
            tp[:, AMPLITUDES],
            tp[:, PHASES],
            tp[:, FREQUENCY, None],
            altitude=self.altitude,
        )


class AttitudeTrackingEnv(QuadrotorEnv):
    """Track the paper's roll-pitch-yaw reference while holding altitude (paper test 1)."""

    horizon = 10.0

    def __init__(
        self,
        *,
        amplitude: float | tuple[float, float] = 0.5,
        frequency: float | tuple[float, float] = 1.0,
        altitude: float = PAPER_ALTITUDE,
        phases: str = "paper",
        **kwargs: Any,
    ) -> None:
        super().__init__(TrackingTask(amplitude, frequency, altitude, phases), **kwargs)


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
    | amplitude | 0.5 | A, rad (a (low, high) tuple: drawn per episode and axis) |
    | frequency | 1.0 | w, rad/s (a (low, high) tuple: drawn per episode) |
    | altitude | 2.5 | altitude set point, m |
    | phases | "paper" | "paper" (φ_i = i) or "random" (each φ_i uniform on [0, 2π) per episode) |

    With a range or random phases the references are random sines (for training a
    tracker); the defaults are the paper's test 1.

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
