"""Learned policies as ONNX (``python -m controllers.export NAME --format onnx``): the
observation normalised as in training, the actor network, the mean action clipped to
[-1, 1]; a pure function of the observation (no delay predictor), checked with onnxruntime."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from controllers.sb3 import SB3Controller

#: Largest gap from the Python policy the check after writing accepts (float32 summation).
TOLERANCE = 1e-5


def actor(ctrl: SB3Controller) -> Any:
    """The policy as one torch module: observation (n, 37) → action (n, 4)."""
    import torch

    from controllers.export.policy import layers

    layers(ctrl)  # refuses what does not export
    policy = ctrl.model.policy
    hidden = np.isinf(ctrl.std)

    class Actor(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.net = torch.nn.Sequential(*policy.mlp_extractor.policy_net, policy.action_net)
            self.register_buffer("mean", torch.tensor(np.where(hidden, 0.0, ctrl.mean)).float())
            self.register_buffer("std", torch.tensor(np.where(hidden, 1.0, ctrl.std)).float())
            self.register_buffer("seen", torch.tensor(~hidden).float())
            self.clip = float(ctrl.clip) if np.isfinite(ctrl.clip) else 1e30

        def forward(self, obs: Any) -> Any:
            x = torch.clamp((obs - self.mean) / self.std * self.seen, -self.clip, self.clip)
            return torch.clamp(self.net(x), -1.0, 1.0)

    return Actor().eval()


def write(ctrl: SB3Controller, path: Path) -> None:
    """The ONNX model of ``ctrl``'s policy at ``path`` (opset 17, any batch size)."""
    import torch

    module = actor(ctrl)
    example = torch.zeros(1, len(ctrl.mean))
    with warnings.catch_warnings():  # the TorchScript exporter's deprecation notes
        warnings.simplefilter("ignore")
        torch.onnx.export(
            module, (example,), str(path), input_names=["observation"],
            output_names=["action"], opset_version=17, dynamo=False,
            dynamic_axes={"observation": {0: "batch"}, "action": {0: "batch"}},
        )  # fmt: skip


class OnnxPolicy:
    """An exported ONNX policy run by onnxruntime: ``act(batch)`` → actions."""

    def __init__(self, path: Path) -> None:
        try:
            import onnxruntime
        except ImportError:
            raise RuntimeError(
                "running an ONNX export needs onnxruntime (the export extra: make setup "
                "installs it, or pip install onnxruntime)"
            ) from None
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = 1
        self.session = onnxruntime.InferenceSession(str(path), options)

    def act(self, batch: np.ndarray) -> np.ndarray:
        obs = np.ascontiguousarray(batch, dtype=np.float32)
        return self.session.run(["action"], {"observation": obs})[0]


def check(ctrl: SB3Controller, path: Path, observations: np.ndarray) -> float:
    """Largest |Δa| between the ONNX model and the Python policy on ``observations``."""
    ours = OnnxPolicy(path).act(observations)
    theirs = np.clip(
        ctrl.model.predict(ctrl.normalise(observations.astype(np.float64)), deterministic=True)[0],
        -1.0,
        1.0,
    )
    return float(np.abs(ours - theirs).max())
