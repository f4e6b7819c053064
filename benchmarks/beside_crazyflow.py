"""Flip-v1 with resets against crazyflow 0.4.0, paired measurements on one core.

Run: ``.venv/bin/python benchmarks/beside_crazyflow.py --crazyflow-python PATH [--rounds 30]
[--baseline REV]``, where PATH is the Python of a separate virtual environment with crazyflow
installed (``python -m venv cf && cf/bin/pip install crazyflow==0.4.0``; crazyflow and jax are
not dependencies of this project).

This machine's speed changes by up to 2.3× between moments, so whole-process runs of the two
simulators one after the other do not compare. Here each simulator lives in one long-lived
process pinned to the same core (``taskset -c 1``, XLA with one thread); the script asks them in
turn for a short measurement (200 steps of 1024 worlds, a fraction of a second), so that each
pair of numbers sees the same machine state, and reports the paired ratios' median and
quartiles over ``--rounds`` alternations:

* crazyflow: ``Sim(n_worlds=1024, freq=500)`` with its default ``first_principles`` dynamics,
  ``Sim.step(200)`` (its ``lax.scan``, "fused") and 200 calls of ``Sim.step()`` ("per call");
* this project: ``Flip-v1``, 1024 sub-envs, 1 RK4 substep per 10 ms, autoreset on, seeded
  random actions (about 11 episodes end and restart each step), as the "with resets" rows of
  ``env_throughput.py``.

``--baseline REV`` runs the same rounds for the git revision REV too (a temporary worktree),
after this tree's.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _trees import ROOT, baseline_tree

N = 1024
STEPS = 200

CRAZYFLOW = f"""
import sys, time, jax
from crazyflow.sim import Sim
fused = Sim(n_worlds={N}, freq=500); fused.reset(); fused.step({STEPS})
jax.block_until_ready(fused.data)
single = Sim(n_worlds={N}, freq=500); single.reset()
for _ in range(50):
    single.step()
jax.block_until_ready(single.data)
print("ready", flush=True)
for line in sys.stdin:
    t0 = time.perf_counter()
    if line.strip() == "fused":
        fused.step({STEPS}); jax.block_until_ready(fused.data)
    else:
        for _ in range({STEPS}):
            single.step()
        jax.block_until_ready(single.data)
    print({N * STEPS} / (time.perf_counter() - t0), flush=True)
"""

OURS = f"""
import sys, time, numpy as np, gymnasium as gym, quad_env
venv = gym.make_vec("quad_env/Flip-v1", num_envs={N}, vectorization_mode="vector_entry_point",
                    physics_substeps=1)
actions = [np.random.default_rng(k).uniform(-1, 1, ({N}, 4)) for k in range(50)]
venv.reset(seed=0)
for a in actions:
    venv.step(a)
k = 0
print("ready", flush=True)
for line in sys.stdin:
    t0 = time.perf_counter()
    for _ in range({STEPS}):
        venv.step(actions[k % 50]); k += 1
    print({N * STEPS} / (time.perf_counter() - t0), flush=True)
"""


class Server:
    """One simulator's process on core 1, answering a rate per request line."""

    def __init__(self, python: str, code: str, env: dict[str, str], cwd: Path) -> None:
        cmd = [python, "-c", code]
        if shutil.which("taskset"):
            cmd = ["taskset", "-c", "1", *cmd]
        self.proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env, cwd=cwd
        )
        assert self.proc.stdout is not None
        for line in self.proc.stdout:  # (imports may print before)
            if line.strip() == "ready":
                return
        raise RuntimeError(f"{python} exited before it was ready (rc {self.proc.wait()})")

    def rate(self, what: str) -> float:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(what + "\n")
        self.proc.stdin.flush()
        return float(self.proc.stdout.readline())

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait()


def rounds(crazyflow_python: str, tree: Path, n_rounds: int) -> dict[str, list[float]]:
    """Alternated measurements: crazyflow fused, ours, crazyflow per call, ours."""
    xla = {"XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"}
    scratch = tempfile.TemporaryDirectory()  # crazyflow's MuJoCo writes MUJOCO_LOG.TXT here
    cf = Server(crazyflow_python, CRAZYFLOW, {**os.environ, **xla}, Path(scratch.name))
    ours = Server(sys.executable, OURS, {**os.environ, "PYTHONPATH": str(tree)}, tree)
    out: dict[str, list[float]] = {"fused": [], "ours_f": [], "per_call": [], "ours_c": []}
    try:
        for _ in range(n_rounds):
            out["fused"].append(cf.rate("fused"))
            out["ours_f"].append(ours.rate("step"))
            out["per_call"].append(cf.rate("per_call"))
            out["ours_c"].append(ours.rate("step"))
    finally:
        cf.close()
        ours.close()
        scratch.cleanup()
    return out


def summary(name: str, r: dict[str, list[float]]) -> dict[str, object]:
    def q(values: list[float]) -> list[float]:
        q1, q2, q3 = statistics.quantiles(values, n=4)
        return [round(q1, 3), round(q2, 3), round(q3, 3)]

    fused = [o / c for o, c in zip(r["ours_f"], r["fused"], strict=True)]
    per_call = [o / c for o, c in zip(r["ours_c"], r["per_call"], strict=True)]
    ours = r["ours_f"] + r["ours_c"]
    return {
        "tree": name,
        "rounds": len(fused),
        "crazyflow fused, M/s (min, median, max)": _spread(r["fused"]),
        "crazyflow per call, M/s": _spread(r["per_call"]),
        "ours, M/s": _spread(ours),
        "ours / fused (q1, median, q3)": q(fused),
        "ours / per call (q1, median, q3)": q(per_call),
    }


def _spread(values: list[float]) -> list[float]:
    return [round(v / 1e6, 2) for v in (min(values), statistics.median(values), max(values))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--crazyflow-python", required=True, help="Python with crazyflow installed")
    ap.add_argument("--rounds", type=int, default=30)
    ap.add_argument("--baseline", metavar="REV", help="also measure this git revision")
    args = ap.parse_args()
    if args.rounds < 2:
        raise SystemExit("--rounds must be at least 2 (quartiles of the paired ratios)")
    python = shutil.which(args.crazyflow_python) or args.crazyflow_python
    check = subprocess.run([python, "-c", "import crazyflow"], capture_output=True, text=True)
    if check.returncode != 0:
        raise SystemExit(
            f"{args.crazyflow_python} cannot import crazyflow; make a virtual environment "
            "with `python -m venv cf && cf/bin/pip install crazyflow==0.4.0` and pass "
            "--crazyflow-python cf/bin/python"
        )
    print(json.dumps(summary("this tree", rounds(python, ROOT, args.rounds))))
    if args.baseline:
        with baseline_tree(args.baseline) as base:
            print(json.dumps(summary(args.baseline, rounds(python, base, args.rounds))))


if __name__ == "__main__":
    main()
