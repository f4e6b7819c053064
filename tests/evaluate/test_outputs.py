"""python -m evaluate never loses work: only its own files are replaced, one run at a time."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest

import evaluate.__main__ as cli
from evaluate import runner
from quad_env import owned

SMALL = ["--controllers", "geometric", "--scenarios", "paper-flip", "--episodes", "2"]


def listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name not in owned.BOOKKEEPING)


def test_another_tools_metrics_json_is_not_taken_for_an_earlier_run(tmp_path, capsys):
    folder = tmp_path / "theirs"
    folder.mkdir()
    (folder / "metrics.json").write_text(json.dumps({"accuracy": 0.9}))
    (folder / "model.ckpt").write_text("weights")
    with pytest.raises(SystemExit):
        cli.main([*SMALL, "--output", str(folder)])
    assert "not an earlier run of quad-evaluate" in capsys.readouterr().err
    assert listing(folder) == ["metrics.json", "model.ckpt"]
    assert json.loads((folder / "metrics.json").read_text()) == {"accuracy": 0.9}


def test_a_new_run_replaces_the_earlier_runs_files_and_nothing_else(tmp_path):
    out = tmp_path / "run"
    assert cli.main([*SMALL, "--output", str(out)]) == 0
    assert "geometric_fig7_roll.png" in listing(out)
    (out / "my_notes.txt").write_text("keep me")
    assert cli.main([*SMALL, "--output", str(out), "--no-plots"]) == 0
    # the earlier run's figures are gone, the user's notes stay
    assert listing(out) == ["metrics.csv", "metrics.json", "my_notes.txt", "report.html"]
    assert owned.owned_entries(out, cli.TOOL) == ["metrics.csv", "metrics.json", "report.html"]


def test_a_second_evaluate_into_the_same_folder_stops_at_once(tmp_path, capsys):
    out = tmp_path / "run"
    with owned.locked(out, "python -m evaluate"):  # a first run holds the folder (flock)
        assert cli.main([*SMALL, "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"being written by another python -m evaluate (pid {os.getpid()})" in err
    assert listing(out) == []  # the second wrote nothing


def test_ctrl_c_before_any_cell_finished_keeps_the_earlier_run(tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    assert cli.main([*SMALL, "--output", str(out), "--no-plots"]) == 0
    before = {name: (out / name).read_bytes() for name in listing(out)}

    def interrupted(cell):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "run_cell", interrupted)
    assert cli.main([*SMALL, "--output", str(out), "--workers", "1"]) == 130
    assert "left as it was" in capsys.readouterr().err
    assert {name: (out / name).read_bytes() for name in listing(out)} == before


def test_ctrl_c_while_drawing_keeps_every_finished_episode(tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"

    def drawing_interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "write_plots", drawing_interrupted)
    assert cli.main([*SMALL, "--output", str(out), "--workers", "1"]) == 130
    data = json.loads((out / "metrics.json").read_text())
    assert data["config"]["complete"] is False and data["config"]["figures"] == "interrupted"
    assert len(data["episodes"]) == 2  # both episodes kept
    assert "interrupted while drawing" in capsys.readouterr().err


def test_sigterm_ends_a_run_as_ctrl_c_does(tmp_path, monkeypatch):
    import signal

    out = tmp_path / "run"
    real = runner.run_cell
    calls = []

    def terminated_at_second(cell):  # SIGTERM arrives while the second cell runs
        calls.append(signal.getsignal(signal.SIGTERM))
        if len(calls) == 2:
            signal.raise_signal(signal.SIGTERM)
        return real(cell)

    monkeypatch.setattr(runner, "run_cell", terminated_at_second)
    args = ["--controllers", "geometric", "hover", "--scenarios", "paper-flip", "--episodes", "2"]
    assert cli.main([*args, "--output", str(out), "--no-plots", "--workers", "1"]) == 130
    data = json.loads((out / "metrics.json").read_text())
    assert data["config"]["complete"] is False
    assert {ep["controller"] for ep in data["episodes"]} == {"geometric"}
    assert signal.getsignal(signal.SIGTERM) is not cli._terminated  # restored after the run


def test_progress_is_a_line_per_tenth_when_output_is_piped(capsys):
    assert list(cli.piped_progress(iter(range(20)), 20)) == list(range(20))
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 10 and lines[0].startswith("quad-evaluate: 2 of 20 episodes (10%")
    assert "20 of 20 episodes (100%" in lines[-1]


def test_the_report_explains_every_column(tmp_path):
    out = tmp_path / "run"
    assert cli.main([*SMALL, "--output", str(out), "--no-plots"]) == 0
    report = (out / "report.html").read_text()
    for column in cli.LEGEND:
        assert f"<dt>{column}</dt>" in report.replace("&#x27;", "'"), column


def test_a_full_disk_while_drawing_keeps_the_episodes(tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cli, "write_plots", disk_full)
    assert cli.main([*SMALL, "--output", str(out), "--workers", "1"]) == 1
    assert "could not write the figures" in capsys.readouterr().err
    data = json.loads((out / "metrics.json").read_text())
    assert data["config"]["figures"].startswith("not written") and len(data["episodes"]) == 2


def test_a_run_that_cannot_be_written_leaves_the_earlier_one(tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    assert cli.main([*SMALL, "--output", str(out), "--no-plots"]) == 0
    before = (out / "metrics.json").read_bytes()

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cli, "write_outputs", disk_full)
    assert cli.main([*SMALL, "--output", str(out), "--no-plots"]) == 1
    assert "the folder is left as it was" in capsys.readouterr().err
    assert (out / "metrics.json").read_bytes() == before
    assert not list(tmp_path.glob(".run.*"))  # no staging folder left behind


@pytest.mark.slow
def test_ctrl_c_twice_to_the_process_group_with_workers_ends_cleanly(tmp_path, terminal_signals):
    """A terminal's Ctrl-C reaches every process of the group: the workers ignore it, the
    main process writes the finished cells, and a second one neither stops that nor prints
    a traceback (nor hangs the pool of the figures)."""
    import os
    import subprocess
    import sys
    import threading
    import time

    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "evaluate", "--controllers", "geometric", "pid", "--scenarios",
         "paper-flip", "robust-flip", "--episodes", "1500", "--workers", "2", "--output",
         str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=terminal_signals,
    )  # fmt: skip
    # 6,000 episodes: seconds of work left after the first interrupt (2,400 fly in about 3 s)
    lines: list[str] = []
    printed: list[str] = []
    readers = [  # each pipe read to its end by its own thread: every line is kept
        threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True),
        threading.Thread(target=lambda: printed.extend(proc.stdout), daemon=True),
    ]
    for reader in readers:
        reader.start()
    deadline = time.time() + 120
    while not any("(50%" in line for line in lines) and time.time() < deadline:
        time.sleep(0.05)  # half the episodes flown: most likely a cell or two finished
    os.killpg(proc.pid, signal.SIGINT)
    time.sleep(0.3)
    os.killpg(proc.pid, signal.SIGINT)
    proc.wait(timeout=120)
    for reader in readers:
        reader.join(timeout=10)
    err, stdout = "".join(lines), "".join(printed)
    assert proc.returncode == 130, f"SIGINT here: {signal.getsignal(signal.SIGINT)!r}\n{err}"
    assert "Traceback" not in err and "Process ForkPoolWorker" not in err, err
    if "no cell finished" in err:  # the interrupt came before any cell was whole
        assert not out.exists() or not (out / "metrics.json").exists()
    else:
        assert "INCOMPLETE" in stdout
        assert json.loads((out / "metrics.json").read_text())["config"]["complete"] is False


def test_checking_the_arguments_makes_no_folder(tmp_path):
    """``parse`` checks that ``--output`` can be written without making it: a command that
    is refused (or only checked, as the docs' commands are in the tests) leaves nothing."""
    target = tmp_path / "new" / "run"
    cli.parse(["--output", str(target)])
    assert not (tmp_path / "new").exists()
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):  # root writes anywhere: nothing to refuse
            pytest.skip("this user can write into a read-only folder")
        with pytest.raises(SystemExit):
            cli.parse(["--output", str(locked / "run")])
    finally:
        locked.chmod(0o700)
