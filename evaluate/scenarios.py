"""The named, seeded evaluation scenarios (new ones are added to :data:`SCENARIOS` only).

Each episode of a scenario is fixed by its seed: the vehicle starts in level hover, nudged by
a seeded perturbation of at most 1° of tilt and 0.05 rad/s per body rate (so seeds differ),
and the robust scenarios have the env draw the true vehicle, its wind and its latencies itself
(``randomize=``, ``wind=``, ``sensors=``, from the seed): references and controllers see the
nominal vehicle only. Every scenario runs on the plant
chosen by ``--plant`` (``full`` by default).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quad_env import QuadrotorParams, VehicleRandomization, dynamics, rotations
from quad_env.plant import coerce_params


def scaled_rotor_drag(vehicle: QuadrotorParams, source: QuadrotorParams) -> QuadrotorParams:
    """``vehicle`` with ``source``'s rotor drag scaled to the same drag per unit mass at
    hover: k Σω_hover / m equal for both."""
    factor = (source.hover_omega / source.mass) / (vehicle.hover_omega / vehicle.mass)
    return vehicle.replace(
        rotor_drag_xy=source.rotor_drag_xy * factor, rotor_drag_z=source.rotor_drag_z * factor
    )


#: The paper's vehicle with rotor drag, for the scenarios with wind (Table 2 gives no drag;
#: the wind acts through drag only): Förster's identified Crazyflie coefficients scaled to
#: the same drag per unit mass at hover (k_d = 1.33e-4, k_z = 9.8e-5 N s/m per rad/s; the
#: drag at hover is 0.24 s⁻¹ × m).
DRAG_VEHICLE = scaled_rotor_drag(QuadrotorParams(), QuadrotorParams.preset("crazyflie"))

#: Gusts: a 5 m/s mean wind (heading drawn per episode) with MIL-F-8785C moderate turbulence
#: (W20 = 30 kt: σ_u = σ_v = 3.0 m/s, σ_w = 1.5 m/s at 2.5 m), drag acting 2 cm above the
#: centre of mass.
GUSTS = {"speed": (5.0, 5.0), "turbulence": "moderate", "torque_arm": 0.02}

#: The vehicles of the robust scenarios: mass and inertia ±20 %, motor time constant
#: 0.01–0.04 s (factors 0.5–2 of the nominal 0.02 s), gyro noise 0.01 rad/s.
ROBUST = VehicleRandomization(
    mass=(0.8, 1.2),
    Ix=(0.8, 1.2),
    Iy=(0.8, 1.2),
    Iz=(0.8, 1.2),
    motor_tau=(0.5, 2.0),
    gyro_noise_std=(0.01, 0.01),
)
#: ... and, in the robust scenarios, their air and latency: a mean wind of 0–4 m/s in a random
#: direction with light turbulence, 0–1 control step of measurement latency and 0–1 of
#: action latency, drawn per episode.
ROBUST_ENV = {
    "params": DRAG_VEHICLE,
    "randomize": ROBUST,
    "wind": {"speed": (0.0, 4.0), "turbulence": "light", "torque_arm": 0.02},
    "sensors": {"observation_delay": (0, 1), "action_delay": (0, 1)},
}


@dataclass(frozen=True)
class Scenario:
    """One configuration of a task, run for several seeds."""

    name: str
    description: str
    env_id: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    max_episode_steps: int | None = None
    episodes: int = 3
    """Episodes (seeds 0 … episodes − 1) when ``--episodes`` is not given."""
    flip_axis: str | None = None
    n_flips: int = 0
    flip_end: float = 0.0
    """End time of the reference motion, s (settling time counts from here)."""
    search_duration: bool = False
    """Bisect the planned flip duration for the shortest one each controller completes."""

    @property
    def flip_duration(self) -> float | None:
        """Duration of the flip, s (None for tracking)."""
        if self.flip_axis is None:
            return None
        return float(self.env_kwargs.get("flip_duration", 1.0))

    @property
    def vehicle(self) -> QuadrotorParams:
        """The nominal vehicle (the env's ``params``)."""
        return coerce_params(self.env_kwargs.get("params"))

    def initial_state(self, seed: int) -> np.ndarray:
        """Nominal level hover at 2.5 m, nudged by the seed (≤ 1° tilt, ≤ 0.05 rad/s rates)."""
        rng = np.random.default_rng([seed, 11])
        state = dynamics.hover_state(self.vehicle, 2.5)
        axis = rng.normal(size=3)
        axis[2] = 0.0
        axis /= np.linalg.norm(axis)
        state[6:10] = rotations.quat_exp(axis * np.radians(rng.uniform(0.0, 1.0)))
        state[10:13] = rng.uniform(-0.05, 0.05, size=3)
        return state


_FLIP = "quad_env/Flip-v1"

SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "paper-tracking",
            "paper test 1: roll, pitch, yaw 0.5 sin(t − i), 10 s",
            "quad_env/AttitudeTracking-v1",
        ),
        Scenario(
            "paper-flip",
            "paper test 2: one 360° roll in 1 s at 2.5 m",
            _FLIP,
            flip_axis="x",
            n_flips=1,
            flip_end=1.5,
        ),
        Scenario(
            "fast-flip",
            "one 360° roll in 0.6 s",
            _FLIP,
            {"flip_duration": 0.6},
            flip_axis="x",
            n_flips=1,
            flip_end=1.1,
        ),
        Scenario(
            "pitch-flip",
            "one 360° pitch in 1 s",
            _FLIP,
            {"axis": "y"},
            flip_axis="y",
            n_flips=1,
            flip_end=1.5,
        ),
        Scenario(
            "double-flip",
            "two 360° rolls in 1.5 s",
            _FLIP,
            {"n_flips": 2, "flip_duration": 1.5},
            max_episode_steps=350,
            flip_axis="x",
            n_flips=2,
            flip_end=2.0,
        ),
        Scenario(
            "planned-flip",
            "one 360° roll in 1 s along the planned manoeuvre (reference='planned': boost, "
            "rotate, coast, stop, recover)",
            _FLIP,
            {"reference": "planned"},
            flip_axis="x",
            n_flips=1,
            flip_end=1.5,
        ),
        Scenario(
            "planned-fast-flip",
            "one 360° roll in 0.5 s along the planned manoeuvre",
            _FLIP,
            {"reference": "planned", "flip_duration": 0.5},
            flip_axis="x",
            n_flips=1,
            flip_end=1.0,
        ),
        Scenario(
            "limit-flip",
            "the shortest planned 360° roll each controller completes (bisection on the "
            "duration, seed 0)",
            _FLIP,
            {"reference": "planned"},
            episodes=1,
            flip_axis="x",
            n_flips=1,
            flip_end=1.5,
            search_duration=True,
        ),
        Scenario(
            "gusty-tracking",
            "paper test 1 in a 5 m/s wind with moderate Dryden turbulence (the paper's "
            "vehicle with rotor drag)",
            "quad_env/AttitudeTracking-v1",
            {"params": DRAG_VEHICLE, "wind": GUSTS},
        ),
        Scenario(
            "gusty-planned-flip",
            "the planned 1 s roll in a 5 m/s wind with moderate Dryden turbulence",
            _FLIP,
            {"params": DRAG_VEHICLE, "wind": GUSTS, "reference": "planned"},
            flip_axis="x",
            n_flips=1,
            flip_end=1.5,
        ),
        Scenario(
            "crazyflie-planned-flip",
            "the planned 1 s roll on a Crazyflie 2.x (Förster 2015; motor τ 0.072 s)",
            _FLIP,
            {"params": "crazyflie", "reference": "planned"},
            flip_axis="x",
            n_flips=1,
            flip_end=1.5,
        ),
        Scenario(
            "robust-flip",
            "the paper flip over randomised vehicles: mass and inertia "
            "±20 %, motor time constant 0.01–0.04 s, gyro noise 0.01 rad/s, 0–4 m/s wind "
            "with light turbulence, 0–1 step of sensor and of actuator latency",
            _FLIP,
            dict(ROBUST_ENV),
            episodes=10,
            flip_axis="x",
            n_flips=1,
            flip_end=1.5,
        ),
        Scenario(
            "robust-planned-flip",
            "the planned 1 s roll over the same randomised vehicles, wind and latency (plan "
            "for the nominal vehicle)",
            _FLIP,
            {**ROBUST_ENV, "reference": "planned"},
            episodes=10,
            flip_axis="x",
            n_flips=1,
            flip_end=1.5,
        ),
    )
}
