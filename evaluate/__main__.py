"""Entry point of ``python -m evaluate`` / ``quad-evaluate``: compare controllers on scenarios.

With no arguments: every scenario, for the tabulated, geometric and PID controllers and the
shipped PPO policy, on the full plant; a table in the terminal, ``metrics.json``,
``metrics.csv`` and the figures in ``results/``.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

import controllers
import quad_env
from controllers.export import on_the_fly
from controllers.sb3 import TRUST_ENV
from evaluate.metrics import aggregate, verdict
from evaluate.report import write_report
from evaluate.runner import (
    SHIPPED,
    Cell,
    Interrupted,
    Result,
    make_cells,
    one_torch_thread,
    run_cells,
)
from evaluate.scenarios import SCENARIOS
from quad_env.infra.owned import (
    FolderInUse,
    foreign_entries,
    locked,
    owned_entries,
    replace_entries,
)

DEFAULT_CONTROLLERS = ("tabulated", "geometric", "pid", "ppo", "ppo-general", "alone:ppo-student")
#: The most episodes one run flies (each episode's metrics stay in memory).
MAX_EPISODES = 1_000_000

COLUMNS = (
    ("success", "success_rate", "{:.0%}"),
    ("RMS err°", "rms_error_deg_mean", "{:.2f}"),
    ("max err°", "max_error_deg_mean", "{:.1f}"),
    ("final err°", "final_error_deg_mean", "{:.2f}"),
    ("alt. loss m", "altitude_loss_m_mean", "{:.2f}"),
    ("limit loss m", "limit_altitude_loss_m_mean", "{:.2f}"),
    ("flip s", "flip_duration_s_mean", "{:.2f}"),
    ("/limit", "duration_over_limit_mean", "{:.2f}"),
    ("settle s", "settling_time_s_mean", "{:.2f}"),
    ("at limit", "saturation_fraction_mean", "{:.0%}"),
    ("effort T", "control_effort_mean", "{:.2f}"),
    ("µs/step med", "decision_median_us_mean", "{:.0f}"),
    ("µs max", "decision_max_us_mean", "{:.0f}"),
)


#: What each column of the table means (the report's and the docs' legend).
LEGEND: dict[str, str] = {
    "scenario": "the scenario (evaluate/scenarios.py; python -m evaluate --help lists them)",
    "controller": "the controller, built for the scenario's nominal vehicle",
    "success": "episodes with the flip completed (through inverted, every turn), no crash, final "
    "attitude error ≤ 5° and altitude error ≤ 0.5 m; Wilson 95 % interval",
    "RMS err°": "root-mean-square geodesic attitude error over the episode, degrees",
    "max err°": "largest attitude error, degrees",
    "final err°": "attitude error at the last step, degrees",
    "alt. loss m": "deepest point below the start altitude, m",
    "limit loss m": "the least altitude loss physics allows for that flip (– where unknown), m",
    "flip s": "flip duration (for a limit search: the shortest completed on every seed), s",
    "/limit": "flip duration over the physical limit of that flip (the nominal vehicle's, in "
    "still air)",
    "settle s": "time to stay within 2° after the reference stops moving (inf: never), s",
    "at limit": "share of steps with a rotor command at 0 or ω_max",
    "effort T": "mean nominal thrust Σ(ω/ω_max)²",
    "µs/step med": "median decision time per observation of the batch, µs (throughput)",
    "µs max": "largest decision time per observation of the batch, µs",
}

#: Columns shown with their bootstrap 95 % interval of the mean.
WITH_INTERVAL = ("rms_error_deg_mean", "altitude_loss_m_mean")


def shipped(name: str) -> Path | None:
    """The run folder of the shipped policy that ``name`` flies (``alone:`` or not), else None."""
    return SHIPPED.get(name.removeprefix(controllers.ALONE))


def parse(argv: list[str] | None) -> argparse.Namespace:
    valid_ctrl = sorted({*controllers.CONTROLLERS, *SHIPPED})
    p = argparse.ArgumentParser(prog="quad-evaluate", description=__doc__.splitlines()[0])
    p.add_argument(
        "--controllers",
        nargs="+",
        default=None,
        metavar="NAME",
        help=f"controllers: {valid_ctrl}, sb3:PATH, c:DIR (a C export of python -m "
        "controllers.export) or c:NAME (NAME exported for each scenario's vehicle, e.g. "
        "c:pid, c:ppo-general; c:pid-double in double precision); alone:POLICY: a learned "
        "policy (sb3:PATH or shipped) without the delay predictor (default: "
        f"{' '.join(DEFAULT_CONTROLLERS)})",
    )
    p.add_argument(
        "--scenarios",
        nargs="+",
        default=list(SCENARIOS),
        metavar="NAME",
        help=f"scenarios: {list(SCENARIOS)} (default: all)",
    )
    p.add_argument("--plant", default="full", help=f"plant: {list(quad_env.PLANTS)}")
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="episodes (seeds 0..N-1) per scenario (default: the scenario's own)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="parallel processes of the local backend (default: one per core)",
    )
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local: this machine (--workers processes); ray: one Ray task per (scenario, "
        "controller, seed range), on --ray-address / $RAY_ADDRESS or a local Ray",
    )
    p.add_argument("--ray-address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--output", default="results", help="output folder")
    p.add_argument("--markdown", action="store_true", help="print the summary as Markdown")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG and GIF figures")
    p.add_argument(
        "--trust-pickle",
        action="store_true",
        help="let sb3:PATH models unpickle what cannot be read otherwise (a pickled "
        "normalisation, pickled entries the loader does not know); unpickling can run any "
        "code the file holds: only for files you made or trust",
    )
    args = p.parse_args(argv)
    if args.trust_pickle:  # read by controllers.sb3 here, in the workers and in Ray tasks
        os.environ[TRUST_ENV] = "1"
    if args.plant not in quad_env.PLANTS:
        p.error(f"unknown plant {args.plant!r}; valid plants: {list(quad_env.PLANTS)}")
    for s in args.scenarios:
        if s not in SCENARIOS:
            p.error(f"unknown scenario {s!r}; valid scenarios: {list(SCENARIOS)}")
    if args.controllers is None:
        folders = {c: shipped(c) for c in DEFAULT_CONTROLLERS}
        args.controllers = [
            c for c, run in folders.items() if run is None or (run / "model.zip").exists()
        ]
        missing = [c for c in DEFAULT_CONTROLLERS if c not in args.controllers]
        for c in missing:
            print(
                f"note: no shipped model for {c!r} at {folders[c]}; train it with the command "
                "in its model card (README.md there). Running without it.",
                file=sys.stderr,
            )
    for c in args.controllers:
        policy = c
        if c.startswith(controllers.ALONE):
            try:
                policy = controllers.alone_policy(c)
            except ValueError as exc:
                p.error(str(exc))
        if policy.startswith("sb3:"):
            continue
        c = policy  # a shipped policy alone is checked as the policy
        if c.startswith("c:"):
            if on_the_fly(c[2:]) is None:
                _check_export(p, c[2:], args.scenarios)
            continue
        if c not in valid_ctrl:
            p.error(f"unknown controller {c!r}; valid controllers: {valid_ctrl}, sb3:PATH or c:DIR")
        if c in SHIPPED and not (SHIPPED[c] / "model.zip").exists():
            p.error(
                f"no trained model for {c!r} at {SHIPPED[c]}; train one with the command "
                "in its model card (README.md there), or pass sb3:PATH"
            )
    for what in ("controllers", "scenarios"):
        names = getattr(args, what)
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            p.error(f"--{what} names {twice} more than once; name each once")
    if args.episodes is not None and args.episodes < 1:
        p.error("--episodes must be >= 1")
    per = [args.episodes or SCENARIOS[s].episodes for s in args.scenarios]
    if sum(per) * len(args.controllers) > MAX_EPISODES:
        p.error(
            f"this run would fly {sum(per) * len(args.controllers):,} episodes; one run takes "
            f"at most {MAX_EPISODES:,} (every episode's metrics stay in memory): run the sweep "
            "in parts (fewer scenarios or controllers per run)"
        )
    if not args.output.strip():
        p.error("--output must name a folder (it would write into the current one)")
    problem = check_output(Path(args.output))
    if problem:
        p.error(problem)
    cores = os.cpu_count() or 1
    if not 1 <= args.workers <= cores:
        p.error(
            f"--workers must be in [1, {cores}] (this machine's cores; more processes only "
            "compete for them); use --backend ray for more"
        )
    if args.ray_address and args.backend != "ray":
        p.error("--ray-address needs --backend ray")
    if args.backend == "ray":
        try:
            from controllers.distributed import check_reachable, import_ray

            import_ray()
            address = args.ray_address or os.environ.get("RAY_ADDRESS")
            if address:
                check_reachable(address)  # before any episode, not after minutes of waiting
        except (ImportError, ValueError) as exc:
            p.error(str(exc))
    return args


#: The marker's name for what this command wrote (:mod:`quad_env.infra.owned`).
TOOL = "quad-evaluate"
#: What a run of quad-evaluate writes, to recognise a folder written before the marker.
LEGACY_PATTERNS = ("metrics.json", "metrics.csv", "report.html", "*.png", "*.gif")


def earlier_run(folder: Path) -> list[str] | None:
    """The entries of an earlier run of quad-evaluate in ``folder`` (by its marker, or, for a
    folder written before the marker, by its own ``metrics.json``); None if it holds none."""
    entries = owned_entries(folder, TOOL)
    if entries is not None:
        return entries
    try:
        legacy = json.loads((folder / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    command = legacy.get("config", {}).get("command", "") if isinstance(legacy, dict) else ""
    if not (isinstance(command, str) and command.startswith("python -m evaluate")):
        return None  # another tool's metrics.json
    return sorted({p.name for pattern in LEGACY_PATTERNS for p in folder.glob(pattern)})


def check_output(folder: Path) -> str | None:
    """Why ``folder`` cannot take the run's files (checked before any episode runs), or None."""
    if folder.exists() and not folder.is_dir():
        return f"--output {folder} is a file, not a folder"
    here = Path.cwd().resolve()
    if folder.resolve() in (here, *here.parents):
        return f"--output {folder} is the folder you are in (a run replaces its folder)"
    if foreign_entries(folder) and earlier_run(folder) is None:
        return (
            f"--output {folder} holds files that are not an earlier run of quad-evaluate "
            "(a run replaces its own files there); pass a new or empty folder"
        )
    if not folder.exists():  # checked without making it: a refused command leaves nothing
        parent = folder.absolute().parent
        while not parent.exists():
            parent = parent.parent
        if not (parent.is_dir() and os.access(parent, os.W_OK | os.X_OK)):
            return (
                f"--output {folder} cannot be made in {parent} (not writable); pass another folder"
            )
        return None
    try:
        probe = folder / ".quad-evaluate-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        return f"--output {folder} is not writable ({exc.strerror}); pass another folder"
    return None


def strict(value: Any) -> Any:
    """``value`` with every NaN or infinite float replaced by None, for strict JSON."""
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


#: How metrics.json writes what is not a finite number (strict JSON has no NaN or Infinity).
NULL_MEANS = (
    "null: the metric does not apply to the scenario (e.g. flip metrics of a tracking test) "
    "or is unbounded (settling_time_s of an episode that never settled or ended early, "
    "shortest_flip_s when no duration was completed); each summary cell's 'unbounded' lists "
    "its metrics that are +inf"
)


def summarise(results: list[Result]) -> dict[str, dict[str, dict[str, float]]]:
    groups: dict[str, dict[str, list[dict[str, float]]]] = {}
    for r in results:
        groups.setdefault(r.job.scenario, {}).setdefault(r.job.controller, []).append(r.metrics)
    return {s: {c: aggregate(rows) for c, rows in by_c.items()} for s, by_c in groups.items()}


def table_rows(summary: dict[str, dict[str, dict[str, float]]]):
    """The comparison table: its header, its rows of text, and one verdict per scenario."""
    head = [
        "scenario",
        "controller",
        "success [95 % CI]",
        *[c[0] + (" [95 % CI]" if c[1] in WITH_INTERVAL else "") for c in COLUMNS[1:]],
    ]

    def success(agg: dict[str, float]) -> str:
        lo, hi = agg["success_ci_low"], agg["success_ci_high"]
        return f"{agg['success_rate']:.0%} [{lo:.0%}–{hi:.0%}]"

    def cell(key: str, fmt: str, agg: dict[str, float]) -> str:
        if key not in agg or agg[key] != agg[key]:
            return "–"
        text = fmt.format(agg[key])
        base = key.removesuffix("_mean")
        lo, hi = agg.get(f"{base}_ci_low", np.nan), agg.get(f"{base}_ci_high", np.nan)
        if key in WITH_INTERVAL and np.isfinite(lo) and np.isfinite(hi):
            text += f" [{fmt.format(lo)}–{fmt.format(hi)}]"
        return text

    rows = [
        [s, c, success(agg), *[cell(key, fmt, agg) for _, key, fmt in COLUMNS[1:]]]
        for s, by_c in summary.items()
        for c, agg in by_c.items()
    ]
    verdicts = [f"{s}: {verdict(by_c)}" for s, by_c in summary.items() if len(by_c) > 1]
    return head, rows, verdicts


def print_table(summary: dict[str, dict[str, dict[str, float]]], markdown: bool) -> None:
    head, rows, verdicts = table_rows(summary)
    if markdown:
        print("| " + " | ".join(head) + " |")
        print("|" + "|".join("---" for _ in head) + "|")
        for row in rows:
            print("| " + " | ".join(row) + " |")
        print()
        for line in verdicts:
            print(f"- {line}")
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title="controllers × scenarios (mean over episodes)")
    for h in head:
        table.add_column(h, justify="left" if h in ("scenario", "controller") else "right")
    for row in rows:
        table.add_row(*row)
    console = Console()
    if not console.is_terminal or console.width < 150:
        console = Console(width=200)
    console.print(table)
    for line in verdicts:
        console.print(line)


def write_outputs(results: list[Result], summary: dict, folder: Path, config: dict) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    episodes = [
        {
            "controller": r.job.controller,
            "scenario": r.job.scenario,
            "seed": r.job.seed,
            "plant": r.job.plant,
            **r.metrics,
            "success": bool(r.metrics["success"]),
        }
        for r in results
    ]
    episodes = strict(episodes)  # CSV and JSON alike: an empty cell / null where no number
    # which nulls of a cell are +inf ("never settled", "no duration completed"), so that a
    # reader of the file can tell them from the metrics that do not apply
    marked = {
        s: {
            c: {**agg, "unbounded": [k for k, v in agg.items() if v == np.inf]}
            for c, agg in by.items()
        }
        for s, by in summary.items()
    }
    document = {"config": config, "null": NULL_MEANS, "episodes": episodes, "summary": marked}
    (folder / "metrics.json").write_text(json.dumps(strict(document), indent=1, allow_nan=False))
    with open(folder / "metrics.csv", "w", newline="") as fh:
        fields = list(dict.fromkeys(k for ep in episodes for k in ep))
        writer = csv.DictWriter(fh, fieldnames=fields, restval="")
        writer.writeheader()
        writer.writerows(episodes)


def write_plots(results: list[Result], summary: dict, folder: Path, workers: int = 1) -> list[Path]:
    """The comparison chart, and the paper's figures of the first episode of each controller
    (``workers`` processes draw them)."""
    from evaluate import plots

    tasks: list[tuple[Any, Any, str, Path]] = []
    first: dict[tuple[str, str], Result] = {}
    for r in results:
        if r.trajectory is not None:
            first.setdefault((r.job.controller, r.job.scenario), r)
    for (name, scenario), r in first.items():
        label = name.replace("alone:", "alone_").replace("sb3:", "").replace("c:", "c_")
        label = label.replace("/", "_")
        figures: tuple = ()
        if scenario == "paper-tracking":
            figures = (plots.fig5_rpy, plots.fig6_e3)
        if scenario == "paper-flip":
            figures = (
                plots.fig7_roll,
                plots.fig8_rotation,
                plots.fig9_altitude,
                plots.fig10_rotors,
                plots.fig11_inputs,
                plots.flip_gif,
            )
        tasks += [(f, r.trajectory, label, folder) for f in figures]
    paths = [plots.comparison_chart(summary, folder)]
    if workers > 1 and len(tasks) > 1:
        import multiprocessing as mp

        from evaluate.runner import quiet_worker

        with mp.get_context("fork").Pool(workers, initializer=quiet_worker) as pool:
            return paths + pool.map(_draw, tasks)
    return paths + [_draw(t) for t in tasks]


def _draw(task: tuple[Any, Any, str, Path]) -> Path:
    figure, trajectory, label, folder = task
    return figure(trajectory, label, folder)


def _check_export(p: argparse.ArgumentParser, folder: str, scenarios: list[str]) -> None:
    """A ``c:DIR`` controller: a readable export whose vehicle is every scenario's."""
    from controllers.export import read_manifest
    from quad_env.sim.params import coerce_params

    try:
        vehicle = coerce_params(read_manifest(folder)["vehicle"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        p.error(f"c:{folder}: {exc}")
    other = [s for s in scenarios if SCENARIOS[s].vehicle != vehicle]
    if other:
        p.error(
            f"c:{folder} was exported for one nominal vehicle, and {len(other)} of the "
            f"scenarios fly another ({', '.join(other[:4])}{', ...' if len(other) > 4 else ''});"
            " name only the scenarios of its vehicle with --scenarios, or export one per vehicle"
        )


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminated) if main_thread else None
    interrupt = signal.getsignal(signal.SIGINT) if main_thread else None
    try:
        with locked(Path(args.output), "python -m evaluate"):
            return run(args, argv)
    except FolderInUse as exc:
        print(f"quad-evaluate: --output {exc}", file=sys.stderr)
        return 2
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
            signal.signal(signal.SIGINT, interrupt)


def _terminated(signum: int, frame: Any) -> None:
    """SIGTERM (a scheduler's stop, ``kill``) ends the run as Ctrl-C does: the finished cells
    are written, marked incomplete."""
    raise KeyboardInterrupt


def _hold_interrupts() -> None:
    """After the first Ctrl-C (or SIGTERM): what finished is being written, and more of them
    only say so; they no longer interrupt (a write cut short would lose the episodes)."""
    if threading.current_thread() is not threading.main_thread():
        return
    said: list[int] = []

    def again(signum: int, frame: Any) -> None:
        if not said:
            said.append(signum)
            print("quad-evaluate: still writing the episodes that finished; it takes a "
                  "moment (Ctrl-C again does not stop it)", file=sys.stderr)  # fmt: skip

    signal.signal(signal.SIGINT, again)
    signal.signal(signal.SIGTERM, again)


def run(args: argparse.Namespace, argv: list[str] | None) -> int:
    """The run of ``main``, with its output folder locked."""
    one_torch_thread()  # one decision at a time: more torch threads only add overhead
    cells = make_cells(args.controllers, args.scenarios, args.plant, args.episodes)
    total = sum(len(c.seeds) for c in cells)
    from rich.progress import track

    def progress(stream: Any, total: int) -> Any:
        if sys.stderr.isatty():
            return track(stream, total=total, description="episodes", transient=True)
        return piped_progress(stream, total)

    t0 = time.perf_counter()
    complete = True
    try:
        results = run_cells(cells, args.workers, progress, args.backend, args.ray_address)
    except (FileNotFoundError, ValueError) as exc:
        print(f"quad-evaluate: {exc}", file=sys.stderr)
        return 2
    except Interrupted as stop:  # keep the cells whose every episode finished
        _hold_interrupts()
        results, complete = finished_cells(stop.results, cells), False
        print(f"quad-evaluate: interrupted; writing the {len(results)} episodes of the "
              "finished cells as an incomplete run", file=sys.stderr)  # fmt: skip
    folder = Path(args.output)
    config = {
        "controllers": args.controllers,
        "scenarios": args.scenarios,
        "plant": args.plant,
        "episodes": args.episodes,
        "backend": args.backend,
        "command": "python -m evaluate " + " ".join(sys.argv[1:] if argv is None else argv),
        "complete": complete,
    }
    if not results:  # nothing finished: the earlier run stays as it was
        print(f"quad-evaluate: no cell finished; {folder}/ is left as it was", file=sys.stderr)
        return 130
    summary = summarise(results)
    status = 0 if complete else 130
    try:
        with staging(folder) as tmp:  # the finished run replaces the earlier one's files
            paths: list[Path] = []
            if not args.no_plots:
                try:
                    paths = write_plots(results, summary, tmp, args.workers)
                except (KeyboardInterrupt, OSError) as exc:  # the episodes are kept
                    stopped = isinstance(exc, KeyboardInterrupt)
                    if stopped:
                        _hold_interrupts()
                    complete = config["complete"] = complete and not stopped
                    config["figures"] = "interrupted" if stopped else f"not written: {exc}"
                    status = 130 if stopped else 1
                    paths = sorted(tmp.glob("*.png")) + sorted(tmp.glob("*.gif"))
                    print("quad-evaluate: " + ("interrupted while drawing" if stopped else
                          f"could not write the figures ({exc})") + "; writing the episodes "
                          "without the remaining figures", file=sys.stderr)  # fmt: skip
            write_outputs(results, summary, tmp, config)
            head, rows, verdicts = table_rows(summary)
            write_report(head, rows, verdicts, paths, tmp, config, LEGEND)
    except OSError as exc:  # a full disk, a folder gone: nothing half-written is left
        print_table(summary, args.markdown)
        print(f"quad-evaluate: could not write the run into {folder}/ ({exc}); the folder is "
              "left as it was. Free space (or pass another --output) and rerun.",
              file=sys.stderr)  # fmt: skip
        return 1
    print_table(summary, args.markdown)
    if paths:
        print(f"{len(paths)} figures in {folder}/")
    mark = "" if complete else ", INCOMPLETE"
    print(
        f"report.html, metrics.json and metrics.csv in {folder}/ "
        f"({time.perf_counter() - t0:.0f} s, {len(results)} of {total} episodes{mark})"
    )
    return status


def piped_progress(stream: Iterator[Any], total: int, every: float = 0.1) -> Iterator[Any]:
    """``stream``, with a line on stderr at every ``every`` of ``total`` (for a log file or a
    pipe, where a progress bar shows nothing)."""
    t0, next_mark, done = time.perf_counter(), every, 0
    for item in stream:
        done += 1
        if total and done / total >= next_mark - 1e-9:
            print(f"quad-evaluate: {done:,} of {total:,} episodes ({done / total:.0%}, "
                  f"{time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)  # fmt: skip
            while done / total >= next_mark - 1e-9:
                next_mark += every
        yield item


def finished_cells(results: list[Result], cells: list[Cell]) -> list[Result]:
    """The results of the (scenario, controller) cells all of whose episodes finished."""
    wanted: dict[tuple[str, str], int] = {}
    for c in cells:
        key = (c.scenario, c.controller)
        wanted[key] = wanted.get(key, 0) + len(c.seeds)
    done: dict[tuple[str, str], int] = {}
    for r in results:
        key = (r.job.scenario, r.job.controller)
        done[key] = done.get(key, 0) + 1
    return [r for r in results if done[(r.job.scenario, r.job.controller)] == wanted[
        (r.job.scenario, r.job.controller)]]  # fmt: skip


@contextlib.contextmanager
def staging(folder: Path) -> Iterator[Path]:
    """A fresh sibling folder to write the run into; on success its files take the place of
    the earlier run's in ``folder`` (only those: nothing else there is touched); on failure it
    is removed and ``folder`` is left as it was."""
    folder.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    replace_entries(folder, tmp, TOOL, earlier_run(folder) or [])


def cli() -> int:
    """``python -m evaluate`` and ``quad-evaluate``: :func:`main`, then the process exits
    with Ctrl-C ignored (one during its shutdown would print a traceback and no more)."""
    status = main()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return status


if __name__ == "__main__":
    sys.exit(cli())
