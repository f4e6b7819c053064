"""Trained Stable-Baselines3 policies behind the controller protocol: ``make("sb3:PATH", env)``.

PATH is a run folder of ``python -m train`` (``model.zip``, ``normalization.json``,
``metadata.json``), a ``.zip`` inside one, an rl-zoo3 run folder (``logs/ppo/<env>_1``: its
final ``<env>.zip``, and ``<env>/vecnormalize.pkl``), or a zip saved by plain SB3 or rl-zoo3
(PPO, A2C, SAC or TD3 with an ``MlpPolicy``) or by SBX (PPO or SAC: :mod:`controllers.sbx`).
The observation normalisation saved with the model is applied again here, and a model whose
observation or action space is not this quad_env's is refused.

Loading never runs code from the files. An SB3 zip stores some entries pickled
(cloudpickle: the policy class, the spaces, the schedules, training buffers); SB3's own
``load`` unpickles them, so a zip whose ``lr_schedule`` holds a crafted payload would run it.
Here every pickled entry is replaced before SB3 sees it (``custom_objects``) by an object
built from what the zip states in plain JSON (the spaces' shapes and bounds, the policy
class's name), by an inert stand-in (schedules and buffers are not used for inference), or,
for entries such as ``policy_kwargs`` that name an optimiser or activation class, by reading
the pickle as plain data only (:func:`data_only_loads`: every opcode that calls code is
refused, and only PyTorch layer and optimiser classes are resolved); the weights are read by
``torch.load(weights_only=True)``. A normalisation stored as SB3's pickled VecNormalize
(``vecnormalize.pkl``) and an SBX policy are read as inert records
(:mod:`controllers.inert`: nothing they name is imported or called). Any other pickled entry
is refused unless the caller passes ``trust_pickle=True`` (``python -m evaluate
--trust-pickle``, or ``QUAD_TRUST_PICKLE=1``), which unpickles it: do that only for files
you made or trust.

Like the classical controllers, a loaded policy acts through the delay predictor
(:mod:`controllers.estimation.latency`, ``latency=``): it estimates the loop's latency and
the rotors' lag from the measured rotor speeds and, where it finds a delay, the policy decides
on the observation predicted that far ahead for the nominal vehicle; commands to rotors slower or
faster than the nominal ones are corrected so that they respond with the lag the policy
trained on. Without latency and with nominal rotors it changes nothing.
``latency=MotorLagObserver(enabled=False)`` gives the policy's own response.
"""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import pickletools
import re
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from controllers.base import BatchController
from controllers.estimation.latency import DelayPredictor
from controllers.estimation.motor_lag import MotorLagObserver
from controllers.given import DIM as GIVEN_DIM
from controllers.given import check_spread, describe, feedforward_scale
from controllers.history import (
    RATES,
    History,
    check_fields,
    check_steps,
    input_bounds,
    input_dim,
    remembered,
)
from controllers.sbx import is_sbx
from controllers.sbx import read_policy as read_sbx_policy
from quad_env import LAYOUT_VERSION, OBS_DIM, QuadrotorParams
from quad_env.infra.cache import write_text
from quad_env.sim.params import coerce_params

TRAIN_HINT = (
    "train one with `python -m train --env-id quad_env/Flip-v1 --total-timesteps 200000` "
    "(see docs/training.md)"
)

#: What to do when the RL extra is missing.
EXTRA_HINT = (
    "Stable-Baselines3 and PyTorch are not installed; they come with the project's train "
    "extra. In the project's checkout: make setup; or pip install torch==2.13.0 first (the "
    "CPU wheel: an unpinned torch pulls a multi-GB CUDA build), then pip install -e '.[train]'"
)

#: The observation normalisation of a run folder, strict JSON (:func:`save_normalization`).
NORMALIZATION_FILE = "normalization.json"
#: SB3's pickled VecNormalize, read only with ``trust_pickle``.
PICKLE_FILE = "vecnormalize.pkl"
#: The ``format`` of :data:`NORMALIZATION_FILE` this loader reads.
NORMALIZATION_FORMAT = "quad_attitude.normalization.v1"
#: Environment variable that, set to 1, makes ``trust_pickle`` the default.
TRUST_ENV = "QUAD_TRUST_PICKLE"

#: Policy class (as its ``__init__`` is named in the zip) → algorithm that uses it.
_POLICIES = {"ActorCriticPolicy": ("ppo", "a2c"), "SACPolicy": ("sac",), "TD3Policy": ("td3",)}
#: Pickled entries that inference does not read: replaced by None.
_INERT = (
    "_last_obs",
    "_last_episode_starts",
    "_last_original_obs",
    "ep_info_buffer",
    "ep_success_buffer",
    "rollout_buffer_class",
    "replay_buffer_class",
    "action_noise",
)
#: Pickled schedules: replaced by a constant (inference does not read them either).
_SCHEDULES = ("lr_schedule", "learning_rate", "clip_range", "clip_range_vf", "exploration_schedule")


def import_sb3() -> tuple[Any, Any]:
    """``(PPO, SAC)`` from Stable-Baselines3, or ``ImportError`` naming the extra to install."""
    try:
        from stable_baselines3 import PPO, SAC
    except ImportError as exc:
        raise ImportError(f"{EXTRA_HINT} ({exc})") from exc
    return PPO, SAC


def _algorithms() -> dict[str, Any]:
    import_sb3()
    from stable_baselines3 import A2C, PPO, SAC, TD3

    return {"ppo": PPO, "a2c": A2C, "sac": SAC, "td3": TD3}


def trusted(trust_pickle: bool | None) -> bool:
    """The caller's choice, or ``$QUAD_TRUST_PICKLE`` when it made none."""
    if trust_pickle is not None:
        return bool(trust_pickle)
    return os.environ.get(TRUST_ENV, "") == "1"


def _constant(_: float) -> float:
    return 0.0


def _normalization_evidence(folder: Path, model_file: Path) -> str | None:
    """Why the run of ``model_file`` had an observation normalisation (another pickle beside
    it, an rl-zoo3 config that normalises), or None when nothing says so."""
    places = (folder, folder / model_file.stem)
    others = sorted(p.name for d in places if d.is_dir() for p in d.glob("*.pkl"))
    if others:
        return f"the run keeps {others} (a VecNormalize saved under another name?)"
    for d in places:
        config = d / "config.yml"
        normalizes = r"-\s*normalize\s*\n\s*-\s+(?!false\b)\S"  # rl-zoo3's YAML pairs
        if config.is_file() and re.search(normalizes, config.read_text()):
            return f"{config} says it was trained with `normalize`"
    return None


def _refuse(path: Path, what: str) -> ValueError:
    return ValueError(
        f"{path}: {what}. Loading it would unpickle, which can run any code the file holds; "
        "refused. If you made or trust this file, pass trust_pickle=True "
        "(python -m evaluate --trust-pickle, or QUAD_TRUST_PICKLE=1)."
    )


def _space_shape(path: Path, data: dict[str, Any], key: str) -> tuple[int, ...]:
    entry = data.get(key)
    try:
        shape = entry["_shape"]  # type: ignore[index]
        return tuple(int(n) for n in (json.loads(shape) if isinstance(shape, str) else shape))
    except (TypeError, KeyError, ValueError) as exc:
        raise ValueError(f"{path}: the zip does not state its {key}'s shape") from exc


def _bounds(text: Any) -> np.ndarray | None:
    """An array as the zip states it (a list, or ``str(array)``), or None when unreadable."""
    if isinstance(text, list):
        try:
            return np.asarray(text, dtype=float).ravel()
        except (TypeError, ValueError):
            return None
    if not isinstance(text, str) or "..." in text:
        return None
    try:
        return np.array(text.replace("[", " ").replace("]", " ").split(), dtype=float)
    except ValueError:
        return None


def read_zip(model_file: Path) -> dict[str, Any]:
    """The ``data`` entry of an SB3 zip, as JSON (nothing unpickled)."""
    try:
        with zipfile.ZipFile(model_file) as archive:
            data = json.loads(archive.read("data"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{model_file} is not a Stable-Baselines3 model zip ({exc})") from exc
    if not isinstance(data, dict):
        raise ValueError(f"{model_file} is not a Stable-Baselines3 model zip")
    return data


def detect_algorithm(model_file: Path, data: dict[str, Any]) -> str:
    """The SB3 algorithm that saved ``data``, from the policy class named in it."""
    text = " ".join(str(v) for v in dict(data.get("policy_class") or {}).values())
    match = re.search(r"<function (\w+)\.__init__", text)
    name = match.group(1) if match else "unknown"
    if name not in _POLICIES:
        raise ValueError(
            f"{model_file}: policy class {name}; supported: the MlpPolicy of PPO, A2C, SAC and "
            "TD3 (ActorCriticPolicy, SACPolicy, TD3Policy)"
        )
    algos = _POLICIES[name]
    if len(algos) > 1:
        return "ppo" if "clip_range" in data else "a2c"
    return algos[0]


#: What reading a model zip's weights raises when the file is damaged or not SB3's.
UNREADABLE = (pickle.UnpicklingError, RuntimeError, EOFError, zipfile.BadZipFile, KeyError)


def why_unreadable(exc: BaseException) -> str:
    """One line on an :data:`UNREADABLE` error; torch's for a file it will not read advises
    ``weights_only=False`` (which would run what the file holds), so it is not quoted."""
    if isinstance(exc, pickle.UnpicklingError):
        return "not a torch file it reads safely"
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0][:160]


def load_model(algo_cls: Any, model_file: Path, **kwargs: Any) -> Any:
    """``algo_cls.load(model_file, **kwargs)`` (SB3's), a zip whose weights cannot be read
    refused in one error saying so (torch's own advises ``weights_only=False``, which would
    run what the file holds)."""
    try:
        return algo_cls.load(model_file, **kwargs)
    except UNREADABLE as exc:
        raise ValueError(
            f"{model_file}: its weights (policy.pth in the zip) cannot be read "
            f"({why_unreadable(exc)}). The "
            "file is damaged or was not written by Stable-Baselines3's save; use an intact copy "
            "of it (or train again)"
        ) from None


def safe_objects(
    model_file: Path,
    data: dict[str, Any],
    algo: str,
    trust: bool,
    history: int = 0,
    fields: tuple[str, ...] = RATES,
    given: bool = False,
) -> dict[str, Any]:
    """``custom_objects`` for every pickled entry of ``data``: SB3 then unpickles nothing.

    Checks that the observation space is this quad_env's (shape and bounds), followed by
    ``history`` steps of actions and readings of ``fields`` (:mod:`controllers.history`) and,
    with ``given``, the vehicle given (:mod:`controllers.given`), and the action space the
    rotor box; with ``trust`` an entry not known here is left to SB3 (unpickled).
    """
    import gymnasium as gym

    obs_space = check_spaces(model_file, data, history, fields, given)
    algo_cls = _algorithms()[algo]
    objects: dict[str, Any] = {
        "observation_space": obs_space,
        "action_space": gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32),
        "policy_class": algo_cls.policy_aliases["MlpPolicy"],
    }
    for key, entry in data.items():
        if key in objects or not (isinstance(entry, dict) and ":serialized:" in entry):
            continue
        if key in _INERT:
            objects[key] = None
        elif key == "train_freq":  # off-policy training rhythm (a named tuple): not used here
            objects[key] = (1, "step")
        elif key in _SCHEDULES:
            objects[key] = _constant
        else:
            try:  # e.g. policy_kwargs naming an optimiser or activation class
                objects[key] = data_only_loads(base64.b64decode(entry[":serialized:"]))
            except (pickle.UnpicklingError, ValueError, TypeError) as exc:
                if not trust:
                    raise _refuse(
                        model_file, f"its entry {key!r} is pickled, and not as plain data ({exc})"
                    ) from None
    return objects


def check_spaces(
    model_file: Path,
    data: dict[str, Any],
    history: int = 0,
    fields: tuple[str, ...] = RATES,
    given: bool = False,
) -> Any:
    """This quad_env's observation space (a gymnasium Box), once the zip's ``data`` states
    that its model was trained for it (shape and bounds, ``history`` steps of actions and
    readings of ``fields`` after it, then with ``given`` the vehicle given) and for the
    rotor box; ``ValueError`` otherwise."""
    import gymnasium as gym

    obs_shape = _space_shape(model_file, data, "observation_space")
    act_shape = _space_shape(model_file, data, "action_space")
    dim = input_dim(history, fields, given)
    if obs_shape != (dim,) or act_shape != (4,):
        kept = "actions" + "".join(f", {f}" for f in fields)
        with_history = f" with a history of {history} steps of {kept}" if history else ""
        with_history += " given the vehicle" if given else ""
        raise ValueError(
            f"{model_file}: trained for observations {obs_shape} and actions {act_shape}; "
            f"this quad_env has ({dim},) ({LAYOUT_VERSION}{with_history}) and (4,). Retrain "
            "it on a quad_env task (or state its history, history_obs and given_vehicle in "
            f"metadata.json): {TRAIN_HINT}"
        )
    obs_space = gym.spaces.Box(*input_bounds(history, fields, given), dtype=np.float32)
    for side, ours in (("low", obs_space.low), ("high", obs_space.high)):
        stated = _bounds(data["observation_space"].get(side))
        if stated is not None and (stated.shape != ours.shape or not np.allclose(stated, ours)):
            raise ValueError(
                f"{model_file}: its observation space's {side} bounds are not those of "
                f"{LAYOUT_VERSION}: trained on another observation layout; {TRAIN_HINT}"
            )
    return obs_space


#: Pickle opcodes that only build plain data (no call, no object state set): what
#: :func:`data_only_loads` accepts. REDUCE, BUILD, NEWOBJ, INST, OBJ and the extension and
#: persistent-id opcodes are refused.
_DATA_OPS = frozenset(
    "PROTO FRAME STOP MARK POP POP_MARK DUP NONE NEWTRUE NEWFALSE INT BININT BININT1 BININT2 "
    "LONG LONG1 LONG4 FLOAT BINFLOAT STRING BINSTRING SHORT_BINSTRING UNICODE BINUNICODE "
    "SHORT_BINUNICODE BINUNICODE8 BINBYTES SHORT_BINBYTES BINBYTES8 BYTEARRAY8 EMPTY_LIST "
    "APPEND APPENDS LIST EMPTY_TUPLE TUPLE TUPLE1 TUPLE2 TUPLE3 EMPTY_DICT DICT SETITEM "
    "SETITEMS EMPTY_SET ADDITEMS FROZENSET GET BINGET LONG_BINGET PUT BINPUT LONG_BINPUT "
    "MEMOIZE GLOBAL STACK_GLOBAL".split()
)


class _ClassesOnly(pickle.Unpickler):
    """Resolves only PyTorch layer and optimiser classes (and SB3's), which are referenced,
    never called, by a data-only pickle."""

    def find_class(self, module: str, name: str) -> Any:
        import torch

        if not module.startswith(("torch.nn.", "torch.optim.", "stable_baselines3.")):
            raise pickle.UnpicklingError(f"it names {module}.{name}")
        obj = super().find_class(module, name)
        if not (isinstance(obj, type) and issubclass(obj, torch.nn.Module | torch.optim.Optimizer)):
            raise pickle.UnpicklingError(f"it names {module}.{name}, not a layer or optimiser")
        return obj


def data_only_loads(blob: bytes) -> Any:
    """A pickle that holds only plain data and layer/optimiser classes (SB3's
    ``policy_kwargs``), read without running anything; ``UnpicklingError`` otherwise."""
    for op, _, _ in pickletools.genops(blob):
        if op.name not in _DATA_OPS:
            raise pickle.UnpicklingError(f"it calls code (opcode {op.name})")
    return _ClassesOnly(io.BytesIO(blob)).load()


def _hidden(norm: Any) -> list[int]:
    """The observation entries the envs under a VecNormalize zero (``train --hide-obs``)."""
    venv = norm
    while venv is not None:  # the instance dicts only: a wrapper's __getattr__ delegates
        own = getattr(venv, "__dict__", {})
        if "hidden" in own:
            return [int(i) for i in own["hidden"]]
        venv = own.get("venv")
    return []


def save_normalization(norm: Any, path: Path, dim: int | None = None) -> None:
    """A VecNormalize's statistics (observations, and returns) as strict JSON at ``path``,
    replaced whole; with the observation entries the policy never sees (``hidden``). ``dim``:
    the first ``dim`` entries only (the policy's input, of a run whose critic saw more)."""
    payload: dict[str, Any] = {
        "format": NORMALIZATION_FORMAT,
        "norm_obs": bool(norm.norm_obs),
        "norm_reward": bool(norm.norm_reward),
        "mean": np.asarray(norm.obs_rms.mean, dtype=float)[:dim].tolist(),
        "var": np.asarray(norm.obs_rms.var, dtype=float)[:dim].tolist(),
        "count": float(norm.obs_rms.count),
        "epsilon": float(norm.epsilon),
        "clip_obs": float(norm.clip_obs),
    }
    hidden = _hidden(norm)
    if hidden:
        payload["hidden"] = hidden
    ret = getattr(norm, "ret_rms", None)
    if ret is not None:  # to resume training with the same reward scaling
        payload["ret_mean"] = float(np.asarray(ret.mean, dtype=float))
        payload["ret_var"] = float(np.asarray(ret.var, dtype=float))
        payload["ret_count"] = float(ret.count)
    text = json.dumps(payload, indent=1, allow_nan=False)
    write_text(path, text)


def read_normalization(path: Path, dim: int = OBS_DIM) -> dict[str, Any]:
    """:func:`save_normalization`'s file, checked: finite statistics of ``dim`` entries (the
    policy's input: the observation and its history)."""

    def number(v: Any) -> bool:
        if isinstance(v, np.ndarray):  # an entry this function already read
            return v.dtype.kind == "f"
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    def finite(value: Any, shape: tuple[int, ...]) -> np.ndarray:
        # JSON numbers only: a string ("3.0") or a bool is no statistic
        items = value if isinstance(value, list) else [value]
        if not all(number(v) for v in items):
            raise ValueError(f"an entry that is not a number: {str(value)[:60]}")
        arr = np.asarray(value, dtype=float)
        if arr.shape != shape or not np.all(np.isfinite(arr)):
            raise ValueError(f"malformed entry of shape {arr.shape}")
        return arr

    try:
        norm = json.loads(path.read_text())
        if not isinstance(norm, dict):
            raise TypeError(f"a {type(norm).__name__}, not an object")
        if norm.get("format") != NORMALIZATION_FORMAT:
            raise ValueError(f"format {norm.get('format')!r}, not {NORMALIZATION_FORMAT!r}")
        if norm.get("norm_obs") is not True:  # python -m train always normalises observations
            raise ValueError(f"norm_obs is {norm.get('norm_obs')!r}; this loader needs true")
        for key, shape in (("mean", (dim,)), ("var", (dim,)), ("count", ())):
            norm[key] = finite(norm[key], shape)
        for key in ("epsilon", "clip_obs", "count", "ret_mean", "ret_var", "ret_count"):
            if key in norm:
                norm[key] = float(finite(norm[key], ()))
        hidden = norm.get("hidden", [])
        if not (
            isinstance(hidden, list)
            and all(isinstance(i, int) and 0 <= i < OBS_DIM for i in hidden)
            and len(set(hidden)) == len(hidden)
        ):
            raise ValueError(f"'hidden' must list distinct entries in [0, {OBS_DIM})")
        norm["hidden"] = hidden
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: unreadable normalisation statistics ({exc})") from exc
    if np.any(norm["var"] < 0) or norm["epsilon"] < 0 or norm["clip_obs"] <= 0:
        raise ValueError(f"{path}: malformed normalisation statistics")
    return norm


def load_normalization(path: Path, dim: int = OBS_DIM) -> tuple[np.ndarray, np.ndarray, float]:
    """(mean, std, clip) of the policy's input (``dim`` entries) from
    :func:`save_normalization`'s file; a hidden entry gets an infinite std, so the policy
    sees it as 0 whatever it is (as in training)."""
    return normalization_arrays(read_normalization(path, dim), dim)


def normalization_arrays(norm: dict[str, Any], dim: int) -> tuple[np.ndarray, np.ndarray, float]:
    """:func:`load_normalization`'s (mean, std, clip) from statistics already read."""
    if not norm["norm_obs"]:
        mean, std, clip = np.zeros(dim), np.ones(dim), np.inf
    else:
        mean, std, clip = norm["mean"], np.sqrt(norm["var"] + norm["epsilon"]), norm["clip_obs"]
    mean, std = mean.copy(), std.copy()
    mean[norm["hidden"]], std[norm["hidden"]] = 0.0, np.inf
    return mean, std, clip


#: The class an SB3 VecNormalize pickle names (:func:`read_vecnormalize`).
VECNORMALIZE = "stable_baselines3.common.vec_env.vec_normalize.VecNormalize"


def read_vecnormalize(path: Path, dim: int = OBS_DIM) -> dict[str, Any]:
    """The observation statistics of SB3's pickled VecNormalize (rl-zoo3's
    ``vecnormalize.pkl``), as :func:`read_normalization` gives them, read as inert records
    (:mod:`controllers.inert`): nothing the pickle names is imported or called."""
    from controllers.inert import Inert, InertReader, recorded_state

    try:
        with open(path, "rb") as fh:
            norm = InertReader(fh).load()
        if not (isinstance(norm, Inert) and norm.name == VECNORMALIZE):
            raise ValueError(f"it holds {norm!r}, not a VecNormalize")
        state = recorded_state(norm)
        rms = recorded_state(state["obs_rms"])
        mean = np.asarray(rms["mean"], dtype=float)
        var = np.asarray(rms["var"], dtype=float)
        out = {
            "mean": mean,
            "var": var,
            "epsilon": float(state.get("epsilon", 1e-8)),
            "clip_obs": float(state.get("clip_obs", 10.0)),
            "norm_obs": state.get("norm_obs", True) is True,
            "hidden": [],
        }
    except (OSError, EOFError, pickle.UnpicklingError, KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable VecNormalize of SB3 ({exc})") from None
    if mean.shape != (dim,) or var.shape != (dim,):
        raise ValueError(f"{path}: statistics of shape {mean.shape}, this quad_env has ({dim},)")
    finite = np.isfinite(mean).all() and np.isfinite(var).all()
    epsilon, clip = float(out["epsilon"]), float(out["clip_obs"])  # type: ignore[arg-type]
    if not finite or np.any(var < 0) or epsilon < 0 or not clip > 0:
        raise ValueError(f"{path}: malformed normalisation statistics")
    return out


def load_pickled_vecnormalize(path: Path) -> Any:
    """SB3's pickled VecNormalize: unpickling runs what the file holds, so only for a file
    the user vouched for (``trust_pickle``, ``--trust-pickle``)."""
    with open(path, "rb") as fh:
        return pickle.load(fh)


def _pickled_normalization(path: Path, dim: int) -> tuple[np.ndarray, np.ndarray, float]:
    norm = load_pickled_vecnormalize(path)
    if not norm.norm_obs:
        return np.zeros(dim), np.ones(dim), np.inf
    return norm.obs_rms.mean, np.sqrt(norm.obs_rms.var + norm.epsilon), norm.clip_obs


def model_in(path: Path) -> tuple[Path, Path]:
    """``(folder, model zip)`` of a run folder: ``model.zip`` (``python -m train``), or
    rl-zoo3's final ``<env>.zip`` (the zip beside an ``<env>/`` folder of its settings);
    ``FileNotFoundError`` naming the zips there when it is neither."""
    if (path / "model.zip").is_file():
        return path, path / "model.zip"
    zips = sorted(path.glob("*.zip")) if path.is_dir() else []
    zoo = [z for z in zips if (path / z.stem / "config.yml").is_file()]
    if len(zoo) == 1:
        return path, zoo[0]
    if zips:
        names = ", ".join(f"sb3:{z}" for z in zips)
        raise FileNotFoundError(
            f"{path} holds no model.zip and no rl-zoo3 run's final model (<env>.zip beside "
            f"<env>/config.yml); name the zip to load: {names}"
        )
    raise FileNotFoundError(
        f"no trained model at {path} (expected {path / 'model.zip'}); {TRAIN_HINT}"
    )


class SB3Controller(BatchController):
    """A saved SB3 model (PPO, A2C, SAC or TD3) with its observation normalisation.

    ``trust_pickle`` (default ``$QUAD_TRUST_PICKLE == "1"``): allow unpickling what cannot
    be loaded otherwise (see the module docstring). A run trained with ``--history K``
    (``"history"`` in its metadata) keeps each row's last K actions and readings of the
    fields ``"history_obs"`` names (the rates when it names none; :mod:`controllers.history`):
    it is then stateful, and :meth:`reset` or ``episode_start`` begins new episodes. A run
    trained with ``--given-vehicle`` (``"given_vehicle"``) is given ``params``
    (:mod:`controllers.given`).

    ``params``: the nominal vehicle of the delay predictor and the one given (default: the
    one the run trained for, from its metadata; the paper's for a zip without one);
    ``controllers.make`` passes the env's. ``latency``: the predictor's settings (default:
    on, as for the classical controllers; ``MotorLagObserver(enabled=False)``: the policy
    acts on the observation as measured). With the predictor on the controller is stateful.
    """

    def __init__(
        self,
        path: str | Path,
        deterministic: bool = True,
        trust_pickle: bool | None = None,
        params: QuadrotorParams | None = None,
        latency: MotorLagObserver | None = None,
    ) -> None:
        path = Path(path)
        trust = trusted(trust_pickle)
        folder, model_file = (path.parent, path) if path.suffix == ".zip" else model_in(path)
        meta_file = folder / "metadata.json"
        self.metadata: dict[str, Any] = {}
        if meta_file.is_file():  # a run of python -m train
            try:
                meta = json.loads(meta_file.read_text())
            except ValueError as exc:
                raise ValueError(f"{meta_file} is not JSON ({exc}); {TRAIN_HINT}") from None
            if not isinstance(meta, dict) or not meta:
                raise ValueError(
                    f"{meta_file} holds {type(meta).__name__} {str(meta)[:40]!r}, not the "
                    f"metadata of a run (a JSON object); {TRAIN_HINT}"
                )
            self.metadata = meta
            layout = self.metadata.get("observation_layout")
            if layout != LAYOUT_VERSION or self.metadata.get("obs_dim") != OBS_DIM:
                raise ValueError(
                    f"the model at {path} was trained for observation layout {layout!r} "
                    f"(obs_dim {self.metadata.get('obs_dim')}), but this quad_env has "
                    f"{LAYOUT_VERSION!r} (obs_dim {OBS_DIM}); retrain it: {TRAIN_HINT}"
                )
        try:
            self.steps = check_steps(self.metadata.get("history", 0))
            self.fields = check_fields(self.metadata.get("history_obs", list(RATES)))
            self.given = check_spread(self.metadata.get("given_vehicle")) is not None
        except ValueError as exc:
            raise ValueError(f"{meta_file}: {exc}") from exc
        if params is None:
            trained_for = (self.metadata.get("env_kwargs") or {}).get("params")
            params = coerce_params(trained_for)
        self.params = params
        self.told = describe([params]).astype(np.float32) if self.given else None
        # a policy learnt the lag of the rotors it trained on: faster ones are eased to it
        self.latency = DelayPredictor(params, latency, slow_faster=True)
        self.stateful = self.steps > 0 or self.latency.observer.enabled
        self.hidden: list[int] = []
        self._history: History | None = None
        self._starting = np.zeros(0, dtype=bool)
        data = read_zip(model_file)
        if is_sbx(data):  # SBX (JAX): its actor's weights, evaluated in NumPy
            check_spaces(model_file, data, self.steps, self.fields, self.given)
            self.model: Any = read_sbx_policy(model_file, data)
            self.algo = "sbx-" + self.model.kind
        else:
            algo = detect_algorithm(model_file, data)
            if self.metadata and self.metadata.get("algo") not in (None, algo):
                raise ValueError(
                    f"{meta_file} says {self.metadata.get('algo')!r} but {model_file} holds a "
                    f"{algo} policy"
                )
            objects = safe_objects(
                model_file, data, algo, trust, self.steps, self.fields, self.given
            )
            self.algo = algo
            self.model = load_model(
                _algorithms()[algo], model_file, device="cpu", custom_objects=objects
            )
        self.mean, self.std, self.clip = self._normalization(folder, model_file, trust)
        if self.given:  # the feed-forward in the paper's vehicle's units: (k x − μ) / σ
            scale = feedforward_scale(params)  # (also where the memory keeps it)
            seen = np.tile(scale[remembered(self.fields)], self.steps)
            full = np.concatenate([scale, np.ones(4 * self.steps), seen, np.ones(GIVEN_DIM)])
            self.mean /= full
            self.std /= full
        self.deterministic = deterministic

    def _normalization(
        self, folder: Path, model_file: Path, trust: bool
    ) -> tuple[np.ndarray, np.ndarray, float]:
        dim = input_dim(self.steps, self.fields, self.given)
        # next to the model, or in rl-zoo3's <run>/<env>/ beside <run>/<env>.zip
        places = (folder, folder / model_file.stem)
        json_file = next(
            (p / NORMALIZATION_FILE for p in places if (p / NORMALIZATION_FILE).is_file()), None
        )
        if json_file is not None:
            norm = read_normalization(json_file, dim)
            self.hidden = norm["hidden"]
            return normalization_arrays(norm, dim)
        found = next((p / PICKLE_FILE for p in places if (p / PICKLE_FILE).is_file()), None)
        if found is not None:  # SB3's pickled VecNormalize: read as inert records
            if trust:
                return _pickled_normalization(found, dim)
            return normalization_arrays(read_vecnormalize(found, dim), dim)
        expected = _normalization_evidence(folder, model_file)
        if expected:
            raise FileNotFoundError(
                f"{model_file}: {expected}, but no {NORMALIZATION_FILE} or {PICKLE_FILE} "
                "where the loader looks; the policy would get raw observations. If a pickle "
                f"holds the run's VecNormalize, name it {PICKLE_FILE} (next to the model or "
                f"in {folder / model_file.stem}) and convert it once with `python -m "
                "train.normalization FOLDER --trust-pickle`."
            )
        if self.metadata:  # python -m train always normalises the observations
            raise FileNotFoundError(
                f"{folder} has no {NORMALIZATION_FILE}: the policy was trained on normalised "
                "observations and gives nonsense without them. Copy the file from the run "
                "folder (or retrain)."
            )
        warnings.warn(
            f"{model_file}: no {NORMALIZATION_FILE} or {PICKLE_FILE} next to it; the policy "
            "gets the raw observations (right only if it was trained on them)",
            stacklevel=3,
        )
        return np.zeros(dim), np.ones(dim), np.inf

    def normalise(self, batch: np.ndarray) -> np.ndarray:
        """The observation as the policy saw it in training."""
        return np.clip((batch - self.mean) / self.std, -self.clip, self.clip).astype(np.float32)

    def reset(self) -> None:
        """Start of new episodes: forget every row's history and delay estimate."""
        super().reset()
        self._history = None
        self.latency.allocate(self.latency.n)

    def prepare(self, n: int) -> None:
        """A fresh history and delay estimate for a batch of another size (every row's
        episode starts)."""
        if self.latency.n != n:
            self.latency.allocate(n)
        if self.steps and (self._history is None or self._history.n != n):
            self._history = History(self.steps, n, self.fields)
            self._starting = np.ones(n, dtype=bool)

    def reset_rows(self, rows: np.ndarray) -> None:
        """The rows flagged start their episode at the next decision."""
        self.latency.reset_rows(rows)
        if self.steps:
            self._starting = self._starting | rows

    def act(self, batch: np.ndarray, deterministic: bool) -> np.ndarray:
        batch = self.latency.observe(batch)
        inputs = batch
        if self._history is not None:
            seen = batch.copy()
            seen[:, self.hidden] = 0.0  # as in training: hidden entries are zero
            if self._starting.any():
                self._history.start(seen, self._starting)
                self._starting[:] = False
            inputs = self._history.inputs(seen)
        if self.told is not None:  # the vehicle given, after the memory
            inputs = np.hstack([inputs, np.repeat(self.told, len(batch), axis=0)])
        action, _ = self.model.predict(self.normalise(inputs), deterministic=deterministic)
        action = np.clip(action, -1.0, 1.0)
        if self._history is not None:
            self._history.push(seen, action)
        return self.latency.send(action, batch)
