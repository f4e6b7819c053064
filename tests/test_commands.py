"""Every command the project prints runs: those in the README, the docs, the model cards and
metadata, and the hints the CLIs and error messages give. The quick test checks that each
names a real target or CLI and that its arguments pass the CLI's own checks; the slow one
runs the training, selection and evaluation commands at small budgets."""

import json
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted(ROOT.glob("docs/**/*.md")),
         *sorted(ROOT.glob("models/*/README.md"))]  # fmt: skip
CODE = [
    p for d in ("controllers", "train", "evaluate", "quad_env") for p in (ROOT / d).rglob("*.py")
]
#: Commands of other tools the pages show (set-up steps): not this project's to run.
FOREIGN = ("pip ", "ray ", "git ", "cd ", "export ", "python -m pip", "python -m rl_zoo3")
#: The metadata of a shipped policy records the command it was trained with; a -v0 id there
#: is history (the reward changed in 0.2.0), refused with the id that replaced it.
HISTORY = "--env-id quad_env/Flip-v0"


def _console_lines(text: str) -> list[str]:
    out = []
    for block in re.findall(r"```(?:console|bash|sh|shell)\n(.*?)```", text, re.S):
        block = block.replace("\\\n", " ")
        for line in block.splitlines():
            line = re.sub(r"\s+#.*$", "", line).strip().removeprefix("$ ")
            if line and not line.startswith("#"):
                out.append(line)
    return out


def printed_commands() -> list[tuple[str, str]]:
    """``(where, command)`` of every command the project prints."""
    found = [
        (p.relative_to(ROOT).as_posix(), c) for p in PAGES for c in _console_lines(p.read_text())
    ]
    for meta in sorted(ROOT.glob("models/*/metadata.json")):
        found.append((meta.relative_to(ROOT).as_posix(), json.loads(meta.read_text())["command"]))
    for path in CODE:  # hints in messages and docstrings: `python -m ...` in one string
        for hint in re.findall(r"`(python -m (?:train|evaluate)[^`\"\n]*)`", path.read_text()):
            found.append((path.relative_to(ROOT).as_posix(), hint))
    return found


COMMANDS = printed_commands()
#: Placeholders the pages and hints use, and what stands for them here.
PLACEHOLDERS = {"FOLDER": "models/ppo_flip", "RUN_FOLDER": "models/ppo_flip", "RESULTS": "results",
                "DIR": "results", "K": "8"}  # fmt: skip


def _argv(command: str) -> list[str]:
    words = shlex.split(command)
    return [PLACEHOLDERS.get(w, w) for w in words]


def _make_targets() -> set[str]:
    return set(re.findall(r"^([\w-]+):", (ROOT / "Makefile").read_text(), re.M))


def test_the_pages_and_hints_print_commands():
    assert len(COMMANDS) > 40
    assert any("quad_env/TaskMix-v1" in c for _, c in COMMANDS)  # the shipped policies'


IDS = [f"{where}:{i}" for i, (where, _) in enumerate(COMMANDS)]


def _answers_help(module: str, monkeypatch, capsys) -> int:
    """``python -m module --help``, run in this process: its exit status."""
    import runpy

    from evaluate.__main__ import parse
    from train.config import parse_args

    parsers = {"evaluate": parse, "train": parse_args}  # imported already: no second run
    monkeypatch.setattr(sys, "argv", [module, "--help"])
    try:
        if module in parsers:
            parsers[module](["--help"])
        else:  # run as a fresh __main__, as python -m does (not the module imported already)
            monkeypatch.delitem(sys.modules, module, raising=False)
            runpy.run_module(module, run_name="__main__", alter_sys=False)
    except SystemExit as stop:
        capsys.readouterr()
        return int(stop.code or 0)
    return 0


@pytest.mark.parametrize(("where", "command"), COMMANDS, ids=IDS)
def test_every_printed_command_names_a_real_cli_and_its_arguments_pass_its_checks(
    where, command, monkeypatch, capsys
):
    monkeypatch.chdir(ROOT)  # the pages' paths are the checkout's
    if command.startswith(FOREIGN) or "HEAD_IP" in command:
        return
    argv = _argv(command)
    if argv[0] == "make":
        assert set(argv[1:]) <= _make_targets(), f"{where}: {command}"
        return
    assert argv[:2] == ["python", "-m"], f"{where}: not a command of this project: {command}"
    module, args = argv[2], argv[3:]
    if "--help" in args:  # every module answers it
        assert _answers_help(module, monkeypatch, capsys) == 0, f"{where}: {command}"
        return
    if module == "train":
        from train.config import parse_args
        from train.run import validate

        parsed = parse_args(args)
        if HISTORY in command:  # a shipped model's record of its training: refused, named
            with pytest.raises(ValueError, match="replaced by quad_env/Flip-v1"):
                validate(parsed)
            return
        validate(parsed)
    elif module == "evaluate":
        from evaluate.__main__ import parse

        parse(args)
    else:  # the smaller CLIs: the module is there and answers --help
        assert _answers_help(module, monkeypatch, capsys) == 0, f"{where}: {command}"


# -- the slow half: run them, small budgets ----------------------------------------------------
#: What a small budget replaces (option → value), and what is removed.
SMALL = {"--total-timesteps": "512", "--n-envs": "2", "--eval-freq": "256", "--eval-episodes": "1",
         "--final-episodes": "1", "--checkpoint-freq": "256", "--snapshot-freq": "256",
         "--episodes": "1", "--teacher-steps": "64", "--teacher-epochs": "1"}  # fmt: skip


#: The options a small budget adds to a command that does not give them.
ADDED = {
    "train": [
        "--total-timesteps",
        "--n-envs",
        "--eval-freq",
        "--eval-episodes",
        "--final-episodes",
    ],
    "evaluate": ["--episodes"],
    "train.select": ["--episodes"],
}


def small_budget(argv: list[str]) -> list[str]:
    out = list(argv)
    for i, word in enumerate(out[:-1]):
        if word in SMALL:
            out[i + 1] = SMALL[word]
    for option in ADDED.get(out[2], []):
        if option not in out:
            out += [option, SMALL[option]]
    return out


@pytest.mark.slow
def test_the_printed_training_selection_and_evaluation_commands_run(tmp_path):
    """In a folder of their own holding the shipped models, in the order the pages give."""
    shutil.copytree(
        ROOT / "models", tmp_path / "models", ignore=shutil.ignore_patterns("ppo_general")
    )
    ran = set()
    todo = [c for _, c in COMMANDS if c.startswith("python -m ") and "--help" not in c]
    todo = [c for c in todo if not any(x in c for x in ("HEAD_IP", HISTORY, "FOLDER"))]
    todo = [c for c in todo if not re.search(r"\{[a-z_]+\}", c)]  # a format string's field
    todo = [c for c in todo if len(c.split()) > 3 or c.split()[-1] in ("train", "evaluate")]
    # the shipped policies' commands first: later ones start from (or select) their runs
    todo.sort(key=lambda c: ("--output-dir models" not in c, "train.select" in c))
    for command in todo:
        argv = small_budget(_argv(command))
        if argv[2] == "evaluate" and "--output" in argv:  # each run into a folder of its own
            at = argv.index("--output")
            del argv[at : at + 2]
        key = " ".join(argv)
        if key in ran or argv[2] not in ("train", "train.select", "evaluate"):
            continue
        ran.add(key)
        if argv[2] == "evaluate":
            argv += ["--output", str(tmp_path / f"eval{len(ran)}")]
        if "--output-dir" in argv and Path(argv[argv.index("--output-dir") + 1]).is_absolute():
            argv[argv.index("--output-dir") + 1] = "runs"  # a record's own folder: kept here
        if argv[2] == "train" and "--run-name" not in argv:  # one folder per command
            argv += ["--run-name", f"command{len(ran)}"]
        out = subprocess.run(
            [sys.executable, *argv[1:]], cwd=tmp_path, capture_output=True, text=True, timeout=600
        )
        assert out.returncode == 0, f"{command}\n{out.stderr[-2000:]}"
    assert len(ran) >= 8
