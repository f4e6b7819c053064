"""PredictionMap: the one-step map p(x_k, u_k) of the attitude and vertical dynamics (eq. 3, 12).

Built offline (paper section 3.1): every point of a regular grid over the joint state × input
space is integrated over one sample period Ts by RK4 with :mod:`quad_env.sim.dynamics`, and the
results are stored in Kuhn-interpolated tables. The structure of eq. (3) keeps them small:

* ``rotation``: (Ω_k, Γ_k) ∈ R⁶ → (Ω_{k+1}, e_R^{k+1}) — Euler's equation depends on the body
  rates and the torque only; e_R^{k+1} = (½ (R_{k+1}ᵀ R_k − R_kᵀ R_{k+1}))^∨ is the rotation
  error between the two steps (eq. 11), ≈ −Ts Ω_k (eq. 15), integrated from R_k = I since it
  does not depend on R_k;
* ``vertical``: (R_k(9), f_k) → v_z^{k+1} − v_z^k — the vertical acceleration depends on the
  tilt cosine R(9) and the thrust only (eq. 3);
* ``motor`` (the ``"full"`` plant, first-order rotors of time constant τ):
  (ω_k/ω_max, ω_c²/ω_max²) → the mean of ω²/ω_max² over the step, which is what the rotors
  deliver while they lag behind the command ω_c.

The inputs of the map are the squared nominal rotor speeds ``u_i = (ω_i/ω_max)²`` ∈ [0, 1]⁴,
so the admissible box is exactly 0 ≤ ω_i ≤ ω_max and thrust and torques are linear in u:
``[f, Γ] = ω_max² M u`` with M of eq. (2).

Tables are cached on disk (``QUAD_CACHE_DIR`` or ``~/.cache/quad_attitude``) under a key
hashed from the parameters, the grid and :data:`CODE_VERSION`; a cache file that does not load,
or whose stored key differs, is rebuilt.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from controllers.tabulated.context import split, unpack
from controllers.tabulated.kuhn import KuhnGrid, interp_2d, interp_point
from controllers.tabulated.observer import X_RATE, X_ROTOR, X_SIZE, X_TILT, X_VZ
from quad_env import TS, QuadrotorParams
from quad_env.infra.cache import cache_dir, write_npz
from quad_env.infra.jit import njit as _jit
from quad_env.infra.jit import njit_inline as _jit_inline
from quad_env.sim.dynamics import (
    QUAT,
    RATE,
    ROTORS,
    VEL,
    body_derivative,
    mixer_matrix,
    motor_derivative,
    rk4,
)
from quad_env.sim.plant import RATE_LIMIT
from quad_env.sim.rotations import quat_to_matrix

#: The vertical velocity column of the state.
VZ = VEL.start + 2

#: Bump when the way tables are built changes: old cache files are then rebuilt.
CODE_VERSION = "prediction-map-2"
#: Parameters the tables do not depend on (the prediction integrates the rigid body without
#: the rotor speeds' drag, :func:`quad_env.sim.dynamics.body_derivative` with ``rotor_sum=None``).
NOT_IN_MAP = ("rotor_drag_xy", "rotor_drag_z")


@_jit_inline
def map_outputs(ctx, u, out):  # pragma: no cover - compiled
    """Prediction M: out ← W (P_y p(x_k, u) − ε̄), y = [Ω_{k+1} (3), v_z^{k+1}], from the tables.

    ``ctx`` is an :class:`controllers.tabulated.outputs.Context` of kind MAP: the measured
    outputs ``ctx.xs`` (:mod:`observer`), the correction ``ctx.eps`` and weights ``ctx.weight``.
    With the motor table, each rotor's effective input is the mean (ω/ω_max)² over the step
    from its measured speed and the command u_i; the wrench is ω_max² M u_eff (eq. 2), the
    rotation table gives Ω_{k+1} from (Ω_k, Γ) and the vertical one Δv_z from (R_k(9), f).
    """
    xs = ctx.xs
    w = ctx.work
    motor = ctx.motor
    for i in range(4):
        if ctx.use_motor:
            w.ueff[i] = interp_2d(motor, xs[X_ROTOR + i], u[i])
        else:
            w.ueff[i] = u[i]
    thrust = 0.0
    for r in range(4):
        s = 0.0
        for i in range(4):
            s += ctx.wrench[r, i] * w.ueff[i]
        if r == 0:
            thrust = s
        else:
            w.q6[2 + r] = s
    for j in range(3):
        w.q6[j] = xs[X_RATE + j]
    rot = ctx.rotation
    interp_point(w.q6, rot.lo, rot.step, rot.npts, rot.strides, rot.values, w.o6, w.c6, w.f6, w.p6)
    dvz = interp_2d(ctx.vertical, xs[X_TILT], thrust)
    for j in range(3):
        out[j] = ctx.weight[j] * (w.o6[j] - ctx.eps[j])
    out[3] = ctx.weight[3] * (xs[X_VZ] + dvz - ctx.eps[3])


@_jit
def _predict_rows(model, xs_rows, u_rows, out):  # pragma: no cover - compiled
    reals, ints = split(model)
    ctx = unpack(reals, ints, np.zeros(X_SIZE), np.zeros(4), np.ones(4))
    for n in range(xs_rows.shape[0]):
        ctx.xs[:] = xs_rows[n]
        map_outputs(ctx, u_rows[n], out[n])


def sized(spec: GridSpec | None, params: QuadrotorParams) -> GridSpec:
    """``spec`` (None: the default) with its rate extent resolved for the vehicle."""
    spec = spec or GridSpec()
    if spec.rate_limit is None:
        return dataclasses.replace(spec, rate_limit=reachable_rate(params))
    return spec


@dataclass(frozen=True)
class GridSpec:
    """Resolution and extent of the prediction-map grids (defaults documented per field)."""

    rate_limit: float | None = None
    """Body-rate axes span ±rate_limit, rad/s; None: the vehicle's :func:`reachable_rate`
    (the paper's vehicle: 66.8 rad/s; a 1 s flip peaks at 11.8 rad/s)."""
    rate_points: int = 21
    """Points per body-rate axis (spacing 4 rad/s by default)."""
    torque_points: int = 3
    """Points per torque axis, spanning the torques the rotors can make (Ω_{k+1} is nearly
    affine in Γ, so 3 points already reproduce it to O(Ts²))."""
    tilt_points: int = 21
    """Points on the R(9) = cos(tilt) axis of the vertical table, over [−1, 1]."""
    thrust_points: int = 21
    """Points on the thrust axis of the vertical table, over [0, f_max]."""
    motor_points: int = 33
    """Points per axis of the motor table."""
    rk4_substeps: int = 10
    """RK4 steps per Ts when integrating each grid point."""

    def __post_init__(self) -> None:
        if self.rate_limit is not None and not (
            isinstance(self.rate_limit, (int, float)) and np.isfinite(self.rate_limit)
            and self.rate_limit > 0
        ):  # fmt: skip
            raise ValueError(
                f"GridSpec.rate_limit must be > 0 rad/s or None, got {self.rate_limit!r}"
            )
        for name in (
            "rate_points",
            "torque_points",
            "tilt_points",
            "thrust_points",
            "motor_points",
            "rk4_substeps",
        ):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 2 - (name == "rk4_substeps"):
                raise ValueError(f"GridSpec.{name} must be an integer >= 2, got {value!r}")


#: Turns of the fastest flip the default grid covers (720°: the flips of the evaluation).
GRID_TURNS = 2
#: The default rate grid spans at least this, rad/s (recoveries start at up to 10 rad/s per
#: axis), and at most the env's divergence limit (an episode past it has ended).
MIN_RATE_LIMIT = 20.0


def reachable_rate(params: QuadrotorParams, turns: int = GRID_TURNS) -> float:
    """The peak body rate of the fastest rest-to-rest flip of ``turns`` turns the rotors
    allow, rad/s: bang-bang at the largest roll or pitch acceleration α = 2 kt ω_max² L /
    min(Ix, Iy) (two rotors at full speed, two stopped), accelerating over half the angle,
    so ω_peak = √(2π turns α); within [MIN_RATE_LIMIT, RATE_LIMIT]."""
    alpha = 2.0 * params.kt * params.omega_max**2 * params.L / min(params.Ix, params.Iy)
    peak = float(np.sqrt(2.0 * np.pi * turns * alpha))
    return min(max(peak, MIN_RATE_LIMIT), RATE_LIMIT)


def integrate_points(
    table: str,
    points: np.ndarray,
    params: QuadrotorParams,
    spec: GridSpec,
    motor_tau: float | None,
) -> np.ndarray:
    """The values of ``table``'s grid ``points``, each integrated over one Ts by RK4
    (``spec.rk4_substeps`` steps): the map's offline build, and its check of a loaded map."""
    h = TS / spec.rk4_substeps
    n = points.shape[0]
    if table == "rotation":  # (Ω, Γ) → (Ω_{k+1}, e_R^{k+1}), from R_k = I
        body = np.zeros((n, ROTORS.start))  # the rigid body: the state without the rotors
        body[:, QUAT.start] = 1.0
        body[:, RATE] = points[:, :3]
        wrench = np.zeros((n, 4))
        wrench[:, 1:] = points[:, 3:]
        for _ in range(spec.rk4_substeps):
            body = rk4(lambda x: body_derivative(x, wrench, params), body, h)
            body[:, QUAT] /= np.linalg.norm(body[:, QUAT], axis=1, keepdims=True)
        dr = quat_to_matrix(body[:, QUAT])  # R_{k+1} with R_k = I
        skew = 0.5 * (np.swapaxes(dr, 1, 2) - dr)
        e_r = np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], axis=1)
        return np.concatenate([body[:, RATE], e_r], axis=1)
    if table == "vertical":  # (R(9), f) → v_z^{k+1} − v_z^k
        body = np.zeros((n, ROTORS.start))
        tilt = np.arccos(np.clip(points[:, 0], -1.0, 1.0))
        body[:, QUAT.start] = np.cos(tilt / 2)  # tilted about body x
        body[:, QUAT.start + 1] = np.sin(tilt / 2)
        wrench = np.zeros((n, 4))
        wrench[:, 0] = points[:, 1]
        for _ in range(spec.rk4_substeps):
            body = rk4(lambda x: body_derivative(x, wrench, params), body, h)
        return body[:, VZ : VZ + 1]
    if table == "motor" and motor_tau:  # (ω/ω_max, ω_c²/ω_max²) → mean ω²/ω_max² over Ts
        omega = points[:, 0].copy()
        cmd = np.sqrt(points[:, 1])
        x = np.stack([omega, np.zeros_like(omega)], axis=1)

        def f(y: np.ndarray) -> np.ndarray:
            return np.stack([motor_derivative(y[:, 0], cmd, motor_tau), y[:, 0] ** 2 / TS], 1)

        for _ in range(spec.rk4_substeps):
            x = rk4(f, x, h)
        return x[:, 1:2]
    raise ValueError(f"unknown table {table!r}")


#: Grid points of the rotation table a loaded map recomputes (all of the small tables are).
CHECKED_POINTS = 4096
#: How a map's values can be held: float64 (as built), float32, or 16 bits per value with each
#: output column scaled to its own largest magnitude (:func:`quantize`), as an exported C
#: table holds them.
STORAGES = ("float64", "float32", "int16")
#: Largest level of a 16-bit value.
INT16_LEVELS = 32767


def quantize(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``values`` (n, m) as signed 16-bit levels: (step (m,), q (n, m) int16) with the value
    held ``q * step``, ``step = max |value| / 32767`` per column (0 for a zero column), q the
    nearest level. Levels about zero (not about the column's lowest value) keep a value's
    relative precision when it is read in single precision: ``lo + q (hi − lo)`` would lose
    to the cancellation |lo| · 6e-8 of every value near zero."""
    step = np.abs(values).max(axis=0) / INT16_LEVELS
    safe = np.where(step > 0, step, 1.0)
    q = np.where(step > 0, np.rint(values / safe), 0.0)
    return step, np.clip(q, -INT16_LEVELS, INT16_LEVELS).astype(np.int16)


def stored(values: np.ndarray, storage: str) -> np.ndarray:
    """``values`` (n, m) as a table of ``storage`` (:data:`STORAGES`) holds them, float64."""
    if storage == "float64":
        return values
    if storage == "float32":
        return values.astype(np.float32).astype(np.float64)
    if storage == "int16":
        step, q = quantize(values)
        return q.astype(np.float64) * step
    raise ValueError(f"storage must be one of {list(STORAGES)}, got {storage!r}")


class PredictionMap:
    """The tabulated one-step prediction of the quadrotor's attitude and vertical dynamics.

    ``PredictionMap.load_or_build(params, motor_tau)`` returns the cached map (building it if
    needed). ``motor_tau`` is the time constant of the rotor lag the prediction models
    (None for rotors that follow the command at once).
    """

    def __init__(
        self,
        params: QuadrotorParams,
        spec: GridSpec,
        motor_tau: float | None,
        rotation: KuhnGrid,
        vertical: KuhnGrid,
        motor: KuhnGrid | None,
        build_seconds: float = 0.0,
    ) -> None:
        self.params = params
        self.spec = spec
        self.motor_tau = motor_tau
        self.rotation = rotation
        self.vertical = vertical
        self.motor = motor
        self.build_seconds = build_seconds
        #: How the values are held (:data:`STORAGES`; see :meth:`stored_as`).
        self.storage = "float64"
        #: For 16-bit storage, each table's (step, levels) of :func:`quantize`.
        self.levels: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        #: [f, Γx, Γy, Γz] = wrench_matrix @ u, u = (ω/ω_max)²
        self.wrench_matrix = mixer_matrix(params) * params.omega_max**2

    def stored_as(self, storage: str) -> PredictionMap:
        """A copy of this map whose values are what a table of ``storage`` holds
        (:func:`stored`); the map itself (and its cache) is left as built."""
        if storage not in STORAGES:
            raise ValueError(f"storage must be one of {list(STORAGES)}, got {storage!r}")
        grids, levels = {}, {}
        for name, grid in self.tables().items():
            values = stored(grid.values, storage)
            if storage == "int16":
                levels[name] = quantize(grid.values)
            shape = (*grid.npts.tolist(), values.shape[1])
            grids[name] = KuhnGrid(grid.lo, grid.hi, grid.npts, values.reshape(shape))
        out = PredictionMap(
            self.params, self.spec, self.motor_tau, grids["rotation"], grids["vertical"],
            grids.get("motor"), self.build_seconds,
        )  # fmt: skip
        out.storage = storage
        out.levels = levels
        return out

    def tables(self) -> dict[str, KuhnGrid]:
        """The map's tables by name (``motor`` only when the rotors lag)."""
        out = {"rotation": self.rotation, "vertical": self.vertical}
        if self.motor is not None:
            out["motor"] = self.motor
        return out

    def check_entries(self, key: str) -> None:
        """``ValueError`` unless a sample of the tables is what the dynamics give: every point
        of the small tables and :data:`CHECKED_POINTS` of the rotation table (chosen from the
        key, so no edit can know them in advance) integrated again. A cache whose checksum was
        recomputed after an edit is caught here."""
        rng = np.random.default_rng(int(key[:12], 16))
        for name, table in self.tables().items():
            points = table.points()
            rows = np.arange(points.shape[0])
            if rows.size > CHECKED_POINTS:
                rows = rng.choice(rows.size, CHECKED_POINTS, replace=False)
            want = integrate_points(name, points[rows], self.params, self.spec, self.motor_tau)
            got = table.values.reshape(points.shape[0], -1)[rows]
            scale = np.abs(want).max() + 1e-300
            if not np.allclose(got, want, rtol=1e-9, atol=1e-12 * scale):
                raise ValueError(f"its {name} table is not what the dynamics give (tampered)")

    # -- building ------------------------------------------------------------------------
    @staticmethod
    def key(params: QuadrotorParams, spec: GridSpec, motor_tau: float | None) -> str:
        """Hash of everything the tables depend on (not the rotor drag, which the one-step
        prediction leaves out: vehicles that differ only in it share a map)."""
        fields = {k: v for k, v in asdict(params).items() if k not in NOT_IN_MAP}
        blob = json.dumps(
            {
                "params": fields,
                "spec": asdict(spec),
                "motor_tau": motor_tau,
                "code": CODE_VERSION,
                "ts": TS,
            },
            sort_keys=True,
        )
        return hashlib.sha256(blob.encode()).hexdigest()[:20]

    @classmethod
    def build(
        cls,
        params: QuadrotorParams,
        spec: GridSpec | None = None,
        motor_tau: float | None = None,
        progress: bool = True,
    ) -> PredictionMap:
        """Integrate every grid point over Ts by RK4 (vectorised over the grid)."""
        spec = sized(spec, params)
        t0 = time.perf_counter()
        bar = tqdm(
            total=3 if motor_tau else 2,
            desc="prediction map",
            unit="table",
            disable=not progress,
            leave=False,
        )

        pmap = cls.build_empty(params, spec, motor_tau)  # the grids; the values come next
        for name, table in pmap.tables().items():
            table.values[:] = integrate_points(name, table.points(), params, spec, motor_tau)
            bar.update()
        bar.close()
        pmap.build_seconds = time.perf_counter() - t0
        return pmap

    # -- cache -----------------------------------------------------------------------------
    @staticmethod
    def cache_dir() -> Path:
        """``$QUAD_CACHE_DIR`` or ``~/.cache/quad_attitude``."""
        return cache_dir()

    @classmethod
    def load_or_build(
        cls,
        params: QuadrotorParams,
        spec: GridSpec | None = None,
        motor_tau: float | None = None,
        cache_dir: Path | str | None = None,
        progress: bool = True,
    ) -> PredictionMap:
        """The cached map for these parameters and grid, rebuilt if missing, stale or corrupt."""
        spec = sized(spec, params)
        key = cls.key(params, spec, motor_tau)
        folder = Path(cache_dir) if cache_dir is not None else cls.cache_dir()
        path = folder / f"prediction-map-{key}.npz"
        if path.exists():
            try:
                return cls._load(path, key, params, spec, motor_tau)
            except Exception as exc:
                warnings.warn(
                    f"rebuilding the prediction map: cache {path} unusable ({exc})", stacklevel=2
                )
        pmap = cls.build(params, spec, motor_tau, progress)
        try:
            pmap._save(path, key)
        except OSError as exc:
            warnings.warn(f"could not write the prediction-map cache {path}: {exc}", stacklevel=2)
        return pmap

    def _save(self, path: Path, key: str) -> None:
        """Write the tables atomically, with a checksum of their contents, mode per umask."""
        arrays: dict[str, np.ndarray] = {
            "key": np.array(key),
            "rotation": self.rotation.values,
            "vertical": self.vertical.values,
            "build_seconds": np.array(self.build_seconds),
        }
        if self.motor is not None:
            arrays["motor"] = self.motor.values
        arrays["checksum"] = np.array(_checksum(arrays))
        write_npz(path, arrays)

    @classmethod
    def _load(
        cls, path: Path, key: str, params: QuadrotorParams, spec: GridSpec, motor_tau: float | None
    ) -> PredictionMap:
        with np.load(path, allow_pickle=False) as data:
            if str(data["key"]) != key:
                raise ValueError("stale cache: its key differs")
            stored = {name: data[name] for name in data.files if name != "checksum"}
            if "checksum" not in data.files or str(data["checksum"]) != _checksum(stored):
                raise ValueError("its contents do not match their checksum (tampered or damaged)")
            empty = cls.build_empty(params, spec, motor_tau)
            rot = data["rotation"]
            vert = data["vertical"]
            if (
                rot.shape != empty.rotation.values.shape
                or vert.shape != empty.vertical.values.shape
            ):
                raise ValueError("table shapes differ from the grid")
            if not (np.all(np.isfinite(rot)) and np.all(np.isfinite(vert))):
                raise ValueError("non-finite table entries")
            empty.rotation.values[:] = rot
            empty.vertical.values[:] = vert
            if empty.motor is not None:
                mot = data["motor"]
                if mot.shape != empty.motor.values.shape or not np.all(np.isfinite(mot)):
                    raise ValueError("bad motor table")
                empty.motor.values[:] = mot
            empty.build_seconds = float(data["build_seconds"])
        empty.check_entries(key)
        return empty

    @classmethod
    def build_empty(
        cls, params: QuadrotorParams, spec: GridSpec, motor_tau: float | None
    ) -> PredictionMap:
        """A map with the right grids and zero tables (filled by :meth:`build` or the cache)."""
        spec = sized(spec, params)
        g_max = np.abs(mixer_matrix(params)[1:] * params.omega_max**2).sum(axis=1) / 2
        r = spec.rate_limit
        assert r is not None
        npts = [spec.rate_points] * 3 + [spec.torque_points] * 3
        rotation = KuhnGrid(
            np.r_[[-r] * 3, -g_max], np.r_[[r] * 3, g_max], npts, np.zeros((*npts, 6))
        )
        vertical = KuhnGrid(
            [-1.0, 0.0],
            [1.0, params.max_thrust],
            [spec.tilt_points, spec.thrust_points],
            np.zeros((spec.tilt_points, spec.thrust_points, 1)),
        )
        motor = None
        if motor_tau:
            m = spec.motor_points
            motor = KuhnGrid([0.0, 0.0], [1.0, 1.0], [m, m], np.zeros((m, m, 1)))
        return cls(params, spec, motor_tau, rotation, vertical, motor)

    # -- evaluation (batched, through the controller's compiled block) -------------------------
    @property
    def nbytes(self) -> int:
        """Memory of the tables, bytes."""
        tables = [self.rotation, self.vertical] + ([self.motor] if self.motor else [])
        return sum(t.values.nbytes for t in tables)

    def predict(
        self,
        rate: np.ndarray,
        vz: np.ndarray,
        tilt_cos: np.ndarray,
        u: np.ndarray,
        rotor_ratio: np.ndarray | None = None,
    ) -> np.ndarray:
        """[Ω_{k+1} (3), v_z^{k+1}] (n, 4) of eq. (12) for states and inputs (n, ·), through
        the compiled block the controller runs (:func:`map_outputs`, no weights or correction).

        ``rate`` Ω_k (n, 3), ``vz`` (n,), ``tilt_cos`` R_k(9) (n,), ``u`` (n, 4) squared
        nominal rotor commands, ``rotor_ratio`` ω_k/ω_max (n, 4) (needed with a motor table).
        """
        from controllers.tabulated.outputs import map_model

        u = np.ascontiguousarray(np.atleast_2d(u), dtype=float)
        n = u.shape[0]
        if self.motor is not None and rotor_ratio is None:
            raise ValueError("this map models the motor lag: pass rotor_ratio = ω_k/ω_max")
        xs = np.zeros((n, X_SIZE))
        xs[:, X_RATE : X_RATE + 3] = np.atleast_2d(rate)
        xs[:, X_VZ] = np.ravel(vz)
        xs[:, X_TILT] = np.ravel(tilt_cos)
        if rotor_ratio is not None:
            xs[:, X_ROTOR : X_ROTOR + 4] = np.atleast_2d(rotor_ratio)
        out = np.empty((n, 4))
        model = map_model(self)
        _predict_rows(model.buffer, xs, u, out)
        return out


def _checksum(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 over the names, dtypes, shapes and bytes of the arrays of a cache file."""
    digest = hashlib.sha256()
    for name in sorted(arrays):
        value = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}:{value.dtype.str}:{value.shape}".encode())
        digest.update(value.tobytes())
    return digest.hexdigest()
