"""The train command: smoke runs, seeding, the sb3 loader, the SB3 VecEnv adapter."""

import json
import shutil

import gymnasium as gym
import numpy as np
import pytest

import controllers
from train.__main__ import main
from train.vec_env import QuadVecEnv

SMOKE = [
    "--total-timesteps",
    "2048",
    "--n-envs",
    "2",
    "--eval-freq",
    "1024",
    "--eval-episodes",
    "1",
    "--final-episodes",
    "1",
    "--tensorboard",
    "false",
    "--progress",
    "false",
    "--hyperparams",
    '{"n_steps": 512, "batch_size": 256}',
]


@pytest.fixture(scope="module")
def smoke_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    for name in ("a", "b"):
        assert main([*SMOKE, "--output-dir", str(root), "--run-name", name, "--seed", "3"]) == 0
    return root


def first_action(folder):
    env = gym.make("quad_env/Flip-v1")
    ctrl = controllers.make(f"sb3:{folder}", env)
    obs, _ = env.reset(seed=0)
    action, _ = ctrl.predict(obs)
    return action, env


def test_smoke_run_writes_a_model_that_loads_and_acts(smoke_runs):
    folder = smoke_runs / "a"
    for name in ("model.zip", "normalization.json", "metadata.json", "training_curve.png"):
        assert (folder / name).exists(), name
    meta = json.loads((folder / "metadata.json").read_text())
    assert meta["command"].startswith("python -m train ") and "--seed 3" in meta["command"]
    assert meta["algo"] == "ppo" and meta["total_timesteps"] == 2048 and meta["seed"] == 3
    action, env = first_action(folder)
    assert action.shape == (4,) and env.action_space.contains(action)
    level = gym.make("quad_env/Flip-v1").reset(seed=0)[0]
    batch, _ = controllers.make(f"sb3:{folder}").predict(np.stack([level] * 3))
    assert batch.shape == (3, 4)


def test_a_run_leaves_no_sb3_log_folder_in_the_temp_dir(tmp_path, monkeypatch):
    # SB3 gives a model without a logger of its own an empty /tmp/SB3-<time> folder per learn()
    import tempfile

    temp = tmp_path / "temp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    assert main([*SMOKE, "--output-dir", str(tmp_path / "runs"), "--run-name", "t"]) == 0
    assert [p.name for p in temp.glob("SB3-*")] == []
    assert (tmp_path / "runs" / "t" / "model.zip").is_file()


def test_same_seed_gives_identical_first_actions(smoke_runs):
    a, _ = first_action(smoke_runs / "a")
    b, _ = first_action(smoke_runs / "b")
    np.testing.assert_array_equal(a, b)


def test_loader_refuses_another_observation_layout(smoke_runs, tmp_path):
    copy = tmp_path / "old"
    shutil.copytree(smoke_runs / "a", copy)
    meta = json.loads((copy / "metadata.json").read_text())
    meta["observation_layout"] = "quad_env.obs.v0"
    (copy / "metadata.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"trained for observation layout 'quad_env\.obs\.v0'"):
        controllers.make(f"sb3:{copy}")


def test_loader_explains_a_missing_model(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"no trained model.*python -m train"):
        controllers.make(f"sb3:{tmp_path}")


def test_bad_arguments_exit_with_a_message(capsys):
    with pytest.raises(SystemExit):
        main(["--algo", "dqn"])
    with pytest.raises(SystemExit):
        main(["--env-kwargs", "{not json"])
    assert "must be JSON" in capsys.readouterr().err


def test_vec_env_restarts_in_the_same_step_with_terminal_observation():
    venv = QuadVecEnv("quad_env/Flip-v1", 2, seed=0)
    venv.reset()
    actions = np.array([[-1.0] * 4, [0.3] * 4])  # env 0 falls
    for _ in range(200):
        obs, rewards, dones, infos = venv.step(actions)
        if dones[0]:
            break
    assert dones[0] and not dones[1]
    assert infos[0]["crashed"] and not infos[0]["TimeLimit.truncated"]
    assert infos[0]["terminal_observation"].shape == (37,)
    assert obs.shape == (2, 37) and rewards.dtype == np.float32


def _strict(text):
    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def test_metadata_is_strict_json_with_the_commit_of_this_checkout(smoke_runs):
    meta = _strict((smoke_runs / "a" / "metadata.json").read_text())
    assert len(meta["commit"]) == 40 and isinstance(meta["dirty"], bool)
    _strict((smoke_runs / "a" / "normalization.json").read_text())


def test_the_commit_recorded_is_the_one_training_started_from(tmp_path, monkeypatch):
    # a commit made while a run trains is not the code that trained it
    import train.run

    states = iter([{"commit": "a" * 40, "dirty": False}, {"commit": "b" * 40, "dirty": True}])
    monkeypatch.setattr(train.run, "_commit", lambda: next(states))
    assert main([*SMOKE, "--output-dir", str(tmp_path), "--run-name", "r"]) == 0
    meta = json.loads((tmp_path / "r" / "metadata.json").read_text())
    assert (meta["commit"], meta["dirty"]) == ("a" * 40, False)


def test_commit_is_unknown_when_the_code_is_not_a_checkout(tmp_path, monkeypatch):
    import subprocess

    import train.run

    enclosing = tmp_path / "home"  # a git repo that merely encloses an installed package
    (enclosing / "site-packages" / "train").mkdir(parents=True)
    subprocess.run(["git", "init", "-q", str(enclosing)], check=True)
    monkeypatch.setattr(train.run, "__file__", str(enclosing / "site-packages/train/run.py"))
    assert train.run._commit() == {"commit": "unknown", "dirty": None}


def test_an_existing_run_is_never_overwritten_without_overwrite(smoke_runs, tmp_path, capsys):
    root = tmp_path / "runs"
    shutil.copytree(smoke_runs / "a", root / "a")
    before = (root / "a" / "model.zip").read_bytes()
    args = [*SMOKE, "--output-dir", str(root), "--run-name", "a", "--seed", "3"]
    assert main(args) == 2
    assert "exists; pass --overwrite" in capsys.readouterr().err
    assert (root / "a" / "model.zip").read_bytes() == before
    assert main([*args, "--overwrite", "true"]) == 0
    assert sorted(p.name for p in root.iterdir()) == ["a"]


@pytest.mark.parametrize(
    "bad",
    [
        ["--run-name", "../escape"],
        ["--run-name", "sub/dir"],
        ["--seed", "-1"],
        ["--final-episodes", "0"],
        ["--max-episode-steps", "-1"],
        ["--checkpoint-freq", "0"],
        ["--resume", "true"],
        ["--env-id", "quad_env/Nope-v1"],
        ["--env-kwargs", '{"bogus": 1}'],
        ["--hyperparams", '{"bogus": 1}'],
        ["--hyperparams", '{"learning_rate": "lin_fast"}'],
        ["--hyperparams", '{"gamma": "lin_0.99"}'],
        ["--overwrite", "true", "--resume", "true", "--run-name", "x"],
        ["--seeds", "1", "1"],
        ["--backend", "ray"],
        ["--init-from", "no/such/run"],
        ["--history", "-1"],
        ["--history", "33"],
        ["--history", "3", "--history-obs", "omega", "nope"],
        ["--history-obs", "rotor"],
        ["--teacher", "nope"],
        ["--teacher", "geometric", "--algo", "sac"],
        ["--teacher", "geometric", "--teacher-rounds", "0"],
        ["--teacher", "geometric", "--teacher-noise", "-0.1"],
        ["--total-timesteps", "0"],
    ],
)
def test_bad_arguments_write_nothing(bad, tmp_path, capsys):
    root = tmp_path / "runs"
    try:
        code = main([*SMOKE, "--output-dir", str(root), *bad])
    except SystemExit as exc:  # argparse's refusal
        code = exc.code
    assert code == 2
    assert capsys.readouterr().err.strip()
    assert not root.exists() and not (tmp_path / "escape").exists()


def test_default_run_names_are_unique():
    from train.config import Args
    from train.run import run_name

    assert len({run_name(Args()) for _ in range(50)}) == 50


def _garble_weights(model_zip):
    """The zip with its policy.pth replaced by bytes that are no torch file."""
    import zipfile

    with zipfile.ZipFile(model_zip) as archive:
        entries = {n: archive.read(n) for n in archive.namelist()}
    entries["policy.pth"] = b"not a torch file" * 8
    with zipfile.ZipFile(model_zip, "w") as archive:
        for name, blob in entries.items():
            archive.writestr(name, blob)


@pytest.mark.slow
def test_ctrl_c_saves_a_checkpoint_that_resume_continues(tmp_path, capsys, terminal_signals):
    import signal
    import subprocess
    import sys
    import time

    root = tmp_path / "runs"
    args = [*SMOKE, "--output-dir", str(root), "--run-name", "r", "--checkpoint-freq", "512"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "train", *args, "--total-timesteps", "10000000"],
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=terminal_signals,
    )
    deadline = time.time() + 120
    while not (root / "r" / "checkpoint.zip").exists() and time.time() < deadline:
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "--resume --run-name r" in err
    assert (root / "r" / "checkpoint.zip").exists() and not (root / "r" / "model.zip").exists()
    stopped = json.loads((root / "r" / "checkpoint_normalization.json").read_text())["count"]
    assert main([*args, "--total-timesteps", "4096", "--resume", "true", "--seed", "4"]) == 2
    intact = (root / "r" / "checkpoint.zip").read_bytes()
    _garble_weights(root / "r" / "checkpoint.zip")
    assert main([*args, "--total-timesteps", "4096", "--resume"]) == 2
    err = capsys.readouterr().err
    assert "policy.pth in the zip) cannot be read" in err and "--overwrite" in err
    assert "weights_only" not in err  # torch's advice would run what the file holds
    (root / "r" / "checkpoint.zip").write_bytes(intact)
    assert main([*args, "--total-timesteps", "4096", "--resume", "true"]) == 0
    meta = _strict((root / "r" / "metadata.json").read_text())
    assert meta["resumed_at"] > 0 and meta["num_timesteps"] >= 4096
    assert json.loads((root / "r" / "normalization.json").read_text())["count"] > stopped


@pytest.mark.slow
def test_seeds_train_one_run_per_seed_each_the_run_of_that_seed(smoke_runs, tmp_path):
    root = tmp_path / "sweep"
    assert main([*SMOKE, "--output-dir", str(root), "--run-name", "sw", "--seeds", "3", "5"]) == 0
    assert sorted(p.name for p in root.iterdir()) == ["sw__s3", "sw__s5"]
    np.testing.assert_array_equal(
        first_action(root / "sw__s3")[0], first_action(smoke_runs / "a")[0]
    )
    assert json.loads((root / "sw__s5" / "metadata.json").read_text())["seed"] == 5
    # a sweep whose folders exist is refused before any seed trains
    assert main([*SMOKE, "--output-dir", str(root), "--run-name", "sw", "--seeds", "7", "5"]) == 2
    assert not (root / "sw__s7").exists()


@pytest.mark.slow
def test_seeds_on_ray_give_the_local_runs(smoke_runs, tmp_path):
    """--backend ray (a local Ray on the loopback): the seed's run is the local one."""
    pytest.importorskip("ray")
    root = tmp_path / "ray"
    args = [*SMOKE, "--output-dir", str(root), "--run-name", "r", "--seeds", "3"]
    assert main([*args, "--backend", "ray"]) == 0
    np.testing.assert_array_equal(
        first_action(root / "r__s3")[0], first_action(smoke_runs / "a")[0]
    )


@pytest.mark.slow
def test_snapshots_are_loadable_runs_and_learning_curves_fly_them(tmp_path):
    """A mix run keeps a snapshot every --snapshot-freq steps; benchmarks/learning_curves.py
    flies each on evaluate's scenarios and writes its JSON and figure."""
    import subprocess
    import sys

    kwargs = '{"weights": {"tracking": 1, "hover": 1, "paper-flip": 1}}'
    args = [*SMOKE, "--env-id", "quad_env/TaskMix-v1", "--env-kwargs", kwargs]
    args += ["--snapshot-freq", "1024", "--output-dir", str(tmp_path), "--run-name", "mix"]
    assert main(args) == 0
    run = tmp_path / "mix"
    snaps = sorted((run / "snapshots").iterdir())
    assert [int(s.name) for s in snaps] == [1024, 2048]
    walls = [json.loads((s / "metadata.json").read_text())["wall_time_s"] for s in snaps]
    assert 0 < walls[0] <= walls[1]
    action, env = first_action(snaps[0])
    assert env.action_space.contains(action)
    meta = json.loads((run / "metadata.json").read_text())
    assert 0.0 <= meta["final_evaluation"]["success_rate"] <= 1.0
    assert meta["final_evaluation"]["delay_predictor"] is True  # flown as evaluate flies it
    out = tmp_path / "curves"
    cmd = [sys.executable, "benchmarks/learning_curves.py", str(run), "--episodes", "2"]
    cmd += ["--scenarios", "paper-flip", "paper-tracking", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    data = json.loads((out / "learning_curves.json").read_text())
    points = data["curves"][0]["points"]
    assert [p["num_timesteps"] for p in points] == [1024, 2048]
    assert set(points[0]["success"]) == {"paper-flip", "paper-tracking"}
    assert (out / "learning_curves.png").stat().st_size > 10_000
    empty = tmp_path / "empty"
    empty.mkdir()
    done = subprocess.run([*cmd[:2], str(empty)], capture_output=True, text=True, timeout=600)
    assert done.returncode != 0 and "--snapshot-freq" in done.stderr


def test_max_wall_minutes_stops_training_and_still_saves_and_evaluates(tmp_path):
    args = [*SMOKE, "--total-timesteps", "100000000", "--max-wall-minutes", "0.002"]
    assert main([*args, "--output-dir", str(tmp_path), "--run-name", "short"]) == 0
    meta = json.loads((tmp_path / "short" / "metadata.json").read_text())
    assert meta["stopped_at_wall_limit"] is True
    assert 0 < meta["num_timesteps"] < 100_000_000 and meta["wall_time_s"] < 60
    assert "success_rate" in meta["final_evaluation"]
    assert (tmp_path / "short" / "model.zip").is_file()
    with pytest.raises(SystemExit):
        main([*SMOKE, "--max-wall-minutes", "-1", "--output-dir", str(tmp_path)])


def test_hidden_observation_entries_are_never_seen_in_training_or_after_loading(tmp_path):
    from quad_env import OBS

    args = [*SMOKE, "--hide-obs", "pos.x", "pos.y", "vel.x", "vel.y"]
    assert main([*args, "--output-dir", str(tmp_path), "--run-name", "blind"]) == 0
    folder = tmp_path / "blind"
    hidden = OBS.indices(["pos.x", "pos.y", "vel.x", "vel.y"])
    assert hidden == [7, 8, 10, 11]  # q(4), omega(3), then pos and vel
    norm = json.loads((folder / "normalization.json").read_text())
    assert norm["hidden"] == hidden
    assert np.all(np.asarray(norm["var"])[hidden] < 1e-6)  # training saw zeros only
    meta = json.loads((folder / "metadata.json").read_text())
    assert meta["hide_obs"] == ["pos.x", "pos.y", "vel.x", "vel.y"]
    ctrl = controllers.make(f"sb3:{folder}")
    obs, _ = gym.make("quad_env/Flip-v1").reset(seed=0)
    moved = obs.copy()
    moved[hidden] = [3.0, -2.0, 4.0, -5.0]  # far away, fast
    a, _ = ctrl.predict(obs)
    b, _ = ctrl.predict(moved)
    assert np.array_equal(a, b)
    moved[OBS.slices["vel"].stop - 1] = 1.0  # vel.z is still seen
    c, _ = ctrl.predict(moved)
    assert not np.array_equal(a, c)
    with pytest.raises(SystemExit):
        main([*SMOKE, "--hide-obs", "vel.q", "--output-dir", str(tmp_path)])
    with pytest.raises(SystemExit):
        main([*SMOKE, "--hide-obs", "wind", "--output-dir", str(tmp_path)])


def test_a_linear_learning_rate_falls_to_zero_and_resume_keeps_it(tmp_path):
    """``lin_<x>`` (rl-zoo3's notation) trains with x·(fraction of training left); a resumed
    run rebuilds that schedule from its config, not the loader's inert constant."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from train.hyperparams import Linear, resolve
    from train.run import _load_checkpoint

    assert resolve({"learning_rate": "lin_2e-4", "clip_range": 0.2}) == {
        "learning_rate": Linear(2e-4),
        "clip_range": 0.2,
    }
    assert [Linear(2e-4)(p) for p in (1.0, 0.25, 0.0)] == [2e-4, 5e-5, 0.0]
    for bad in ("lin_0", "lin_-1", "lin_inf", "3e-4", "lin_"):
        with pytest.raises(ValueError, match="lin_<start>"):
            resolve({"learning_rate": bad})
    hyper = '{"n_steps": 512, "batch_size": 256, "learning_rate": "lin_1e-3"}'
    args = [*SMOKE, "--hyperparams", hyper, "--checkpoint-freq", "1024"]
    assert main([*args, "--output-dir", str(tmp_path), "--run-name", "lin"]) == 0
    folder = tmp_path / "lin"
    config = json.loads((folder / "run_config.json").read_text())
    assert config["hyperparams"]["learning_rate"] == "lin_1e-3"  # strict JSON, as given
    venv = VecNormalize(QuadVecEnv("quad_env/Flip-v1", 2, seed=0))
    model = _load_checkpoint(folder, PPO, venv, config["hyperparams"])
    for p in (1.0, 0.5, 0.1):
        assert model.lr_schedule(p) == pytest.approx(1e-3 * p, rel=1e-12)
    assert model.clip_range(0.5) == 0.2


def test_init_from_starts_from_the_run_and_refuses_one_that_does_not_fit(
    smoke_runs, tmp_path, capsys
):
    """``--init-from``: the new run starts with the old run's weights and normalisation
    statistics (at learning rate 0 the weights stay exactly the old ones, and the statistics
    count on from the old count), records where it started, and refuses a run of another
    algorithm, hidden entries or network before anything is written."""
    import torch

    from controllers.sb3 import read_normalization

    source = smoke_runs / "a"
    zero = '{"n_steps": 512, "batch_size": 256, "learning_rate": 0.0}'
    args = [*SMOKE, "--hyperparams", zero, "--init-from", str(source), "--seed", "5"]
    assert main([*args, "--output-dir", str(tmp_path), "--run-name", "tuned"]) == 0
    folder = tmp_path / "tuned"
    old = controllers.make(f"sb3:{source}", gym.make("quad_env/Flip-v1"))
    new = controllers.make(f"sb3:{folder}", gym.make("quad_env/Flip-v1"))
    for a, b in zip(
        old.model.policy.state_dict().values(), new.model.policy.state_dict().values(), strict=True
    ):
        assert torch.equal(a, b)
    before = read_normalization(source / "normalization.json")["count"]
    after = read_normalization(folder / "normalization.json")["count"]
    # one count per observation: the 2 envs' first observations, then 2048 steps
    assert after == pytest.approx(before + 2 + 2048, abs=1e-6)
    meta = json.loads((folder / "metadata.json").read_text())
    start = json.loads((source / "metadata.json").read_text())
    assert meta["init_from"]["folder"] == str(source)
    assert meta["init_from"]["command"] == start["command"]
    assert meta["init_from"]["num_timesteps"] == start["num_timesteps"] == 2048
    for bad in (
        ["--algo", "sac"],
        ["--hide-obs", "pos.x"],
        [
            "--hyperparams",
            '{"n_steps": 512, "batch_size": 256, "policy_kwargs": {"net_arch": [8]}}',
        ],
    ):
        root = tmp_path / "refused"
        code = main([*SMOKE, "--init-from", str(source), "--output-dir", str(root), *bad])
        assert code == 2
        assert "--init-from" in capsys.readouterr().err
        assert not root.exists()


def test_boolean_options_work_as_switches_as_the_ctrl_c_hint_writes_them():
    from train.config import parse_args

    assert parse_args(["--resume", "--run-name", "x"]).resume is True
    assert parse_args(["--overwrite"]).overwrite is True
    assert parse_args(["--tensorboard", "false"]).tensorboard is False
    assert parse_args([]).overwrite is False
