"""SBX (Stable-Baselines-Jax) policies read as NumPy weights: no JAX, nothing unpickled run.

An SBX zip is an SB3 zip whose ``policy`` entry is a cloudpickle of the whole policy (its
flax modules, jitted functions and train states). :class:`controllers.inert.InertReader`
reads that pickle without running any of it. The actor's weights are then taken from the
records (``actor_state.params``) and the policy is evaluated here, in NumPy, as SBX's actor
computes it: dense layers with the recorded activation, then for PPO the Gaussian's mean
(clipped to the action box, as SB3's ``predict`` does) and for SAC the tanh-squashed mean.
"""

from __future__ import annotations

import base64
import io
import itertools
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from controllers.inert import Inert, InertReader, recorded_state

#: What the loader evaluates: SBX algorithm (from the policy's module) → how it acts.
SUPPORTED = {"sbx.ppo.policies": "ppo", "sbx.sac.policies": "sac"}

#: Activations by the name SBX's jitted function records (flax.linen's, as NumPy).
ACTIVATIONS = {
    "tanh": np.tanh,
    "relu": lambda x: np.maximum(x, 0.0),
    "elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))),
    "silu": lambda x: x / (1.0 + np.exp(-x)),
    "swish": lambda x: x / (1.0 + np.exp(-x)),
    "leaky_relu": lambda x: np.where(x > 0, x, 0.01 * x),
}


def is_sbx(data: dict[str, Any]) -> bool:
    """Whether the ``data`` entry of a zip was written by SBX."""
    return str(dict(data.get("policy_class") or {}).get("__module__", "")).startswith("sbx.")


def _array(leaf: Any) -> np.ndarray:
    """A jax array as recorded: ``_reconstruct_array(fun, args, arr_state, aval)``."""
    if isinstance(leaf, np.ndarray):
        return leaf
    if isinstance(leaf, Inert) and leaf.name.endswith("_reconstruct_array") and leaf.args:
        for part in leaf.args:
            if isinstance(part, np.ndarray):
                return part
            if isinstance(part, tuple) and len(part) == 5 and isinstance(part[2], np.dtype):
                _, shape, dtype, fortran, raw = part
                order = "F" if fortran else "C"
                flat = np.frombuffer(raw, dtype=dtype)
                return np.array(flat.reshape(tuple(shape), order=order))  # type: ignore[call-overload]
    raise ValueError(f"a weight that is not an array ({leaf!r})")


def _function_name(fn: Any) -> str:
    """The name a recorded function carries: a jitted one's ``function_name``, a
    ``custom_jvp``'s ``__name__`` (flax's relu), empty when none."""
    try:
        state = recorded_state(fn)
    except ValueError:
        return ""
    return str(state.get("function_name") or state.get("__name__") or "")


class NumpyActor:
    """An SBX actor as NumPy: ``predict(obs, deterministic)`` like SB3's."""

    def __init__(self, kind: str, layers: list[tuple[np.ndarray, np.ndarray]], activation: Any,
                 log_std: np.ndarray | None, std_layer: tuple[np.ndarray, np.ndarray] | None,
                 ) -> None:  # fmt: skip
        self.kind, self.layers, self.activation = kind, layers, activation
        self.log_std, self.std_layer = log_std, std_layer
        self.rng = np.random.default_rng()

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        x = np.asarray(obs, dtype=np.float32)
        for kernel, bias in self.layers[:-1]:
            x = self.activation(x @ kernel + bias)
        kernel, bias = self.layers[-1]
        mean = x @ kernel + bias
        if not deterministic:
            if self.std_layer is not None:  # SAC: a state-dependent log std
                log_std = np.clip(x @ self.std_layer[0] + self.std_layer[1], -20.0, 2.0)
            else:
                log_std = self.log_std if self.log_std is not None else np.zeros_like(mean)
            mean = mean + np.exp(log_std) * self.rng.standard_normal(mean.shape)
        if self.kind == "sac":
            return np.tanh(mean).astype(np.float32), None
        return np.clip(mean, -1.0, 1.0).astype(np.float32), None


def read_policy(model_file: Path, data: dict[str, Any]) -> NumpyActor:
    """The actor of an SBX zip's ``data`` (see the module docstring); ``ValueError`` for an
    SBX algorithm or network this loader does not evaluate."""
    module = str(dict(data.get("policy_class") or {}).get("__module__", ""))
    kind = SUPPORTED.get(module)
    if kind is None:
        raise ValueError(
            f"{model_file}: an SBX policy from {module}; supported: SBX's PPO and SAC with "
            "an MLP policy"
        )
    entry = data.get("policy")
    if not (isinstance(entry, dict) and ":serialized:" in entry):
        raise ValueError(f"{model_file}: the SBX zip holds no policy entry")
    try:
        policy = InertReader(io.BytesIO(base64.b64decode(entry[":serialized:"]))).load()
        state = recorded_state(policy)
        actor = recorded_state(state["actor"])
        params = recorded_state(state["actor_state"])["params"]
        params = params.get("params", params)
    except (pickle.UnpicklingError, ValueError, KeyError, TypeError, EOFError) as exc:
        raise ValueError(f"{model_file}: its SBX policy cannot be read ({exc})") from None
    if state.get("use_sde") is True or (kind == "ppo" and state.get("_squash_output") is True):
        raise ValueError(f"{model_file}: an SBX policy with gSDE (or a squashed PPO output)")
    fn = actor.get("activation_fn")
    fn_name = _function_name(fn)
    activation = ACTIVATIONS.get(fn_name)
    if activation is None:
        raise ValueError(
            f"{model_file}: SBX actor activation {fn_name or fn!r}; this loader evaluates "
            f"{sorted(ACTIVATIONS)}"
        )
    dense = sorted(
        (k for k in params if k.startswith("Dense_")), key=lambda k: int(k.split("_")[1])
    )
    unknown = sorted(set(params) - set(dense) - {"log_std"})
    if not dense or unknown:
        raise ValueError(f"{model_file}: an SBX actor with layers {sorted(params)}; not an MLP")
    layers = [(_array(params[k]["kernel"]), _array(params[k]["bias"])) for k in dense]
    std_layer = None
    if kind == "sac":  # the last two dense layers: the mean and the log std
        layers, std_layer = layers[:-1], layers[-1]
    for (k1, _), (k2, _) in itertools.pairwise(layers):
        if k1.shape[1] != k2.shape[0]:
            raise ValueError(f"{model_file}: SBX actor layers that do not chain")
    log_std = _array(params["log_std"]) if "log_std" in params else None
    return NumpyActor(kind, layers, activation, log_std, std_layer)
