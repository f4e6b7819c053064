"""Trained Stable-Baselines3 policies behind the controller protocol: ``make("sb3:PATH", env)``.

PATH is a run folder of ``python -m train`` (``model.zip``, ``vecnormalize.pkl``,
``metadata.json``) or a ``.zip`` inside one. The observation normalisation saved with the
model is applied again here, and a model trained for another observation layout is refused.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from controllers.base import BatchController
from quad_env import LAYOUT_VERSION, OBS_DIM

TRAIN_HINT = (
    "train one with `python -m train --env-id quad_env/Flip-v1 --total-timesteps 200000` "
    "(see README, Training)"
)


#: What to do when the RL extra is missing.
EXTRA_HINT = (
    "Stable-Baselines3 and PyTorch are not installed; they come with the project's train extra: "
    "pip install 'quad-attitude[train]' (make setup installs it, with the CPU torch wheel)"
)


def import_sb3() -> tuple[Any, Any]:
    """``(PPO, SAC)`` from Stable-Baselines3, or ``ImportError`` naming the extra to install."""
    try:
        from stable_baselines3 import PPO, SAC
    except ImportError as exc:
        raise ImportError(f"{EXTRA_HINT} ({exc})") from exc
    return PPO, SAC


class SB3Controller(BatchController):
    """A saved SB3 model (PPO or SAC) with its observation normalisation."""

    def __init__(self, path: str | Path, deterministic: bool = True) -> None:
        path = Path(path)
        folder, model_file = (
            (path.parent, path) if path.suffix == ".zip" else (path, path / "model.zip")
        )
        meta_file = folder / "metadata.json"
        if not model_file.exists() or not meta_file.exists():
            raise FileNotFoundError(
                f"no trained model at {path} (expected {model_file} and {meta_file}); {TRAIN_HINT}"
            )
        self.metadata: dict[str, Any] = json.loads(meta_file.read_text())
        layout = self.metadata.get("observation_layout")
        if layout != LAYOUT_VERSION or self.metadata.get("obs_dim") != OBS_DIM:
            raise ValueError(
                f"the model at {path} was trained for observation layout {layout!r} "
                f"(obs_dim {self.metadata.get('obs_dim')}), but this quad_env has "
                f"{LAYOUT_VERSION!r} (obs_dim {OBS_DIM}); retrain it: {TRAIN_HINT}"
            )
        PPO, SAC = import_sb3()
        algo: Any = {"ppo": PPO, "sac": SAC}[self.metadata["algo"]]
        self.model = algo.load(model_file, device="cpu")
        self.mean = np.zeros(OBS_DIM)
        self.std = np.ones(OBS_DIM)
        self.clip = np.inf
        norm_file = folder / "vecnormalize.pkl"
        if norm_file.exists():
            with open(norm_file, "rb") as fh:
                norm = pickle.load(fh)
            if norm.norm_obs:
                self.mean = norm.obs_rms.mean
                self.std = np.sqrt(norm.obs_rms.var + norm.epsilon)
                self.clip = norm.clip_obs
        self.deterministic = deterministic

    def normalise(self, batch: np.ndarray) -> np.ndarray:
        """The observation as the policy saw it in training."""
        return np.clip((batch - self.mean) / self.std, -self.clip, self.clip).astype(np.float32)

    def act(self, batch: np.ndarray, deterministic: bool) -> np.ndarray:
        action, _ = self.model.predict(self.normalise(batch), deterministic=deterministic)
        return np.clip(action, -1.0, 1.0)
