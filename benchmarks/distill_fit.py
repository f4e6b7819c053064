"""Where a distillation's time goes, and the fit's alternatives side by side.

Run: ``.venv/bin/python benchmarks/distill_fit.py``. The geometric teacher (with the shipped
student's ``--teacher-kwargs``) flies ``--steps`` env steps of the shipped student's task
(``models/ppo_student``'s env keywords and memory, 32 envs), timed; then the policy's
least-squares fit (``train.distill.fit``, the student's network) is timed on that data for
each batch size × torch thread count (``--batches``, ``--threads``; ``--compile`` adds
``torch.compile`` of the network; ``--losses mse box`` compares the regression errors of
``--teacher-loss``), ``--epochs`` passes from the same initial weights, median of
``--repeats`` runs. Each row also gives the fit's mean squared error on a tenth of the data
held out (the same rows for every run), of the mean and of the action flown (the mean
clipped to the action box, as the env flies it): a faster fit that fits worse is no gain.
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from train.config import LOSSES
from train.distill import _student_mean, fit, flown, make_teacher
from train.hyperparams import HYPERPARAMS, resolve
from train.vec_env import QuadVecEnv

STUDENT = Path(__file__).resolve().parents[1] / "models" / "ppo_student" / "metadata.json"


def teacher_data(steps: int, n: int = 32) -> tuple[VecNormalize, np.ndarray, np.ndarray, float]:
    """(the env, normalised inputs, the teacher's labels, seconds flown) of ``steps`` env steps
    flown by the geometric teacher with the distillation's noise on the flown actions."""
    from quad_env import OBS

    meta = json.loads(STUDENT.read_text())
    hidden = OBS.indices(meta["hide_obs"])
    native = QuadVecEnv(
        meta["env_id"], n, seed=0, hidden=hidden, history=meta["history"],
        fields=tuple(meta.get("history_obs", ["omega"])), given=meta.get("given_vehicle"),
        **meta["env_kwargs"],
    )  # fmt: skip
    venv = VecNormalize(native, norm_obs=True, norm_reward=False)
    teacher = make_teacher("geometric", venv, kwargs=(meta.get("teacher") or {}).get("kwargs"))
    rng = np.random.default_rng(0)
    venv.reset()
    teacher.reset()
    starts = np.ones(n, dtype=bool)
    seen, labels = [], []
    t0 = time.perf_counter()
    for _ in range(-(-steps // n)):
        label, _ = teacher.predict(native.observations, episode_start=starts)
        seen.append(venv.get_original_obs().astype(np.float32))
        labels.append(np.asarray(label, dtype=np.float32))
        act = np.clip(label + 0.1 * rng.standard_normal(label.shape), -1.0, 1.0)
        flown(teacher, act)
        _, _, starts, _ = venv.step(act)
    flown_s = time.perf_counter() - t0
    return venv, venv.normalize_obs(np.concatenate(seen)), np.concatenate(labels), flown_s


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=200_000)
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--batches", type=int, nargs="+", default=[512, 2048, 8192])
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--compile", action="store_true", help="also torch.compile the network")
    p.add_argument("--losses", nargs="+", default=["mse"], choices=list(LOSSES))
    args = p.parse_args()
    venv, x, y, flown_s = teacher_data(args.steps)
    print(f"the teacher flew {len(x):,} steps in {flown_s:.1f} s ({len(x) / flown_s:,.0f}/s)")
    held = np.arange(len(x)) % 10 == 0
    hyper = resolve(dict(HYPERPARAMS["quad_env/TaskMix-v1"]["ppo"]))
    torch.manual_seed(0)
    model = PPO("MlpPolicy", venv, device="cpu", seed=0, **hyper)
    start = {k: v.clone() for k, v in model.policy.state_dict().items()}
    held_x = torch.as_tensor(x[held])
    held_y = torch.as_tensor(y[held])
    print(f"fit: {int((~held).sum()):,} labels, {args.epochs} passes, lr 1e-3, median of "
          f"{args.repeats} runs")  # fmt: skip
    print("| loss | batch | threads | compiled | fit s | labels·passes/s | held-out MSE | flown |")
    print("|---|---:|---:|---|---:|---:|---:|---:|")
    compiled = [False, True] if args.compile else [False]
    for loss, batch, threads, comp in itertools.product(
        args.losses, args.batches, args.threads, compiled
    ):
        torch.set_num_threads(threads)
        times, errors, flown_errors = [], [], []
        for _ in range(args.repeats):
            model.policy.load_state_dict(start)
            policy = model.policy
            if comp:
                policy.mlp_extractor.policy_net = torch.compile(policy.mlp_extractor.policy_net)
            t0 = time.perf_counter()
            fit(policy, x[~held], y[~held], args.epochs, 1e-3, 0, batch=batch, loss=loss)
            times.append(time.perf_counter() - t0)
            with torch.no_grad():
                mean = _student_mean(policy, held_x)
                errors.append(float(((mean - held_y) ** 2).mean()))
                flown_errors.append(float(((mean.clamp(-1, 1) - held_y) ** 2).mean()))
            if comp:  # back to the plain module for the next run
                policy.mlp_extractor.policy_net = policy.mlp_extractor.policy_net._orig_mod
        t = statistics.median(times)
        rate = args.epochs * int((~held).sum()) / t
        print(
            f"| {loss} | {batch} | {threads} | {'yes' if comp else 'no'} | {t:.1f} "
            f"| {rate:,.0f} | {statistics.median(errors):.2e} "
            f"| {statistics.median(flown_errors):.2e} |"
        )


if __name__ == "__main__":
    main()
