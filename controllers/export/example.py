"""The worked example of an export in a C control loop, fed by the env: ``python -m
controllers.export.example DIR [--paced]`` builds ``c/example/loop.c`` around the C export in
DIR and flies one paper flip through it (the env in Python, the controller in the C process,
one observation and one action through a pipe per period)."""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from controllers.export import read_manifest
from controllers.export.host import compiler
from quad_env.sim.dynamics import QUAT

LOOP = Path(__file__).with_name("c") / "example" / "loop.c"


def build(folder: Path, work: Path) -> Path:
    """The loop around the export in ``folder``, compiled in ``work``; the program."""
    manifest = read_manifest(folder)
    if manifest.get("kind") != "c" or manifest["real"] != "float":
        raise ValueError(f"{folder}: the example loop takes a float C export")
    prefix = manifest["prefix"]
    for file in manifest["files"]:
        shutil.copy(folder / file, work / file)
    (work / "loop.c").write_text(LOOP.read_text().replace("CONTROLLER", prefix))
    program = work / "loop"
    cmd = [compiler(), "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(program),
           "loop.c", f"{prefix}.c", "-lm"]  # fmt: skip
    done = subprocess.run(cmd, cwd=work, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"building the loop failed:\n{done.stderr[-2000:]}")
    return program


def fly(program: Path, env, seed: int = 0, paced: bool = False) -> dict:
    """One episode of ``env`` with the C loop deciding: the attitudes (T, 4) and reference
    attitudes (T, 4) after each step, and whether it ended early."""
    proc = subprocess.Popen(
        [str(program), "paced" if paced else "free"], stdin=subprocess.PIPE, stdout=subprocess.PIPE
    )
    assert proc.stdin is not None and proc.stdout is not None
    obs, info = env.reset(seed=seed)
    q, q_ref, start = [], [], True
    try:
        while True:
            proc.stdin.write((b"R" if start else b"N") + obs.astype(np.float32).tobytes())
            proc.stdin.flush()
            start = False
            action = np.frombuffer(proc.stdout.read(16), dtype=np.float32)
            obs, _, terminated, truncated, info = env.step(action)
            q.append(info["state"][QUAT])
            q_ref.append(info["reference"]["q"])
            if terminated or truncated:
                return {"q": np.array(q), "q_ref": np.array(q_ref), "terminated": terminated}
    finally:
        proc.stdin.close()
        proc.wait(timeout=10)


def main(argv: list[str] | None = None) -> int:
    import gymnasium as gym

    from controllers.episode import attitude_errors_deg
    from quad_env.envs.flip import flip_completed

    p = argparse.ArgumentParser(prog="python -m controllers.export.example", description=__doc__)
    p.add_argument("folder", help="a float C export (python -m controllers.export ... --out DIR)")
    p.add_argument("--paced", action="store_true", help="hold the 100 Hz period in wall time")
    args = p.parse_args(argv)
    try:
        manifest = read_manifest(args.folder)
    except (FileNotFoundError, ValueError) as exc:
        p.error(str(exc))
    env = gym.make("quad_env/Flip-v1", params=manifest["vehicle"])
    with tempfile.TemporaryDirectory() as tmp:
        program = build(Path(args.folder), Path(tmp))
        result = fly(program, env, paced=args.paced)
    flipped = flip_completed(result["q"], "x", 1)
    final = float(attitude_errors_deg(result["q"], result["q_ref"])[-1])
    print(
        f"{manifest['controller']} in a C loop: {len(result['q'])} periods, flip "
        f"{'completed' if flipped else 'not completed'}, final attitude error {final:.2f}°"
        + (", ended early (crash)" if result["terminated"] else "")
    )
    return 0 if flipped and not result["terminated"] else 1


if __name__ == "__main__":
    sys.exit(main())
