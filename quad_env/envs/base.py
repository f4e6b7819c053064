"""The single-env base of every task (plant, step, observation, reward, rendering) and its docs."""

from __future__ import annotations

import inspect
import sys
import types
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.error import ResetNeeded

from quad_env.disturbances.family import VehicleFamily
from quad_env.disturbances.faults import FaultModel, fault_info
from quad_env.disturbances.kicks import KickModel
from quad_env.disturbances.randomization import VehicleMix, VehicleRandomization
from quad_env.disturbances.wind import WindModel
from quad_env.envs.config import PlantConfig
from quad_env.envs.pipeline import Pipeline
from quad_env.envs.task import Task, check_options, reference_info
from quad_env.infra.checks import check_number
from quad_env.sim import _kernel
from quad_env.sim.observation import OBS
from quad_env.sim.params import TS, QuadrotorParams
from quad_env.sim.reward import REWARD_DOC, REWARD_KEYS, RewardWeights
from quad_env.sim.sensors import SensorModel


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


def late_rows(task: Task, task_params: np.ndarray, max_episode_steps: int | None) -> list[int]:
    """The rows of ``task_params`` whose reference still moves after ``max_episode_steps``
    (a flip that the time limit would cut off); none without a limit or an end."""
    end = getattr(task, "episode_end", None)
    if max_episode_steps is None or end is None:
        return []
    limit = max_episode_steps * TS + 1e-9
    return [i for i, row in enumerate(np.atleast_2d(task_params)) if end(row) > limit]


def late_message(which: str, max_episode_steps: int) -> str:
    """The error for :func:`late_rows`: what moved past the limit and what to pass instead."""
    return (
        f"the reset options make the reference of {which} move past the time limit of "
        f"{max_episode_steps * TS:g} s (max_episode_steps={max_episode_steps}): the flip would "
        "be cut off; pass an earlier flip_start or a shorter flip_duration"
    )


def wrapping_time_limit(env: gym.Env, depth: int = 16) -> int | None:  # type: ignore[type-arg]
    """The ``max_episode_steps`` of the ``TimeLimit`` wrapper whose ``reset`` is calling
    ``env.reset`` (None when no TimeLimit wraps it).

    ``gym.make`` puts its time limit in a wrapper and gives the unwrapped env none (its spec
    says ``max_episode_steps=None``), and Gymnasium refuses ``additional_wrappers`` on ids
    with a vector entry point, so the env finds the wrapper on the call stack: the frames
    above its ``reset`` up to ``depth``, through its wrappers' methods (and the functions
    they call, such as the env checker's), ending at the first frame of anything else.
    """
    frame: types.FrameType | None = sys._getframe(1)
    for _ in range(depth):
        if frame is None:
            return None
        owner = frame.f_locals.get("self")
        if isinstance(owner, gym.wrappers.TimeLimit) and owner.unwrapped is env:
            return int(owner._max_episode_steps)
        if (
            owner is not None
            and owner is not env
            and not (isinstance(owner, gym.Wrapper) and owner.unwrapped is env)
        ):
            return None
        frame = frame.f_back
    return None


class QuadrotorEnv(gym.Env[np.ndarray, np.ndarray]):
    """Base of the quadrotor envs: the plant, the step, the observation, reward and rendering.

    Subclasses supply a :class:`quad_env.envs.task.Task`; the documentation page of each env is
    assembled by :func:`env_doc`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}  # noqa: RUF012

    #: Episode length used to pre-tabulate the reference, s (registration sets the time limit).
    horizon: float = 10.0

    def __init__(
        self,
        task: Task,
        *,
        plant: str = "full",
        params: QuadrotorParams | dict[str, float] | None = None,
        randomize: VehicleRandomization | VehicleFamily | VehicleMix | dict[str, Any] | None = None,
        physics_substeps: int = 4,
        gyro_noise_std: float = 0.0,
        sensors: SensorModel | dict[str, Any] | None = None,
        wind: WindModel | dict[str, Any] | None = None,
        kicks: KickModel | dict[str, Any] | None = None,
        faults: FaultModel | dict[str, Any] | None = None,
        reward_weights: RewardWeights | dict[str, float] | None = None,
        max_attitude_error: float | None = None,
        render_mode: str | None = None,
        **unknown: Any,
    ) -> None:
        if unknown:
            raise TypeError(
                f"{type(self).__name__} got unknown keyword argument(s) {sorted(unknown)}; "
                f"valid keyword arguments: {valid_kwargs(type(self))}"
            )
        self.config = PlantConfig(plant, params, physics_substeps, gyro_noise_std, randomize)  # type: ignore[arg-type]
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r}; valid: {self.metadata['render_modes']} "
                "or None"
            )
        self.reward_weights = RewardWeights.coerce(reward_weights)
        self.render_mode = render_mode
        self.task = task
        self.dt = TS
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(OBS.low, OBS.high, dtype=np.float32)
        if max_attitude_error is not None:
            max_attitude_error = check_number(
                "max_attitude_error", max_attitude_error, 0.0, np.pi, low_open=True, unit="rad"
            )
        self.max_attitude_error = max_attitude_error
        self.sensor_model = SensorModel.coerce(sensors)
        self.wind_model = WindModel.coerce(wind)
        if self.wind_model is not None:
            self.wind_model.check(self.params)
        self.kick_model = KickModel.coerce(kicks)
        self.fault_model = FaultModel.coerce(faults)
        self.pipeline = self.make_pipeline(1, render=render_mode is not None)
        """The batch of one this env steps (plant, sensors, disturbances, references)."""
        self._row = np.zeros(1, dtype=np.int64)
        self._action = np.zeros((1, 4))
        self._started = False
        self._ended = ""
        self._vehicle_info: dict[str, float] = {}
        self.time_limit: int | None = None  # max_episode_steps of a TimeLimit above, if any
        self._renderer: Any = None

    def make_pipeline(self, n: int, render: bool = False) -> Pipeline:
        """A batch of n rows of this env's task, plant, sensors, disturbances and faults (the
        single env steps one; the vector env builds its own from its prototype env)."""
        return Pipeline(
            n,
            self.task,
            self.config,
            self.reward_weights,
            self.max_attitude_error,
            self.sensor_model,
            self.wind_model,
            self.kick_model,
            self.horizon,
            render=render,
            faults=self.fault_model,
        )

    # -- plant access ---------------------------------------------------------------------
    @property
    def params(self) -> QuadrotorParams:
        """The nominal vehicle (references, feed-forward and controllers use it)."""
        return self.config.params

    @property
    def wind(self) -> np.ndarray:
        """The world air velocity the vehicle flies in now (the last RK4 step's), m/s, (3,)."""
        return self.pipeline.disturbances.air_velocity()[0]

    @property
    def vehicle(self) -> QuadrotorParams:
        """The true vehicle of this episode (``params`` unless ``randomize`` is set)."""
        return self.pipeline.vehicles[0]

    @property
    def plant(self) -> str:
        """``"full"`` or ``"ideal"``."""
        return self.config.plant

    @property
    def state(self) -> np.ndarray:
        """A copy of the plant state ``[p, v, q (w first), Ω, ω_rotors]``, shape (17,)."""
        return self.pipeline.plant.state[0].copy()

    @property
    def task_params(self) -> np.ndarray:
        """A copy of the task's parameters of this episode, shape (k,)."""
        return self.pipeline.task_params[0].copy()

    @property
    def time(self) -> float:
        """Time since the reset, s."""
        return float(self.pipeline.k[0]) * TS

    def reference_at(self, k: int) -> np.ndarray:
        """The task's reference vector at step k of this episode, shape (REF_DIM,).

        Steps past the pre-tabulated horizon are computed a chunk at a time and only the
        latest chunk is kept, so memory stays bounded however long an episode runs.
        """
        return self.pipeline.references(np.array([k]), self._row)[0]

    # -- Gymnasium API --------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        opts = check_options(options, self.task.option_keys)
        if not self._started or opts:  # the limit of gym.make (or any TimeLimit above)
            limit = wrapping_time_limit(self)
            if limit != self.time_limit:
                self.set_time_limit(limit)
        pipe, rngs = self.pipeline, [self.np_random]
        episodes = pipe.draw(rngs, self._row, opts)
        if opts and late_rows(self.task, episodes.task_params, self.time_limit):
            raise ValueError(late_message("this episode", self.time_limit or 0))
        pipe.reset_rows(rngs, self._row, episodes)
        self._vehicle_info = episodes.info(0)
        self._started, self._ended = True, ""
        flags = pipe.plant.flags[:, 0]
        info = {
            "state": pipe.plant.state[0].copy(),
            "reference": reference_info(pipe.refs[0]),
            "t": 0.0,
            "crashed": bool(flags[_kernel.F_CRASHED]),
            "diverged": bool(flags[_kernel.F_DIVERGED]),
            "lost_track": bool(flags[_kernel.F_LOST]),
            "vehicle": dict(self._vehicle_info),
        }
        if pipe.faults is not None:
            info["fault"] = fault_info(pipe.fault_table, 0)
        # the keys of a step's info, as Minari's record_infos needs: no step yet, so no reward
        info.update(dict.fromkeys(REWARD_KEYS, 0.0))
        return pipe.plant.obs[0].copy(), info

    def check_time_limit(self, max_episode_steps: int | None) -> None:
        """``ValueError`` if the task cannot be done within ``max_episode_steps`` (None: none).

        The vector env calls it with its limit when it is made; the single env at its first
        reset with the limit of the ``TimeLimit`` wrapper above it (``gym.make``'s, found by
        :func:`wrapping_time_limit`). Both then check at every reset that reset options do
        not move a flip past it.
        """

    def set_time_limit(self, max_episode_steps: int | None) -> None:
        """Check and keep the time limit of the episodes (None: none), for the resets."""
        self.check_time_limit(max_episode_steps)
        self.time_limit = max_episode_steps
        self.pipeline.max_steps = max_episode_steps

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._started:
            raise ResetNeeded("call env.reset() before env.step(): no episode has started")
        if self._ended:
            raise ResetNeeded(
                f"the episode has ended ({self._ended}); call env.reset() before stepping again"
            )
        shape = np.shape(action)
        if shape != (4,):
            raise ValueError(
                f"action must have shape (4,) (one value in [-1, 1] per rotor), got shape {shape}"
            )
        self._action[0] = action  # (as float64)
        pipe = self.pipeline
        if not pipe.step([self.np_random], self._action, self._row):
            raise ValueError(
                f"action contains NaN or inf ({self._action[0].tolist()}); the state is "
                "unchanged. Pass finite values in [-1, 1]."
            )
        plant = pipe.plant
        terms = plant.terms[:, 0].tolist()
        reward = terms.pop()
        flags = plant.flags[:, 0].tolist()
        crashed, diverged = flags[_kernel.F_CRASHED], flags[_kernel.F_DIVERGED]
        lost = flags[_kernel.F_LOST]
        info: dict[str, Any] = {
            "state": plant.state[0].copy(),
            "reference": reference_info(pipe.refs[0]),
            "t": float(pipe.k[0]) * TS,
            "crashed": crashed,
            "diverged": diverged,
            "lost_track": lost,
            "vehicle": dict(self._vehicle_info),
        }
        if pipe.faults is not None:
            info["fault"] = fault_info(pipe.fault_table, 0)
        info.update(zip(REWARD_KEYS, terms, strict=True))
        terminated = crashed or diverged or lost
        if terminated:
            self._ended = "crashed" if crashed else "diverged" if diverged else "lost_track"
        return plant.obs[0].copy(), reward, terminated, False, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """An RGB frame (H, W, 3) uint8 of the body axes and the recent path (rgb_array)."""
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
            return None
        from quad_env.envs.render import draw_frame

        pipe = self.pipeline
        ref_q = pipe.refs[0, :4]
        return draw_frame(pipe.plant.state[0], ref_q, np.array(pipe.trails[0]), self.params.L)


# -- the documentation page of each env ------------------------------------------------------
_ACTION_DOC = """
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
"""

_EPISODE_END_DOC = """
    Termination: ``crashed`` (z ≤ 0, the ground) or ``diverged`` (a non-finite state,
    ‖Ω‖ > 100 rad/s, ‖v‖ > 30 m/s or |p_i| > 100 m), both also in ``info``; with
    ``max_attitude_error`` set, also ``lost_track`` (θ above it, e.g. for RL training).
    Stepping after termination without ``reset()`` raises ``gymnasium.error.ResetNeeded``.
    Truncation: the time limit of the registration (``max_episode_steps``).
"""

_ARGUMENTS_DOC = """
    | keyword | default | meaning |
    |---------|---------|---------|
    | plant | "full" | "full": first-order motors (``params.motor_tau``), measured rotors; |
    |       |        | "ideal": eq. (1) exactly, rotors follow commands at once |
    | params | QuadrotorParams() | the **nominal** vehicle (paper Table 2), or a dict of its |
    |        |                   | fields |
    | randomize | None | draw the **true** vehicle per episode: ``VehicleRandomization`` |
    |           |      | (or a dict): ranges of mass, Ix, Iy, Iz, L, kt, kc, motor_tau as |
    |           |      | factors of the nominal value, gyro_noise_std in rad/s; or a |
    |           |      | ``VehicleFamily`` (``{"family": {"mass": (0.03, 2.5)}}``): vehicles |
    |           |      | of any size, by Froude scaling laws fitted to the vehicle zoo; or |
    |           |      | a ``VehicleMix`` (``{"mix": [draw, draw], "weights": [1, 1]}``) |
    | physics_substeps | 4 | RK4 steps per 10 ms control step (env.dt = 0.01 s exactly) |
    | gyro_noise_std | 0.0 | std of white noise on the observed Ω, rad/s |
    | sensors | None | ``SensorModel`` (or dict): gyro bias walk, attitude, position, |
    |         |      | velocity, rotor-speed noise, observation and action delay (steps, |
    |         |      | or a (low, high) range drawn per episode) |
    | wind | None | ``WindModel`` (or dict): mean wind (fixed, or a speed range in a |
    |      |      | random heading per episode) plus MIL-F-8785C Dryden turbulence at the |
    |      |      | physics rate, acting through the drag on v − v_wind (needs a vehicle |
    |      |      | with drag) and optionally as a centre-of-pressure torque |
    | kicks | None | ``KickModel`` (or dict): Poisson force/torque impulses (rate /s, |
    |       |      | force N, torque N m, duration s) |
    | faults | None | ``FaultModel`` (or dict): per episode a weak rotor (thrust loss), |
    |        |      | battery sag (ω_max falling), a payload picked up at a random time |
    |        |      | (mass, inertia, centre-of-mass offset); ``info["fault"]`` |
    | reward_weights | RewardWeights() | weights of the reward above (or a dict of them) |
    | max_attitude_error | None | end the episode (``lost_track``) once θ exceeds it, rad |
    | render_mode | None | "rgb_array": body axes and recent path, 400×400 |

    ``info``: ``"state"`` (the true 17-vector), ``"reference"`` (dict with ``"q"``,
    ``"omega"``, ``"domega"``, ``"z"``, ``"vz"``, ``"vector"``), ``"t"``, ``"crashed"``,
    ``"diverged"``, ``"lost_track"``, the reward terms ``"reward_<name>"`` (zeros after a
    reset) and ``"vehicle"`` (every field of the episode's true vehicle and its gyro noise
    std), with ``faults`` also ``"fault"`` (the episode's draw, ``FAULT_KEYS``). A reset's
    info and a step's have the same keys and types, as dataset recorders (Minari's
    ``record_infos``) need.
    ``env.unwrapped.state`` is a copy of the plant state; ``reset(options={"state": s})``
    sets it (17 numbers, unit quaternion). ``env.unwrapped.wind`` is the world air velocity
    the vehicle flies in (m/s).
"""


def observation_table() -> str:
    """The observation space as a Markdown table, generated from :data:`quad_env.OBS`."""
    lines = [
        "    | field | entries | scale | physical bounds | unit | meaning |",
        "    |-------|---------|-------|-----------------|------|---------|",
    ]
    for f in OBS.fields:
        s = OBS.slices[f.name]
        lines.append(
            f"    | {f.name} | {s.start}:{s.stop} | {f.scale:g} | "
            f"[{f.bound[0]:g}, {f.bound[1]:g}] | {f.unit} | {f.doc} |"
        )
    return "\n".join(lines)


def env_doc(
    summary: str, description: str, starting_state: str, arguments: str, history: str
) -> str:
    """An env's documentation page in Gymnasium's section order."""
    obs = (
        f"\n    A flat float32 ``Box`` with finite bounds, {OBS.dim} entries, laid out by "
        '``quad_env.OBS`` (read\n    fields by name: ``quad_env.OBS.get(obs, "omega")`` '
        "gives rad/s). Entry = value/scale, clipped\n    to the bounds. The reference part "
        "(``q_ref`` on) comes from the **nominal** vehicle.\n\n" + observation_table() + "\n"
    )
    sections = [
        ("Description", description),
        ("Action Space", _ACTION_DOC),
        ("Observation Space", obs),
        ("Rewards", REWARD_DOC),
        ("Starting State", starting_state),
        ("Episode End", _EPISODE_END_DOC),
        ("Arguments", arguments + "\n    Every task also takes:\n" + _ARGUMENTS_DOC),
        ("Version History", history),
    ]
    body = "".join(f"\n    ## {title}\n{text.rstrip()}\n" for title, text in sections)
    return summary + "\n" + body
