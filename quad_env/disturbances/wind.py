"""Wind: a mean wind plus Dryden turbulence (MIL-F-8785C low altitude) at the physics rate.

The air moves with ``v_wind = mean + R_ψ (u, v, w)``: ``u`` along the horizontal mean wind
(heading ψ; x when there is none), ``v`` across it, ``w`` vertical. It acts on the vehicle
through the drag of :class:`quad_env.QuadrotorParams` on the relative air velocity
``v − v_wind`` (so a vehicle without drag feels nothing, and the env refuses it) and, with
``torque_arm``, as a torque: the drag applied at a centre of pressure ``(0, 0, torque_arm)``
in the body frame, ``Γ = r_cp × F_drag``.

Turbulence (MIL-F-8785C, section 3.7.2.3; also MIL-HDBK-1797 and MathWorks' "Dryden Wind
Turbulence Model" block, whose low-altitude form this is): with h the altitude in feet
(clamped to [10, 1000] ft as the low-altitude form is specified) and W20 the mean wind speed at
20 ft (6 m),

    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2,
    σ_w = 0.1 W20,  σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4,

and, under Taylor's frozen-turbulence hypothesis with airspeed V, the one-sided power spectral
densities over ω in rad/s (each integrates to σ²)

    Φ_u(ω) = σ_u² (2 L_u / (π V)) / (1 + (L_u ω / V)²),
    Φ_v(ω) = σ_v² (L_v / (π V)) (1 + 3 (L_v ω / V)²) / (1 + (L_v ω / V)²)²   (w alike).

Each component is white noise through the Dryden forming filter
``H_u = σ √(2τ) / (1 + τ s)``, ``H_v = σ √τ (1 + √3 τ s) / (1 + τ s)²`` (τ = L / V), realised
as two first-order lags in series and discretised exactly for noise held over each RK4 step
of length h_s (one standard normal per component and step, from the env's own stream of
:mod:`quad_env.sim.prng`, seeded from ``env.np_random`` at every reset): the spectrum is the
Dryden one to O((h_s ω)²) (within 1 % for ω h_s < 0.25, i.e. below 16 Hz at the default
400 Hz physics rate; the sampled process aliases above) and the variance σ² to O((h_s/τ)²).
Episodes start
from the stationary distribution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from quad_env.infra.checks import check_number, coerce_config
from quad_env.infra.jit import njit
from quad_env.sim.params import QuadrotorParams
from quad_env.sim.prng import normal

#: W20 (wind speed at 20 ft) of the MIL-F-8785C intensity levels, m/s (15, 30, 45 knots).
TURBULENCE_PRESETS = {"light": 15 * 0.514444, "moderate": 30 * 0.514444, "severe": 45 * 0.514444}
FT = 0.3048
#: Airspeed below which Taylor's hypothesis uses this one (a hovering vehicle in still air).
MIN_AIRSPEED = 1.0
# coefficient rows of one turbulence component: a, a h/τ, Γ1/√h, Γ2/√h, c1, c2
_K = 6
N_COEF = 3 * _K + 2  # three components, then cos ψ, sin ψ
COS_PSI, SIN_PSI = 3 * _K, 3 * _K + 1


def dryden_scales(altitude: float, speed_6m: float) -> tuple[np.ndarray, np.ndarray]:
    """(L_u, L_v, L_w) in m and (σ_u, σ_v, σ_w) in m/s of MIL-F-8785C at low altitude."""
    h = min(max(altitude / FT, 10.0), 1000.0)
    k = 0.177 + 0.000823 * h
    lu = h / k**1.2 * FT
    sw = 0.1 * speed_6m
    su = sw / k**0.4
    return np.array([lu, lu, h * FT]), np.array([su, su, sw])


def dryden_psd(omega: np.ndarray, sigma: float, scale: float, airspeed: float, axis: str):
    """One-sided Dryden PSD of component ``axis`` ("u", "v" or "w") at ω rad/s, (m/s)²/(rad/s)."""
    x = scale * np.asarray(omega) / airspeed
    base = sigma**2 * scale / (math.pi * airspeed)
    if axis == "u":
        return 2.0 * base / (1.0 + x * x)
    return base * (1.0 + 3.0 * x * x) / (1.0 + x * x) ** 2


@dataclass(frozen=True)
class WindModel:
    """Mean wind and Dryden turbulence of an env (``wind=``); all off by default.

    Give the mean wind as ``mean`` (a fixed world vector) or ``speed`` (a range drawn per
    episode, horizontal, heading uniform), and the turbulence as one of ``turbulence`` (a
    MIL-F-8785C level), ``speed_6m`` (W20, m/s) or ``sigma`` (σ_u, σ_v, σ_w in m/s).
    """

    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Mean wind in the world frame (z up), m/s."""
    speed: tuple[float, float] | None = None
    """(low, high) m/s: the horizontal mean wind speed drawn per episode, in a uniform
    direction (replaces ``mean``)."""
    turbulence: str | None = None
    """"light", "moderate" or "severe": W20 = 15, 30 or 45 knots."""
    speed_6m: float | None = None
    """W20, the wind speed at 6 m (20 ft) that sets the intensities, m/s."""
    sigma: tuple[float, float, float] | None = None
    """Explicit intensities (σ_u, σ_v, σ_w), m/s (length scales still from ``altitude``)."""
    altitude: float = 2.5
    """Altitude of the length scales, m (clamped to the spec's 10–1000 ft)."""
    airspeed: float | None = None
    """V of Taylor's hypothesis, m/s; None: the mean wind speed, at least 1 m/s (hover)."""
    torque_arm: float = 0.0
    """Height of the centre of pressure above the centre of mass along body z, m: the drag
    there gives the torque r_cp × F_drag (0: drag at the centre of mass, no torque)."""

    def __post_init__(self) -> None:
        mean = self.mean
        if not (isinstance(mean, (tuple, list, np.ndarray)) and len(mean) == 3):
            raise ValueError(f"wind.mean must be 3 numbers (m/s, world frame), got {mean!r}")
        object.__setattr__(
            self,
            "mean",
            tuple(check_number(f"wind.mean[{i}]", v, -50, 50) for i, v in enumerate(mean)),
        )
        if self.speed is not None:
            lo, hi = _pair("wind.speed", self.speed, 0.0, 50.0)
            if any(self.mean):
                raise ValueError("give wind.mean or wind.speed, not both")
            object.__setattr__(self, "speed", (lo, hi))
        given = [f for f in ("turbulence", "speed_6m", "sigma") if getattr(self, f) is not None]
        if len(given) > 1:
            raise ValueError(f"give one of wind.turbulence, speed_6m or sigma, got {given}")
        if self.turbulence is not None and self.turbulence not in TURBULENCE_PRESETS:
            raise ValueError(
                f"unknown wind.turbulence {self.turbulence!r}; levels: {list(TURBULENCE_PRESETS)}"
            )
        if self.speed_6m is not None:
            object.__setattr__(
                self, "speed_6m", check_number("wind.speed_6m", self.speed_6m, 0, 50)
            )
        if self.sigma is not None:
            sig = self.sigma
            if not (isinstance(sig, (tuple, list, np.ndarray)) and len(sig) == 3):
                raise ValueError(f"wind.sigma must be (σ_u, σ_v, σ_w) in m/s, got {sig!r}")
            object.__setattr__(
                self, "sigma", tuple(check_number("wind.sigma", v, 0, 20) for v in sig)
            )
        object.__setattr__(self, "altitude", check_number("wind.altitude", self.altitude, 0, 1e4))
        if self.airspeed is not None:
            v = check_number("wind.airspeed", self.airspeed, 0, 100)
            if v <= 0:
                raise ValueError("wind.airspeed must be > 0 m/s (or None)")
            object.__setattr__(self, "airspeed", v)
        object.__setattr__(
            self, "torque_arm", check_number("wind.torque_arm", self.torque_arm, -1, 1, unit="m")
        )

    @classmethod
    def coerce(cls, value: Any) -> WindModel | None:
        """``None``, a :class:`WindModel`, or a dict of its fields."""
        return coerce_config(cls, value, "wind", "{'mean': (3, 0, 0), 'turbulence': 'light'}")

    def check(self, params: QuadrotorParams) -> None:
        """``ValueError`` when the vehicle has no drag (the wind would not act on it)."""
        if not params.has_drag:
            raise ValueError(
                "wind acts on the vehicle through its drag, and params has none "
                "(drag_xy = drag_z = rotor_drag_xy = rotor_drag_z = 0): give the vehicle "
                "drag, e.g. params=QuadrotorParams().replace(drag_xy=0.12, drag_z=0.12), or "
                "use params='crazyflie'"
            )

    @property
    def intensities(self) -> np.ndarray:
        """(σ_u, σ_v, σ_w), m/s (zeros without turbulence)."""
        if self.sigma is not None:
            return np.array(self.sigma)
        w20 = self.speed_6m
        if self.turbulence is not None:
            w20 = TURBULENCE_PRESETS[self.turbulence]
        return dryden_scales(self.altitude, w20 or 0.0)[1]

    @property
    def scales(self) -> np.ndarray:
        """(L_u, L_v, L_w), m."""
        return dryden_scales(self.altitude, 0.0)[0]

    @property
    def turbulent(self) -> bool:
        """Whether the model has turbulence."""
        return bool(self.intensities.any())

    def draw_mean(self, rng: np.random.Generator) -> np.ndarray:
        """The mean wind of one episode (draws only with ``speed``)."""
        if self.speed is None:
            return np.array(self.mean, dtype=float)
        lo, hi = self.speed
        speed = float(rng.uniform(lo, hi)) if lo < hi else lo
        psi = float(rng.uniform(0.0, 2.0 * math.pi))
        return np.array([speed * math.cos(psi), speed * math.sin(psi), 0.0])

    def coefficients(self, mean: np.ndarray, h: float) -> np.ndarray:
        """The filter coefficients (N_COEF,) of an episode with mean wind ``mean``, RK4 step h."""
        coef = np.zeros(N_COEF)
        horizontal = math.hypot(mean[0], mean[1])
        psi = math.atan2(mean[1], mean[0]) if horizontal > 0 else 0.0
        coef[COS_PSI], coef[SIN_PSI] = math.cos(psi), math.sin(psi)
        v = self.airspeed or max(float(np.linalg.norm(mean)), MIN_AIRSPEED)
        for axis, (scale, sigma) in enumerate(zip(self.scales, self.intensities, strict=True)):
            tau = scale / v
            a = math.exp(-h / tau)
            c = coef[_K * axis : _K * (axis + 1)]
            c[0], c[1] = a, a * h / tau
            c[2] = (1.0 - a) / math.sqrt(h)
            c[3] = (1.0 - a * (1.0 + h / tau)) / math.sqrt(h)
            if axis == 0:  # H_u = σ √(2τ) / (1 + τ s): the first lag only
                c[4], c[5] = sigma * math.sqrt(2.0 * tau), 0.0
            else:  # H = σ √τ (1 + √3 τ s)/(1 + τ s)² = σ √τ (√3 z1 + (1 − √3) z2)
                c[4] = sigma * math.sqrt(tau) * math.sqrt(3.0)
                c[5] = sigma * math.sqrt(tau) * (1.0 - math.sqrt(3.0))
        return coef

    def initial_state(self, mean: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The two lags of each component drawn from their stationary distribution (6,)."""
        v = self.airspeed or max(float(np.linalg.norm(mean)), MIN_AIRSPEED)
        n = rng.standard_normal(6)
        z = np.empty(6)
        for axis, scale in enumerate(self.scales):
            s = 1.0 / math.sqrt(scale / v)  # cov = [[1/2, 1/4], [1/4, 1/4]] / τ
            z[2 * axis] = s * math.sqrt(0.5) * n[2 * axis]
            z[2 * axis + 1] = s * math.sqrt(0.125) * (n[2 * axis] + n[2 * axis + 1])
        return z


def _pair(name: str, value: Any, lo: float, hi: float) -> tuple[float, float]:
    ok = isinstance(value, (tuple, list)) and len(value) == 2
    if ok:
        a = check_number(name, value[0], lo, hi)
        b = check_number(name, value[1], lo, hi)
        ok = a <= b
    if not ok:
        raise ValueError(
            f"{name} must be (low, high) with {lo:g} <= low <= high <= {hi:g}, got {value!r}"
        )
    return a, b


#: The columns of a row of turbulence filters (n, TF_SIZE): the shaping filters' lags (6),
#: their coefficients (N_COEF) and the env's mean wind (3), world frame.
TF_Z, TF_COEF = 0, 6
TF_MEAN = TF_COEF + N_COEF
TF_SIZE = TF_MEAN + 3


@njit
def turbulence_step(filters, streams, rows, wind):  # pragma: no cover - compiled
    """Advance the lags of the turbulence ``filters`` (n, TF_SIZE, columns ``TF_*``) of the
    envs ``rows`` by one control step and write the air velocity of each RK4 step into
    ``wind`` (n, substeps, 3), world frame.

    Each env draws one standard normal per component and RK4 step from its own stream
    ``streams[i]`` (:mod:`quad_env.sim.prng`).
    """
    z = filters[:, TF_Z : TF_Z + 6]
    coef = filters[:, TF_COEF:TF_MEAN]
    mean = filters[:, TF_MEAN:TF_SIZE]
    substeps = wind.shape[1]
    for r in range(rows.shape[0]):
        i = rows[r]
        c = coef[i]
        for k in range(substeps):
            y0 = 0.0
            y1 = 0.0
            y2 = 0.0
            for axis in range(3):
                o = _K * axis
                x = normal(streams, i)
                z1 = z[i, 2 * axis]
                z2 = z[i, 2 * axis + 1]
                n1 = c[o] * z1 + c[o + 2] * x
                n2 = c[o + 1] * z1 + c[o] * z2 + c[o + 3] * x
                z[i, 2 * axis] = n1
                z[i, 2 * axis + 1] = n2
                y = c[o + 4] * n1 + c[o + 5] * n2
                if axis == 0:
                    y0 = y
                elif axis == 1:
                    y1 = y
                else:
                    y2 = y
            cp = c[COS_PSI]
            sp = c[SIN_PSI]
            wind[i, k, 0] = mean[i, 0] + cp * y0 - sp * y1
            wind[i, k, 1] = mean[i, 1] + sp * y0 + cp * y1
            wind[i, k, 2] = mean[i, 2] + y2
