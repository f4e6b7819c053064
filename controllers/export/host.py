"""An exported controller compiled for this machine and flown from Python: ``make("c:DIR", env)``.

The export's source is compiled with the system C compiler (``$CC``, else ``cc``) together
with a small host shim that loops over a batch's rows (one state struct per row), into a
shared library cached by the SHA-256 of the sources, and called through ``ctypes``. The
export's manifest is checked first: a corrupt export, one for another observation layout or
one for another nominal vehicle than the env's is refused with one error.
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

from controllers.base import BatchController
from controllers.export import read_manifest
from quad_env import LAYOUT_VERSION, OBS_DIM, QuadrotorParams
from quad_env.infra.cache import cache_dir
from quad_env.sim.params import coerce_params

SHIM = """#include <stddef.h>
#include "{prefix}.h"
size_t host_state_size(void) {{ return sizeof({prefix}_state); }}
void host_reset(char *states, const unsigned char *rows, long n) {{
    for (long i = 0; i < n; i++)
        if (rows[i]) {prefix}_reset(({prefix}_state *)(states + i * sizeof({prefix}_state)));
}}
void host_decide(const {real} *obs, char *states, {real} *actions, long n) {{
    for (long i = 0; i < n; i++)
        {prefix}_decide(obs + i * {prefix}_OBS_DIM,
                        ({prefix}_state *)(states + i * sizeof({prefix}_state)), actions + 4 * i);
}}
"""

#: Flags of the host build: the C99 the export promises, every warning an error.
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror", "-pedantic")


def compiler() -> str:
    """The C compiler to use; a clear error if none is installed."""
    cc = os.environ.get("CC") or "cc"
    found = shutil.which(cc)
    if found is None:
        raise RuntimeError(
            f"no C compiler {cc!r} on PATH: install one (Debian: apt-get install gcc) or set CC"
        )
    return found


def build_library(folder: Path, manifest: dict[str, Any]) -> Path:
    """The export in ``folder`` compiled into a shared library (cached); its path."""
    prefix, real = manifest["prefix"], manifest["real"]
    shim = SHIM.format(prefix=prefix, real=real)
    digest = hashlib.sha256(
        "\0".join([*sorted(manifest["files"].values()), shim, *CFLAGS]).encode()
    ).hexdigest()[:24]
    target = cache_dir() / "c-exports" / f"{prefix}-{digest}.so"
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    work = target.with_suffix(f".{os.getpid()}.build")
    work.mkdir(exist_ok=True)
    try:
        for file in manifest["files"]:
            shutil.copy(folder / file, work / file)
        (work / "host_shim.c").write_text(shim)
        sources = [str(work / f) for f in manifest["files"] if f.endswith(".c")]
        shim_file = str(work / "host_shim.c")
        cmd = [compiler(), *CFLAGS, "-o", str(work / "lib.so"), *sources, shim_file, "-lm"]
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            raise RuntimeError(f"compiling the export in {folder} failed:\n{done.stderr[-2000:]}")
        os.replace(work / "lib.so", target)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return target


def cached_export(
    name: str, params: QuadrotorParams, real: str = "float", plant: str | None = None
) -> Path:
    """The export of controller ``name`` for ``params`` in the cache, kept under the hash of
    what it holds and the vehicle it is for (so a new version of the controller, its gains or
    a policy's weights makes a new one, never a stale one)."""
    from controllers.export import build, export, render

    kwargs = {"plant": plant} if plant is not None and name == "tabulated" else {}
    _, files = render(name, build(name, params, **kwargs), real)
    # the vehicle too: the manifest names it, and a controller may not read all of it (the
    # tabulated map leaves out the rotor drag)
    vehicle = repr(dataclasses.astuple(params))
    digest = hashlib.sha256("\0".join([real, vehicle, *files.values()]).encode()).hexdigest()
    label = name.replace("sb3:", "sb3_").replace("/", "_")[-40:]
    folder = cache_dir() / "c-exports" / f"{label}-{real}-{digest[:16]}"
    try:
        read_manifest(folder)
        return folder
    except (OSError, ValueError):
        pass
    staging = folder.with_name(f"{folder.name}.{os.getpid()}")
    export(name, staging, params, real, overwrite=True, **kwargs)
    try:
        os.replace(staging, folder)  # another process may have made it meanwhile
    except OSError:
        shutil.rmtree(staging, ignore_errors=True)
        read_manifest(folder)
    return folder


def load(
    path: str | Path, params: QuadrotorParams | None = None, plant: str | None = None
) -> BatchController:
    """The controller exported into ``path``: compiled C, or an ONNX policy (``params`` and
    ``plant``: the env's, checked against the export's when given)."""
    if read_manifest(path).get("kind") == "onnx":
        return OnnxController(path, params, plant)
    return CController(path, params, plant)


def _checked(
    folder: Path, params: QuadrotorParams | None, plant: str | None = None
) -> tuple[dict, QuadrotorParams]:
    """The export's manifest and vehicle, refused for another layout, nominal vehicle or
    plant (an export that records the plant it models: the tabulated controller's map)."""
    manifest = read_manifest(folder)
    made_for = manifest.get("plant")
    if plant is not None and made_for is not None and plant != made_for:
        raise ValueError(
            f"the export in {folder} models the {made_for!r} plant, the env is the {plant!r} "
            f"one; export it for this plant (python -m controllers.export "
            f"{manifest['controller']} --plant {plant})"
        )
    layout = manifest.get("observation_layout")
    if layout != LAYOUT_VERSION or manifest.get("obs_dim") != OBS_DIM:
        raise ValueError(
            f"the export in {folder} reads observation layout {layout!r} (obs_dim "
            f"{manifest.get('obs_dim')}), this quad_env writes {LAYOUT_VERSION!r} "
            f"({OBS_DIM}); export it again"
        )
    vehicle = coerce_params(manifest["vehicle"])
    if params is not None and params != vehicle:
        changed = [
            f"{k} {getattr(vehicle, k)!r} (env: {getattr(params, k)!r})"
            for k in (f.name for f in dataclasses.fields(params))
            if getattr(vehicle, k) != getattr(params, k)
        ]
        raise ValueError(
            f"the export in {folder} was made for another nominal vehicle than the env's: "
            f"{', '.join(changed[:4])}; export it for this vehicle "
            f"(python -m controllers.export {manifest['controller']} --vehicle ...)"
        )
    return manifest, vehicle


class OnnxController(BatchController):
    """A policy exported as ONNX (``--format onnx``), run by onnxruntime: the policy alone."""

    def __init__(
        self, path: str | Path, params: QuadrotorParams | None = None, plant: str | None = None
    ) -> None:
        from controllers.export.onnx import OnnxPolicy

        folder = Path(path)
        self.manifest, self.params = _checked(folder, params, plant)
        self.name = f"c:{folder}"
        self.policy = OnnxPolicy(folder / next(iter(self.manifest["files"])))

    def act(self, batch: np.ndarray, deterministic: bool) -> np.ndarray:
        return self.policy.act(batch).astype(np.float32)


class CController(BatchController):
    """An exported controller (folder ``path``) compiled for this machine, one state per row."""

    stateful = True

    def __init__(
        self, path: str | Path, params: QuadrotorParams | None = None, plant: str | None = None
    ) -> None:
        folder = Path(path)
        manifest, vehicle = _checked(folder, params, plant)
        self.params = vehicle
        self.manifest = manifest
        self.name = f"c:{folder}"
        self.real = np.float32 if manifest["real"] == "float" else np.float64
        ctype = ctypes.c_float if manifest["real"] == "float" else ctypes.c_double
        lib = ctypes.CDLL(str(build_library(folder, manifest)))
        lib.host_state_size.restype = ctypes.c_size_t
        lib.host_reset.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long]
        lib.host_decide.argtypes = [
            ctypes.POINTER(ctype), ctypes.c_void_p, ctypes.POINTER(ctype), ctypes.c_long,
        ]  # fmt: skip
        self._lib, self._ctype = lib, ctype
        self._size = int(lib.host_state_size())
        self._states = np.zeros(0, dtype=np.uint8)
        self._n = 0

    def _allocate(self, n: int) -> None:
        self._n = n
        self._states = np.zeros(n * self._size, dtype=np.uint8)
        self._reset(np.ones(n, dtype=bool))

    def _reset(self, rows: np.ndarray) -> None:
        flags = np.ascontiguousarray(rows, dtype=np.uint8)
        self._lib.host_reset(self._states.ctypes.data, flags.ctypes.data, self._n)

    def reset(self) -> None:
        super().reset()
        if self._n:
            self._reset(np.ones(self._n, dtype=bool))

    def prepare(self, n: int) -> None:
        if n != self._n:
            self._allocate(n)

    def reset_rows(self, rows: np.ndarray) -> None:
        self._reset(rows)

    def act(self, batch: np.ndarray, deterministic: bool) -> np.ndarray:
        obs = np.ascontiguousarray(batch, dtype=self.real)
        n = obs.shape[0]
        actions = np.empty((n, 4), dtype=self.real)
        pointer = ctypes.POINTER(self._ctype)
        states = self._states.ctypes.data
        out = actions.ctypes.data_as(pointer)
        self._lib.host_decide(obs.ctypes.data_as(pointer), states, out, n)
        return actions.astype(np.float32)
