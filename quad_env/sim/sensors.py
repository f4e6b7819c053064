"""Sensor and actuator imperfections, drawn per env from its own generator.

White gyro noise (``gyro_noise_std``) and a :class:`SensorModel`: gyro bias random walk,
attitude, position, velocity and rotor-speed measurement noise, and measurement and action
latencies of whole control steps. The observation keeps its layout; ``info["state"]`` and the
reward stay the truth.

Noise is drawn in blocks of :data:`BLOCK` steps (``normal(0, 1, (BLOCK, d))``) so a batch of
envs with a generator each draws a few times per second rather than once per env and step.
The single env and the vector env share these classes, so the same seed gives the same
noise in both; a new episode starts new blocks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from quad_env.infra.checks import check_number, coerce_config
from quad_env.infra.jit import njit
from quad_env.sim._kernel import rotation_error
from quad_env.sim.observation import OBS
from quad_env.sim.params import TS
from quad_env.sim.rotations import quat_exp, quat_mul

#: Steps of noise drawn at a time (1 s at the control rate).
BLOCK = 100

#: The measured part of the observation (what latency delays): everything before q_ref.
MEASURED = slice(0, OBS.slices["q_ref"].start)
_Q, _OMEGA, _POS, _VEL = (OBS.slices[f] for f in ("q", "omega", "pos", "vel"))
_ROTOR, _ROT_ERR, _Q_REF = OBS.slices["rotor"], OBS.slices["rot_err"], OBS.slices["q_ref"]
# what the compiled finish() reads, as globals (numba compiles them in as constants)
_M, _IQ, _IQR, _IRE = MEASURED.stop, _Q.start, _Q_REF.start, _ROT_ERR.start
_INV_SCALE = 1.0 / OBS.scale
_LOW, _HIGH = OBS.low.astype(np.float64), OBS.high.astype(np.float64)


@njit
def _finish(o, rows, buf, delays, obs):  # pragma: no cover - compiled
    """The measurements of ``o`` (len(rows), OBS.dim) through the latency buffer ``buf``
    (n, D + 1, M) float32 (the last D + 1 measurements, oldest first) at each env's delay
    ``delays`` (n,), the rotation error recomputed from the observed attitude and the
    reference, clipped to the bounds, into ``obs[rows]`` (float32)."""
    depth = buf.shape[1] - 1
    for r in range(rows.shape[0]):
        i = rows[r]
        if depth > 0:
            for k in range(depth):
                for j in range(_M):
                    buf[i, k, j] = buf[i, k + 1, j]
            for j in range(_M):
                buf[i, depth, j] = o[r, j]
            late = depth - delays[i]
            for j in range(_M):
                o[r, j] = buf[i, late, j]
        else:
            for j in range(_M):
                o[r, j] = np.float32(o[r, j])
        qw, qx, qy, qz = o[r, _IQ], o[r, _IQ + 1], o[r, _IQ + 2], o[r, _IQ + 3]
        norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        ex, ey, ez, _ = rotation_error(
            o[r, _IQR],
            o[r, _IQR + 1],
            o[r, _IQR + 2],
            o[r, _IQR + 3],
            qw / norm,
            qx / norm,
            qy / norm,
            qz / norm,
        )
        o[r, _IRE] = ex * _INV_SCALE[_IRE]
        o[r, _IRE + 1] = ey * _INV_SCALE[_IRE + 1]
        o[r, _IRE + 2] = ez * _INV_SCALE[_IRE + 2]
        for j in range(o.shape[1]):
            obs[i, j] = min(max(o[r, j], _LOW[j]), _HIGH[j])


@njit
def _late_commands(actions, buf, rows, delays, applied):  # pragma: no cover - compiled
    """``applied[rows]`` ← each row's command ``delays[i]`` steps old (the buffer ``buf``
    (n, D, 4) holds the last D, oldest first; 0 steps: the new one), then the new
    ``actions`` enter the buffer."""
    depth = buf.shape[1]
    for r in range(rows.shape[0]):
        i = rows[r]
        late = delays[i]
        for j in range(4):
            applied[i, j] = buf[i, depth - late, j] if late > 0 else actions[i, j]
        for k in range(depth - 1):
            for j in range(4):
                buf[i, k, j] = buf[i, k + 1, j]
        for j in range(4):
            buf[i, depth - 1, j] = actions[i, j]


@dataclass(frozen=True)
class SensorModel:
    """Imperfect measurements and a late actuator (every field 0 = perfect)."""

    gyro_bias_walk: float = 0.0
    """Gyro bias random walk, rad/s/√s: b_{k+1} = b_k + σ √Ts n_k, b_0 = 0 each episode."""
    attitude_noise: float = 0.0
    """Std of each component of a small rotation applied to the observed attitude, rad."""
    position_noise: float = 0.0
    """Std of white noise on the observed position, m."""
    velocity_noise: float = 0.0
    """Std of white noise on the observed velocity, m/s."""
    rotor_noise: float = 0.0
    """Std of white noise on the observed rotor speeds ω/ω_max (a fraction of ω_max)."""
    observation_delay: int | tuple[int, int] = 0
    """Steps by which the measurements reach the observation late (the reference does not);
    ``(low, high)``: drawn per episode, uniform over the integers low..high."""
    action_delay: int | tuple[int, int] = 0
    """Steps by which a command reaches the rotors late (before: the hover command);
    ``(low, high)`` as for ``observation_delay``."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name.endswith("delay"):
                object.__setattr__(self, f.name, _steps(f.name, value))
            else:
                object.__setattr__(self, f.name, check_number(f"sensors.{f.name}", value, 0, 10))

    @classmethod
    def coerce(cls, value: Any) -> SensorModel | None:
        """``None``, a :class:`SensorModel`, or a dict of its fields."""
        return coerce_config(cls, value, "sensors", "{'attitude_noise': 0.01}")


def _steps(name: str, value: Any) -> int | tuple[int, int]:
    """A delay: an integer in [0, 100] steps or a (low, high) pair of them."""
    pair = isinstance(value, (tuple, list))
    items = list(value) if pair else [value]
    ok = (len(items) == 2 or not pair) and all(
        isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 0 <= v <= 100
        for v in items
    )
    if not ok or (pair and items[0] > items[1]):
        raise ValueError(
            f"sensors.{name} must be an integer in [0, 100] steps or a (low, high) pair of "
            f"them with low <= high, got {value!r}"
        )
    return (int(items[0]), int(items[1])) if pair else int(value)


def _largest(delay: int | tuple[int, int]) -> int:
    return delay[1] if isinstance(delay, tuple) else delay


class NoiseStream:
    """Gaussian noise of ``dim`` components for n envs, σ per env (0 = off, draws nothing)."""

    def __init__(self, n: int, dim: int) -> None:
        self.std = np.zeros(n)
        self._buf = np.zeros((n, BLOCK, dim))
        self._pos = np.full(n, BLOCK)
        self.active = False
        """Whether any env has noise."""

    def restart(self, rows: np.ndarray, std: np.ndarray | float) -> None:
        """New episodes in ``rows`` (indices) with std ``std``; their old block is dropped."""
        self.std[rows] = std
        self._pos[rows] = BLOCK
        self.active = bool(self.std.any())

    def draw(self, rngs: list[np.random.Generator], rows: np.ndarray) -> np.ndarray:
        """The next sample (len(rows), dim) of each env in ``rows`` (zeros where σ = 0)."""
        out = np.zeros((rows.size, self._buf.shape[2]))
        on = self.std[rows] > 0.0
        live = rows[on]
        if live.size:
            for i in live[self._pos[live] >= BLOCK]:
                self._buf[i] = rngs[i].normal(0.0, self.std[i], size=self._buf.shape[1:])
                self._pos[i] = 0
            out[on] = self._buf[live, self._pos[live]]
            self._pos[live] += 1
        return out


class Sensors:
    """Everything between the true plant and the observation/actuators of n envs."""

    def __init__(self, n: int, model: SensorModel | None, hover_action: float) -> None:
        self.model = model or SensorModel()
        m = self.model
        self.gyro = NoiseStream(n, 3)  # white; σ per episode (gyro_noise_std, randomisable)
        self.bias_walk = NoiseStream(n, 3)
        self.attitude = NoiseStream(n, 3)
        self.position = NoiseStream(n, 3)
        self.velocity = NoiseStream(n, 3)
        self.rotor = NoiseStream(n, 4)
        self.bias = np.zeros((n, 3))
        self._hover = hover_action
        self._max_obs_delay = _largest(m.observation_delay)
        self._max_act_delay = _largest(m.action_delay)
        self.obs_delay = np.full(n, self._max_obs_delay)
        """Each env's observation delay this episode, steps."""
        self.act_delay = np.full(n, self._max_act_delay)
        """Each env's action delay this episode, steps."""
        self._measured = np.zeros((n, self._max_obs_delay + 1, MEASURED.stop), dtype=np.float32)
        self._actions = np.full((n, max(self._max_act_delay, 1), 4), hover_action)
        self.shapes_observation = (
            bool(m.attitude_noise or m.position_noise or m.velocity_noise or m.rotor_noise)
            or self._max_obs_delay > 0
        )
        self.idle = True
        """Nothing to do on a step (no noise, no latency): the envs skip every call."""
        self._ranged = [
            (out, delay)
            for out, delay in (
                (self.obs_delay, m.observation_delay),
                (self.act_delay, m.action_delay),
            )
            if isinstance(delay, tuple)
        ]  # the delays drawn per episode, with their ranges
        self._model_streams = [
            (stream, std)
            for stream, std in (
                (self.bias_walk, m.gyro_bias_walk * math.sqrt(TS)),
                (self.attitude, m.attitude_noise),
                (self.position, m.position_noise),
                (self.velocity, m.velocity_noise),
                (self.rotor, m.rotor_noise),
            )
            if std > 0.0
        ]

    def restart(self, rows: np.ndarray, gyro_std: np.ndarray, rngs: list) -> None:
        """New episodes in ``rows`` (indices): their delays (drawn first, where ranged), fresh
        noise blocks, zero bias, hover commands."""
        m = self.model
        ranged = self._ranged
        for i in rows.tolist() if ranged else ():
            for out, (lo, hi) in ranged:
                out[i] = rngs[i].integers(lo, hi + 1) if lo < hi else lo
        if self.gyro.active or gyro_std.any():
            self.gyro.restart(rows, gyro_std)
        for stream, std in self._model_streams:  # those the model switches on
            stream.restart(rows, std)
        if m.gyro_bias_walk:
            self.bias[rows] = 0.0
        if self._max_act_delay:
            self._actions[rows] = self._hover
        self.idle = not (
            self.gyro.active
            or self.bias_walk.active
            or self.shapes_observation
            or self._max_act_delay > 0
        )

    def rate_noise(self, rngs: list, out: np.ndarray, rows: np.ndarray, walk: bool) -> None:
        """``out[rows]`` ← the gyro's error this step: white noise plus the bias (which
        first takes its random-walk step when ``walk``, i.e. on a step, not a reset)."""
        if walk and self.bias_walk.active:
            self.bias[rows] += self.bias_walk.draw(rngs, rows)
        if self.gyro.active or self.bias_walk.active:
            out[rows] = self.gyro.draw(rngs, rows) + self.bias[rows]

    def delayed_actions(self, actions: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The commands reaching the rotors of ``rows`` now, given the new ``actions``."""
        if self._max_act_delay == 0:
            return actions
        applied = actions.copy()
        _late_commands(actions, self._actions, rows, self.act_delay, applied)
        return applied

    def observe(self, rngs: list, obs: np.ndarray, rows: np.ndarray, reset: bool) -> None:
        """Measurement noise and latency applied in place to the observations ``obs[rows]``.

        The rotation error is recomputed from the observed attitude and the current
        reference, so the two stay consistent.
        """
        if not self.shapes_observation or rows.size == 0:
            return
        o = obs[rows].astype(np.float64)
        if self.attitude.active:
            q = quat_mul(o[:, _Q], quat_exp(self.attitude.draw(rngs, rows)))
            o[:, _Q] = q * np.where(q[:, :1] < 0, -1.0, 1.0)
        scale = OBS.scale
        for stream, block in (
            (self.position, _POS),
            (self.velocity, _VEL),
            (self.rotor, _ROTOR),
        ):
            if stream.active:
                o[:, block] += stream.draw(rngs, rows) / scale[block]
        if reset and self._max_obs_delay:  # before the episode the sensors read its first state
            self._measured[rows] = o[:, None, MEASURED]
        _finish(o, rows, self._measured, self.obs_delay, obs)
