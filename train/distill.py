"""Teacher–student distillation: a model-based controller's actions taught to a policy (DAgger)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from train.config import LOSSES, VEHICLES

#: Observations per gradient step of the regression.
BATCH = 512
#: A label this close to a bound of the action box is at the bound.
AT_BOUND = 1e-6


@dataclass(frozen=True)
class Distillation:
    """What ``python -m train --teacher geometric`` (or another teacher) does before RL: the
    ``--teacher-*`` options.

    DAgger (Ross et al. 2011) with noise injection (DART, Laskey et al. 2017): in the first round
    the teacher flies the training envs, in each later round the student flies them, and in every
    round the teacher labels each visited observation with its own action. The executed
    actions get Gaussian noise of std ``noise`` (in action units), so the data covers the
    states just off the flown path that the student will meet. After each round the policy's
    action mean is fitted by least squares to every label so far (``epochs`` passes). The
    policy's action std is then set to ``noise``, so RL after it explores on that scale.
    """

    teacher: str
    """A name of ``controllers.make`` (e.g. ``geometric``), built as ``vehicle`` says."""
    steps: int
    """Env steps (all envs together) per round."""
    rounds: int
    """DAgger rounds (1: behaviour cloning of the teacher alone)."""
    noise: float
    """Std of the noise on the executed actions."""
    epochs: int
    """Passes over the data after each round."""
    vehicle: str = "nominal"
    """Whom the teacher is built for: ``"nominal"``, the task's nominal vehicle (one teacher
    for every env, as evaluate builds a controller), or ``"true"``, each env's true vehicle
    of its episode (one teacher per env, rebuilt at each episode start: privileged
    information the student never sees, for students of randomised or scaled vehicles)."""
    learning_rate: float = 1e-3
    """Adam's step size for the regression."""
    kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of ``controllers.make`` for the teacher (e.g. ``{"rotor_tau": 0}``:
    geometric or PID with the rotors' lag inverted)."""
    loss: str = "mse"
    """The regression's error: ``"mse"``, the squared difference of mean and label; or
    ``"box"``, the same on the actions as flown: where the label is at a bound of the action
    box, a mean beyond that bound counts as the bound (the env clips it), so a teacher's
    saturated, bang-bang commands are matched without pulling the mean inside the box."""


def _native_env(venv: Any) -> Any:
    """The :class:`train.vec_env.QuadVecEnv` under SB3's wrappers."""
    from train.vec_env import QuadVecEnv

    inner = venv
    while not isinstance(inner, QuadVecEnv):
        if not hasattr(inner, "venv"):
            raise TypeError(f"distillation needs the native QuadVecEnv, got {type(venv).__name__}")
        inner = inner.venv
    return inner


def feedforward_for(obs: np.ndarray, planned_for: Any, vehicle: Any) -> np.ndarray:
    """The observation ``obs`` (OBS_DIM,) whose reference was made for the vehicle
    ``planned_for`` with its feed-forward made for ``vehicle`` (both
    :class:`quad_env.QuadrotorParams`): the same motion asked of another vehicle. A planned
    thrust ``thrust_ref`` = m a becomes m' a, and a feed-forward torque ``torque_ref`` =
    J Ω̇_r − (J Ω_r) × Ω_r becomes J' Ω̇_r − (J' Ω_r) × Ω_r; a feed-forward the task does not
    give (zero) stays zero. Each is clipped to the observation's bounds, as the env clips."""
    from quad_env import OBS

    out = np.array(obs, dtype=np.float64)
    thrust = OBS.slices["thrust_ref"]
    out[thrust] *= vehicle.mass / planned_for.mass
    torque = OBS.slices["torque_ref"]
    if np.any(out[torque] != 0.0):
        rate, accel = OBS.get(out, "omega_ref"), OBS.get(out, "domega_ref")
        dj = np.array([vehicle.Ix, vehicle.Iy, vehicle.Iz]) - np.array(
            [planned_for.Ix, planned_for.Iy, planned_for.Iz]
        )
        extra = dj * accel - np.cross(dj * rate, rate)  # (J' − J) Ω̇ − ((J' − J) Ω) × Ω
        out[torque] += extra / OBS.field("torque_ref").scale
    for part in (thrust, torque):
        out[part] = np.clip(out[part], OBS.low[part], OBS.high[part])
    return out.astype(np.asarray(obs).dtype)


class TrueVehicleTeachers:
    """One teacher per env, each built for its env's true vehicle of the episode now and
    given the reference's feed-forward for that vehicle (:func:`feedforward_for`: a plan is
    made for the nominal vehicle, and its thrust would make a lighter vehicle climb away)."""

    def __init__(self, name: str, native: Any, kwargs: dict[str, Any] | None = None) -> None:
        self.name = name
        self.kwargs = dict(kwargs or {})
        self.envs = native.venv.unwrapped
        self.nominal = self.envs.pipeline.config.params
        self.rows: list[Any] = [None] * native.num_envs

    def reset(self) -> None:
        self.rows = [None] * len(self.rows)

    def predict(self, obs: np.ndarray, episode_start: np.ndarray) -> tuple[np.ndarray, None]:
        import controllers

        vehicles = self.envs.vehicles
        out = np.empty((len(self.rows), 4), dtype=np.float32)
        for i, teacher in enumerate(self.rows):
            if teacher is None or episode_start[i]:
                teacher = self.rows[i] = controllers.make(
                    self.name, None, **{**self.kwargs, "params": vehicles[i]}
                )
            seen = feedforward_for(obs[i], self.nominal, vehicles[i])
            out[i] = teacher.predict(seen[None])[0][0]
        return out, None


def check_teacher(
    name: str, vehicle: str = "nominal", kwargs: dict[str, Any] | None = None
) -> None:
    """A ValueError naming the valid choices unless ``name`` is a controller of
    ``controllers.make``, ``vehicle`` one of :data:`train.config.VEHICLES` and ``kwargs``
    keyword arguments that build it (it is built once to tell)."""
    import controllers

    if name not in controllers.CONTROLLERS:
        raise ValueError(
            f"unknown --teacher {name!r}; valid: {sorted(controllers.CONTROLLERS)} (a "
            "model-based controller such as geometric, pid or tabulated)"
        )
    if vehicle not in VEHICLES:
        raise ValueError(f"unknown --teacher-vehicle {vehicle!r}; valid: {list(VEHICLES)}")
    if kwargs:
        try:
            controllers.make(name, None, **kwargs)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"--teacher-kwargs {kwargs} do not build {name!r}: {exc}") from exc


def make_teacher(
    name: str, venv: Any, vehicle: str = "nominal", kwargs: dict[str, Any] | None = None
) -> Any:
    """The controller ``name`` (``controllers.make``'s ``kwargs``) for the nominal vehicle of
    ``venv``'s envs, or (``vehicle="true"``) one per env for its true vehicle (checked by
    :func:`check_teacher`)."""
    import controllers

    check_teacher(name, vehicle, kwargs)
    native = _native_env(venv)
    if vehicle == "true":
        return TrueVehicleTeachers(name, native, kwargs)
    return controllers.make(name, native.venv.unwrapped, **(kwargs or {}))


def flown(teacher: Any, actions: np.ndarray) -> None:
    """Tell a teacher with a delay predictor which commands were flown instead of its own
    (its estimates of the loop's latency and the rotors' lag compare the measured rotor
    speeds with the commands sent)."""
    from controllers.estimation.latency import DelayPredictor

    if isinstance(teacher, TrueVehicleTeachers):
        for i, one in enumerate(teacher.rows):
            flown(one, actions[i : i + 1])
        return
    predictor = getattr(teacher, "latency", None)  # (the classical controllers' and sb3's)
    if isinstance(predictor, DelayPredictor):
        predictor.sent[:, 0] = np.clip((actions + 1.0) / 2.0, 0.0, 1.0)


def _student_mean(policy: Any, inputs: Any) -> Any:
    """The policy's action mean (deterministic action before clipping) for normalised inputs."""
    features = policy.pi_features_extractor(inputs)  # the actor's (a privileged critic's too)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def _beyond(labels: Any, error: Any) -> Any:
    """Where a mean lies beyond the bound of the action box its label is at (``error`` =
    mean − label): the env flies the bound there, as the label asks."""
    return ((labels >= 1.0 - AT_BOUND) & (error > 0)) | ((labels <= -1.0 + AT_BOUND) & (error < 0))


def fit(
    policy: Any,
    inputs: np.ndarray,
    targets: np.ndarray,
    epochs: int,
    lr: float,
    seed: int,
    batch: int = BATCH,
    loss: str = "mse",
) -> float:
    """Least-squares fit of the policy's action mean to ``targets`` (m, 4) at the normalised
    ``inputs`` (m, d), ``epochs`` shuffled passes of ``batch`` rows per step; returns the last
    pass's mean squared error (with ``loss="box"``, of the actions as flown: see
    :attr:`Distillation.loss`)."""
    import torch

    if loss not in LOSSES:
        raise ValueError(f"unknown distillation loss {loss!r}; valid: {list(LOSSES)}")
    box = loss == "box"
    x = torch.as_tensor(inputs, dtype=torch.float32)
    y = torch.as_tensor(targets, dtype=torch.float32)
    params = [
        *policy.features_extractor.parameters(),
        *policy.mlp_extractor.policy_net.parameters(),
        *policy.action_net.parameters(),
    ]
    opt = torch.optim.Adam(params, lr=lr)
    gen = torch.Generator().manual_seed(seed)
    loss_sum = 0.0
    for _ in range(epochs):
        order = torch.randperm(x.shape[0], generator=gen)
        loss_sum = 0.0
        for start in range(0, x.shape[0], batch):
            rows = order[start : start + batch]
            error = _student_mean(policy, x[rows]) - y[rows]
            if box:
                error = torch.where(_beyond(y[rows], error), torch.zeros_like(error), error)
            mse = (error**2).mean()
            opt.zero_grad()
            mse.backward()
            opt.step()
            loss_sum += float(mse.detach()) * rows.shape[0]
    return loss_sum / x.shape[0]


def distill(
    model: Any,
    venv: Any,
    spec: Distillation,
    seed: int,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Teach ``model``'s policy (SB3 PPO) the teacher's actions in the training envs ``venv``
    (a ``VecNormalize`` over the native env, whose observation statistics the data updates)
    and return what was done: samples, the fit's error per round, the wall time. ``log``
    gets a line per round."""
    import torch

    native = _native_env(venv)
    teacher = make_teacher(spec.teacher, venv, spec.vehicle, spec.kwargs)
    n = venv.num_envs
    per_round = max(1, -(-spec.steps // n))
    rng = np.random.default_rng(seed)
    policy = model.policy
    inputs: list[np.ndarray] = []
    labels: list[np.ndarray] = []
    errors: list[float] = []
    t0 = time.perf_counter()
    for round_ in range(spec.rounds):
        r0 = time.perf_counter()
        venv.reset()
        teacher.reset()
        starts = np.ones(n, dtype=bool)
        for _ in range(per_round):
            seen = venv.get_original_obs()  # what the student sees, unnormalised
            label, _ = teacher.predict(native.observations, episode_start=starts)
            if round_ == 0:
                act = np.asarray(label, dtype=np.float64)
            else:
                with torch.no_grad():
                    x = torch.as_tensor(venv.normalize_obs(seen), dtype=torch.float32)
                    act = _student_mean(policy, x).numpy().astype(np.float64)
            inputs.append(np.array(seen, dtype=np.float32))
            labels.append(np.asarray(label, dtype=np.float32))
            act = np.clip(act + spec.noise * rng.standard_normal(act.shape), -1.0, 1.0)
            flown(teacher, act)
            _, _, starts, _ = venv.step(act)
        flown_s = time.perf_counter() - r0
        data = venv.normalize_obs(np.concatenate(inputs))
        targets = np.concatenate(labels)
        errors.append(
            fit(
                policy,
                data,
                targets,
                spec.epochs,
                spec.learning_rate,
                seed + round_,
                loss=spec.loss,
            )
        )
        if log is not None:
            who = "the teacher" if round_ == 0 else "the student"
            log(
                f"distillation round {round_ + 1}/{spec.rounds}: {per_round * n:,} steps flown "
                f"by {who} in {flown_s:.0f} s, fit on {len(targets):,} labels: mean squared "
                f"error {errors[-1]:.2e} ({time.perf_counter() - t0:.0f} s in all)"
            )
    if spec.noise > 0.0:  # RL after it explores on the scale the data covered
        with torch.no_grad():
            policy.log_std.fill_(math.log(spec.noise))
    venv.reset()
    return {
        "teacher": spec.teacher,
        "vehicle": spec.vehicle,
        "rounds": spec.rounds,
        "steps_per_round": per_round * n,
        "noise": spec.noise,
        "epochs": spec.epochs,
        "samples": int(sum(len(x) for x in inputs)),
        "loss": spec.loss,
        "fit_mse_per_round": [round(e, 6) for e in errors],
        "wall_time_s": round(time.perf_counter() - t0, 1),
    }
