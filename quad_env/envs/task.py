"""What a task adds to the plant (initial states, references), its draws, the reset checks."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from quad_env.infra.checks import check_number, check_range, coerce_config  # noqa: F401 - re-exported
from quad_env.sim.dynamics import QUAT, ROTORS, STATE_DIM
from quad_env.sim.observation import REF_LAYOUT
from quad_env.sim.params import QuadrotorParams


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
        rng.random(out=out[i])  # (into the row: no array made per generator)
    return out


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
    off = np.abs(norm - 1.0) > 1e-6
    if off.any():
        raise ValueError(
            f"options['state'] quaternion (entries 6:10) must have unit norm, got norm "
            f"{_offending(off, norm)}; normalise it first (q / np.linalg.norm(q))"
        )
    rotors = arr[:, ROTORS]
    outside = ((rotors < 0) | (rotors > params.omega_max)).any(axis=1)
    if outside.any():
        raise ValueError(
            f"options['state'] rotor speeds (entries 13:17) must lie in [0, {params.omega_max}] "
            f"rad/s, got {_offending(outside, rotors)}"
        )
    arr[:, QUAT] /= norm[:, None]
    if n is not None and arr.shape[0] == 1:
        arr = np.repeat(arr, n, axis=0)
    return arr


def _offending(bad: Any, values: np.ndarray, shown: int = 3) -> str:
    """The values of the rows ``bad`` of a state check: those of one row as they are, of a
    batch the first ``shown`` rows by index and how many there are."""
    if values.shape[0] == 1:
        return str(values[0].tolist())
    rows = np.flatnonzero(bad)
    first = ", ".join(f"row {i}: {values[i].tolist()}" for i in rows[:shown])
    more = f" … ({rows.size} rows in all)" if rows.size > shown else ""
    return first + more


_Q, _OMEGA, _DOMEGA = (REF_LAYOUT.slices[k] for k in ("q_ref", "omega_ref", "domega_ref"))
_Z, _VZ = REF_LAYOUT.slices["z_ref"].start, REF_LAYOUT.slices["vz_ref"].start


def reference_info(ref: np.ndarray) -> dict[str, Any]:
    """``info["reference"]``: the named parts of one reference vector plus the vector itself
    (a copy; the parts are views of it)."""
    vector = ref.copy()
    return {
        "q": vector[_Q],
        "omega": vector[_OMEGA],
        "domega": vector[_DOMEGA],
        "z": float(vector[_Z]),
        "vz": float(vector[_VZ]),
        "vector": vector,
    }
