"""One training run: envs, algorithm from the table, callbacks, saved model and metadata."""

from __future__ import annotations

import json
import os
import re
import secrets
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from controllers.history import RATES, input_dim, per_step
from controllers.sb3 import (
    NORMALIZATION_FILE,
    UNREADABLE,
    read_normalization,
    save_normalization,
    why_unreadable,
)
from quad_env.infra.cache import write_text
from quad_env.infra.owned import owned_entries, remove_entries, write_marker
from quad_env.sim.observation import OBS, OBS_DIM
from train.config import Args
from train.hyperparams import HYPERPARAMS, resolve
from train.privileged import DIM as PRIVILEGED_DIM

#: Sub-folder of a run with the --snapshot-freq policies, one loadable run folder each.
SNAPSHOTS = "snapshots"


def _algorithms() -> dict[str, Any]:
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}


def run_name(args: Args) -> str:
    """<task>__<algo>__s<seed>__<UTC time, µs>-<random>, unless --run-name says otherwise."""
    if args.run_name:
        return args.run_name
    task = args.env_id.split("/")[-1]
    now = time.time()
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime(now)) + f".{int(now % 1 * 1e6):06d}"
    return f"{task}__{args.algo}__s{args.seed}__{stamp}-{secrets.token_hex(2)}"


def _commit() -> dict[str, Any]:
    """The commit of this source tree and whether it has changes, or "unknown" when the code
    does not run from a git checkout of this project (an installed package: a git repo that
    merely encloses site-packages is not this project's)."""
    root = Path(__file__).resolve().parents[1]
    if not ((root / ".git").exists() and (root / "pyproject.toml").is_file()):
        return {"commit": "unknown", "dirty": None}

    def git(*cmd: str) -> str:
        out = subprocess.run(
            ["git", "-C", str(root), *cmd], capture_output=True, text=True, timeout=5, check=False
        )
        return out.stdout.strip() if out.returncode == 0 else ""

    try:
        sha = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return {"commit": "unknown", "dirty": None}
    return {"commit": sha or "unknown", "dirty": dirty if sha else None}


def write_json(path: Path, payload: dict[str, Any]) -> None:
    """Strict JSON (no NaN or infinity), written whole or not at all."""
    text = json.dumps(payload, indent=2, allow_nan=False)
    write_text(path, text + "\n")


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def make_vec_env(args: Args, n_envs: int, seed: int):
    """The native batched env as an SB3 VecEnv."""
    from train.vec_env import QuadVecEnv

    kwargs = args.env_kwargs_dict()
    if args.max_episode_steps:
        kwargs["max_episode_steps"] = args.max_episode_steps
    from stable_baselines3.common.vec_env import VecMonitor

    hidden = OBS.indices(args.hide_obs)
    venv = QuadVecEnv(
        args.env_id, n_envs, seed=seed, hidden=hidden, history=args.history,
        fields=tuple(args.history_obs), given=args.given,
        privileged=args.critic == "privileged", **kwargs,
    )  # fmt: skip
    return VecMonitor(venv)


def episode_task(task: Any, row: np.ndarray) -> tuple[str, float | None, int]:
    """The task of an episode from its task parameters: its name in a mix (``"task"``
    otherwise) and, for a flip, its axis in degrees and its turns (``None, 0`` otherwise)."""
    from quad_env.envs.flip import AXIS, N_FLIPS, FlipTask
    from quad_env.envs.mix import MixTask

    name = "task"
    if isinstance(task, MixTask):
        name, task, row = task.split(row)
    if isinstance(task, FlipTask):
        return name, float(row[AXIS]), int(row[N_FLIPS])
    return name, None, 0


def evaluate_success(model_dir: Path, args: Args, episodes: int, seed: int) -> dict[str, Any]:
    """Final evaluation through the controller protocol, as evaluate flies and judges the
    policy (through the delay predictor; success by evaluate's rule, as ``train.select``'s):
    mean return and success rate."""
    import gymnasium as gym

    import controllers
    from controllers.episode import episode_metrics
    from controllers.rollout import rollout

    kwargs = args.env_kwargs_dict()
    if args.max_episode_steps:
        kwargs["max_episode_steps"] = args.max_episode_steps
    env = gym.make(args.env_id, **kwargs)
    ctrl = controllers.make(f"sb3:{model_dir}", env)
    returns, successes = [], []
    for tr in rollout(env, ctrl, range(seed, seed + episodes)):
        assert tr.reward is not None and tr.task_params is not None
        returns.append(float(tr.reward.sum()))
        _, axis, turns = episode_task(env.unwrapped.task, tr.task_params)  # type: ignore[attr-defined]
        successes.append(episode_metrics(tr, axis, turns, 0.0)["success"])
    return {
        "mean_return": float(np.mean(returns)),
        "success_rate": float(np.mean(successes)),
        "episodes": episodes,
        "rule": "evaluate's: no crash, within 5° and 0.5 m at the end, every turn flown",
        "delay_predictor": True,
    }


def plot_curve(folder: Path, title: str) -> None:
    """training_curve.png from the periodic evaluations (evaluations.npz)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = np.load(folder / "evaluations.npz")
    steps, results = data["timesteps"], data["results"]
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=120)
    mean, std = results.mean(axis=1), results.std(axis=1)
    ax.plot(steps, mean, color="C0")
    ax.fill_between(steps, mean - std, mean + std, color="C0", alpha=0.25)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("evaluation return")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(folder / "training_curve.png")
    plt.close(fig)


#: Files of a run folder besides the final model, normalisation and metadata.
CHECKPOINT = "checkpoint.zip"
CHECKPOINT_NORMALIZATION = "checkpoint_normalization.json"
RUN_CONFIG = "run_config.json"
#: Settings a resumed run must share with the run it continues.
SAME_ON_RESUME = (
    "env_id", "env_kwargs", "algo", "n_envs", "seed", "hyperparams", "max_episode_steps",
    "hide_obs", "init_from", "history", "history_obs", "given_vehicle",
)  # fmt: skip


class Interrupted(Exception):
    """Training stopped on Ctrl-C after saving a checkpoint (the run folder is in ``args[0]``)."""


def validate(args: Args) -> dict[str, Any]:
    """Everything that can be checked before a file is written; returns the hyperparameters."""
    import gymnasium as gym

    import quad_env  # noqa: F401  (registers the tasks)

    if args.env_id not in HYPERPARAMS:
        newer = args.env_id.rsplit("-v", 1)[0] + "-v1"
        if args.env_id.endswith("-v0") and newer in HYPERPARAMS:
            raise ValueError(
                f"{args.env_id} was replaced by {newer} in quad-attitude 0.2.0 (its reward "
                f"changed; the observation layout is the same): pass --env-id {newer}"
            )
        raise ValueError(f"unknown task {args.env_id!r}; tasks: {sorted(HYPERPARAMS)}")
    hyper = dict(HYPERPARAMS[args.env_id][args.algo])
    hyper.update(args.hyperparams_dict())
    try:
        resolve(hyper)
    except ValueError as exc:
        raise ValueError(f"--hyperparams: {exc}") from exc
    kwargs = args.env_kwargs_dict()
    try:  # with the run's time limit: a flip it would cut off is refused here
        env = gym.make(args.env_id, max_episode_steps=args.max_episode_steps or None, **kwargs)
        env.reset(seed=0)
        env.close()
    except (TypeError, ValueError) as exc:
        if "max_episode_steps=" in str(exc):  # the time limit, not the kwargs
            what = f"--max-episode-steps {args.max_episode_steps or '(the default)'}"
        else:
            what = f"--env-kwargs {json.dumps(kwargs)}"
        raise ValueError(f"{what} for {args.env_id}: {exc}") from exc
    if args.init_from:
        init_source(args, hyper)
    if args.teacher:
        from train.distill import check_teacher

        check_teacher(args.teacher, args.teacher_vehicle, json.loads(args.teacher_kwargs))
    return hyper


def init_source(args: Args, hyper: dict[str, Any]) -> None:
    """``--init-from``'s run folder checked to fit this run: its files, the algorithm, the
    observation layout, the hidden entries, the network and a history no longer than this
    run's (a ValueError says which)."""
    import quad_env

    folder = Path(args.init_from)
    for file in ("model.zip", NORMALIZATION_FILE, "metadata.json"):
        if not (folder / file).is_file():
            raise FileNotFoundError(
                f"--init-from {folder}: no {file}; give a run folder of python -m train (a "
                "run, a snapshot or a train.select export)"
            )
    meta = json.loads((folder / "metadata.json").read_text())
    theirs = {
        "--algo": meta.get("algo"),
        "observation layout": meta.get("observation_layout"),
        "--hide-obs": sorted(meta.get("hide_obs") or []),
        "network (policy_kwargs)": dict(meta.get("hyperparams") or {}).get("policy_kwargs"),
    }
    ours = {
        "--algo": args.algo,
        "observation layout": quad_env.LAYOUT_VERSION,
        "--hide-obs": sorted(args.hide_obs),
        "network (policy_kwargs)": hyper.get("policy_kwargs"),
    }
    for key, value in ours.items():
        if theirs[key] != value:
            raise ValueError(
                f"--init-from {folder} was trained with {key} {theirs[key]!r}, this run has "
                f"{value!r}; pass the same"
            )
    if meta.get("history", 0) > args.history:
        raise ValueError(
            f"--init-from {folder} was trained with --history {meta['history']}, this run has "
            f"{args.history}; pass at least as long a history"
        )
    fields = meta.get("history_obs", list(RATES))
    if meta.get("history", 0) and fields != args.history_obs:
        raise ValueError(
            f"--init-from {folder} remembers {fields} (--history-obs), this run "
            f"{args.history_obs}; pass --history-obs {' '.join(fields)}"
        )
    if (meta.get("given_vehicle") is None) != (args.given is None):
        given = args.given is not None
        fix = "leave out --given-vehicle" if given else "pass --given-vehicle"
        raise ValueError(
            f"--init-from {folder} was {'not ' if given else ''}given its vehicle in training "
            f"(--given-vehicle), this run {'is' if given else 'is not'}; {fix}"
        )


def start_from(
    model: Any,
    venv: Any,
    folder: Path,
    history: int,
    fields: tuple[str, ...] = RATES,
    given: bool = False,
) -> None:
    """``--init-from``: ``folder``'s policy and normalisation statistics in ``model`` and
    ``venv`` (weights read with ``torch.load(weights_only=True)``: nothing unpickled).

    The same history: the weights and the optimiser state as they are. A shorter one
    (e.g. a memoryless policy given a memory): every weight as it is except the first layer
    of each network, whose columns move to where their inputs lie now (:func:`positions`)
    and whose new columns are zero, so the policy starts acting exactly as ``folder``'s; the
    optimiser starts afresh (its moments do not fit the wider layer). A ``--critic
    privileged`` run is widened so too: its critic starts as ``folder``'s, blind to the extra
    entries until training teaches it to read them.
    """
    import torch
    from stable_baselines3.common.save_util import load_from_zip_file

    from controllers.history import input_dim, positions

    meta = json.loads((folder / "metadata.json").read_text())
    shorter = int(meta.get("history", 0))
    new = int(model.policy.observation_space.shape[0])  # (a privileged critic's: wider)
    try:
        if shorter == history and new == input_dim(history, fields, given):
            model.set_parameters(str(folder / "model.zip"), device="cpu")
            restore_normalization(venv, folder / NORMALIZATION_FILE, fields=fields, given=given)
            return
        _, params, _ = load_from_zip_file(folder / "model.zip", device="cpu", load_data=False)
        old = input_dim(shorter, fields, given)
        where = torch.as_tensor(positions(shorter, history, fields, given))
        state = model.policy.state_dict()
        weights: dict[str, Any] = params["policy"]  # type: ignore[assignment]
        for key, value in weights.items():
            ours = state[key]
            if value.shape == ours.shape:
                state[key] = value
            elif value.ndim == 2 and value.shape[1] == old and ours.shape == (len(value), new):
                state[key] = torch.zeros_like(ours)
                state[key][:, where] = value
            else:
                raise ValueError(f"its {key} has shape {tuple(value.shape)}, ours {ours.shape}")
        model.policy.load_state_dict(state)
    except (ValueError, *UNREADABLE) as exc:
        raise ValueError(
            f"--init-from {folder}: its model.zip cannot be read or does not fit "
            f"({why_unreadable(exc)})"
        ) from None
    restore_normalization(venv, folder / NORMALIZATION_FILE, shorter, fields, given)


def init_metadata(args: Args) -> dict[str, Any] | None:
    """What the metadata records of the run it started from (None without --init-from)."""
    if not args.init_from:
        return None
    meta = json.loads((Path(args.init_from) / "metadata.json").read_text())
    keep = ("command", "num_timesteps", "wall_time_s", "snapshot", "selection", "init_from")
    return {"folder": args.init_from, **{k: meta[k] for k in keep if k in meta}}


#: The marker's name for what a training run wrote (:mod:`quad_env.infra.owned`).
TOOL = "quad-train"
#: Every entry a run writes into its folder: all that ``--overwrite`` may remove there.
RUN_ENTRIES = (
    RUN_CONFIG, CHECKPOINT, CHECKPOINT_NORMALIZATION, "checkpoint.partial.zip", "model.zip",
    "model.partial.zip", NORMALIZATION_FILE, NORMALIZATION_FILE + ".tmp", "metadata.json",
    "metadata.json.tmp", "evaluations.npz", "best_model.zip", "training_curve.png",
    "tensorboard", SNAPSHOTS,
)  # fmt: skip
#: A snapshot's folder name: the steps, ten digits (``.partial`` while it is written).
SNAPSHOT_NAME = re.compile(r"\d{10}(\.partial)?")


def run_entries(folder: Path) -> list[str] | None:
    """What a training run wrote into ``folder`` (by its marker, or for a run written before
    the marker, by its run_config.json or metadata.json); None if it is no run."""
    entries = owned_entries(folder, TOOL)
    if entries is not None:
        return entries
    try:
        meta = json.loads((folder / "metadata.json").read_text())
        command = meta.get("command", "") if isinstance(meta, dict) else ""
        legacy = str(command).startswith("python -m train")
    except (OSError, ValueError):
        legacy = False
    if legacy or (folder / RUN_CONFIG).is_file():
        return [name for name in RUN_ENTRIES if (folder / name).exists()]
    return None


def snapshot_entries(folder: Path) -> list[str]:
    """The snapshots a run wrote into a snapshot folder (nothing else there is a snapshot)."""
    if not folder.is_dir():
        return []
    names = (p.name for p in folder.iterdir() if p.is_dir())
    return sorted(n for n in names if SNAPSHOT_NAME.fullmatch(n))


def _inside(path: Path, folder: Path) -> bool:
    path, folder = path.resolve(), folder.resolve()
    return path == folder or folder in path.parents


def run_folder(args: Args, name: str, hyper: dict[str, Any]) -> Path:
    """The run folder, confined to --output-dir, checked against --overwrite / --resume.

    ``--overwrite`` replaces only what a run wrote: the entries of :data:`RUN_ENTRIES` in a
    folder that is a run, and the snapshots in ``--snapshot-dir``; it refuses a folder that is
    no run and a ``--snapshot-dir`` that holds the runs, the current folder or ``--init-from``.
    """
    out = Path(args.output_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--output-dir {out} is a file, not a folder")
    folder = out / name
    if folder.resolve().parent != out.resolve():
        raise ValueError(f"run folder {folder} would lie outside --output-dir {out}")
    if args.resume:
        if not (folder / CHECKPOINT).is_file():
            raise FileNotFoundError(f"--resume: no {CHECKPOINT} in {folder}")
        config = json.loads((folder / RUN_CONFIG).read_text())
        now = _config(args, hyper)
        # a run config without hide_obs or history: nothing hidden, no history
        before = {
            "hide_obs": [], "history": 0, "history_obs": list(RATES), "given_vehicle": None,
            **config,
        }  # fmt: skip
        changed = [k for k in SAME_ON_RESUME if before.get(k) != now.get(k)]
        if changed:
            raise ValueError(f"--resume: {folder} was trained with other {changed}; pass those")
    elif folder.exists() and not args.overwrite:
        raise FileExistsError(
            f"{folder} exists; pass --overwrite to replace it, --resume to continue it, or "
            "another --run-name"
        )
    elif folder.exists() and run_entries(folder) is None:
        raise FileExistsError(
            f"{folder} exists and is not a run of python -m train, so --overwrite leaves it "
            "alone; pass another --run-name"
        )
    snaps = Path(args.snapshot_dir) if args.snapshot_dir else None
    if snaps is not None:
        here = Path.cwd().resolve()
        if snaps.resolve() in (here, *here.parents) or _inside(out, snaps):
            raise ValueError(
                f"--snapshot-dir {snaps} holds the current folder or --output-dir {out}; "
                "pass a folder of its own for the snapshots"
            )
        if snaps.exists() and any(snaps.iterdir()) and not args.resume and not args.overwrite:
            raise FileExistsError(
                f"--snapshot-dir {snaps} holds files; pass --overwrite to replace its "
                "snapshots, --resume to continue the run, or another --snapshot-dir"
            )
    if args.init_from and args.overwrite and not args.resume:
        source = Path(args.init_from)
        doomed = [folder] if folder.exists() else []
        doomed += [snaps / s for s in snapshot_entries(snaps)] if snaps is not None else []
        if any(_inside(source, d) for d in doomed):
            raise ValueError(
                f"--init-from {source} lies in what --overwrite would replace; copy it "
                "elsewhere first or pass another --run-name / --snapshot-dir"
            )
    return folder


def _config(args: Args, hyper: dict[str, Any]) -> dict[str, Any]:
    return {
        "env_id": args.env_id,
        "env_kwargs": args.env_kwargs_dict(),
        "max_episode_steps": args.max_episode_steps or None,
        "hide_obs": args.hide_obs,
        "history": args.history,
        "history_obs": args.history_obs,
        "given_vehicle": args.given,
        "algo": args.algo,
        "hyperparams": hyper,
        "n_envs": args.n_envs,
        "seed": args.seed,
        "init_from": args.init_from or None,
        "teacher": _distillation(args).__dict__ if args.teacher else None,
        "critic": args.critic,
    }


def _distillation(args: Args) -> Any:
    from train.distill import Distillation

    return Distillation(
        args.teacher, args.teacher_steps, args.teacher_rounds, args.teacher_noise,
        args.teacher_epochs, args.teacher_vehicle,
        kwargs=json.loads(args.teacher_kwargs), loss=args.teacher_loss,
    )  # fmt: skip


def restore_normalization(
    venv: Any,
    path: Path,
    shorter: int | None = None,
    fields: tuple[str, ...] = RATES,
    given: bool = False,
) -> None:
    """A VecNormalize's running statistics from :func:`save_normalization`'s file, of a policy
    whose memory remembers ``fields`` (and, with ``given``, given the vehicle); with
    ``shorter``, the file is of a policy with that shorter history, and the entries it lacks
    start from the steady state (:func:`controllers.history.steady_statistics`)."""
    from controllers.given import DIM as GIVEN_DIM
    from controllers.history import input_dim, positions, steady_statistics

    extra = PRIVILEGED_DIM if getattr(venv, "privileged", False) else 0
    actor = venv.observation_space.shape[0] - extra
    steps = (actor - OBS_DIM - GIVEN_DIM * given) // per_step(fields)
    before = steps if shorter is None else shorter
    norm = read_normalization(path, input_dim(before, fields, given))
    mean, var = norm["mean"], norm["var"]
    if shorter is not None and shorter != steps:
        where = positions(shorter, steps, fields, given)
        mean, var = steady_statistics(mean[:OBS_DIM], var[:OBS_DIM], steps, fields, given)
        mean[where], var[where] = norm["mean"], norm["var"]
    if extra:  # a privileged critic's entries: their statistics start afresh
        mean = np.concatenate([mean, venv.obs_rms.mean[actor:]])
        var = np.concatenate([var, venv.obs_rms.var[actor:]])
    venv.obs_rms.mean, venv.obs_rms.var, venv.obs_rms.count = mean, var, norm["count"]
    if "ret_mean" in norm:
        venv.ret_rms.mean, venv.ret_rms.var, venv.ret_rms.count = (
            np.float64(norm["ret_mean"]), np.float64(norm["ret_var"]), norm["ret_count"],
        )  # fmt: skip


def _callbacks(folder: Path, args: Args, venv: Any, eval_env: Any) -> tuple[Any, Any]:
    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

    class Checkpoint(BaseCallback):
        """A checkpoint every --checkpoint-freq steps; stops training on Ctrl-C (the first)."""

        def __init__(self) -> None:
            super().__init__()
            self.last = 0
            self.interrupted = False
            self.out_of_time = False
            self.t0, self.next_snapshot = time.time(), args.snapshot_freq
            self.wall_before = _wall_before(args, folder) if args.resume else 0.0

        def _on_step(self) -> bool:
            if self.num_timesteps - self.last >= args.checkpoint_freq:
                self.last = self.num_timesteps
                save_checkpoint(self.model, venv, folder)
            if args.max_wall_minutes and time.time() - self.t0 >= 60 * args.max_wall_minutes:
                self.out_of_time = True
                return False
            if args.snapshot_freq and self.num_timesteps >= self.next_snapshot:
                self.next_snapshot += args.snapshot_freq
                wall = time.time() - self.t0 + self.wall_before
                save_policy(
                    self.model, venv, snapshot_dir(args, folder) / f"{self.num_timesteps:010d}",
                    {"num_timesteps": self.num_timesteps, "wall_time_s": round(wall, 1),
                     "history": args.history, "history_obs": args.history_obs,
                     "given_vehicle": args.given},
                )  # fmt: skip
            return not self.interrupted

        def _on_training_start(self) -> None:
            self.t0 = time.time()
            self.next_snapshot = self.num_timesteps + args.snapshot_freq

    evaluation = EvalCallback(
        eval_env,
        n_eval_episodes=args.eval_episodes,
        eval_freq=max(args.eval_freq // args.n_envs, 1),
        best_model_save_path=None if args.critic == "privileged" else str(folder),
        log_path=str(folder),
        deterministic=True,
        verbose=0,
    )
    old = folder / "evaluations.npz"
    if args.resume and old.is_file():  # carry the learning curve on
        data = np.load(old)
        evaluation.evaluations_timesteps = list(data["timesteps"])
        evaluation.evaluations_results = [list(r) for r in data["results"]]
        evaluation.evaluations_length = [list(r) for r in data["ep_lengths"]]
        evaluation.best_mean_reward = float(np.max(np.mean(data["results"], axis=1)))
    return evaluation, Checkpoint()


def save_policy(
    model: Any, venv: Any, folder: Path, meta: dict[str, Any], exclude: list[str] | None = None
) -> None:
    """The policy so far as a run folder ``sb3:`` loads (model, normalisation, metadata with
    ``meta``), written whole or not at all; ``exclude``: attributes of the model not saved."""
    import quad_env

    tmp = folder.with_name(folder.name + ".partial")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    save_acting(model, venv, tmp / "model.zip", tmp / NORMALIZATION_FILE, exclude)
    info = {
        "algo": type(model).__name__.lower(),
        "observation_layout": quad_env.LAYOUT_VERSION,
        "obs_dim": quad_env.OBS_DIM,
        **meta,
    }
    write_json(tmp / "metadata.json", info)
    if folder.exists():
        shutil.rmtree(folder)
    os.replace(tmp, folder)


def save_acting(
    model: Any, venv: Any, model_file: Path, norm_file: Path, exclude: list[str] | None = None
) -> None:
    """The policy and its normalisation as ``sb3:`` loads them; of a ``--critic privileged``
    run, the actor alone, as a plain MlpPolicy of the policy's input
    (:func:`train.privileged.save_actor`)."""
    if getattr(venv, "privileged", False):
        from train.privileged import save_actor

        save_actor(model, model_file, exclude)
        save_normalization(venv, norm_file, model.policy.actor_dim)
    else:
        model.save(model_file, exclude=exclude)
        save_normalization(venv, norm_file)


def snapshot_dir(args: Args, folder: Path) -> Path:
    """Where the run keeps its snapshots: ``--snapshot-dir`` or ``<run folder>/snapshots``."""
    return Path(args.snapshot_dir) if args.snapshot_dir else folder / SNAPSHOTS


def _wall_before(args: Args, folder: Path) -> float:
    """Training wall time of the snapshots before a resume, s (0 without any)."""
    times = [
        json.loads(m.read_text()).get("wall_time_s", 0.0)
        for m in snapshot_dir(args, folder).glob("*/metadata.json")
    ]
    return float(max(times, default=0.0))


def save_checkpoint(model: Any, venv: Any, folder: Path) -> None:
    """The model and its normalisation statistics, each replaced whole."""
    tmp = folder / "checkpoint.partial.zip"
    model.save(tmp)
    save_normalization(venv, folder / CHECKPOINT_NORMALIZATION)
    os.replace(tmp, folder / CHECKPOINT)


def _load_checkpoint(
    folder: Path,
    algo_cls: Any,
    venv: Any,
    hyper: dict[str, Any],
    history: int = 0,
    fields: tuple[str, ...] = RATES,
    given: bool = False,
) -> Any:
    """The run's checkpoint, nothing in it unpickled (controllers.sb3.safe_objects), its
    schedules rebuilt from the run's hyperparameters."""
    from controllers.sb3 import detect_algorithm, load_model, read_zip, safe_objects

    file = folder / CHECKPOINT
    data = read_zip(file)
    algo = detect_algorithm(file, data)
    objects = safe_objects(
        file, data, algo, trust=False, history=history, fields=fields, given=given
    )
    rebuilt = resolve(hyper)
    for key, default in (("clip_range", 0.2), ("clip_range_vf", None), ("learning_rate", None)):
        if key in objects:
            objects[key] = rebuilt.get(key, default)
    try:
        model = load_model(algo_cls, file, env=venv, device="cpu", custom_objects=objects)
    except ValueError as exc:
        raise ValueError(
            f"--resume: {exc}; the run cannot continue from it: start it again with "
            "--overwrite (or --init-from an intact run)"
        ) from None
    restore_normalization(venv, folder / CHECKPOINT_NORMALIZATION, fields=fields, given=given)
    return model


def silent_logger() -> Any:
    """An SB3 logger that writes nothing anywhere (SB3's own for no output still makes an empty
    ``/tmp/SB3-<time>`` folder at every ``learn``)."""
    from stable_baselines3.common.logger import Logger

    return Logger(folder=None, output_formats=[])


def train(args: Args, argv: list[str] | None = None) -> Path:
    """Train, evaluate, save; returns the run folder. Raises :class:`Interrupted` after a
    Ctrl-C (a checkpoint saved). Nothing is written before every argument is checked."""
    import torch
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize

    import quad_env

    source = _commit()  # the code that trains (the tree may change while it does)
    hyper = validate(args)
    name = run_name(args)
    folder = run_folder(args, name, hyper)
    torch.set_num_threads(args.torch_threads)
    set_random_seed(args.seed)
    venv = VecNormalize(
        make_vec_env(args, args.n_envs, args.seed),
        norm_obs=True,
        norm_reward=args.normalize_reward,
        gamma=hyper.get("gamma", 0.99),
    )
    eval_env = VecNormalize(
        make_vec_env(args, min(4, args.eval_episodes), args.seed + 10_000),
        norm_obs=True,
        norm_reward=False,
        training=False,
    )
    algo_cls = _algorithms()[args.algo]
    tb = str(folder / "tensorboard") if args.tensorboard else None
    if args.resume:
        fields = tuple(args.history_obs)
        model = _load_checkpoint(
            folder, algo_cls, venv, hyper, args.history, fields, args.given is not None
        )
        model.tensorboard_log = tb
    else:
        policy: Any = "MlpPolicy"
        settings = resolve(hyper)
        if args.critic == "privileged":
            from train.privileged import policy_class

            policy = policy_class()
            actor_dim = input_dim(args.history, tuple(args.history_obs), args.given is not None)
            actor = {"actor_dim": actor_dim}
            settings["policy_kwargs"] = {**settings.get("policy_kwargs", {}), **actor}
        try:
            model = algo_cls(
                policy, venv, seed=args.seed, verbose=0, tensorboard_log=tb, device="cpu",
                **settings,
            )  # fmt: skip
        except TypeError as exc:  # an unknown hyperparameter
            raise ValueError(f"--hyperparams for {args.algo}: {exc}") from exc
        if args.init_from:
            start_from(
                model, venv, Path(args.init_from), args.history, tuple(args.history_obs),
                args.given is not None,
            )  # fmt: skip
        if folder.exists():  # --overwrite, checked in run_folder: only what a run wrote
            remove_entries(folder, run_entries(folder) or [])
        if args.snapshot_dir:  # --overwrite too: only the snapshots
            remove_entries(Path(args.snapshot_dir), snapshot_entries(Path(args.snapshot_dir)))
        folder.mkdir(parents=True, exist_ok=True)
        write_marker(folder, TOOL, RUN_ENTRIES)
        write_json(folder / RUN_CONFIG, _config(args, hyper))
    if tb is None:
        model.set_logger(silent_logger())
    distilled = None
    if args.teacher and not args.resume:  # (a resumed run's checkpoint holds it)
        from train.distill import distill

        say = (lambda line: print(line, file=sys.stderr, flush=True)) if args.progress else None
        distilled = distill(model, venv, _distillation(args), args.seed, say)
    evaluation, checkpoint = _callbacks(folder, args, venv, eval_env)

    def on_sigint(signum: int, frame: Any) -> None:
        checkpoint.interrupted = True
        signal.signal(signal.SIGINT, signal.default_int_handler)  # a second Ctrl-C: at once
        print("\nCtrl-C: saving a checkpoint (Ctrl-C again to stop at once)", file=sys.stderr)

    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, on_sigint) if main_thread else None
    t0 = time.time()
    done_before = model.num_timesteps if args.resume else 0
    try:
        left = max(args.total_timesteps - done_before, 0)
        model.learn(
            total_timesteps=left,
            callback=[evaluation, checkpoint],
            progress_bar=args.progress and left > 0,  # (a distillation alone: no RL steps)
            tb_log_name=name,
            reset_num_timesteps=not args.resume,
        )
    finally:
        if main_thread:
            signal.signal(signal.SIGINT, previous)
    rl_wall = time.time() - t0
    wall = rl_wall + (distilled["wall_time_s"] if distilled else 0.0)  # the teacher's included
    if checkpoint.interrupted:
        save_checkpoint(model, venv, folder)
        raise Interrupted(folder, model.num_timesteps)

    final = folder / "model.partial.zip"
    save_acting(model, venv, final, folder / NORMALIZATION_FILE)
    os.replace(final, folder / "model.zip")

    command = "python -m train " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    steps = model.num_timesteps - done_before
    meta: dict[str, Any] = {
        **_config(args, hyper),
        "total_timesteps": args.total_timesteps,
        "num_timesteps": model.num_timesteps,
        "resumed_at": done_before or None,
        "stopped_at_wall_limit": checkpoint.out_of_time,
        "wall_time_s": round(wall, 1),
        "steps_per_s": round(steps / rl_wall, 1) if rl_wall > 0 and steps else None,
        "observation_layout": quad_env.LAYOUT_VERSION,
        "obs_dim": quad_env.OBS_DIM,
        "package_version": quad_env.__version__,
        **source,
        "command": command,
        "run_name": name,
        "best_eval_mean_reward": _finite(evaluation.best_mean_reward),
    }
    if args.init_from:
        meta["init_from"] = init_metadata(args)
    if distilled:
        meta["distillation"] = distilled
    write_json(folder / "metadata.json", meta)  # the loader reads it for the evaluation
    meta["final_evaluation"] = evaluate_success(folder, args, args.final_episodes, 50_000)
    write_json(folder / "metadata.json", meta)
    if (folder / "evaluations.npz").exists():
        plot_curve(
            folder, f"{name}: {args.algo.upper()} on {args.env_id}, wall {wall / 60:.1f} min"
        )
    venv.close()
    eval_env.close()
    return folder


def _train_seed(job: tuple[Args, list[str]]) -> Path:
    """One seed of a sweep (a module-level function, so Ray can ship it)."""
    args, argv = job
    return train(args, argv)


def sweep(args: Args, argv: list[str] | None = None) -> list[Path]:
    """``train`` once per ``--seeds`` entry, in sequence or as Ray tasks; the run of a seed is
    exactly the run ``--seed`` alone gives (same code, same seed, one torch thread)."""
    import dataclasses

    jobs = []
    out = str(Path(args.output_dir).resolve())  # the same folder from a Ray worker's cwd
    for seed in args.seeds:
        one = dataclasses.replace(args, seed=seed, seeds=[], backend="local", output_dir=out)
        name = f"{args.run_name}__s{seed}" if args.run_name else run_name(one)
        one = dataclasses.replace(one, run_name=name)
        run_folder(one, name, validate(one))  # refuse now, before any seed trains
        jobs.append((one, list(argv or [])))
    if args.backend == "ray":
        from controllers.distributed import ray_map

        return list(ray_map(_train_seed, jobs, args.ray_address or None))
    return [_train_seed(job) for job in jobs]
