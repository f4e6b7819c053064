"""The vehicle family: quadrotors drawn by mass, every other parameter by scaling laws and spread.

``randomize=VehicleFamily(mass=(0.03, 2.5))`` (or ``randomize={"family": {...}}``) draws at
every reset a true vehicle of log-uniform mass; the rest follows the scaling of a rotorcraft
with its size ℓ (R. Mahony, V. Kumar and P. Corke, "Multirotor aerial vehicles: modeling,
estimation, and control of quadrotor", IEEE Robotics & Automation Magazine 19(3), 2012,
section "Size, weight, and power constraints and scaling laws": mass ∝ ℓ³, inertia ∝ ℓ⁵,
thrust and rotor torque ∝ Ω² ℓ⁴; under Froude scaling Ω ∝ ℓ^-½, so the thrust-to-weight
ratio does not change with size and the angular acceleration falls as 1/ℓ):

=====================  ==========================================  =========
field                  law                                         exponent
=====================  ==========================================  =========
arm L                  c_L m^⅓                                     ℓ
inertia Ix, Iy, Iz     c_I m L² (one constant per axis)            ℓ⁵
ω_max                  c_ω m^-⅙ (Froude)                           ℓ^-½
thrust coefficient kt  (T/W) m g / (4 ω_max²), T/W drawn           ℓ⁴
drag torque kc         kt c_κ L (the torque arm grows with rotors)  ℓ⁵
motor τ                c_τ m^⅙                                     ℓ^½
rotor drag k_d, k_z    the nominal vehicle's drag per unit mass
                       at hover (k Σω_hover / m)                   ℓ^3.5
=====================  ==========================================  =========

The motor law follows from the same scaling: a rotor's speed loop, linearised about ω, has the
time constant J_rotor / (2 kc ω), with the rotor's inertia ∝ ℓ⁵ (mass ℓ³ × radius² ℓ²) and
kc ω ∝ ℓ^4.5, so τ ∝ ℓ^½. Each constant c is the geometric mean of the real vehicles of
:data:`quad_env.sim.presets.ZOO` (30 g to 2 kg) with the law's exponent, fitted when this
module loads (:data:`LAWS`), and each law has an independent log-uniform spread whose width is
``spread`` times the largest deviation of a zoo vehicle from it (``spread=1``, the default,
covers the zoo: e.g. its arms lie within ×/÷ 1.3 of c_L m^⅓ and its motor constants within
×/÷ 3.4 of c_τ m^⅙; ``spread=0`` gives the laws exactly). ω_max sets only the scale of the
rotor speeds (kt follows from the drawn thrust-to-weight ratio). The thrust-to-weight ratio is
drawn uniformly from its range, so every draw hovers at ω/ω_max = (W/T)^½ of full speed, at
most (1/low)^½ (70 % at the default low of 2.05).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from quad_env.infra.checks import check_number, check_range
from quad_env.sim.params import QuadrotorParams, check_can_hover
from quad_env.sim.presets import ZOO

#: Hover speed over full speed ω/ω_max of every draw is at most this (thrust-to-weight ≥ 1/0.7²
#: at the default low end).
HOVER_SPEED_FRACTION = 0.7


def _unit(x: float, lo: float, hi: float) -> float:
    """``x`` mapped from [lo, hi] to [−1, 1] (a single point: 0 on it, ±inf off it)."""
    if hi > lo:
        return 2.0 * (x - lo) / (hi - lo) - 1.0
    return 0.0 if x == lo else math.copysign(math.inf, x - lo)


#: The laws in the order a draw spreads them.
_LAWS = ("L", "Ix", "Iy", "Iz", "omega_max", "kappa", "motor_tau")


def _law_terms(p: QuadrotorParams) -> dict[str, tuple[float, float]]:
    """Each law's (value, base) for the vehicle ``p``: the law says value = c · base."""
    m, arm = p.mass, p.L
    return {
        "L": (arm, m ** (1.0 / 3.0)),
        "Ix": (p.Ix, m * arm**2),
        "Iy": (p.Iy, m * arm**2),
        "Iz": (p.Iz, m * arm**2),
        "omega_max": (p.omega_max, m ** (-1.0 / 6.0)),
        "kappa": (p.kc / p.kt, arm),
        "motor_tau": (p.motor_tau, m ** (1.0 / 6.0)),
    }


def _fit_laws() -> dict[str, tuple[float, float]]:
    """Each law's constant c (geometric mean over the zoo) and its spread width (the largest
    |log| deviation of a zoo vehicle from it)."""
    terms = [_law_terms(QuadrotorParams.preset(name)) for name in ZOO]
    laws = {}
    for name in _LAWS:
        r = np.log([value / base for value, base in (t[name] for t in terms)])
        laws[name] = (float(np.exp(r.mean())), float(np.abs(r - r.mean()).max()))
    return laws


#: Each law's constant c and its log spread width at ``spread=1`` (fitted to the zoo).
LAWS: dict[str, tuple[float, float]] = _fit_laws()


@dataclass(frozen=True)
class VehicleFamily:
    """Vehicles of every size, drawn per episode: mass log-uniform, the rest by scaling laws.

    The laws are in the module docstring; ``thrust_to_weight`` is drawn uniformly and
    ``spread`` scales every law's independent log-uniform spread (1: the zoo's own). A draw
    takes 9 uniforms of the episode's generator (in the order mass, L, Ix, Iy, Iz, T/W,
    ω_max, kc, τ; also with ``spread`` 0, so the draws that follow never shift), then one for
    the gyro noise when its range is given. The env's nominal vehicle gives only g and the
    drag per unit mass.
    """

    mass: tuple[float, float] = (0.03, 2.5)
    """Range of the mass, kg (log-uniform)."""
    thrust_to_weight: tuple[float, float] = (2.05, 4.0)
    """Range of the ratio of full thrust 4 kt ω_max² to the weight m g (uniform)."""
    spread: float = 1.0
    """Width of each law's spread over the zoo's own (0: the laws exactly)."""
    gyro_noise_std: tuple[float, float] | None = None
    """Std of the white gyro noise, rad/s (absolute, uniform); None keeps the env's."""

    def __post_init__(self) -> None:
        mass = check_range("randomize.family.mass", self.mass, 1e-3, 1e3, unit="kg")
        if mass[0] <= 0.0:
            raise ValueError("randomize.family.mass must be positive")
        tw = check_range("randomize.family.thrust_to_weight", self.thrust_to_weight, 0.0, 100.0)
        if tw[0] <= 1.0:
            raise ValueError(
                f"randomize.family.thrust_to_weight={self.thrust_to_weight!r} cannot hover: "
                "full thrust must exceed the weight, so its low end must be above 1 (e.g. "
                f"(2.05, 4.0): every draw then hovers below {HOVER_SPEED_FRACTION:.0%} of ω_max)"
            )
        spread = check_number("randomize.family.spread", self.spread, 0.0, 3.0)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "thrust_to_weight", tw)
        object.__setattr__(self, "spread", spread)
        if self.gyro_noise_std is not None:
            std = check_range("randomize.family.gyro_noise_std", self.gyro_noise_std, 0.0, 1.0)
            object.__setattr__(self, "gyro_noise_std", std)

    @classmethod
    def coerce(cls, value: Any) -> VehicleFamily:
        """A :class:`VehicleFamily` or a dict of its fields."""
        if isinstance(value, cls):
            return value
        if isinstance(value, dict):
            valid = ["mass", "thrust_to_weight", "spread", "gyro_noise_std"]
            unknown = sorted(set(value) - set(valid))
            if unknown:
                raise ValueError(
                    f"randomize.family: unknown field(s) {unknown}; valid fields: {valid}"
                )
            return cls(**value)
        raise ValueError(
            "randomize.family must be a quad_env.VehicleFamily or a dict of its fields "
            f"(e.g. {{'mass': (0.03, 2.5)}}), got {type(value).__name__}"
        )

    def check(self, nominal: QuadrotorParams) -> None:
        """Every vehicle of the family must be a valid one that hovers; else ``ValueError``."""
        for m in self.mass:
            for corner in (-1.0, 1.0):
                e = self._factors(np.full(8, corner))
                e[4] = self.thrust_to_weight[0]
                try:
                    vehicle = self.scaled(nominal, m, e)
                except ValueError as exc:
                    raise ValueError(
                        f"randomize.family (mass {m:g} kg) reaches an invalid vehicle: {exc}"
                    ) from None
                check_can_hover(vehicle, f"randomize.family (mass {m:g} kg)")

    def _factors(self, v: np.ndarray) -> np.ndarray:
        """The spread factors of L, Ix, Iy, Iz, (T/W), ω_max, κ, τ for v in [−1, 1] each."""
        widths = [LAWS[name][1] for name in _LAWS]
        w = np.array([*widths[:4], 0.0, *widths[4:]])
        return np.exp(self.spread * w * v)

    def scaled(self, nominal: QuadrotorParams, mass: float, e: np.ndarray) -> QuadrotorParams:
        """The family's vehicle of that mass: ``e`` holds the spread factors of L, Ix, Iy, Iz,
        then the thrust-to-weight ratio, then the factors of ω_max, κ = kc/kt and τ."""
        c = {name: law[0] for name, law in LAWS.items()}
        arm = c["L"] * mass ** (1.0 / 3.0) * e[0]
        omega_max = c["omega_max"] * mass ** (-1.0 / 6.0) * e[5]
        kt = e[4] * mass * nominal.g / (4.0 * omega_max**2)
        # the nominal vehicle's drag per unit mass at hover: k Σω_hover / m unchanged
        r = nominal
        hover = math.sqrt(mass * r.g / (4.0 * kt))
        drag = (mass / r.mass) * (r.hover_omega / hover)
        return r.replace(
            mass=mass,
            L=arm,
            Ix=c["Ix"] * mass * arm**2 * e[1],
            Iy=c["Iy"] * mass * arm**2 * e[2],
            Iz=c["Iz"] * mass * arm**2 * e[3],
            omega_max=omega_max,
            kt=kt,
            kc=kt * c["kappa"] * arm * e[6],
            motor_tau=c["motor_tau"] * mass ** (1.0 / 6.0) * e[7],
            drag_xy=r.drag_xy * mass / r.mass,
            drag_z=r.drag_z * mass / r.mass,
            rotor_drag_xy=r.rotor_drag_xy * drag,
            rotor_drag_z=r.rotor_drag_z * drag,
        )

    def place(self, vehicle: QuadrotorParams) -> dict[str, float]:
        """Where ``vehicle`` lies in this family, one number per drawn quantity: the mass and
        the thrust-to-weight ratio in their ranges (log and linear), each law's deviation
        (``L``, ``Ix``, ``Iy``, ``Iz``, ``omega_max``, ``kappa`` = kc/kt, ``motor_tau``) in
        its spread band. −1 and 1 are the ends of the draw: a vehicle the family draws has
        every entry in [−1, 1]. A law without spread gives 0 on the law (to 1e-9 in log),
        ±inf off it."""
        m = vehicle.mass
        lo, hi = self.mass
        out = {"mass": _unit(math.log(m), math.log(lo), math.log(hi))}
        out["thrust_to_weight"] = _unit(
            vehicle.max_thrust / (m * vehicle.g), *self.thrust_to_weight
        )
        for name, (value, base) in _law_terms(vehicle).items():
            law = LAWS[name][0] * base
            width = self.spread * LAWS[name][1]
            off = math.log(value / law) if value > 0.0 else -math.inf
            if width > 0.0:
                out[name] = off / width
            else:  # on the law to rounding, or off it
                out[name] = 0.0 if abs(off) <= 1e-9 else math.copysign(math.inf, off)
        return out

    def contains(self, vehicle: QuadrotorParams, tol: float = 1e-9) -> bool:
        """Whether the family can draw ``vehicle``: every entry of :meth:`place` in [−1, 1]
        (to ``tol``; the drag, which follows the nominal vehicle, is not compared)."""
        return all(abs(v) <= 1.0 + tol for v in self.place(vehicle).values())

    def draw(
        self, rng: np.random.Generator, nominal: QuadrotorParams, gyro_noise_std: float
    ) -> tuple[QuadrotorParams, float]:
        """The true vehicle and gyro noise std of one episode."""
        u = rng.random(9)
        lo, hi = self.mass
        mass = lo * (hi / lo) ** u[0]
        e = self._factors(2.0 * u[1:] - 1.0)
        e[4] = (
            self.thrust_to_weight[0] + (self.thrust_to_weight[1] - self.thrust_to_weight[0]) * u[5]
        )
        # u[1:] holds L, Ix, Iy, Iz, T/W, ω_max, kc, τ in the order scaled() reads them
        if self.gyro_noise_std is not None:
            a, b = self.gyro_noise_std
            gyro_noise_std = float(a + (b - a) * rng.random()) if a < b else a
        return self.scaled(nominal, float(mass), e), gyro_noise_std
