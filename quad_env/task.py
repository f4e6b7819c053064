"""What a task adds to the plant (initial states, references) and the checks of user input."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import fields
from typing import Any, Protocol, TypeVar

import numpy as np

from quad_env.dynamics import QUAT, ROTORS, STATE_DIM
from quad_env.observation import REF_LAYOUT
from quad_env.params import QuadrotorParams


class Task(Protocol):
    """What a task adds to the plant: its initial states and its reference over time."""

    #: Option keys ``reset(options=...)`` accepts besides ``"state"``.
    option_keys: tuple[str, ...]

    #: Whether :meth:`sample` draws from the generators when given no options (if not,
    #: every episode starts alike).
    random: bool

    def sample(
        self, rngs: Sequence[np.random.Generator], params: QuadrotorParams, options: dict[str, Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        """One episode per generator, drawn in batch: initial states (n, 17) and task
        parameters (n, k). Row i draws from ``rngs[i]`` only, in the same order whatever n,
        so an episode does not depend on the batch it is drawn in."""
        ...

    def reference(
        self, t: np.ndarray, task_params: np.ndarray, params: QuadrotorParams
    ) -> np.ndarray:
        """Reference vectors (n, REF_DIM) at times t (n,) for task parameters (n, k)."""
        ...


def uniform(low: float, high: float, u: np.ndarray) -> np.ndarray:
    """``Generator.uniform(low, high)`` of the standard uniforms ``u`` (``rng.random()``):
    the same numbers, bit for bit, so a batch of raw draws replaces a call per episode."""
    return low + (high - low) * u


def standard_uniforms(rngs: Sequence[np.random.Generator], width: int) -> np.ndarray:
    """``width`` standard uniforms from each generator, in its order: (len(rngs), width)."""
    out = np.empty((len(rngs), width))
    for i, rng in enumerate(rngs):
        out[i] = rng.random(width)
    return out


def check_number(
    name: str,
    value: Any,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    unit: str = "",
) -> float:
    """``value`` as a float if it is a real number in [low, high] (or (low, high]).

    Anything else (None, a string, NaN, out of range) raises one ``ValueError`` that names
    the argument and the allowed range.
    """
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    x = float(value) if ok else math.nan
    inside = math.isfinite(x) and x <= high and (x > low if low_open else x >= low)
    if not inside:
        bracket = "(" if low_open else "["
        units = f" {unit}" if unit else ""
        raise ValueError(
            f"{name} must be a finite number in {bracket}{low:g}, {high:g}]{units}, got {value!r}"
        )
    return x


def check_range(
    name: str, value: Any, low: float = -math.inf, high: float = math.inf, *, unit: str = ""
) -> tuple[float, float]:
    """A number or a ``(low, high)`` pair as a checked range (a number x gives (x, x)).

    Each end must lie in [low, high] and the pair be ordered; anything else raises one
    ``ValueError`` that names the argument.
    """
    if isinstance(value, (tuple, list)):
        if len(value) != 2:
            raise ValueError(f"{name} as a range must be (low, high), got {value!r}")
        a, b = (check_number(name, v, low, high, unit=unit) for v in value)
        if a > b:
            raise ValueError(f"{name} range needs low <= high, got {value!r}")
        return a, b
    x = check_number(name, value, low, high, unit=unit)
    return x, x


C = TypeVar("C")


def coerce_config(cls: type[C], value: Any, name: str, example: str) -> C | None:
    """``None``, a ``cls``, or a dict of its fields (checked); else one ``ValueError`` that
    names the keyword ``name`` and shows ``example``."""
    if value is None or isinstance(value, cls):
        return value
    if isinstance(value, dict):
        valid = [f.name for f in fields(cls)]  # type: ignore[arg-type]
        unknown = sorted(set(value) - set(valid))
        if unknown:
            raise ValueError(f"{name}: unknown field(s) {unknown}; valid fields: {valid}")
        return cls(**value)
    raise ValueError(
        f"{name} must be a quad_env.{cls.__name__}, a dict of its fields (e.g. {example}) or "
        f"None, got {type(value).__name__}"
    )


def check_options(options: dict[str, Any] | None, allowed: tuple[str, ...]) -> dict[str, Any]:
    """A copy of ``options`` after checking its keys against ``allowed`` and ``"state"``."""
    if options is not None and not isinstance(options, dict):
        raise ValueError(f"options must be a dict or None, got {type(options).__name__}")
    options = dict(options or {})
    unknown = sorted(set(options) - {"state", *allowed})
    if unknown:
        raise ValueError(
            f"unknown reset option(s) {unknown}; valid options: {sorted({'state', *allowed})}"
        )
    return options


def check_state(state: Any, params: QuadrotorParams, n: int | None = None) -> np.ndarray:
    """Validate a user-given plant state (17,) or (n, 17); returns a float64 (n, 17) copy."""
    try:
        arr = np.array(state, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.ndim == 1:
        arr = arr[None]
    want = f"({STATE_DIM},)" if n is None else f"({STATE_DIM},) or ({n}, {STATE_DIM})"
    rows = arr.shape[0] if arr.ndim == 2 else -1
    rows_ok = rows == 1 if n is None else rows in (1, n)
    if arr.ndim != 2 or arr.shape[1] != STATE_DIM or not rows_ok:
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
