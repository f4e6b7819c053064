"""Packaging: read-only installs, the base install without torch, shipped policies, entry points."""

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def run_python(code: str, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=cwd,
        env={**os.environ, **(env or {})},
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.mark.slow
def test_import_without_a_writable_cache_falls_back_with_one_warning(tmp_path):
    # numba finds no place for its cache (a read-only package folder and $HOME): simulated by
    # leaving numba no cache locator at all, which is what it then reports
    out = run_python(
        """
        import warnings
        import numba.core.caching as caching
        caching.CacheImpl._locator_classes = []
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            import gymnasium as gym
            import numpy as np
            import quad_env
            env = gym.make("quad_env/Hover-v1")
            env.reset(seed=0)
            env.step(np.zeros(4))
        messages = [str(w.message) for w in caught if "numba cannot cache" in str(w.message)]
        print(len(messages), messages[0][:60])
        """,
        tmp_path,
        {"NUMBA_CACHE_DIR": ""},
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("1 numba cannot cache compiled code here"), out.stdout


BLOCK_TORCH = """
import sys, importlib.abc
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in ("torch", "stable_baselines3"):
            raise ImportError(f"No module named {name!r} (blocked by the test)")
sys.meta_path.insert(0, Block())
"""


def test_base_install_runs_envs_classical_tabulated_and_evaluate_without_torch(tmp_path):
    out = run_python(
        BLOCK_TORCH
        + """
import gymnasium as gym, numpy as np
import controllers, quad_env
env = gym.make("quad_env/Flip-v1")
for name in ("geometric", "pid", "tabulated", "hover"):
    ctrl = controllers.make(name, env)
    ctrl.predict(env.reset(seed=0)[0])
try:
    controllers.make("ppo", env)
except ImportError as exc:
    print("ppo:", exc)
from evaluate.__main__ import main
code = main(["--controllers", "geometric", "tabulated", "--scenarios", "paper-flip",
             "--episodes", "1", "--no-plots", "--output", "out"])
assert "torch" not in sys.modules and "stable_baselines3" not in sys.modules
print("evaluate", code)
""",
        tmp_path,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert "ppo: Stable-Baselines3 and PyTorch are not installed" in out.stdout
    assert "pip install torch==2.13.0 first" in out.stdout
    assert "evaluate 0" in out.stdout and (tmp_path / "out" / "metrics.json").exists()


def test_train_without_sb3_names_the_extra(tmp_path):
    out = run_python(
        BLOCK_TORCH
        + "from train.__main__ import main\nsys.exit(main(['--total-timesteps', '1']))\n",
        tmp_path,
    )
    assert out.returncode == 2
    assert out.stderr.startswith("error: Stable-Baselines3 and PyTorch are not installed")
    assert "pip install -e '.[train]'" in out.stderr and "Traceback" not in out.stderr


def test_plain_install_finds_the_shipped_policy(tmp_path):
    source, target = tmp_path / "src", tmp_path / "site"
    skip = (".venv", ".git", "build", "results", "runs", "*.egg-info", "__pycache__", ".*_cache")
    skip += (".hypothesis", "tests")
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(*skip))  # builds leave build/
    build = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--target", str(target), str(source)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    if build.returncode != 0 and "setuptools" in build.stderr:
        pytest.skip("setuptools is not installed in this environment")
    assert build.returncode == 0, build.stderr[-2000:]
    out = run_python(
        """
        import controllers
        from controllers.export import classical, target
        from quad_env.planning.planner import BANK_DIR
        path = controllers.shipped_path("ppo")
        print(path, (path / "model.zip").exists(), (path / "metadata.json").exists(),
              (path / "README.md").exists(), len(list(BANK_DIR.glob("*.npz"))) > 700,
              all(part.is_file() for part in classical.SOURCES),
              all((target.HARNESS / f).is_file() for f in ("startup.c", "timing.c", "image.ld")))
        """,
        tmp_path,
        {"PYTHONPATH": str(target)},
    )
    assert out.returncode == 0, out.stderr
    # the policy, its metadata and model card, the shipped plan bank and the C sources of
    # the exports are installed
    assert out.stdout.startswith(str(target)) and out.stdout.split()[1:] == ["True"] * 6


@pytest.mark.parametrize("name", ["evaluate", "train"])
def test_a_namesake_module_that_shadows_ours_is_named_not_run(name, tmp_path):
    # Hugging Face's `evaluate` installed over this project's: the console script says so
    fake = tmp_path / name
    fake.mkdir()
    (fake / "__init__.py").write_text("HF = True\n")
    code = (
        f"import sys; sys.path.insert(0, {str(tmp_path)!r}); "
        f"import quad_attitude; quad_attitude.{name}()"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 1
    assert (
        f"the module {name!r} found at {fake / '__init__.py'} is not quad-attitude's" in out.stderr
    )
    assert "Traceback" not in out.stderr
