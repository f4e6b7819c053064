"""Export of controllers as portable C99 (``python -m controllers.export``), and its manifest.

``export(name, out, params=...)`` writes ``<prefix>.h``, ``<prefix>.c`` and ``manifest.json``
into the folder ``out``: one header and one source per controller, no dynamic allocation, only
``<math.h>``, every constant of the vehicle and the gains in the header, one state struct,
``<prefix>_reset(state)`` and ``<prefix>_decide(observation, state, action)``. The manifest
says what was exported (controller, vehicle, observation layout, precision) and holds the
SHA-256 of both files, so a loader can refuse a corrupt export or one for another vehicle or
layout (:mod:`controllers.export.host`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from quad_env import LAYOUT_VERSION, OBS_DIM, QuadrotorParams

#: The model-based controllers that export, and the C prefix of their functions; learned
#: policies (``sb3:PATH`` and the shipped names) export too (:mod:`controllers.export.policy`).
EXPORTABLE = {"tabulated": "quad_tabulated", "geometric": "quad_geometric", "pid": "quad_pid"}
#: The prediction map a tabulated export holds unless told otherwise: 11 points per body-rate
#: axis and 16-bit values, 214 KB of tables for the paper's vehicle, within the 256 KB of
#: flash allowed. Of the maps benchmarks/map_size.py measures, the smallest that flies every
#: default scenario as the Python default (21 points in float64, 5.7 MB of tables read) does;
#: 3 points (7 KB) keep the paper, planned and robust flips but lose some wide robust ones.
TABULATED_MAP: dict[str, Any] = {"rate_points": 11, "storage": "int16"}
#: The simplex search a tabulated export runs unless told otherwise (``SimplexSearch``'s
#: limits): the first simplex and two quasi-gradient jumps, no walk: 15 map reads, 3
#: projections and 2 box least squares at most, against 32 reads and 4 and 3 of the Python
#: default (8 walk steps, 3 jumps). Every default scenario keeps its success; the RMS error
#: is within 1.02x of the default's on most, at most 1.41x (the limit flips, the any-axis
#: flips; benchmarks/search_limits.py, docs/export.md); the worst decision on a Cortex-M4 is
#: half the default's.
TABULATED_SEARCH: dict[str, int] = {"max_evaluations": 15, "walk_steps": 0, "max_jumps": 2}
#: Precisions of the exported arithmetic.
PRECISIONS = ("float", "double")
#: What an export is written as: C99 (every controller), ONNX (learned policies).
FORMATS = ("c", "onnx")
MANIFEST = "manifest.json"
#: What ``manifest.json``'s ``format`` says; a loader refuses anything else.
FORMAT = "quad-attitude-c-export-1"


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def is_policy(name: str) -> bool:
    """Whether ``name`` is a learned policy (``sb3:PATH`` or a shipped one)."""
    from controllers import SHIPPED

    return name.startswith("sb3:") or name in SHIPPED


def exportable(name: str) -> bool:
    return name in EXPORTABLE or is_policy(name)


def exportable_names() -> str:
    """What exports, for a message: the model-based controllers, the shipped policies and
    ``sb3:PATH``."""
    from controllers import SHIPPED

    return ", ".join([*sorted(EXPORTABLE), *SHIPPED, "sb3:PATH"])


def on_the_fly(target: str) -> tuple[str, str] | None:
    """For ``c:TARGET``: (controller, precision) when TARGET names an exportable controller
    (``pid``, ``ppo-general``, ``pid-double``, ...) rather than an existing folder, else None."""
    base = target.removesuffix("-double")
    if not exportable(base) or Path(target).exists():
        return None
    return base, "double" if target.endswith("-double") else "float"


def without_predictor(name: str) -> dict[str, Any]:
    """The keyword that builds controller ``name`` without its delay predictor / motor-lag
    observer (``--no-predictor``): it acts on the observation as measured."""
    from controllers.estimation.motor_lag import MotorLagObserver

    key = "motor_observer" if name == "tabulated" else "latency"
    return {key: MotorLagObserver(enabled=False)}


def build(name: str, params: QuadrotorParams, **kwargs: Any) -> Any:
    """The Python controller ``name`` for the nominal vehicle ``params`` (what is exported)."""
    import controllers

    if not exportable(name):
        raise ValueError(f"cannot export {name!r}; exportable: {exportable_names()}")
    if name == "tabulated":
        from controllers.tabulated.prediction_map import GridSpec
        from controllers.tabulated.simplex_search import SimplexSearch

        kwargs.setdefault("grid", GridSpec(rate_points=TABULATED_MAP["rate_points"]))
        kwargs.setdefault("storage", TABULATED_MAP["storage"])
        kwargs.setdefault("search", SimplexSearch(**TABULATED_SEARCH))
        kwargs.setdefault("progress", False)
    return controllers.make(name, None, params=params, **kwargs)


def export(
    name: str,
    out: str | Path,
    params: QuadrotorParams | None = None,
    real: str = "float",
    overwrite: bool = False,
    command: str | None = None,
    fmt: str = "c",
    **kwargs: Any,
) -> Path:
    """Write controller ``name`` for the nominal vehicle ``params`` (default: the paper's) as
    C into the folder ``out``; returns it. ``real``: ``"float"`` (default, for a
    single-precision FPU) or ``"double"``. An existing ``out`` is replaced only if it holds
    an earlier export (its manifest) and ``overwrite``; anything else there is refused, and
    nothing is half written (the files are written next to it, then moved in place).
    ``command``: what the manifest records as the command that made it. ``fmt="onnx"``
    writes a learned policy's network (normalisation and clipping included, no delay
    predictor) as ONNX instead, checked against the policy with onnxruntime."""
    if real not in PRECISIONS:
        raise ValueError(f"real must be one of {list(PRECISIONS)}, got {real!r}")
    params = params or QuadrotorParams()
    ctrl = build(name, params, **kwargs)
    out = Path(out)
    _check_target(out, overwrite)
    if fmt not in FORMATS:
        raise ValueError(f"fmt must be one of {list(FORMATS)}, got {fmt!r}")
    if fmt == "onnx":
        if not is_policy(name):
            raise ValueError(f"only learned policies export to ONNX; {name!r} exports as C")
        return _export_onnx(name, ctrl, params, out, command)
    prefix, files = render(name, ctrl, real)

    def write(staging: Path) -> list[str]:
        for file, text in files.items():
            (staging / file).write_text(text)
        return list(files)

    manifest = _manifest(name, "c", prefix, real, params, _predictor(ctrl))
    if name == "tabulated":
        from controllers.export import tabulated

        manifest["plant"] = ctrl.plant
        manifest["map"] = {
            "grid": dataclasses.asdict(ctrl.map.spec),
            "storage": ctrl.map.storage,
            "bytes": tabulated.map_bytes(ctrl),
        }
        manifest["search"] = tabulated.search_limits(ctrl)
    manifest["command"] = command or f"controllers.export.export({name!r}, {str(out)!r}, ...)"
    return _write(out, write, manifest)


def _predictor(ctrl: Any) -> bool:
    """Whether the export estimates the rotors' lag and the loop's delay online."""
    from controllers.export import tabulated

    if hasattr(ctrl, "latency"):
        return bool(ctrl.latency.observer.enabled)
    return tabulated.observer_on(ctrl)


def render(name: str, ctrl: Any, real: str) -> tuple[str, dict[str, str]]:
    """The C prefix and files (name → text) of controller ``ctrl`` (called ``name``)."""
    from controllers.export import classical, policy, tabulated

    if is_policy(name):
        prefix = policy.prefix_of(name)
        return prefix, {
            f"{prefix}.h": policy.header(prefix, ctrl, real),
            f"{prefix}.c": policy.source(prefix, ctrl, real),
        }
    prefix = EXPORTABLE[name]
    if name == "tabulated":
        return prefix, {
            f"{prefix}.h": tabulated.header(prefix, ctrl, real),
            f"{prefix}.c": tabulated.source(prefix, ctrl),
        }
    return prefix, {
        f"{prefix}.h": classical.header(prefix, ctrl, real),
        f"{prefix}.c": classical.source(prefix),
    }


def _manifest(
    name: str, kind: str, prefix: str, real: str, params: QuadrotorParams, predictor: bool
) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "kind": kind,
        "controller": name,
        "prefix": prefix,
        "real": real,
        "observation_layout": LAYOUT_VERSION,
        "obs_dim": OBS_DIM,
        "vehicle": dataclasses.asdict(params),
        "predictor": bool(predictor),
    }


def _write(out: Path, write: Any, manifest: dict[str, Any]) -> Path:
    """The files ``write(staging)`` writes (it returns their names) and the manifest (with
    their hashes), moved to ``out`` in one step."""
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
    try:
        files = write(staging)
        manifest = {**manifest, "files": {f: sha256(staging / f) for f in files}}
        (staging / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
        if out.exists():
            shutil.rmtree(out)
        os.replace(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return out


def _export_onnx(
    name: str, ctrl: Any, params: QuadrotorParams, out: Path, command: str | None
) -> Path:
    import gymnasium as gym
    import numpy as np

    from controllers.export import onnx
    from controllers.export.policy import prefix_of

    if getattr(ctrl, "steps", 0):
        raise ValueError(
            f"{name!r} remembers its last {ctrl.steps} actions and readings (--history), which "
            "an ONNX graph of the network alone would leave to the caller: export it as C "
            "(--format c), which keeps that memory in its state"
        )
    if getattr(ctrl, "told", None) is not None:
        raise ValueError(
            f"{name!r} is given its vehicle (--given-vehicle), which an ONNX graph of the "
            "network alone would leave to the caller: export it as C (--format c), which "
            "holds the vehicle given as constants"
        )
    file = f"{prefix_of(name)}.onnx"
    env = gym.make("quad_env/TaskMix-v1", params=params)
    observations = np.stack([env.reset(seed=seed)[0] for seed in range(64)])

    def write(staging: Path) -> list[str]:
        onnx.write(ctrl, staging / file)
        gap = onnx.check(ctrl, staging / file, observations)
        if gap > onnx.TOLERANCE:
            raise ValueError(f"the ONNX model's actions differ from the policy's by {gap:.1e}")
        return [file]

    manifest = _manifest(name, "onnx", prefix_of(name), "float", params, False)
    default = f"controllers.export.export({name!r}, {str(out)!r}, fmt='onnx')"
    manifest["command"] = command or default
    return _write(out, write, manifest)


def _check_target(out: Path, overwrite: bool) -> None:
    if not out.exists():
        return
    if not out.is_dir():
        raise FileExistsError(f"{out} exists and is not a folder; give --out a new folder")
    entries = list(out.iterdir())
    if not entries:
        return
    if not (out / MANIFEST).is_file():
        raise FileExistsError(
            f"{out} is not empty and holds no export ({MANIFEST}); nothing was written. "
            "Give --out a new or empty folder."
        )
    if not overwrite:
        raise FileExistsError(
            f"{out} holds an earlier export; pass --overwrite (overwrite=True) to replace it"
        )
    known = set(read_manifest(out).get("files", {})) | {MANIFEST}
    others = sorted(e.name for e in entries if e.name not in known)
    if others:
        raise FileExistsError(
            f"{out} holds files that are not the export's ({', '.join(others[:5])}); "
            "nothing was written. Move them away or give --out a new folder."
        )


def read_manifest(folder: str | Path) -> dict[str, Any]:
    """The manifest of the export in ``folder``, checked: its format, and that every file
    it names is there with the hash it records."""
    folder = Path(folder)
    path = folder / MANIFEST
    if not path.is_file():
        raise FileNotFoundError(
            f"{folder} holds no {MANIFEST}: not an export of `python -m controllers.export`"
        )
    try:
        manifest = json.loads(path.read_text())
    except ValueError as exc:
        raise ValueError(f"{path} is not JSON ({exc}); export again") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise ValueError(f"{path} is not a manifest of format {FORMAT!r}; export again")
    for file, digest in manifest.get("files", {}).items():
        target = folder / file
        if not target.is_file():
            raise FileNotFoundError(f"{target} is missing from the export; export again")
        if sha256(target) != digest:
            raise ValueError(
                f"{target} differs from the file that was exported (SHA-256 mismatch: "
                "edited or corrupt); export again"
            )
    return manifest
