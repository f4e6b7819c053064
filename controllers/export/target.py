"""An export on the flight controller's instruction set: sizes for a Cortex-M4F and
instructions per decision under QEMU (``python -m controllers.export.target NAME``).

The export is cross-compiled with Debian's ``gcc-arm-none-eabi`` for the Crazyflie 2.1's
STM32F405 core (``-mcpu=cortex-m4 -mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2``) and its sections
reported. Its decisions of a paper flip and of a planned flip at the vehicle's limit are then
run on QEMU's ``mps2-an386`` board (a Cortex-M4) with ``-icount``: the virtual clock advances
2^shift ns per instruction executed, the SysTick counts it, and a loop of known length
calibrates ticks per instruction. Instructions are not cycles: the M4 takes one cycle for most
of them, 14 for a float division or square root and 2 for a load, so the time at 168 MHz given
(one instruction per cycle) is an estimate, not a bound.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers.export import exportable, exportable_names, read_manifest, without_predictor

HARNESS = Path(__file__).with_name("c") / "target"
#: The Crazyflie 2.1's STM32F405: a Cortex-M4 with single-precision FPU.
CPU_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
CFLAGS = (*CPU_FLAGS, "-O2", "-std=c99", "-ffunction-sections", "-fdata-sections")
#: The STM32F405's clock on the Crazyflie 2.1, Hz.
CLOCK_HZ = 168e6
#: QEMU's -icount shift: 2^6 ns per instruction, 1.6 SysTick ticks (25 MHz) per instruction.
SHIFT = 6
PACKAGES = "gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm"


def tool(name: str) -> str:
    found = shutil.which(name)
    if found is None:
        raise RuntimeError(
            f"{name} is not installed: `make export-target` installs {PACKAGES} (Debian), "
            f"or install them yourself"
        )
    return found


def _run(cmd: list[str], cwd: Path, timeout: float = 120) -> str:
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        what = (done.stderr or done.stdout)[-2000:]
        raise RuntimeError(f"{' '.join(cmd[:3])} ... failed:\n{what}")
    return done.stdout + done.stderr  # QEMU's semihosting writes to its stderr


def sections(folder: Path) -> dict[str, int]:
    """Bytes of each section of the export compiled alone for the Cortex-M4F."""
    manifest = read_manifest(folder)
    source = next(f for f in manifest["files"] if f.endswith(".c"))
    with tempfile.TemporaryDirectory() as work:
        obj = Path(work) / "controller.o"
        _run([tool("arm-none-eabi-gcc"), *CFLAGS, "-c", source, "-o", str(obj)], folder)
        out = _run([tool("arm-none-eabi-size"), "-A", str(obj)], folder)
    sizes = {".text": 0, ".rodata": 0, ".data": 0, ".bss": 0}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[1].isdigit():
            for key in sizes:
                if parts[0] == key or parts[0].startswith(key + "."):
                    sizes[key] += int(parts[1])
    return sizes


def flights_header(observations: np.ndarray, starts: np.ndarray, real: str) -> str:
    """The decisions to time as C (exact: hexadecimal floats)."""
    suffix = "f" if real == "float" else ""
    rows = []
    for obs in observations.astype(np.float32):
        rows.append("{" + ", ".join(float(v).hex() + suffix for v in obs) + "}")
    flags = ", ".join(str(int(s)) for s in starts)
    n, dim = observations.shape
    return (
        f"#define N_DECISIONS {n}u\n"
        f"static const {real} OBSERVATIONS[{n}][{dim}] = {{\n" + ",\n".join(rows) + "\n};\n"
        f"static const unsigned char STARTS[{n}] = {{{flags}}};\n"
    )


@dataclass
class Timing:
    """Instructions per decision on the Cortex-M4 and the actions it decided."""

    instructions: np.ndarray
    actions: np.ndarray
    state_bytes: int
    image: dict[str, int]

    def summary(self) -> dict[str, float]:
        i = self.instructions
        return {
            "median": float(np.median(i)),
            "p99": float(np.percentile(i, 99)),
            "max": float(i.max()),
            "max_us_at_168MHz": float(i.max() / CLOCK_HZ * 1e6),
        }


def run_on_target(folder: Path, observations: np.ndarray, starts: np.ndarray) -> Timing:
    """Every decision of ``observations`` (n, obs_dim), the export's state reset where
    ``starts``, run on QEMU's Cortex-M4 with instruction counting."""
    manifest = read_manifest(folder)
    prefix, real = manifest["prefix"], manifest["real"]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for file in manifest["files"]:
            shutil.copy(folder / file, work / file)
        for file in ("startup.c", "image.ld"):
            shutil.copy(HARNESS / file, work / file)
        timing = (HARNESS / "timing.c").read_text().replace("CONTROLLER", prefix)
        (work / "timing.c").write_text(timing)
        (work / "flights.h").write_text(flights_header(observations, starts, real))
        elf = work / "image.elf"
        _run(
            [tool("arm-none-eabi-gcc"), *CFLAGS, "-nostartfiles", "--specs=nano.specs",
             "-T", "image.ld", "-Wl,--gc-sections", "-o", str(elf), "startup.c", "timing.c",
             f"{prefix}.c", "-lm"],
            work,
        )  # fmt: skip
        image = footprint(work, prefix, observations[:1], starts[:1], real)
        out = _run(
            [tool("qemu-system-arm"), "-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic",
             "-monitor", "none", "-serial", "none", "-semihosting-config",
             "enable=on,target=native", "-icount", f"shift={SHIFT},align=off", "-kernel",
             str(elf)],
            work, timeout=600,
        )  # fmt: skip
    lines = out.strip().splitlines()
    if not lines or not lines[0].startswith("calibration "):
        raise RuntimeError(f"the target run printed no calibration:\n{out[-500:]}")
    loop, empty, state_bytes = (int(v) for v in lines[0].split()[1:4])
    per_instruction = loop / 100_000  # ticks per instruction (2 per iteration)
    rows = [line.split() for line in lines[1:]]
    if len(rows) != len(observations):
        raise RuntimeError(f"the target decided {len(rows)} of {len(observations)} times")
    ticks = np.array([int(r[0]) for r in rows], dtype=float)
    bits = np.array([[int(v, 16) for v in r[1:5]] for r in rows], dtype=np.uint32)
    actions = bits.view(np.float32) if real == "float" else bits.astype(np.float64)
    return Timing((ticks - empty) / per_instruction, actions, state_bytes, image)


def footprint(work: Path, prefix: str, obs: np.ndarray, starts: np.ndarray, real: str) -> dict:
    """Sections of a firmware image holding the export, the libm it calls and the harness,
    with a single decision's data (the flights' data would dwarf the rest)."""
    (work / "flights.h").write_text(flights_header(obs, starts, real))
    elf = work / "footprint.elf"
    _run(
        [tool("arm-none-eabi-gcc"), *CFLAGS, "-nostartfiles", "--specs=nano.specs", "-T",
         "image.ld", "-Wl,--gc-sections", "-o", str(elf), "startup.c", "timing.c",
         f"{prefix}.c", "-lm"],
        work,
    )  # fmt: skip
    return sections_of(elf, work)


def sections_of(elf: Path, cwd: Path) -> dict[str, int]:
    out = _run([tool("arm-none-eabi-size"), "-A", str(elf)], cwd)
    rows = (line.split() for line in out.splitlines())
    return {r[0]: int(r[1]) for r in rows if len(r) >= 2 and r[1].isdigit() and r[0][:1] == "."}


def flights(name: str, params, **kwargs: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The observations, episode starts and Python actions of a paper flip, of a planned flip
    at the vehicle's limit, and of that flip with 2 + 2 steps of latency (the predictor's
    longest integration), flown by the Python controller ``name`` (built with ``kwargs``)."""
    import gymnasium as gym

    from controllers.export import build
    from quad_env.planning.planner import shortest_duration

    limit = shortest_duration("x", 1, params, "full")
    planned: dict[str, Any] = {"reference": "planned", "flip_duration": limit}
    # with 2 + 2 steps of latency the delay predictor integrates the vehicle 4 steps ahead
    late = {**planned, "sensors": {"observation_delay": 2, "action_delay": 2}}
    observations, starts, actions = [], [], []
    for flight in ({}, planned, late):
        env = gym.make("quad_env/Flip-v1", params=params, **flight)
        ctrl = build(name, params, **kwargs)  # what is exported (the tabulated one: its map)
        obs, _ = env.reset(seed=0)
        steps = (env.spec.max_episode_steps if env.spec else None) or 1000
        for k in range(steps):
            action, _ = ctrl.predict(obs, episode_start=np.array([k == 0]))
            observations.append(obs)
            starts.append(k == 0)
            actions.append(action)
            obs, _, term, trunc, _ = env.step(action)
            if term or trunc:
                break
    return np.array(observations), np.array(starts), np.array(actions)


def measure(name: str, params, **kwargs: Any) -> dict:
    """Sizes, instructions per decision and parity of controller ``name`` exported for the
    vehicle ``params`` (see the module docstring), built with ``kwargs``."""
    from controllers.export import export
    from controllers.export.host import CController

    with tempfile.TemporaryDirectory() as tmp:
        folder = export(name, Path(tmp) / "export", params, **kwargs)
        obs, starts, py_actions = flights(name, params, **kwargs)
        host = CController(folder, params)
        pairs = zip(obs, starts, strict=True)
        host_actions = np.array([host.predict(o, episode_start=np.array([s]))[0] for o, s in pairs])
        size = sections(folder)
        timing = run_on_target(folder, obs, starts)
    return {
        "object": size,
        "state_bytes": timing.state_bytes,
        "image": timing.image,
        "decisions": len(obs),
        "instructions": timing.summary(),
        "target_vs_host": float(np.abs(timing.actions - host_actions).max()),
        "host_vs_python": float(np.abs(host_actions - py_actions).max()),
    }


def main(argv: list[str] | None = None) -> int:
    from quad_env.sim.params import coerce_params

    p = argparse.ArgumentParser(
        prog="python -m controllers.export.target", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("name", help=f"what exports: {exportable_names()}")
    p.add_argument("--vehicle", default=None, help="a preset (default: the paper's vehicle)")
    p.add_argument(
        "--no-predictor",
        action="store_true",
        help="without the delay predictor / motor-lag observer (as `python -m controllers."
        "export --no-predictor` writes it; a student distilled to act alone)",
    )
    args = p.parse_args(argv)
    if not exportable(args.name):
        p.error(f"cannot export {args.name!r}; exportable: {exportable_names()}")
    kwargs = without_predictor(args.name) if args.no_predictor else {}
    try:
        params = coerce_params(args.vehicle)
    except ValueError as exc:
        p.error(f"--vehicle: {exc}")
    try:
        r = measure(args.name, params, **kwargs)
    except (RuntimeError, FileNotFoundError, ValueError) as exc:
        print(f"python -m controllers.export.target: error: {exc}", file=sys.stderr)
        return 2
    i = r["instructions"]
    obj = ", ".join(f"{k} {v} B" for k, v in r["object"].items())
    image = ", ".join(f"{k} {r['image'].get(k, 0)} B" for k in (".text", ".data", ".bss"))
    alone = ", no predictor" if args.no_predictor else ""
    print(f"{args.name} ({args.vehicle or 'paper'}{alone}) for the Cortex-M4F: {obj}")
    print(f"state {r['state_bytes']} B; firmware image (it, newlib's libm, the harness): {image}")
    print(
        f"{r['decisions']} decisions (paper flip, planned limit flip, the same with 4 steps of "
        f"latency): instructions median {i['median']:.0f}, p99 {i['p99']:.0f}, max "
        f"{i['max']:.0f} ({i['max_us_at_168MHz']:.1f} µs at 168 MHz, one per cycle)"
    )
    print(
        f"actions: target vs host C max |Δa| {r['target_vs_host']:.1e}, host C vs Python "
        f"{r['host_vs_python']:.1e}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
