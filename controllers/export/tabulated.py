"""The paper's tabulated controller as portable C: its prediction map's tables and settings."""

from __future__ import annotations

import numpy as np

from controllers.estimation.motor_lag import LAG_COMPENSATE, LAG_ON
from controllers.export import cgen
from controllers.tabulated.controller import TabulatedController
from controllers.tabulated.prediction_map import PredictionMap

SOURCE = cgen.SOURCE_DIR / "tabulated.c"
#: Columns of each table the controller reads (the rotation table's e_R columns are not).
COLUMNS = {"rotation": 3, "vertical": 1, "motor": 1}


#: The reals of the tabulated state struct (the header's ``PREFIX_state``) before and after
#: its two ints (the delay estimate, has_prev): the observer's sums, the rotors' last speeds
#: and the commands in flight (36); ε̄, the chosen u and the prediction (12).
STATE_REALS = (36, 12)


def float_state(state: np.ndarray) -> np.ndarray:
    """A tabulated double export's state struct (its bytes) as the float export's: the same
    values rounded to float32, so that the two builds can be compared decision by decision
    from the same state."""
    head, tail = STATE_REALS
    ints = head * 8
    if state.size != ints + 8 + tail * 8:
        raise ValueError(
            f"not a tabulated double export's state: {state.size} bytes, expected "
            f"{ints + 8 + tail * 8}"
        )
    reals = [state[:ints], state[ints + 8 :]]
    down = [r.view(np.float64).astype(np.float32).view(np.uint8) for r in reals]
    return np.concatenate([down[0], state[ints : ints + 8], down[1]])


def state_tail(state: np.ndarray, real: str) -> np.ndarray:
    """ε̄ (4), the chosen u (4) and the prediction (4) of a tabulated export's state struct."""
    size = 8 if real == "double" else 4
    start = STATE_REALS[0] * size + 8
    return state[start : start + STATE_REALS[1] * size].view(
        np.float64 if size == 8 else np.float32
    )


def settings(ctrl: TabulatedController) -> np.void:
    """The record of fixed settings the compiled step reads (what the C reads too)."""
    return ctrl._settings[0]


def search_limits(ctrl: TabulatedController) -> dict[str, int]:
    """The simplex search's settings the export runs (what its manifest records)."""
    search = ctrl.search
    return {
        "divisions": search.divisions,
        "max_evaluations": search.max_evaluations,
        "walk_steps": search.walk_steps,
        "max_jumps": search.max_jumps,
    }


def observer_on(ctrl: TabulatedController) -> bool:
    """Whether the motor-lag observer runs (the full plant's map models a lag)."""
    return bool(ctrl._motor_args[LAG_ON] > 0)


def _values(name: str, pmap: PredictionMap) -> list[str]:
    """The C definitions of one table's values (the columns read) and of the function that
    reads entry (i, k) as the controller holds it (:meth:`PredictionMap.stored_as`)."""
    cols = COLUMNS[name]
    held = np.ascontiguousarray(pmap.tables()[name].values[:, :cols])
    upper = name.upper()
    storage = pmap.storage
    if storage == "int16":
        step, q = (a[..., :cols] for a in pmap.levels[name])
        if not np.array_equal(q.astype(np.float64) * step, held):
            raise ValueError(f"the map's {name} table is not held as its 16-bit levels")
        items = ", ".join(str(int(v)) for v in q.ravel())
        lines = [
            f"static const short {upper}_VALUES[{q.size}] = {{{items}}};",
            f"static const real {upper}_LEVEL[{cols}] = {{{_reals(step)}}};",
        ]
        read = f"(real){upper}_VALUES[{cols} * i + k] * {upper}_LEVEL[k]"
    else:
        kind = "float" if storage == "float32" else "real"
        if storage == "float32":
            items = ", ".join(f"{v}f" for v in held.astype(np.float32).ravel())
        else:
            items = _reals(held.ravel())
        lines = [f"static const {kind} {upper}_VALUES[{held.size}] = {{{items}}};"]
        read = f"(real){upper}_VALUES[{cols} * i + k]"
    if cols == 1:
        lines.append(f"static real {name}_value(long i) {{ const int k = 0; return {read}; }}")
    else:
        lines.append(f"static real {name}_value(long i, int k) {{ return {read}; }}")
    return lines


def _reals(values: np.ndarray) -> str:
    return ", ".join(cgen.literal(v) for v in np.ravel(values))


def _grid(name: str, grid) -> list[str]:
    upper, d = name.upper(), grid.lo.size
    return [
        f"static const real {upper}_LO[{d}] = {{{_reals(grid.lo)}}};",
        f"static const real {upper}_STEP[{d}] = {{{_reals(grid.step)}}};",
        f"static const int {upper}_NPTS[{d}] = {{{', '.join(str(int(n)) for n in grid.npts)}}};",
        f"static const long {upper}_STRIDES[{d}] = "
        f"{{{', '.join(str(int(s)) for s in grid.strides)}}};",
    ]


def _rate_points(grid) -> list[str]:
    """The rotation table's rate-axis points, each as two floats (hi + lo) for the float build
    (``locate_rate`` in tabulated.c)."""
    d = 3
    n = int(grid.npts[0])
    if not all(int(k) == n for k in grid.npts[:d]):
        raise ValueError("the rotation table's rate axes must have as many points each")
    points = grid.lo[:d, None] + np.arange(n)[None, :] * grid.step[:d, None]
    hi = points.astype(np.float32)
    lo = (points - hi.astype(np.float64)).astype(np.float32)

    def floats(a: np.ndarray) -> str:
        return ", ".join(
            "{" + ", ".join(cgen.literal(float(v)) + "f" for v in row) + "}" for row in a
        )

    return [
        "#if !PREFIX_DOUBLE",
        f"static const float ROTATION_RATE_HI[{d}][{n}] = {{{floats(hi)}}};",
        f"static const float ROTATION_RATE_LO[{d}][{n}] = {{{floats(lo)}}};",
        "#endif",
    ]


def tables(ctrl: TabulatedController) -> str:
    """The map's tables (the columns read, as the controller holds them) and grids as C."""
    pmap = ctrl.map
    lines = [
        "/* ---- the prediction map's tables (prediction_map.py) --------------------------- */"
    ]
    grids = {"rotation": pmap.rotation, "vertical": pmap.vertical, "motor": pmap.motor}
    for name, grid in grids.items():
        if grid is None:  # rotors that follow the command: no motor table (never read)
            lines += [
                "static const real MOTOR_LO[2] = {0, 0}, MOTOR_STEP[2] = {1, 1};",
                "static const int MOTOR_NPTS[2] = {2, 2};",
                "static const long MOTOR_STRIDES[2] = {2, 1};",
                "static real motor_value(long i) { (void)i; return 0; }",
            ]
            continue
        lines += _values(name, pmap) + _grid(name, grid)
        if name == "rotation":
            lines += _rate_points(grid)
    return "\n".join(lines) + "\n"


def map_bytes(ctrl: TabulatedController) -> int:
    """Bytes of the tables' values in the export (the columns read, in the map's storage)."""
    per = {"int16": 2, "float32": 4, "float64": 8}[ctrl.map.storage]
    grids = [g for g in (ctrl.map.rotation, ctrl.map.vertical, ctrl.map.motor) if g is not None]
    names = ("rotation", "vertical", "motor")
    return sum(g.values.shape[0] * COLUMNS[n] * per for g, n in zip(grids, names, strict=False))


def header(prefix: str, ctrl: TabulatedController, real: str) -> str:
    """The header: the API, the state struct, the settings and the vehicle's constants."""
    if not isinstance(ctrl, TabulatedController):
        raise TypeError(f"cannot export a {type(ctrl).__name__} as the tabulated controller")
    cfg = settings(ctrl)
    p = ctrl.params
    limits = [int(v) for v in cfg["limits"]]
    hover = p.hover_omega / p.omega_max
    constants = cgen.observer_constants(ctrl.motor_observer, ctrl._b_model)
    constants.update(
        HOVER_RATIO=hover, U_HOVER=hover**2,
        DECAY_ATTITUDE=cfg["decays"][0], DECAY_RATE=cfg["decays"][1],
        DECAY_VERTICAL=cfg["decays"][2], K_Z=cfg["altitude_gains"][0],
        K_V=cfg["altitude_gains"][1], ALPHA=cfg["alpha"],
        WEIGHT_X=ctrl._weights[0], WEIGHT_Y=ctrl._weights[1], WEIGHT_Z=ctrl._weights[2],
        VERTICAL_WEIGHT=cfg["vertical_weights"][0],
        PLANNED_VERTICAL_WEIGHT=cfg["vertical_weights"][1],
    )  # fmt: skip
    defines = {
        "OBSERVER": int(observer_on(ctrl)),
        "COMPENSATE_DELAY": int(ctrl._motor_args[LAG_COMPENSATE] > 0),
        "USE_MOTOR": int(ctrl.map.motor is not None),
        "DIVISIONS": int(cfg["divisions"]),
        "MAX_READS": limits[0],
        "WALK_STEPS": limits[1],
        "MAX_JUMPS": limits[2],
        "MAP_BYTES": map_bytes(ctrl),
    }
    return cgen.header(
        prefix,
        "the paper's tabulated one-step prediction-map controller of quad-attitude for one vehicle",
        real,
        defines,
        {k: float(v) for k, v in constants.items()},
        {"WRENCH": cgen.array(prefix, ctrl.map.wrench_matrix)},
        [f"{prefix}_real eps[4], u[4], pred[4];"],
    )


def source(prefix: str, ctrl: TabulatedController) -> str:
    """The C source: the shared part, the map's tables, the controller."""
    return cgen.source(prefix, tables(ctrl), SOURCE)
