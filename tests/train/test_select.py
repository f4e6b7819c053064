"""python -m train.select: validation on held-out episodes, the selection rule, the export."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import controllers
from evaluate.runner import Cell, run_cell
from evaluate.scenarios import SCENARIOS
from train.__main__ import main as train_main
from train.select import main, task_of, validate_snapshot, validation_envs

SHIPPED = Path(__file__).resolve().parents[2] / "models" / "ppo_general"

SMOKE = [
    "--total-timesteps", "2048", "--n-envs", "2", "--eval-freq", "1024", "--eval-episodes", "1",
    "--final-episodes", "1", "--tensorboard", "false", "--progress", "false",
    "--hyperparams", '{"n_steps": 512, "batch_size": 256}',
]  # fmt: skip


@pytest.fixture(scope="module")
def mix_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("sel")
    kwargs = '{"weights": {"tracking": 1, "hover": 1, "paper-flip": 1}}'
    args = [*SMOKE, "--env-id", "quad_env/TaskMix-v1", "--env-kwargs", kwargs]
    assert (
        train_main([*args, "--snapshot-freq", "1024", "--output-dir", str(root), "--run-name", "m"])
        == 0
    )
    return root / "m"


@pytest.mark.parametrize("scenario", ["paper-flip", "pitch-flip", "paper-tracking"])
def test_validation_judges_an_episode_as_evaluate_does(scenario):
    """On an evaluate scenario's own env and seeds, the validation success of the shipped
    generalist equals evaluate's (the pitch flip checks the axis read from the task row)."""
    sc = SCENARIOS[scenario]
    seeds = list(range(4))
    expected = [
        r.metrics["success"] for r in run_cell(Cell("ppo-general", scenario, tuple(seeds), "full"))
    ]
    task = {
        "env_id": sc.env_id,
        "env_kwargs": {**sc.env_kwargs, "max_episode_steps": sc.episode_steps},
    }
    got = validate_snapshot(SHIPPED, validation_envs(task, len(seeds)), 0)
    assert got["success_rate"] == pytest.approx(np.mean(expected))
    assert got["success_rate"] == 1.0  # evaluate's table: 100 % on all three


def test_select_writes_its_choice_and_exports_a_loadable_run(mix_run, tmp_path, capsys):
    out, dest = tmp_path / "select.json", tmp_path / "chosen"
    assert main([str(mix_run), "--episodes", "6", "--out", str(out), "--export", str(dest)]) == 0
    data = json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f"not JSON: {c}"))
    rows = data["snapshots"]
    assert [r["num_timesteps"] for r in rows] == [
        1024,
        2048,
        2048,
    ]  # two snapshots, the final model
    best = max(rows, key=lambda r: (r["success_rate"], r["mean_return"]))
    assert data["selected"] == best["snapshot"]
    for r in rows:
        counts = np.array(list(r["per_task"].values()))
        assert 0.0 <= r["success_rate"] <= 1.0 and np.all((0 <= counts) & (counts <= 1))
    assert data["task"] == task_of(json.loads((mix_run / "run_config.json").read_text()))
    meta = json.loads((dest / "metadata.json").read_text())
    assert meta["snapshot"] == best["snapshot"] and meta["num_timesteps"] == best["num_timesteps"]
    assert meta["selection"]["command"].startswith("python -m train.select ")
    assert meta["selection"]["validation"]["success_rate"] == best["success_rate"]
    assert "final_evaluation" not in meta  # that was the final model's, not this one's
    trained = json.loads((mix_run / "metadata.json").read_text())
    assert meta["command"] == trained["command"] and meta["seed"] == trained["seed"]
    env = gym.make("quad_env/Flip-v1")
    obs, _ = env.reset(seed=0)
    a, _ = controllers.make(f"sb3:{dest}", env).predict(obs)
    b, _ = controllers.make(f"sb3:{best['snapshot']}", env).predict(obs)
    assert np.array_equal(a, b)
    assert "selected:" in capsys.readouterr().out


def test_select_never_overwrites_and_explains_bad_input(mix_run, tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.mkdir()
    for flag in ("--out", "--export"):
        with pytest.raises(SystemExit) as exc:
            main([str(mix_run), "--episodes", "2", flag, str(taken)])
        assert exc.value.code == 2 and "exists" in capsys.readouterr().err
    assert list(taken.iterdir()) == []
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main([str(empty)]) == 2
    assert "--snapshot-freq" in capsys.readouterr().err
    lone = mix_run / "snapshots" / "0000001024"  # its run's config is two folders up
    assert main([str(lone), "--episodes", "2"]) == 2
    assert "--task-from" in capsys.readouterr().err
    assert main([str(lone), "--episodes", "2", "--task-from", str(mix_run)]) == 0


def test_validation_flies_through_the_delay_predictor_unless_told_otherwise():
    """On vehicles with up to 2 + 2 steps of latency (robust-wide-planned-flip's env, the
    task's own starts) the shipped generalist validates far better through the predictor."""
    sc = SCENARIOS["robust-wide-planned-flip"]
    task = {
        "env_id": sc.env_id,
        "env_kwargs": {**sc.env_kwargs, "max_episode_steps": sc.episode_steps},
    }
    envs = validation_envs(task, 100)
    through = validate_snapshot(SHIPPED, envs, 0)["success_rate"]
    alone = validate_snapshot(SHIPPED, envs, 0, alone=True)["success_rate"]
    print(f"validation success through the predictor {through:.0%}, alone {alone:.0%}")
    # measured: 100 % and 65 % (on evaluate's 1,000 vehicles: 100 % and 65 %)
    assert through >= 0.95 and alone <= 0.8


@pytest.mark.slow
def test_the_final_evaluation_judges_as_the_selection_does():
    """train's final evaluation (one env, episode after episode) and train.select's validation
    (the vector env) fly the same episodes of the shipped generalist's own task and judge them
    by evaluate's rule (an episode that ends off its reference without crashing fails)."""
    from types import SimpleNamespace

    from quad_env.envs.mix import UNPLANNED
    from train.run import evaluate_success

    meta = json.loads((SHIPPED / "metadata.json").read_text())
    # the mix's tasks that plan nothing (the planned flips would be planned first, minutes)
    kwargs = {**meta["env_kwargs"], "weights": dict.fromkeys(UNPLANNED, 1.0)}
    args = SimpleNamespace(
        env_id=meta["env_id"], env_kwargs_dict=lambda: kwargs, max_episode_steps=0
    )
    final = evaluate_success(SHIPPED, args, 20, 50_000)
    task = task_of({**meta, "env_kwargs": kwargs})
    got = validate_snapshot(SHIPPED, validation_envs(task, 20), 50_000)
    print(f"final evaluation {final}, validation {got['success_rate']}, {got['mean_return']}")
    assert got["success_rate"] == final["success_rate"]
    assert got["mean_return"] == pytest.approx(final["mean_return"], rel=1e-3)
    # measured: 0.7 for both (the final evaluation's old rule, no crash and every turn flown, 0.8)
    assert 0.0 < final["success_rate"] < 1.0


def test_the_shipped_v0_policy_is_validated_on_the_v1_task(tmp_path, capsys):
    # ppo_flip was trained on quad_env/Flip-v0, which v1 replaced (the reward only)
    out = tmp_path / "sel.json"
    assert main([str(controllers.shipped_path("ppo")), "--episodes", "2", "--out", str(out)]) == 0
    assert "validating on it" in capsys.readouterr().err
    assert json.loads(out.read_text())["task"]["env_id"] == "quad_env/Flip-v1"
