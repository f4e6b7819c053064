"""The arguments of ``python -m train``: one dataclass whose field docstrings are the --help."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import itertools
import json
import re
import textwrap
from dataclasses import dataclass
from typing import Any

ALGOS = ("ppo", "sac")
BACKENDS = ("local", "ray")
#: Whom a distillation teacher is built for (``--teacher-vehicle``, train/distill.py).
VEHICLES = ("nominal", "true")
#: What PPO's value function sees (``--critic``, train/privileged.py).
CRITICS = ("policy", "privileged")
#: The distillation's regression errors (``--teacher-loss``; train.distill.Distillation.loss).
LOSSES = ("mse", "box")


@dataclass
class Args:
    """Train a Stable-Baselines3 policy on a quad_env task."""

    env_id: str = "quad_env/Flip-v1"
    """task id (quad_env/AttitudeTracking-v1, quad_env/Flip-v1, quad_env/Hover-v1,
    quad_env/TaskMix-v1)"""
    env_kwargs: str = "{}"
    """JSON of env keyword arguments, e.g. '{"plant": "full", "axis": "random"}'"""
    algo: str = "ppo"
    """algorithm: ppo or sac"""
    total_timesteps: int = 1_000_000
    """environment steps to train for (all envs together)"""
    max_wall_minutes: float = 0.0
    """stop training after this many minutes of wall time (then save and evaluate as at the
    end; the metadata says so); 0: no limit"""
    n_envs: int = 16
    """parallel envs, stepped as one batch by the native vector env"""
    seed: int = 0
    """seed of the envs, the policy and the optimiser"""
    seeds: list[int] = dataclasses.field(default_factory=list)
    """train one run per seed (e.g. --seeds 1 2 3; each run folder gets a __s<seed> suffix),
    in sequence or, with --backend ray, as Ray tasks; each seed's run is the one --seed gives"""
    backend: str = "local"
    """where --seeds runs: local (in sequence) or ray (one task per seed)"""
    ray_address: str = ""
    """Ray cluster address for --backend ray (default: $RAY_ADDRESS, else a local Ray)"""
    hyperparams: str = "{}"
    """JSON overriding the defaults of train/hyperparams.py, e.g. '{"learning_rate": 1e-4}'"""
    max_episode_steps: int = 0
    """episode length in steps (0: the registered time limit)"""
    hide_obs: list[str] = dataclasses.field(default_factory=list)
    """observation entries the policy never sees, zeroed in training and on every load (e.g.
    pos.x pos.y vel.x vel.y: attitude control that does not depend on where the vehicle is
    over the ground, which short training episodes cannot cover); fields of quad_env.OBS or
    their components"""
    history: int = 0
    """the policy also sees its last this many actions and gyro readings (0–32 steps; see
    controllers/history.py): the memory that tells a slow motor, a heavy vehicle or a delayed
    sensor from the nominal one; recorded in the metadata, kept by the sb3: loader"""
    history_obs: list[str] = dataclasses.field(default_factory=lambda: ["omega"])
    """the observation entries whose last --history readings the memory keeps beside the
    actions (fields of quad_env.OBS or components such as vel.z; omega: the gyro; omega rotor
    adds the measured rotor speeds, whose response to the commands shows the motors' lag and
    the loop's latency)"""
    given_vehicle: bool = False
    """the policy also sees the vehicle it is built for (see controllers/given.py): its mass,
    inertia, arm, rotor constants and motor time constant as log ratios to the paper's
    vehicle, the env's nominal vehicle once loaded (as a model-based controller is given); in
    training, each episode's true vehicle, off by up to --given-spread"""
    given_spread: float = 0.2
    """with --given-vehicle: in training, each entry of the vehicle given is the true one's
    moved by a uniform draw in [-spread, spread] (log units; 0.2: about ±20 percent, the error of a
    nominal vehicle in evaluate's randomised scenarios)"""
    critic: str = "policy"
    """what PPO's value function sees: the policy's input (policy), or that and the episode's
    true vehicle, faults, air and latency (privileged: an asymmetric actor–critic, see
    train/privileged.py; the policy acts on its own input alone, and model.zip holds it as
    a plain MlpPolicy)"""
    normalize_reward: bool = True
    """scale rewards by a running estimate of the return's spread (observations are always
    normalised; the statistics are saved with the model)"""
    output_dir: str = "runs"
    """folder of the run's folder"""
    run_name: str = ""
    """run folder name, a plain name inside --output-dir (default: a new unique
    <task>__<algo>__s<seed>__<UTC time>-<random>)"""
    overwrite: bool = False
    """replace an existing run folder of the same name (it is refused otherwise)"""
    resume: bool = False
    """continue the run folder's last checkpoint (same --run-name and settings) up to
    --total-timesteps"""
    init_from: str = ""
    """start from this run folder's policy and normalisation statistics instead of a fresh
    policy (fine-tuning on another task or wider randomisation): a folder of python -m train,
    a snapshot or a train.select export, trained with the same --algo, --hide-obs and network
    and a --history no longer than this run's (a shorter one is widened: the policy starts
    acting as it did, see train.run.start_from); its command and training time go into the
    new run's metadata"""
    teacher: str = ""
    """distil this model-based controller (a name of controllers.make, e.g. geometric) into the
    policy before RL (PPO only; see train/distill.py): DAgger rounds of --teacher-steps env
    steps, the teacher flying the first and the student the later ones, every observation
    labelled with the teacher's action; then PPO fine-tunes for --total-timesteps (0: none)"""
    teacher_steps: int = 64_000
    """env steps (all envs together) of each distillation round"""
    teacher_rounds: int = 3
    """distillation rounds (1: behaviour cloning of the teacher alone)"""
    teacher_noise: float = 0.1
    """std of the noise on the actions flown while the teacher labels (action units)"""
    teacher_epochs: int = 20
    """passes of the least-squares fit over the data after each round"""
    teacher_kwargs: str = "{}"
    """JSON of the teacher's keyword arguments for controllers.make, e.g. '{"rotor_tau": 0}'
    (geometric or pid with the rotors' lag inverted: each rotor driven to reach its command
    within one control period)"""
    teacher_loss: str = "mse"
    """the distillation's regression error: mse (squared difference of the policy's action
    mean and the teacher's action) or box (the same on the actions as flown: a mean beyond the
    action box's bound where the teacher's action is at that bound counts as the bound, so a
    saturated, bang-bang teacher is matched without pulling the mean inside the box)"""
    teacher_vehicle: str = "nominal"
    """the teacher is built for the task's nominal vehicle (nominal), or, one per env, for
    each env's true vehicle of its episode (true: privileged, for randomised vehicles)"""
    checkpoint_freq: int = 100_000
    """save a checkpoint every this many environment steps (and on Ctrl-C)"""
    snapshot_freq: int = 0
    """keep the policy every this many environment steps in <snapshot dir>/<steps> (each a
    run folder that sb3: loads, with the training wall time so far; for learning curves on
    the evaluate scenarios, benchmarks/learning_curves.py); 0: none"""
    snapshot_dir: str = ""
    """folder of the snapshots (default: <run folder>/snapshots)"""
    tensorboard: bool = True
    """log to TensorBoard in <run folder>/tensorboard"""
    eval_freq: int = 100_000
    """evaluate every this many environment steps"""
    eval_episodes: int = 10
    """episodes per periodic evaluation"""
    final_episodes: int = 20
    """episodes of the final evaluation written to the metadata"""
    progress: bool = True
    """show a progress bar"""
    torch_threads: int = 1
    """threads PyTorch may use"""

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"unknown algo {self.algo!r}; valid: {list(ALGOS)}")
        for name in ("env_kwargs", "hyperparams", "teacher_kwargs"):
            try:
                value = json.loads(getattr(self, name))
            except json.JSONDecodeError as exc:
                raise ValueError(f"--{name.replace('_', '-')} must be JSON: {exc}") from exc
            if not isinstance(value, dict):
                raise ValueError(f"--{name.replace('_', '-')} must be a JSON object")
        for name in (
            "total_timesteps", "n_envs", "eval_freq", "eval_episodes", "final_episodes",
            "torch_threads", "checkpoint_freq", "teacher_steps", "teacher_rounds",
            "teacher_epochs",
        ):  # fmt: skip
            if getattr(self, name) < 1 and not (name == "total_timesteps" and self.teacher):
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1")
        if self.total_timesteps < 0:
            raise ValueError("--total-timesteps must be >= 0 (0: distillation alone)")
        if json.loads(self.teacher_kwargs) and not self.teacher:
            raise ValueError("--teacher-kwargs are the teacher's: pass --teacher NAME too")
        if self.teacher and self.algo != "ppo":
            raise ValueError("--teacher distils into a PPO policy: pass --algo ppo")
        if self.teacher_loss not in LOSSES:
            raise ValueError(
                f"--teacher-loss must be one of {list(LOSSES)}, got {self.teacher_loss!r}"
            )
        if self.teacher_loss != "mse" and not self.teacher:
            raise ValueError("--teacher-loss is the distillation's: pass --teacher NAME too")
        if self.teacher_vehicle not in VEHICLES:
            raise ValueError(
                f"--teacher-vehicle must be nominal or true, got {self.teacher_vehicle!r}"
            )
        if self.critic not in CRITICS:
            raise ValueError(f"--critic must be one of {list(CRITICS)}, got {self.critic!r}")
        if self.critic == "privileged" and self.algo != "ppo":
            raise ValueError("--critic privileged is PPO's state-value critic: pass --algo ppo")
        if self.critic == "privileged" and self.resume:
            raise ValueError(
                "--resume does not continue a --critic privileged run yet: start it again "
                "with --overwrite, or --init-from its model.zip (the policy, a fresh critic)"
            )
        if not (0.0 <= self.teacher_noise < float("inf")):
            raise ValueError("--teacher-noise must be a finite number >= 0")
        if not 0 <= self.seed < 2**32:
            raise ValueError(f"--seed must be in [0, 2**32), got {self.seed}")
        if not (self.max_wall_minutes >= 0 and self.max_wall_minutes < float("inf")):
            raise ValueError("--max-wall-minutes must be a finite number >= 0 (0: no limit)")
        from quad_env.sim.observation import OBS

        OBS.indices(self.hide_obs)  # ValueError names the valid fields
        from controllers.history import check_steps

        try:
            check_steps(self.history)
        except ValueError as exc:
            raise ValueError(f"--history: {exc}") from exc
        from controllers.history import RATES, check_fields

        try:
            check_fields(self.history_obs)
        except ValueError as exc:
            raise ValueError(f"--history-obs: {exc}") from exc
        if not self.history and tuple(self.history_obs) != RATES:
            raise ValueError("--history-obs names what a memory keeps: pass --history K too")
        from controllers.given import check_spread

        try:
            check_spread(self.given_spread)
        except ValueError as exc:
            raise ValueError(f"--given-spread: {exc}") from exc
        if self.given_spread != 0.2 and not self.given_vehicle:
            raise ValueError(
                "--given-spread is the training error of the vehicle given: pass --given-vehicle"
            )
        if self.snapshot_freq < 0:
            raise ValueError("--snapshot-freq must be >= 0 (0: no snapshots)")
        if self.max_episode_steps < 0:
            raise ValueError("--max-episode-steps must be >= 0 (0: the task's own time limit)")
        name = self.run_name
        if name and (name != name.strip() or name in (".", "..") or re.search(r"[/\\\0]", name)):
            raise ValueError(
                f"--run-name must be a plain folder name inside --output-dir, got {name!r}"
            )
        if any(not 0 <= s < 2**32 for s in self.seeds) or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"--seeds must be distinct seeds in [0, 2**32), got {self.seeds}")
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown backend {self.backend!r}; valid: {list(BACKENDS)}")
        if self.backend == "ray" and not self.seeds:
            raise ValueError("--backend ray runs --seeds; give the seeds to train")
        if self.ray_address and self.backend != "ray":
            raise ValueError("--ray-address needs --backend ray")
        if self.overwrite and self.resume:
            raise ValueError("--overwrite and --resume exclude each other")
        if self.resume and not self.run_name:
            raise ValueError("--resume needs the --run-name of the run to continue")
        if not self.output_dir.strip():
            raise ValueError("--output-dir must name a folder")

    @property
    def given(self) -> float | None:
        """The training error of the vehicle given (--given-spread), None without
        --given-vehicle."""
        return self.given_spread if self.given_vehicle else None

    def env_kwargs_dict(self) -> dict[str, Any]:
        return json.loads(self.env_kwargs)

    def hyperparams_dict(self) -> dict[str, Any]:
        return json.loads(self.hyperparams)


def field_docs(cls: type) -> dict[str, str]:
    """The string literal under each field of a dataclass, read from its source."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, nxt in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(nxt, ast.Expr)
            and isinstance(nxt.value, ast.Constant)
            and isinstance(nxt.value.value, str)
        ):
            docs[node.target.id] = " ".join(nxt.value.value.split())
    return docs


def _bool(text: str) -> bool:
    if text.lower() in ("1", "true", "yes", "on"):
        return True
    if text.lower() in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def parse_args(argv: list[str] | None = None) -> Args:
    """``Args`` from the command line; every field is an option --field-name."""
    docs = field_docs(Args)
    parser = argparse.ArgumentParser(
        prog="quad-train",
        description=Args.__doc__,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    for f in dataclasses.fields(Args):
        kinds: dict[str, Any] = {"int": int, "bool": _bool, "str": str, "float": float}
        option = f"--{f.name.replace('_', '-')}"
        if str(f.type) in ("list[int]", "list[str]"):
            kind = int if str(f.type) == "list[int]" else str
            factory = f.default_factory  # type: ignore[misc]
            default = factory() if callable(factory) else []
            parser.add_argument(option, type=kind, nargs="+", default=default, help=docs[f.name])
            continue
        choices = {
            "algo": ALGOS,
            "backend": BACKENDS,
            "teacher_vehicle": VEHICLES,
            "teacher_loss": LOSSES,
            "critic": CRITICS,
        }.get(f.name)
        # a switch alone means true (--resume), as the CLI's own hints write it; a value
        # (--resume true, --tensorboard false) still works
        switch = str(f.type) == "bool"
        parser.add_argument(
            option,
            type=kinds[str(f.type)],
            default=f.default,
            help=docs.get(f.name, ""),
            choices=choices,
            nargs="?" if switch else None,
            const=True if switch else None,
        )
    ns = parser.parse_args(argv)
    try:
        return Args(**vars(ns))
    except ValueError as exc:
        parser.error(str(exc))
        raise  # unreachable: error() exits
