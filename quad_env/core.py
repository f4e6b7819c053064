"""The plant configuration, reward, task interface and single-env base shared by every task."""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from quad_env import _kernel
from quad_env.dynamics import QUAT, ROTORS, STATE_DIM
from quad_env.observation import OBS, REF_DIM, REF_LAYOUT
from quad_env.params import TS, QuadrotorParams

PLANTS = ("full", "ideal")

#: Beyond these the episode ends with ``diverged``: |Ω| rad/s, |v| m/s, |p_i| m.
RATE_LIMIT, SPEED_LIMIT, POSITION_LIMIT = 100.0, 30.0, 100.0
#: The ground: the episode ends with ``crashed`` when z falls to it, m.
GROUND_Z = 0.0


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward (see :class:`QuadrotorEnv`); every field ≥ 0."""

    alive: float = 1.0
    """w_alive: paid every step."""
    attitude: float = 1.0
    """w_q: weight of the geodesic attitude error θ/π."""
    rate: float = 0.1
    """w_Ω: weight of the saturated body-rate error."""
    rate_scale: float = 10.0
    """Ω_s, rad/s: rate error at which its term saturates."""
    altitude: float = 0.5
    """w_z: weight of the saturated altitude error."""
    altitude_scale: float = 1.0
    """z_s, m: altitude error at which its term saturates."""
    smoothness: float = 0.05
    """w_u: weight of ||a_k − a_{k−1}||²/16."""
    crash: float = 100.0
    """w_crash: paid once when the episode ends crashed or diverged."""

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"RewardWeights.{name}={value!r}: must be finite and >= 0")
        if self.rate_scale == 0 or self.altitude_scale == 0:
            raise ValueError("RewardWeights.rate_scale and altitude_scale must be > 0")

    def as_array(self) -> np.ndarray:
        return np.array(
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


@dataclass(frozen=True)
class PlantConfig:
    """Which plant is simulated and how (validated keyword arguments of every env)."""

    plant: str = "full"
    params: QuadrotorParams = field(default_factory=QuadrotorParams)
    physics_substeps: int = 4
    gyro_noise_std: float = 0.0

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise ValueError(f"unknown plant {self.plant!r}; valid plants: {list(PLANTS)}")
        if not isinstance(self.params, QuadrotorParams):
            raise ValueError(
                "params must be a quad_env.QuadrotorParams, e.g. "
                "QuadrotorParams().replace(mass=0.6)"
            )
        substeps = self.physics_substeps
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)):
            raise ValueError(f"physics_substeps must be an integer >= 1, got {substeps!r}")
        if not 1 <= substeps <= 1000:
            raise ValueError(f"physics_substeps must be in [1, 1000], got {substeps}")
        if not np.isfinite(self.gyro_noise_std) or self.gyro_noise_std < 0:
            raise ValueError(f"gyro_noise_std must be >= 0 rad/s, got {self.gyro_noise_std!r}")

    @property
    def motor(self) -> bool:
        """Whether rotor speeds follow the first-order motor model (the ``"full"`` plant)."""
        return self.plant == "full"


class Task(Protocol):
    """What a task adds to the plant: its initial states and its reference over time."""

    #: Option keys ``reset(options=...)`` accepts besides ``"state"``.
    option_keys: tuple[str, ...]

    def sample(
        self, rng: np.random.Generator, n: int, params: QuadrotorParams, options: dict[str, Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Initial states (n, 17) and per-episode task parameters (n, k)."""
        ...

    def reference(
        self, t: np.ndarray, task_params: np.ndarray, params: QuadrotorParams
    ) -> np.ndarray:
        """Reference vectors (n, REF_DIM) at times t (n,) for task parameters (n, k)."""
        ...


def check_options(options: dict[str, Any] | None, allowed: tuple[str, ...]) -> dict[str, Any]:
    """A copy of ``options`` after checking its keys against ``allowed`` and ``"state"``."""
    options = dict(options or {})
    unknown = sorted(set(options) - {"state", *allowed})
    if unknown:
        raise ValueError(
            f"unknown reset option(s) {unknown}; valid options: {sorted({'state', *allowed})}"
        )
    return options


def check_state(state: Any, params: QuadrotorParams, n: int | None = None) -> np.ndarray:
    """Validate a user-given plant state (17,) or (n, 17); returns a float64 (n, 17) copy."""
    arr = np.array(state, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None]
    want = f"({STATE_DIM},)" if n is None else f"({STATE_DIM},) or ({n}, {STATE_DIM})"
    if arr.ndim != 2 or arr.shape[1] != STATE_DIM or (n is not None and arr.shape[0] not in (1, n)):
        raise ValueError(
            f"options['state'] must have shape {want} "
            f"[p(3), v(3), q(4, w first), Ω(3), ω_rotors(4)], got shape {np.shape(state)}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError("options['state'] must be finite (it contains NaN or inf)")
    norm = np.linalg.norm(arr[:, QUAT], axis=1)
    if np.any(np.abs(norm - 1.0) > 1e-6):
        raise ValueError(
            f"options['state'] quaternion (entries 6:10) must have unit norm, got norm "
            f"{norm.tolist()}; normalise it first (q / np.linalg.norm(q))"
        )
    rotors = arr[:, ROTORS]
    if np.any(rotors < 0) or np.any(rotors > params.omega_max):
        raise ValueError(
            f"options['state'] rotor speeds (entries 13:17) must lie in [0, {params.omega_max}] "
            f"rad/s, got {rotors.tolist()}"
        )
    arr[:, QUAT] /= norm[:, None]
    if n is not None and arr.shape[0] == 1:
        arr = np.repeat(arr, n, axis=0)
    return arr


def reference_info(ref: np.ndarray) -> dict[str, Any]:
    """``info["reference"]``: the named parts of one reference vector plus the vector itself."""
    s = REF_LAYOUT.slices
    return {
        "q": ref[s["q_ref"]].copy(),
        "omega": ref[s["omega_ref"]].copy(),
        "domega": ref[s["domega_ref"]].copy(),
        "z": float(ref[s["z_ref"].start]),
        "vz": float(ref[s["vz_ref"].start]),
        "vector": ref.copy(),
    }


class PlantBatch:
    """The arrays the compiled kernel works on for n vehicles, and its two calls.

    Shared by the single env (n = 1) and the vector env, so both step the same code.
    """

    def __init__(
        self, n: int, config: PlantConfig, weights: RewardWeights, max_attitude_error: float | None
    ) -> None:
        p = config.params
        lost = np.inf if max_attitude_error is None else float(max_attitude_error)
        self.config = config
        self.params = p.as_array()[None]
        self.weights = weights.as_array()
        self.limits = np.array([RATE_LIMIT, SPEED_LIMIT, POSITION_LIMIT, GROUND_Z, lost])
        self.state = np.zeros((n, STATE_DIM))
        self.last_action = np.full((n, 4), p.hover_action)
        self.cmd = np.zeros((n, 4))
        self.noise = np.zeros((n, 3))
        self.obs = np.zeros((n, OBS.dim), dtype=np.float32)
        self.terms = np.zeros((n, len(_kernel.REWARD_TERMS) + 1))  # the terms, then the reward
        self.flags = np.zeros((n, 3), dtype=np.bool_)

    def observe(self, refs: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Observation, reward terms and flags of the rows (all when None) at ``refs``."""
        if rows is None:
            self._observe(
                self.state, refs, self.noise, self.last_action, self.obs, self.terms, self.flags
            )
            return
        obs, terms, flags = self.obs[rows], self.terms[rows], self.flags[rows]
        self._observe(
            self.state[rows], refs, self.noise[rows], self.last_action[rows], obs, terms, flags
        )
        self.obs[rows], self.terms[rows], self.flags[rows] = obs, terms, flags

    def _observe(self, state, refs, noise, last, obs, terms, flags) -> None:
        _kernel.observe(
            state,
            refs,
            noise,
            last,
            last,
            self.params,
            self.weights,
            self.limits,
            _kernel.OBS_INV_SCALE,
            _kernel.OBS_LOW,
            _kernel.OBS_HIGH,
            obs,
            terms,
            flags,
        )

    def step(self, actions: np.ndarray, refs: np.ndarray) -> bool:
        """One control step of every vehicle; False (nothing changed) on a non-finite action."""
        return bool(
            _kernel.env_step(
                actions,
                self.last_action,
                self.cmd,
                self.state,
                self.params,
                TS,
                self.config.physics_substeps,
                self.config.motor,
                refs,
                self.noise,
                self.weights,
                self.limits,
                _kernel.OBS_INV_SCALE,
                _kernel.OBS_LOW,
                _kernel.OBS_HIGH,
                self.obs,
                self.terms,
                self.flags,
            )
        )


def valid_kwargs(cls: type) -> list[str]:
    """Keyword arguments an env class takes: its own and those of every base up to the plant."""
    names: set[str] = set()
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is not None and klass is not object and klass.__module__.startswith("quad_env"):
            sig = inspect.signature(init)
            names |= {
                n
                for n, p in sig.parameters.items()
                if p.kind == p.KEYWORD_ONLY and n not in ("self", "task")
            }
    return sorted(names)


class QuadrotorEnv(gym.Env[np.ndarray, np.ndarray]):
    """Base of the quadrotor envs: the plant, the step, the observation, reward and rendering.

    Subclasses supply a :class:`Task`. The reward of every task is

    ``r = w_alive − w_q θ/π − w_Ω min(||Ω − Ω_r||/Ω_s, 1) − w_z min(|z − z_r|/z_s, 1)
    − w_u ||a_k − a_{k−1}||²/16 − w_crash·[crashed or diverged]``

    with θ the geodesic angle between q and q_r (see :class:`RewardWeights`), each term in
    ``info["reward_<name>"]``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}  # noqa: RUF012

    #: Episode length used to pre-tabulate the reference, s (registration sets the time limit).
    horizon: float = 10.0

    def __init__(
        self,
        task: Task,
        *,
        plant: str = "full",
        params: QuadrotorParams | None = None,
        physics_substeps: int = 4,
        gyro_noise_std: float = 0.0,
        reward_weights: RewardWeights | None = None,
        max_attitude_error: float | None = None,
        render_mode: str | None = None,
        **unknown: Any,
    ) -> None:
        if unknown:
            raise TypeError(
                f"{type(self).__name__} got unknown keyword argument(s) {sorted(unknown)}; "
                f"valid keyword arguments: {valid_kwargs(type(self))}"
            )
        self.config = PlantConfig(
            plant,
            params if params is not None else QuadrotorParams(),
            physics_substeps,
            float(gyro_noise_std),
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r}; valid: {self.metadata['render_modes']} "
                "or None"
            )
        if reward_weights is not None and not isinstance(reward_weights, RewardWeights):
            raise ValueError("reward_weights must be a quad_env.RewardWeights or None")
        self.reward_weights = reward_weights or RewardWeights()
        self.render_mode = render_mode
        self.task = task
        self.dt = TS
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(OBS.low, OBS.high, dtype=np.float32)
        if max_attitude_error is not None and not (
            np.isfinite(max_attitude_error) and 0 < max_attitude_error <= np.pi
        ):
            raise ValueError(
                f"max_attitude_error must be in (0, π] rad or None, got {max_attitude_error!r}"
            )
        self.max_attitude_error = max_attitude_error
        self._plant = PlantBatch(1, self.config, self.reward_weights, max_attitude_error)
        self._action = np.zeros((1, 4))
        self._task_params = np.zeros((1, 0))
        self._table = np.zeros((0, REF_DIM))
        self._k = 0
        self._trail: list[np.ndarray] = []
        self._renderer: Any = None

    # -- plant access ---------------------------------------------------------------------
    @property
    def params(self) -> QuadrotorParams:
        """The vehicle's parameters."""
        return self.config.params

    @property
    def plant(self) -> str:
        """``"full"`` or ``"ideal"``."""
        return self.config.plant

    @property
    def state(self) -> np.ndarray:
        """A copy of the plant state ``[p, v, q (w first), Ω, ω_rotors]``, shape (17,)."""
        return self._plant.state[0].copy()

    @property
    def time(self) -> float:
        """Time since the reset, s."""
        return self._k * TS

    def reference_at(self, k: int) -> np.ndarray:
        """The task's reference vector at step k of this episode, shape (REF_DIM,)."""
        if k >= self._table.shape[0]:
            extra = np.arange(self._table.shape[0], 2 * k + 2) * TS
            more = self.task.reference(
                extra, np.repeat(self._task_params, extra.size, axis=0), self.params
            )
            self._table = np.concatenate([self._table, more])
        return self._table[k]

    # -- Gymnasium API --------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        opts = check_options(options, self.task.option_keys)
        user_state = opts.pop("state", None)
        state, self._task_params = self.task.sample(self.np_random, 1, self.params, opts)
        if user_state is not None:
            state = check_state(user_state, self.params)
        self._plant.state[:] = state
        steps = round(self.horizon / TS) + 2
        t = np.arange(steps) * TS
        self._table = self.task.reference(
            t, np.repeat(self._task_params, steps, axis=0), self.params
        )
        self._k = 0
        self._plant.last_action[:] = self.params.hover_action
        self._trail = [self._plant.state[0, :3].copy()]
        self._draw_noise()
        ref = self._table[0][None]
        self._plant.observe(ref)
        info = {
            "state": self._plant.state[0].copy(),
            "reference": reference_info(self._table[0]),
            "t": 0.0,
            "crashed": bool(self._plant.flags[0, 0]),
            "diverged": bool(self._plant.flags[0, 1]),
            "lost_track": bool(self._plant.flags[0, 2]),
        }
        return self._plant.obs[0].copy(), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (4,):
            raise ValueError(
                f"action must have shape (4,) (one value in [-1, 1] per rotor), got shape {a.shape}"
            )
        self._action[0] = a
        ref = self.reference_at(self._k + 1)
        self._draw_noise()
        ok = self._plant.step(self._action, ref[None])
        if not ok:
            raise ValueError(
                f"action contains NaN or inf ({a.tolist()}); the state is unchanged. "
                "Pass finite values in [-1, 1]."
            )
        self._k += 1
        if self.render_mode is not None:
            self._trail.append(self._plant.state[0, :3].copy())
            del self._trail[:-300]
        terms = self._plant.terms[0].tolist()
        reward = terms.pop()
        crashed, diverged = bool(self._plant.flags[0, 0]), bool(self._plant.flags[0, 1])
        lost = bool(self._plant.flags[0, 2])
        info: dict[str, Any] = {
            "state": self._plant.state[0].copy(),
            "reference": reference_info(ref),
            "t": self._k * TS,
            "crashed": crashed,
            "diverged": diverged,
            "lost_track": lost,
        }
        for name, value in zip(_kernel.REWARD_TERMS, terms, strict=True):
            info["reward_" + name] = value
        return self._plant.obs[0].copy(), reward, crashed or diverged or lost, False, info

    def _draw_noise(self) -> None:
        if self.config.gyro_noise_std > 0.0:
            self._plant.noise[0] = self.np_random.normal(0.0, self.config.gyro_noise_std, size=3)

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """An RGB frame (H, W, 3) uint8 of the body axes and the recent path (rgb_array)."""
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
            return None
        from quad_env.render import draw_frame

        ref_q = self._table[min(self._k, self._table.shape[0] - 1), :4]
        return draw_frame(self._plant.state[0], ref_q, np.array(self._trail), self.params.L)


COMMON_DOC = """
    ## Action Space

    ``Box(-1, 1, (4,), float32)``: one value per rotor, mapped linearly to the rotor speed
    command ``ω_i = ω_max (a_i + 1)/2`` (the paper's nominal speed ω/ω_max = (a + 1)/2).

    | index | rotor | position (body) | spin (seen from above) | unit |
    |-------|-------|-----------------|------------------------|------|
    | 0 | 1 front-left  | (+L, +L) | counter-clockwise | - |
    | 1 | 2 rear-left   | (−L, +L) | clockwise         | - |
    | 2 | 3 rear-right  | (−L, −L) | counter-clockwise | - |
    | 3 | 4 front-right | (+L, −L) | clockwise         | - |

    Out-of-range actions are clipped; a NaN or infinite action raises ``ValueError`` and leaves
    the state unchanged; a shape other than (4,) raises ``ValueError``.

    ## Observation Space

    A flat float32 ``Box`` with finite bounds, 37 entries, laid out by ``quad_env.OBS``
    (read fields by name: ``quad_env.OBS.get(obs, "omega")`` gives rad/s). Entry = value/scale,
    clipped to the bounds.

    | field | size | scale | physical bounds | meaning |
    |-------|------|-------|-----------------|---------|
    | q | 4 | 1 | [−1, 1] | attitude quaternion, body to world, w first |
    | omega | 3 | 10 | ±100 rad/s | body rates Ω (with gyro noise if set) |
    | pos | 3 | 10 | ±100 m | position, world frame, z up |
    | vel | 3 | 5 | ±30 m/s | velocity, world frame |
    | rotor | 4 | 1 | [0, 1] | measured rotor speeds ω_i/ω_max |
    | rot_err | 3 | 1 | ±π rad | rotation vector of q_ref* ⊗ q (body frame) |
    | q_ref | 4 | 1 | [−1, 1] | desired attitude |
    | omega_ref | 3 | 10 | ±100 rad/s | desired body rates |
    | domega_ref | 3 | 100 | ±2000 rad/s² | desired angular acceleration |
    | torque_ref | 3 | 1 | ±10 N m | feed-forward torque J Ω̇_r − (J Ω_r) × Ω_r |
    | z_ref | 1 | 10 | ±100 m | desired altitude |
    | vz_ref | 1 | 5 | ±30 m/s | desired vertical velocity (0 when none) |
    | az_ref | 1 | 10 | ±100 m/s² | desired vertical acceleration (0 when none) |
    | thrust_ref | 1 | 10 | [0, 100] N | feed-forward collective thrust (0 = none) |

    ## Rewards

    ``r = w_alive − w_q θ/π − w_Ω min(‖Ω − Ω_r‖/Ω_s, 1) − w_z min(|z − z_r|/z_s, 1)
    − w_u ‖a_k − a_{k−1}‖²/16 − w_crash 1[crashed ∨ diverged]``

    θ is the geodesic angle between q and q_r. Defaults (``RewardWeights``): w_alive = 1,
    w_q = 1, w_Ω = 0.1, Ω_s = 10 rad/s, w_z = 0.5, z_s = 1 m, w_u = 0.05, w_crash = 100.
    The terms are ``info["reward_alive" | "reward_attitude" | "reward_rate" |
    "reward_altitude" | "reward_smoothness" | "reward_crash"]`` and add up to r exactly.

    ## Episode End

    Termination: ``crashed`` (z ≤ 0, the ground) or ``diverged`` (a non-finite state,
    ‖Ω‖ > 100 rad/s, ‖v‖ > 30 m/s or |p_i| > 100 m), both also in ``info``; with
    ``max_attitude_error`` set, also ``lost_track`` (θ above it, e.g. for RL training).
    Truncation: the time limit of the registration (``max_episode_steps``).

    ## Arguments (every task)

    | keyword | default | meaning |
    |---------|---------|---------|
    | plant | "full" | "full": first-order motors (``params.motor_tau``), measured rotor |
    |       |        | speeds; "ideal": eq. (1) exactly, rotors follow commands at once |
    | params | QuadrotorParams() | the vehicle (paper Table 2), incl. motor_tau and body drag |
    | physics_substeps | 4 | RK4 steps per 10 ms control step (env.dt = 0.01 s exactly) |
    | gyro_noise_std | 0.0 | std of white noise on the observed Ω, rad/s |
    | reward_weights | RewardWeights() | weights of the reward above |
    | max_attitude_error | None | end the episode (``lost_track``) once θ exceeds it, rad |
    | render_mode | None | "rgb_array": body axes and recent path, 400×400 |

    ``info``: ``"state"`` (true 17-vector), ``"reference"`` (dict with ``"q"``, ``"omega"``,
    ``"domega"``, ``"z"``, ``"vz"``, ``"vector"``), ``"t"``, ``"crashed"``, ``"diverged"``
    and the reward terms. ``env.unwrapped.state`` is a copy of the plant state;
    ``reset(options={"state": s})`` sets it (17 numbers, unit quaternion).
"""
