"""Folders the project writes: only what it wrote is ever removed, and one writer at a time."""

from __future__ import annotations

import json
import multiprocessing as mp
import shutil
from pathlib import Path

import pytest

from quad_env import owned
from train.__main__ import main as train_main

SMOKE = [
    *("--total-timesteps", "1024", "--n-envs", "2", "--eval-freq", "1024"),
    *("--eval-episodes", "1", "--final-episodes", "1", "--tensorboard", "false"),
    *("--progress", "false", "--hyperparams", '{"n_steps": 512, "batch_size": 256}'),
]


def test_replacing_removes_the_old_entries_only(tmp_path):
    folder, staged = tmp_path / "out", tmp_path / "staged"
    folder.mkdir()
    staged.mkdir()
    for name in ("old.png", "kept.json", "mine.txt"):
        (folder / name).write_text(name)
    (staged / "kept.json").write_text("new")
    (staged / "fresh.csv").write_text("new")
    owned.write_marker(folder, "tool", ["old.png", "kept.json"])
    owned.replace_entries(folder, staged, "tool", owned.owned_entries(folder, "tool") or [])
    assert sorted(p.name for p in folder.iterdir() if p.name not in owned.BOOKKEEPING) == [
        "fresh.csv",
        "kept.json",
        "mine.txt",  # not the tool's: untouched
    ]
    assert (folder / "kept.json").read_text() == "new" and not staged.exists()
    assert owned.owned_entries(folder, "tool") == ["fresh.csv", "kept.json"]
    assert owned.owned_entries(folder, "another tool") is None


def test_a_marker_cannot_point_outside_its_folder(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    (tmp_path / "precious").write_text("keep")
    (folder / owned.MARKER).write_text(json.dumps({"tool": "t", "entries": ["../precious", "/"]}))
    owned.remove_entries(folder, owned.owned_entries(folder, "t") or ["../precious"])
    assert (tmp_path / "precious").read_text() == "keep"
    (folder / owned.MARKER).write_text("[1, 2]")  # damaged: no owner
    assert owned.read_marker(folder) is None


def _hold(folder: str, ready, release) -> None:  # pragma: no cover - in a child process
    with owned.locked(Path(folder), "test"):
        ready.set()
        release.wait(30)


def test_a_second_writer_is_refused_while_the_first_holds_the_folder(tmp_path):
    ctx = mp.get_context("fork")
    ready, release = ctx.Event(), ctx.Event()
    child = ctx.Process(target=_hold, args=(str(tmp_path), ready, release))
    child.start()
    try:
        assert ready.wait(30)
        with pytest.raises(owned.FolderInUse, match=rf"another test \(pid {child.pid}\)"):
            with owned.locked(tmp_path, "test"):
                pass
    finally:
        release.set()
        child.join(30)
    with owned.locked(tmp_path, "test"):  # free again once the first is done
        pass


@pytest.fixture(scope="module")
def one_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    assert train_main([*SMOKE, "--output-dir", str(root), "--run-name", "a"]) == 0
    return root / "a"


def copy_run(run: Path, root: Path) -> Path:
    shutil.copytree(run, root / run.name)
    return root / run.name


def test_overwrite_replaces_only_what_the_run_wrote(one_run, tmp_path):
    folder = copy_run(one_run, tmp_path / "runs")
    (folder / "my_notes.md").write_text("mine")
    args = [*SMOKE, "--output-dir", str(tmp_path / "runs"), "--run-name", "a", "--overwrite"]
    assert train_main(args) == 0
    assert (folder / "my_notes.md").read_text() == "mine" and (folder / "model.zip").is_file()


def test_overwrite_leaves_a_folder_that_is_no_run_alone(tmp_path, capsys):
    folder = tmp_path / "runs" / "src"
    folder.mkdir(parents=True)
    (folder / "main.py").write_text("print('my code')")
    assert train_main([*SMOKE, "--output-dir", str(tmp_path / "runs"), "--run-name", "src",
                       "--overwrite", "true"]) == 2  # fmt: skip
    assert "is not a run of python -m train" in capsys.readouterr().err
    assert (folder / "main.py").is_file()


@pytest.mark.parametrize("where", ["cwd", "parent of cwd", "output-dir", "parent of output-dir"])
def test_a_snapshot_dir_that_holds_the_runs_or_the_cwd_is_refused(where, tmp_path, monkeypatch,
                                                                  capsys):  # fmt: skip
    work = tmp_path / "project"
    (work / "src").mkdir(parents=True)
    (work / "src" / "code.py").write_text("x = 1")
    (work / "runs" / "other").mkdir(parents=True)
    (work / "runs" / "other" / "model.zip").write_text("another run")
    monkeypatch.chdir(work)
    snaps = {"cwd": ".", "parent of cwd": "..", "output-dir": "runs", "parent of output-dir": "."}
    code = train_main([*SMOKE, "--output-dir", "runs", "--run-name", "new", "--snapshot-dir",
                       snaps[where], "--snapshot-freq", "512", "--overwrite", "true"])  # fmt: skip
    assert code == 2
    assert "pass a folder of its own for the snapshots" in capsys.readouterr().err
    assert (work / "src" / "code.py").is_file()
    assert (work / "runs" / "other" / "model.zip").is_file()


def test_overwrite_of_a_snapshot_dir_removes_only_snapshots(tmp_path):
    snaps = tmp_path / "snaps"
    (snaps / "0000000512").mkdir(parents=True)
    (snaps / "0000000512" / "model.zip").write_text("old snapshot")
    (snaps / "README.txt").write_text("mine")
    (snaps / "plots").mkdir()
    args = [*SMOKE, "--output-dir", str(tmp_path / "runs"), "--run-name", "r", "--overwrite",
            "--snapshot-dir", str(snaps), "--snapshot-freq", "512"]  # fmt: skip
    assert train_main(args) == 0
    assert (snaps / "README.txt").read_text() == "mine" and (snaps / "plots").is_dir()
    assert (snaps / "0000000512" / "model.zip").read_bytes() != b"old snapshot"  # a new one


def test_init_from_what_overwrite_would_replace_is_refused(one_run, tmp_path, capsys):
    folder = copy_run(one_run, tmp_path / "runs")
    before = (folder / "model.zip").read_bytes()
    args = [*SMOKE, "--output-dir", str(tmp_path / "runs"), "--run-name", "a", "--overwrite",
            "--init-from", str(folder)]  # fmt: skip
    assert train_main(args) == 2
    assert "lies in what --overwrite would replace" in capsys.readouterr().err
    assert (folder / "model.zip").read_bytes() == before
