"""Learned policies as portable C: the network's weights as tables, the normalisation, the
memory of a ``--history`` policy, the vehicle a ``--given-vehicle`` policy is given, the delay
predictor it acts through (``controllers.sb3``)."""

from __future__ import annotations

import re

import numpy as np

from controllers.export import cgen
from controllers.history import remembered
from controllers.sb3 import SB3Controller

SOURCE = cgen.SOURCE_DIR / "policy.c"
#: Activations the C forward pass knows (PyTorch class name → code in the source).
ACTIVATIONS = {"Identity": 0, "Tanh": 1, "ReLU": 2}


def layers(ctrl: SB3Controller) -> list[tuple[np.ndarray, np.ndarray, int]]:
    """(weights (out, in), bias (out,), activation code) of the policy's actor, in order:
    a PPO or A2C ``MlpPolicy`` (flattened observation → policy net → mean action)."""
    import torch

    if ctrl.algo not in ("ppo", "a2c"):
        raise ValueError(
            f"only PPO and A2C policies export (their deterministic action is the actor "
            f"network's output); this one is {ctrl.algo}"
        )
    policy = ctrl.model.policy
    if getattr(policy, "squash_output", False) or type(policy.features_extractor).__name__ != (
        "FlattenExtractor"
    ):
        raise ValueError("only an MlpPolicy without squashing, on the flat observation, exports")
    modules = [*policy.mlp_extractor.policy_net, policy.action_net]
    out: list[tuple[np.ndarray, np.ndarray, int]] = []
    for module in modules:
        name = type(module).__name__
        if isinstance(module, torch.nn.Linear):
            out.append((module.weight.detach().numpy(), module.bias.detach().numpy(), 0))
        elif name in ACTIVATIONS and out and out[-1][2] == 0:
            w, b, _ = out[-1]
            out[-1] = (w, b, ACTIVATIONS[name])
        else:
            raise ValueError(f"the policy network holds a {name}, which does not export")
    if out[-1][0].shape[0] != 4 or out[0][0].shape[1] != len(ctrl.mean):
        raise ValueError("the network does not map the observation to four rotor commands")
    return out


def prefix_of(name: str) -> str:
    """A C prefix for the policy called ``name`` (``ppo-general`` → ``quad_ppo_general``)."""
    stem = name.rsplit("/", 1)[-1].removesuffix(".zip") if name.startswith("sb3:") else name
    return "quad_" + (re.sub(r"[^0-9a-zA-Z]+", "_", stem).strip("_").lower() or "policy")


def table(values: np.ndarray, real: str) -> str:
    """A C initialiser of a network's float32 values: the shortest literal that gives the
    same float (``float``), or the exact value (``double``)."""
    flat = np.asarray(values, dtype=np.float32).reshape(-1)
    if real == "float":
        return "{" + ", ".join(f"{v}f" for v in flat) + "}"
    return "{" + ", ".join(cgen.literal(float(v)) for v in flat) + "}"


def header(prefix: str, ctrl: SB3Controller, real: str) -> str:
    net = layers(ctrl)
    return cgen.header(
        prefix,
        "a learned attitude controller of quad-attitude (an SB3 policy) for one vehicle",
        real,
        {
            **cgen.predictor_flags(ctrl.latency),
            "N_LAYERS": len(net),
            "MAX_WIDTH": max(max(w.shape) for w, _, _ in net),
            "STEPS": ctrl.steps,
            "N_SEEN": len(remembered(ctrl.fields)),
            "N_GIVEN": 0 if ctrl.told is None else ctrl.told.shape[1],
            "N_IN": len(ctrl.mean),
        },
        cgen.predictor_constants(ctrl.params, ctrl.latency),
        {},
        [  # the memory of a --history policy (controllers/history.py; one unused row without)
            f"{prefix}_real past_action[{max(ctrl.steps, 1)}][4], "
            f"past_seen[{max(ctrl.steps, 1)}][{max(len(remembered(ctrl.fields)), 1)}];",
            "int starting;",
        ],
    )


def source(prefix: str, ctrl: SB3Controller, real: str) -> str:
    """The C source: the shared part, the policy's tables, its forward pass."""
    p = prefix
    net = layers(ctrl)
    hidden = np.isinf(ctrl.std)
    std = np.where(hidden, 1.0, ctrl.std)  # hidden entries are zero, whatever their scale
    clip = float(ctrl.clip)
    seen = remembered(ctrl.fields)
    given = np.zeros(1) if ctrl.told is None else ctrl.told[0].astype(np.float64)
    tables = [
        "/* ---- the policy's tables ---------------------------------------------------------- */",
        f"static const unsigned char {p}_HIDDEN[{len(hidden)}] = "
        "{" + ", ".join(str(int(h)) for h in hidden) + "};",
        f"static const real {p}_MEAN[{len(hidden)}] = {cgen.array(p, ctrl.mean)};",
        f"static const real {p}_STD[{len(hidden)}] = {cgen.array(p, std)};",
        "/* the observation's entries that the memory remembers at each step, in order */",
        f"static const int {p}_SEEN[{max(len(seen), 1)}] = "
        "{" + ", ".join(str(int(i)) for i in (seen if len(seen) else [0])) + "};",
        "/* the vehicle given (controllers/given.py): the one exported for */",
        f"static const real {p}_GIVEN[{len(given)}] = {cgen.array(p, given)};",
        f"#define {p}_CLIPPED {int(np.isfinite(clip))}",
        f"#define {p}_CLIP {cgen.literal(clip if np.isfinite(clip) else 0.0)}",
    ]
    for i, (w, b, _) in enumerate(net):
        tables.append(f"static const real {p}_W{i}[{w.size}] = {table(w, real)};")
        tables.append(f"static const real {p}_B{i}[{b.size}] = {table(b, real)};")
    n = len(net)
    weights = ", ".join(f"{p}_W{i}" for i in range(n))
    biases = ", ".join(f"{p}_B{i}" for i in range(n))
    tables += [
        f"static const real *const {p}_WEIGHTS[{n}] = {{{weights}}};",
        f"static const real *const {p}_BIASES[{n}] = {{{biases}}};",
        f"static const int {p}_IN[{n}] = {{{', '.join(str(w.shape[1]) for w, _, _ in net)}}};",
        f"static const int {p}_OUT[{n}] = {{{', '.join(str(w.shape[0]) for w, _, _ in net)}}};",
        f"static const int {p}_ACTIVATION[{n}] = {{{', '.join(str(a) for _, _, a in net)}}};",
        "",
    ]
    return cgen.source(p, cgen.PREDICTOR, "\n".join(tables), SOURCE)
