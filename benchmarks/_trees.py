"""A git revision beside the working tree, for the benchmarks that compare the two in one run."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@contextlib.contextmanager
def baseline_tree(revision: str) -> Iterator[Path]:
    """A temporary detached worktree of ``revision``, removed afterwards."""
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "baseline"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base), revision],
            check=True,
            capture_output=True,
        )
        try:
            yield base
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)])


def worker(script: str, tree: Path, args: list[str]) -> dict:
    """Run ``script --worker ARGS`` with ``tree``'s packages on the path; the JSON it prints
    last (this tree's script measures either tree's code)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cmd = [sys.executable, script, "--worker", *args]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.splitlines()[-1])
