"""The nominal vehicle given to a learned policy: its parameters as log ratios to the paper's.

A policy trained with ``python -m train --given-vehicle`` sees, after its observation and
memory (:mod:`controllers.history`), the vehicle it is built for::

    g = [log(m / m₀), log(Ix / Ix₀), log(Iy / Iy₀), log(Iz / Iz₀), log(L / L₀), log(kt / kt₀),
         log(kc / kc₀), log(ω_max / ω_max₀), log(τ / τ₀)]

with ₀ the paper's vehicle (Table 2; ``QuadrotorParams()``). The reference's feed-forward,
made for the nominal vehicle, is seen in the paper's vehicle's units (the thrust ``thrust_ref``
times m₀ / m, each axis of the torque ``torque_ref`` times I₀ / I: :func:`feedforward_scale`),
so that it means the same manoeuvre for a vehicle of any size. It is what a model-based
controller is given: ``controllers.make(name, env)`` builds both for the env's nominal
vehicle. In training, the vehicle given is the episode's true vehicle with each entry moved
by a uniform draw in [−s, s] (``--given-spread s``), the error a nominal vehicle has; the
policy's memory tells the rest apart.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from quad_env import OBS
from quad_env.sim.params import QuadrotorParams

#: The parameters given, in order (log ratios to the paper's vehicle).
FIELDS = ("mass", "Ix", "Iy", "Iz", "L", "kt", "kc", "omega_max", "motor_tau")
DIM = len(FIELDS)
#: The bound of each entry in the input space (a factor of e^12 ≈ 160,000 either way).
BOUND = 12.0
#: The largest spread accepted (a factor of e ≈ 2.7 either way).
MAX_SPREAD = 1.0


def check_spread(spread: object) -> float | None:
    """``spread`` as the training error of the vehicle given, in [0, :data:`MAX_SPREAD`], or
    None (no vehicle given); else one ``ValueError`` that says what is valid."""
    if spread is None:
        return None
    if isinstance(spread, bool) or not isinstance(spread, (int, float, np.floating)):
        raise ValueError(f"the given vehicle's spread must be a number or null, got {spread!r}")
    if not 0.0 <= float(spread) <= MAX_SPREAD:
        raise ValueError(
            f"the given vehicle's spread must be in [0, {MAX_SPREAD}] (log units: 0.2 is "
            f"about ±20 %), got {spread}"
        )
    return float(spread)


def _reference() -> np.ndarray:
    paper = QuadrotorParams()
    return np.array([getattr(paper, name) for name in FIELDS])


def describe(vehicles: Sequence[QuadrotorParams]) -> np.ndarray:
    """The given entries of each vehicle (n, :data:`DIM`), float64."""
    values = np.array([[getattr(v, name) for name in FIELDS] for v in vehicles], dtype=float)
    values = values.reshape(len(vehicles), DIM)
    return np.clip(np.log(np.maximum(values, 1e-300) / _reference()), -BOUND, BOUND)


def bounds() -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the given entries in the policy's input space, float32."""
    return np.full(DIM, -BOUND, dtype=np.float32), np.full(DIM, BOUND, dtype=np.float32)


def feedforward_scale(nominal: QuadrotorParams) -> np.ndarray:
    """The factor on each observation entry (OBS.dim,) that a policy given its vehicle sees
    it with: m₀ / m on ``thrust_ref``, I₀ / I on each axis of ``torque_ref``, 1 elsewhere
    (1 everywhere for the paper's vehicle)."""
    paper = QuadrotorParams()
    scale = np.ones(OBS.dim)
    scale[OBS.slices["thrust_ref"]] = paper.mass / nominal.mass
    axes = ("Ix", "Iy", "Iz")
    scale[OBS.slices["torque_ref"]] = [getattr(paper, a) / getattr(nominal, a) for a in axes]
    return scale
