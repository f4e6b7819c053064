"""Domain randomisation: the ranges the true vehicle of each episode is drawn from.

The env's ``params`` is the **nominal** vehicle: references, feed-forward, the planner and
every controller built by ``controllers.make`` use it. With ``randomize=`` the env draws the
**true** vehicle it simulates at every reset from ``env.np_random`` (uniformly within each
range), reports it in ``info["vehicle"]`` of the reset, and shows nothing of it in the
observation except the motion it causes.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from quad_env.disturbances.family import VehicleFamily
from quad_env.infra.checks import coerce_config
from quad_env.sim.params import PARAM_FIELDS, QuadrotorParams, check_can_hover

#: Fields drawn as factors of the nominal value, in the order they are drawn.
#: The largest gyro noise a draw may give, rad/s (a MEMS gyro's is about 0.01).
MAX_GYRO_NOISE = 1.0
FACTOR_FIELDS = ("mass", "Ix", "Iy", "Iz", "L", "kt", "kc", "motor_tau")

Range = tuple[float, float] | None


@dataclass(frozen=True)
class VehicleRandomization:
    """Uniform ranges of the true vehicle; ``None`` keeps a field at its nominal value.

    Physical fields are ``(low, high)`` **factors** of the nominal value
    (``mass=(0.8, 1.2)`` is ±20 %); ``gyro_noise_std`` is an absolute range in rad/s that
    replaces the env's ``gyro_noise_std``. Fields are drawn in the order of the class, only
    those with ``low < high`` consume random numbers.
    """

    mass: Range = None
    """Factor on the mass m."""
    Ix: Range = None
    """Factor on Ix."""
    Iy: Range = None
    """Factor on Iy."""
    Iz: Range = None
    """Factor on Iz."""
    L: Range = None
    """Factor on the arm length L."""
    kt: Range = None
    """Factor on the thrust coefficient kt."""
    kc: Range = None
    """Factor on the drag-torque coefficient kc."""
    motor_tau: Range = None
    """Factor on the motor time constant."""
    gyro_noise_std: Range = None
    """Std of the white gyro noise, rad/s (absolute, not a factor)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            ok = isinstance(value, (tuple, list)) and len(value) == 2
            # numbers only: a bool or a string is no factor (float("0.8") and True would pass)
            ok = ok and all(
                isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
                for v in value
            )
            if ok:
                lo, hi = float(value[0]), float(value[1])
            if ok:
                positive = f.name in ("mass", "Ix", "Iy", "Iz", "L", "kt")
                ok = bool(np.isfinite([lo, hi]).all()) and (lo > 0 if positive else lo >= 0)
                ok = ok and lo <= hi
                ok = ok and (f.name != "gyro_noise_std" or hi <= MAX_GYRO_NOISE)
            if not ok:
                what = "rad/s" if f.name == "gyro_noise_std" else "factors of the nominal value"
                raise ValueError(
                    f"randomize.{f.name}={value!r} is invalid: give (low, high) with "
                    f"0 {'<' if f.name in ('mass', 'Ix', 'Iy', 'Iz', 'L', 'kt') else '<='} "
                    f"low <= high, finite numbers ({what}"
                    + (f", at most {MAX_GYRO_NOISE}" if f.name == "gyro_noise_std" else "")
                    + "), or None"
                )
            object.__setattr__(self, f.name, (lo, hi))

    @classmethod
    def coerce(cls, value: Any) -> VehicleRandomization | VehicleFamily | VehicleMix | None:
        """``None``, a :class:`VehicleRandomization` or a dict of its fields, a
        :class:`~quad_env.disturbances.family.VehicleFamily` or ``{"family": {...}}``, or a
        :class:`VehicleMix` or ``{"mix": [...], "weights": [...]}``."""
        if isinstance(value, (VehicleFamily, VehicleMix)):
            return value
        if isinstance(value, dict) and "mix" in value:
            return VehicleMix.coerce(value)
        if isinstance(value, dict) and "family" in value:
            if len(value) > 1:
                raise ValueError(
                    "randomize: a vehicle family draws every field; give {'family': {...}} "
                    f"alone, got also {sorted(set(value) - {'family'})}"
                )
            return VehicleFamily.coerce(value["family"])
        return coerce_config(cls, value, "randomize", "{'mass': (0.8, 1.2)}")

    def check(self, nominal: QuadrotorParams) -> None:
        """Every vehicle of the ranges must be valid and able to hover; else ``ValueError``."""
        for name in FACTOR_FIELDS:  # every extreme must be a valid parameter
            r = getattr(self, name)
            for factor in r or ():
                try:
                    nominal.replace(**{name: getattr(nominal, name) * factor})
                except ValueError as exc:
                    raise ValueError(f"randomize.{name}={r} reaches {exc}") from None
        heaviest = nominal.replace(
            mass=nominal.mass * (self.mass or (1.0, 1.0))[1],
            kt=nominal.kt * (self.kt or (1.0, 1.0))[0],
        )
        check_can_hover(heaviest, "randomize: the heaviest, weakest vehicle of the ranges")

    def draw(
        self, rng: np.random.Generator, nominal: QuadrotorParams, gyro_noise_std: float
    ) -> tuple[QuadrotorParams, float]:
        """The true vehicle and gyro noise std of one episode."""
        changes: dict[str, float] = {}
        for name in FACTOR_FIELDS:
            r = getattr(self, name)
            if r is not None:
                factor = float(rng.uniform(r[0], r[1])) if r[0] < r[1] else r[0]
                changes[name] = getattr(nominal, name) * factor
        if self.gyro_noise_std is not None:
            lo, hi = self.gyro_noise_std
            gyro_noise_std = float(rng.uniform(lo, hi)) if lo < hi else lo
        return (nominal.replace(**changes) if changes else nominal), gyro_noise_std


@dataclass(frozen=True)
class VehicleMix:
    """Each episode's true vehicle drawn from one of several draws, chosen at random.

    ``{"mix": [{"mass": (0.75, 1.25)}, {"family": {"mass": (0.03, 2.5)}}], "weights": [1, 1]}``
    draws half the episodes near the nominal vehicle and half over the vehicle family. Each
    member is what ``randomize`` takes (:class:`VehicleRandomization`,
    :class:`~quad_env.disturbances.family.VehicleFamily`); ``weights`` (default: equal) are
    their chances. A draw takes one uniform of the episode's generator to choose the member,
    then the member's own.
    """

    members: tuple[VehicleRandomization | VehicleFamily, ...]
    """The draws mixed (two or more)."""
    weights: tuple[float, ...] | None = None
    """Their chances, normalised (None: equal)."""

    def __post_init__(self) -> None:
        members = self.members
        if not isinstance(members, (list, tuple)) or len(members) < 2:
            raise ValueError(
                "randomize.mix must list two or more draws, e.g. [{'mass': (0.8, 1.2)}, "
                f"{{'family': {{'mass': (0.03, 2.5)}}}}], got {members!r}"
            )
        drawn = []
        for k, member in enumerate(members):
            if (isinstance(member, dict) and "mix" in member) or isinstance(member, VehicleMix):
                raise ValueError(f"randomize.mix[{k}] is itself a mix; list its draws instead")
            try:
                one = VehicleRandomization.coerce(member)
            except ValueError as exc:
                raise ValueError(f"randomize.mix[{k}]: {exc}") from None
            if one is None:
                raise ValueError(f"randomize.mix[{k}] is null; give a draw (or leave it out)")
            drawn.append(one)
        weights: Any = self.weights if self.weights is not None else [1.0] * len(drawn)
        w = np.asarray(weights, dtype=float) if isinstance(weights, (list, tuple)) else None
        if w is None or w.shape != (len(drawn),) or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(
                f"randomize.weights must be {len(drawn)} numbers >= 0, one per draw of the "
                f"mix, got {weights!r}"
            )
        if w.sum() <= 0:
            raise ValueError("randomize.weights must not all be zero")
        object.__setattr__(self, "members", tuple(drawn))
        object.__setattr__(self, "weights", tuple(float(x) for x in w / w.sum()))

    @classmethod
    def coerce(cls, value: Any) -> VehicleMix:
        """A :class:`VehicleMix` or ``{"mix": [...], "weights": [...]}``."""
        if isinstance(value, cls):
            return value
        unknown = sorted(set(value) - {"mix", "weights"})
        if unknown:
            raise ValueError(f"randomize: unknown key(s) {unknown} beside 'mix'; valid: weights")
        return cls(value["mix"], value.get("weights"))

    def check(self, nominal: QuadrotorParams) -> None:
        """Every member's vehicles must be valid and able to hover; else ``ValueError``."""
        for k, member in enumerate(self.members):
            try:
                member.check(nominal)
            except ValueError as exc:
                raise ValueError(f"randomize.mix[{k}]: {exc}") from None

    def draw(
        self, rng: np.random.Generator, nominal: QuadrotorParams, gyro_noise_std: float
    ) -> tuple[QuadrotorParams, float]:
        """The true vehicle and gyro noise std of one episode."""
        edges = np.cumsum(np.asarray(self.weights, dtype=float))
        k = min(int(np.searchsorted(edges, rng.random(), side="right")), len(self.members) - 1)
        return self.members[k].draw(rng, nominal, gyro_noise_std)


#: The keys of ``info["vehicle"]``: every field of the vehicle, then its gyro noise std.
VEHICLE_KEYS = (*PARAM_FIELDS, "gyro_noise_std")


def vehicle_info(params: QuadrotorParams, gyro_noise_std: float) -> dict[str, float]:
    """``info["vehicle"]``: every field of the true vehicle and its gyro noise std."""
    return dict(zip(VEHICLE_KEYS, vehicle_row(params, gyro_noise_std).tolist(), strict=True))


@functools.lru_cache(maxsize=4096)
def vehicle_row(params: QuadrotorParams, gyro_noise_std: float) -> np.ndarray:
    """The values of :func:`vehicle_info` in the order of :data:`VEHICLE_KEYS` (read-only)."""
    row = np.append(params.as_array(), float(gyro_noise_std))
    row.flags.writeable = False
    return row
