"""quad_env/Hover-v1: recover level hover from a random attitude and body rates."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from quad_env.envs.base import QuadrotorEnv, env_doc
from quad_env.envs.task import standard_uniforms, uniform
from quad_env.envs.vector import VectorEntryPoint
from quad_env.infra.checks import check_number, check_range
from quad_env.infra.jit import njit, njit_inline
from quad_env.planning.references import PAPER_ALTITUDE, hover_reference, reorientation_reference
from quad_env.sim.dynamics import QUAT, RATE, hover_state
from quad_env.sim.observation import REF_LAYOUT
from quad_env.sim.params import QuadrotorParams
from quad_env.sim.rotations import quat_conj, quat_exp, quat_log, quat_mul

#: Columns of a hover episode's task parameters: the altitude set point and heading, then,
#: with a ``recovery_time``, the initial tilt as a body rotation vector and its duration.
ALTITUDE, YAW, TILT_X, TILT_Y, TILT_Z, RECOVERY_TIME = range(6)


#: How the initial tilt angle θ ≤ max_tilt is drawn: "disc" (uniform over the disc of tilt
#: vectors, θ = max_tilt √u) or "uniform" (the body z axis uniform over the sphere's cap,
#: cos θ uniform: with max_tilt = π and the uniform heading, the attitude is uniform on SO(3)).
TILT_DRAWS = ("disc", "uniform")


@njit
def _tilted(u, max_tilt, max_rate, cap, states):  # pragma: no cover - compiled
    """In place, row by row: the attitude and rates of ``states`` (n, 17) from the standard
    uniforms ``u`` (n, ≥ 6) (heading, tilt direction, tilt, three rates); the headings (n,).

    The numbers of ``uniform``, ``quat_exp`` and ``quat_mul`` bit for bit (the same
    operations in the same order, one row at a time; the cap's tilt is libm's ``acos``, which
    NumPy's AVX-512 ``arccos`` misses by an ulp now and then): a reset of a few rows costs a
    few microseconds instead of some sixty NumPy calls. ``cap``: the tilt's cosine is uniform
    (``attitude="uniform"``), else its vector is uniform over the disc.
    """
    n = u.shape[0]
    yaw = np.empty(n)
    for i in range(n):
        psi = -np.pi + (np.pi - -np.pi) * u[i, 0]
        direction = -np.pi + (np.pi - -np.pi) * u[i, 1]
        if cap:
            tilt = math.acos(1.0 + (math.cos(max_tilt) - 1.0) * u[i, 2])
        else:
            tilt = max_tilt * math.sqrt(0.0 + (1.0 - 0.0) * u[i, 2])
        p = _exp(math.cos(direction) * tilt, math.sin(direction) * tilt, 0.0)
        q = _exp(0.0, 0.0, psi)
        pw, px, py, pz = p
        qw, qx, qy, qz = q
        states[i, QUAT.start] = pw * qw - px * qx - py * qy - pz * qz
        states[i, QUAT.start + 1] = pw * qx + px * qw + py * qz - pz * qy
        states[i, QUAT.start + 2] = pw * qy - px * qz + py * qw + pz * qx
        states[i, QUAT.start + 3] = pw * qz + px * qy - py * qx + pz * qw
        for j in range(3):
            states[i, RATE.start + j] = -max_rate + (max_rate - -max_rate) * u[i, 3 + j]
        yaw[i] = psi
    return yaw


@njit_inline
def _exp(x, y, z):  # pragma: no cover - compiled
    """``quat_exp`` of one rotation vector, as a (w, x, y, z) tuple."""
    angle = math.sqrt(x * x + y * y + z * z)
    half = 0.5 * angle
    k = 0.5 - angle**2 / 48.0 if angle < 1e-8 else math.sin(half) / angle
    return math.cos(half), k * x, k * y, k * z


class HoverTask:
    """Random initial tilt (≤ max_tilt about a random horizontal axis), heading and rates.

    The reference is level at the initial heading, so the task is tilt and rate recovery;
    task parameters per episode: (altitude, yaw). With a ``recovery_time`` T (s, or a
    ``(low, high)`` range drawn per episode) the reference instead starts at the initial
    attitude and turns it level along the minimum-jerk rotation of duration T (rates and
    angular accelerations as feed-forward), so the attitude error starts at zero even upside
    down; the parameters then add the tilt's body rotation vector and T.
    """

    option_keys: tuple[str, ...] = ()
    random = True

    def __init__(
        self,
        max_tilt: float,
        max_rate: float,
        altitude: float,
        recovery_time: float | tuple[float, float] | None = None,
        attitude: str = "disc",
    ) -> None:
        if attitude not in TILT_DRAWS:
            raise ValueError(f"attitude must be one of {list(TILT_DRAWS)}, got {attitude!r}")
        self.attitude = attitude
        self.max_tilt = check_number("max_tilt", max_tilt, 0, np.pi, unit="rad")
        self.max_rate = check_number("max_rate", max_rate, 0, 50, unit="rad/s")
        self.altitude = check_number("altitude", altitude, 0, 50, low_open=True, unit="m")
        self.recovery_time = (
            None
            if recovery_time is None
            else check_range("recovery_time", recovery_time, 0.05, 20, unit="s")
        )
        self._starts: dict[QuadrotorParams, np.ndarray] = {}

    @property
    def steady(self) -> bool:
        """The reference does not change with time (level hover) unless it recovers in T."""
        return self.recovery_time is None

    def sample(
        self, rngs: Sequence[np.random.Generator], params: QuadrotorParams, options: dict[str, Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        n = len(rngs)
        # per episode, in this order: heading, tilt direction, tilt, three rates (, T)
        u = standard_uniforms(rngs, 6 if self.recovery_time is None else 7)
        start = self._starts.get(params)
        if start is None:  # params are frozen: one hover state per vehicle
            start = self._starts[params] = hover_state(params, self.altitude)
        states = start[None].repeat(n, axis=0)
        # the attitude: the tilt θ about the horizontal direction, after the heading ψ
        cap = self.attitude == "uniform"  # cos θ uniform in [cos max_tilt, 1]
        yaw = _tilted(u, self.max_tilt, self.max_rate, cap, states)
        rows = np.empty((n, 2))
        rows[:, ALTITUDE], rows[:, YAW] = self.altitude, yaw
        if self.recovery_time is None:
            return states, rows
        heading = np.zeros((n, 3))
        heading[:, 2] = yaw
        level = quat_exp(heading)
        tilt_body = quat_log(quat_mul(quat_conj(level), states[:, QUAT]))
        duration = uniform(*self.recovery_time, u[:, 6])
        return states, np.concatenate([rows, tilt_body, duration[:, None]], axis=1)

    def reference(
        self, t: np.ndarray, task_params: np.ndarray, params: QuadrotorParams
    ) -> np.ndarray:
        tp = task_params
        ref = hover_reference(t, params, tp[:, ALTITUDE], tp[:, YAW])
        if tp.shape[1] == RECOVERY_TIME + 1:
            level = ref[:, REF_LAYOUT.slices["q_ref"]]
            ref = reorientation_reference(
                t, params, level, tp[:, TILT_X : TILT_Z + 1], tp[:, RECOVERY_TIME], tp[:, ALTITUDE]
            )
        return ref


class HoverEnv(QuadrotorEnv):
    """Recover level hover at the set-point altitude from a random attitude and body rates."""

    horizon = 3.0

    def __init__(
        self,
        *,
        max_tilt: float = np.pi / 6,
        max_rate: float = 1.0,
        altitude: float = PAPER_ALTITUDE,
        recovery_time: float | tuple[float, float] | None = None,
        attitude: str = "disc",
        **kwargs: Any,
    ) -> None:
        task = HoverTask(max_tilt, max_rate, altitude, recovery_time, attitude)
        super().__init__(task, **kwargs)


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
    | recovery_time | None | T, s (a (low, high) tuple: drawn): reference turns level in T |
    | attitude | "disc" | how the tilt θ is drawn: "disc" (tilt vector uniform over the |
    |          |        | disc, θ = max_tilt √u) or "uniform" (cos θ uniform: body z uniform |
    |          |        | over the cap; ``max_tilt=π`` gives attitudes uniform on SO(3)) |

    ``recovery_time=None``: the reference is level from the start. With T the reference
    starts at the initial attitude and turns it level along the minimum-jerk rotation of
    duration T.

    Registered with ``max_episode_steps=300`` (3 s). A ``recovery_time`` makes recovery from
    any attitude, inverted included, trainable with ``max_attitude_error`` (the error starts
    at zero instead of at the tilt).
""",
    history="""
    * v1: reward re-weighted (see Rewards); nominal vs true vehicle (``randomize``);
      ``info["vehicle"]``; the vector env returns what ``SyncVectorEnv`` returns.
    * v0: initial version.
""",
)

#: ``vector_entry_point`` of the registration.
make_vector = VectorEntryPoint(HoverEnv)
