"""The observation layout, defined once: field names, slices, scales and bounds.

An observation is a flat float32 vector; field ``name`` holds ``physical_value / scale``.
Controllers read fields by name, never by index::

    omega = OBS.get(obs, "omega")        # body rates in rad/s, shape (..., 3)

The reference part (``q_ref`` … ``thrust_ref``) is the task's reference at the current step,
laid out as :data:`REF_FIELDS` (the same vector is ``info["reference"]["vector"]``).
Feed-forward fields a task does not provide are zero.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Changes whenever the layout changes; saved with trained policies and checked on load.
LAYOUT_VERSION = "quad_env.obs.v1"


@dataclass(frozen=True)
class Field:
    """One named block of the observation."""

    name: str
    size: int
    scale: float
    """Physical units per observation unit."""
    bound: tuple[float, float]
    """(low, high) in physical units; the observation is clipped to it."""
    doc: str
    unit: str


_PLANT_FIELDS = (
    Field("q", 4, 1.0, (-1.0, 1.0), "attitude quaternion, body to world, w first", "-"),
    Field("omega", 3, 10.0, (-100.0, 100.0), "body angular velocity Ω (gyro)", "rad/s"),
    Field("pos", 3, 10.0, (-100.0, 100.0), "position, world frame, z up", "m"),
    Field("vel", 3, 5.0, (-30.0, 30.0), "velocity, world frame", "m/s"),
    Field("rotor", 4, 1.0, (0.0, 1.0), "measured rotor speeds ω_i/ω_max", "-"),
    Field("rot_err", 3, 1.0, (-np.pi, np.pi), "rotation vector of q_ref* ⊗ q, body frame", "rad"),
)

_REF_FIELDS = (
    Field("q_ref", 4, 1.0, (-1.0, 1.0), "desired attitude, w first", "-"),
    Field("omega_ref", 3, 10.0, (-100.0, 100.0), "desired body rates", "rad/s"),
    Field("domega_ref", 3, 100.0, (-2000.0, 2000.0), "desired angular acceleration", "rad/s²"),
    Field("torque_ref", 3, 1.0, (-10.0, 10.0), "feed-forward torque J Ω̇_r − (J Ω_r) × Ω_r", "N m"),
    Field("z_ref", 1, 10.0, (-100.0, 100.0), "desired altitude", "m"),
    Field("vz_ref", 1, 5.0, (-30.0, 30.0), "desired vertical velocity", "m/s"),
    Field("az_ref", 1, 10.0, (-100.0, 100.0), "desired vertical acceleration", "m/s²"),
    Field("thrust_ref", 1, 10.0, (0.0, 100.0), "feed-forward collective thrust (0 = none)", "N"),
)


@dataclass(frozen=True)
class Layout:
    """Names, slices and scales of a flat vector made of :class:`Field` blocks."""

    fields: tuple[Field, ...]
    version: str = LAYOUT_VERSION
    slices: dict[str, slice] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        slices, start = {}, 0
        for f in self.fields:
            slices[f.name] = slice(start, start + f.size)
            start += f.size
        object.__setattr__(self, "slices", slices)

    @property
    def dim(self) -> int:
        """Length of the vector."""
        return sum(f.size for f in self.fields)

    @property
    def names(self) -> tuple[str, ...]:
        """Field names in order."""
        return tuple(f.name for f in self.fields)

    def _expand(self, attr: str) -> np.ndarray:
        return np.concatenate([np.full(f.size, getattr(f, attr)) for f in self.fields])

    @property
    def scale(self) -> np.ndarray:
        """Per-entry scale, shape (dim,)."""
        return self._expand("scale")

    @property
    def low(self) -> np.ndarray:
        """Per-entry lower bound in observation units, float32."""
        lo = np.concatenate([np.full(f.size, f.bound[0] / f.scale) for f in self.fields])
        return lo.astype(np.float32)

    @property
    def high(self) -> np.ndarray:
        """Per-entry upper bound in observation units, float32."""
        hi = np.concatenate([np.full(f.size, f.bound[1] / f.scale) for f in self.fields])
        return hi.astype(np.float32)

    def get(self, vec: np.ndarray, name: str) -> np.ndarray:
        """Field ``name`` of a vector or batch (..., dim), in physical units (float64)."""
        f = self.field(name)
        return np.asarray(vec[..., self.slices[name]], dtype=np.float64) * f.scale

    def field(self, name: str) -> Field:
        """The :class:`Field` called ``name``; ``KeyError`` lists the valid names."""
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(f"no observation field {name!r}; fields are {list(self.names)}")

    def indices(self, names: list[str] | tuple[str, ...]) -> list[int]:
        """Entries of the vector named ``names``: a field (``"vel"``) or one component of it
        (``"vel.x"``; x, y, z for a 3-vector, w, x, y, z for a quaternion); sorted, unique.
        ``ValueError`` lists the valid names."""
        out: set[int] = set()
        for name in names:
            base, _, comp = name.partition(".")
            if base not in self.names:
                raise ValueError(f"no observation field {base!r} in {name!r}; fields: {self.names}")
            f, start = self.field(base), self.slices[base].start
            letters = {1: "", 3: "xyz", 4: "wxyz"}.get(f.size, "")
            if not comp:
                out.update(range(start, start + f.size))
            elif len(comp) == 1 and comp in letters:
                out.add(start + letters.index(comp))
            else:
                valid = [f"{base}.{c}" for c in letters] or [base]
                raise ValueError(f"no component {comp!r} of {base!r}; valid: {valid}")
        return sorted(out)

    def pack(self, **values: np.ndarray) -> np.ndarray:
        """A float32 vector from physical values by name (missing fields are zero)."""
        unknown = set(values) - set(self.names)
        if unknown:
            raise KeyError(f"no observation field(s) {sorted(unknown)}; fields: {self.names}")
        batch = np.broadcast_shapes(*[np.shape(v)[:-1] for v in values.values()] or [()])
        out = np.zeros((*batch, self.dim), dtype=np.float32)
        for name, value in values.items():
            out[..., self.slices[name]] = np.asarray(value) / self.field(name).scale
        return out


#: The reference vector of every task (the tail of the observation), physical units.
REF_LAYOUT = Layout(_REF_FIELDS)
REF_DIM = REF_LAYOUT.dim
#: The observation of every environment.
OBS = Layout(_PLANT_FIELDS + _REF_FIELDS)
OBS_DIM = OBS.dim
