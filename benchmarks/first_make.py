"""Time of the first ``gym.make`` (and reset) of every id in a new process: empty cache, then warm.

Each measurement is a fresh ``python`` process (the planner keeps plans per process), timed
from after ``import quad_env`` to the end of the first ``reset``; the import itself (numba's
cached compile included) is reported beside it. "empty" points ``QUAD_CACHE_DIR`` at a new
empty folder (the shipped plan bank is then all there is); "warm" reuses the folder the empty
run filled. Median of ``--repeats`` runs.

    python benchmarks/first_make.py [--repeats 3] [--ids quad_env/TaskMix-v1 ...]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

CHILD = """
import json, sys, time
t0 = time.perf_counter()
import gymnasium as gym
import quad_env
t1 = time.perf_counter()
env = gym.make(sys.argv[1], **json.loads(sys.argv[2]))
env.reset(seed=0)
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "make_s": t2 - t1}))
"""


def once(env_id: str, kwargs: dict, cache: str) -> dict[str, float]:
    env = {**os.environ, "QUAD_CACHE_DIR": cache}
    out = subprocess.run(
        [sys.executable, "-c", CHILD, env_id, json.dumps(kwargs)],
        env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    import quad_env

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--ids", nargs="+", default=list(quad_env.ENV_IDS))
    p.add_argument("--plant", default="full")
    args = p.parse_args()
    print(f"| id (plant={args.plant}) | import s | first make, empty cache s | later make s |")
    print("|---|---:|---:|---:|")
    for env_id in args.ids:
        empty, warm, imports = [], [], []
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as cache:
                first = once(env_id, {"plant": args.plant}, cache)
                empty.append(first["make_s"])
                imports.append(first["import_s"])
                warm.append(once(env_id, {"plant": args.plant}, cache)["make_s"])
        print(
            f"| `{env_id}` | {statistics.median(imports):.2f} | "
            f"{statistics.median(empty):.2f} | {statistics.median(warm):.2f} |"
        )


if __name__ == "__main__":
    main()
