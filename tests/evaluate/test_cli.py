"""The evaluate CLI: outputs, honesty about failing controllers, reproducibility, errors."""

import csv
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import controllers
from evaluate.__main__ import main
from evaluate.runner import Cell, run_cell

SMALL = ["--controllers", "geometric", "hover", "--scenarios", "paper-flip", "--episodes", "2"]


@pytest.mark.slow
def test_small_run_writes_json_csv_and_every_plot(tmp_path, capsys):
    assert main([*SMALL, "--output", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "metrics.json").read_text())
    with open(tmp_path / "metrics.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(data["episodes"]) == 4
    for row, ep in zip(rows, data["episodes"], strict=True):
        for key, value in ep.items():
            if isinstance(value, float):
                assert float(row[key]) == pytest.approx(value, rel=1e-12, abs=1e-12), key
            elif value is None:  # not a number (see data["null"]): an empty CSV cell
                assert row[key] == "", key
            else:
                assert row[key] == str(value)
    assert {ep["success"] for ep in data["episodes"]} == {True, False}  # booleans
    hover = [ep for ep in data["episodes"] if ep["controller"] == "hover"]
    assert all(ep["settling_time_s"] is None for ep in hover)  # never settled: null, not 0
    assert "unbounded" in data["null"]
    for name in ("geometric", "hover"):
        for fig in ("fig7_roll", "fig8_flip_axis", "fig9_altitude", "fig10_rotors", "fig11_inputs"):
            assert (tmp_path / f"{name}_{fig}.png").stat().st_size > 5000
        assert (tmp_path / f"{name}_paper_flip.gif").stat().st_size > 5000
    assert (tmp_path / "comparison.png").exists()
    # report.html: offline, and every file it links is in the folder
    from html.parser import HTMLParser

    class Links(HTMLParser):
        found: list[str] = []  # noqa: RUF012

        def handle_starttag(self, tag, attrs):
            self.found += [v for k, v in attrs if k in ("src", "href")]

    page = (tmp_path / "report.html").read_text()
    links = Links()
    links.feed(page)
    assert len(links.found) >= 14 and "comparison.png" in links.found
    assert all("://" not in link and (tmp_path / link).exists() for link in links.found)
    assert "<script" not in page and "100% [34%–100%]" in page
    out = capsys.readouterr().out
    assert "paper-flip" in out and "geometric" in out


def test_constant_action_controller_is_reported_failing(tmp_path):
    main([*SMALL, "--output", str(tmp_path), "--no-plots"])
    summary = json.loads((tmp_path / "metrics.json").read_text())["summary"]
    assert summary["paper-flip"]["hover"]["success_rate"] == 0.0
    assert summary["paper-flip"]["geometric"]["success_rate"] == 1.0


@pytest.mark.slow
def test_same_seeds_give_the_same_metrics():
    a = run_cell(Cell("tabulated", "robust-flip", (3,), "full"))[0].metrics
    b = run_cell(Cell("tabulated", "robust-flip", (3,), "full"))[0].metrics
    for key in a:
        if not key.startswith("decision"):
            assert a[key] == b[key] or (np.isnan(a[key]) and np.isnan(b[key])), key


def test_parallel_workers_give_the_same_metrics(tmp_path):
    main([*SMALL, "--output", str(tmp_path / "one"), "--no-plots", "--workers", "1"])
    main([*SMALL, "--output", str(tmp_path / "two"), "--no-plots", "--workers", "2"])
    one = json.loads((tmp_path / "one" / "metrics.json").read_text())["episodes"]
    two = json.loads((tmp_path / "two" / "metrics.json").read_text())["episodes"]
    for a, b in zip(one, two, strict=True):
        assert {k: v for k, v in a.items() if not k.startswith("decision")} == {
            k: v for k, v in b.items() if not k.startswith("decision")
        }


def test_markdown_summary(tmp_path, capsys):
    main([*SMALL, "--output", str(tmp_path), "--no-plots", "--markdown"])
    out = capsys.readouterr().out
    assert "| scenario | controller | success [95 % CI] |" in out
    assert "| paper-flip | geometric | 100% [34%–100%] |" in out  # Wilson, 2 of 2
    assert "- paper-flip: best geometric (100% [34%–100%]); not separable in success from " in out
    assert "hover, but with a significantly lower RMS error" in out


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--controllers", "lqr"], r"unknown controller 'lqr'; valid controllers: \["),
        (["--scenarios", "loop"], r"unknown scenario 'loop'; valid scenarios: \["),
        (["--plant", "wet"], r"unknown plant 'wet'; valid plants: \['full', 'ideal'\]"),
    ],
)
def test_bad_names_give_one_clear_error(argv, match, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    import re

    assert re.search(match, capsys.readouterr().err)


def test_missing_model_file_says_how_to_train(tmp_path, capsys):
    assert (
        main(
            [
                "--controllers",
                f"sb3:{tmp_path}/nothing",
                "--scenarios",
                "paper-flip",
                "--episodes",
                "1",
                "--no-plots",
                "--output",
                str(tmp_path),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "no trained model" in err and "python -m train" in err


@pytest.mark.slow
def test_limit_flip_bisects_to_a_completed_planned_flip():
    from quad_env.planning.planner import shortest_duration

    results = run_cell(Cell("geometric", "limit-flip", (0, 1, 2), "full"))
    assert len(results) == 3
    for res in results:  # every seed completes the shortest duration found
        assert res.metrics["success"] == 1.0
        assert shortest_duration("x") - 1e-9 <= res.metrics["shortest_flip_s"] <= 1.5
        assert res.metrics["flip_duration_s"] == pytest.approx(res.metrics["shortest_flip_s"])
        assert res.metrics["duration_over_limit"] == pytest.approx(
            res.metrics["flip_duration_s"] / 0.39444
        )


@pytest.mark.slow
def test_limit_flip_on_the_ideal_plant_searches_the_ideal_plants_durations():
    # rotors without lag flip faster than the full plant's shortest plan (0.41 s); the
    # search failed there, planning its trial durations on the full plant
    from evaluate.runner import flip_limit
    from quad_env.planning.planner import shortest_duration

    (res,) = run_cell(Cell("geometric", "limit-flip", (0,), "ideal"))
    limit = flip_limit("x", "ideal")  # instant rotors, ending at rest (the shared table)
    print(f"ideal plant: shortest roll {res.metrics['shortest_flip_s']} s, limit {limit:.4f} s")
    # measured: 0.37 s, 1.03x the limit (the full plant's shortest plan 0.41 s)
    assert res.metrics["success"] == 1.0
    assert limit <= res.metrics["shortest_flip_s"] < shortest_duration("x") - 0.02
    assert res.metrics["duration_over_limit"] == pytest.approx(
        res.metrics["shortest_flip_s"] / limit
    )


def test_strict_json_and_output_checked_before_any_episode(tmp_path, capsys):
    import math

    assert main([*SMALL, "--output", str(tmp_path / "ok"), "--no-plots"]) == 0
    text = (tmp_path / "ok" / "metrics.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    json.loads(text, parse_constant=lambda c: math.nan)  # parses without NaN/Infinity
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    for bad, message in (("", "--output must name a folder"), (str(blocker), "is a file")):
        with pytest.raises(SystemExit):
            main([*SMALL, "--output", bad])
        assert message in capsys.readouterr().err


def test_a_second_run_replaces_the_first_whole_and_an_interrupt_keeps_finished_cells(
    tmp_path, monkeypatch, capsys
):
    import evaluate.__main__ as cli
    from evaluate import runner

    out = tmp_path / "run"
    assert main([*SMALL, "--output", str(out)]) == 0
    assert (out / "geometric_fig7_roll.png").exists()
    assert main([*SMALL, "--output", str(out), "--no-plots"]) == 0
    assert not (out / "geometric_fig7_roll.png").exists()  # no figure of the old run left
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))  # bookkeeping
    assert names == ["metrics.csv", "metrics.json", "report.html"]

    real = runner.run_cell
    calls = []

    def stop_at_second(cell):  # the geometric cell finishes, the hover cell is interrupted
        calls.append(cell)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(cell)

    monkeypatch.setattr(runner, "run_cell", stop_at_second)
    assert cli.main([*SMALL, "--output", str(out), "--no-plots", "--workers", "1"]) == 130
    data = json.loads((out / "metrics.json").read_text())
    assert data["config"]["complete"] is False
    assert {ep["controller"] for ep in data["episodes"]} == {"geometric"}  # hover unfinished
    assert "INCOMPLETE" in capsys.readouterr().out
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    with pytest.raises(SystemExit):
        main([*SMALL, "--output", str(other)])
    assert "not an earlier run" in capsys.readouterr().err and (other / "notes.txt").exists()


@pytest.mark.parametrize("controller", ["tabulated", "geometric", "pid", "ppo"])
def test_batched_episodes_are_the_episodes_flown_one_by_one(controller):
    """A cell's episodes flown together in one vector env, the controller deciding for the
    batch, equal the same seeds flown one at a time in a single env: every logged array
    and every metric but the decision time, bit for bit. The policy network is the one
    exception: torch's matrix products round differently for a batch than for one row, so
    PPO's episodes agree to that rounding (success identical, metrics to 1e-4)."""
    import gymnasium as gym

    from controllers.rollout import rollout
    from evaluate.runner import _controller, episode_result
    from evaluate.scenarios import SCENARIOS

    sc = SCENARIOS["robust-planned-flip"]
    seeds = (4, 5, 6)
    batched = run_cell(Cell(controller, sc.name, seeds, "full"))
    env = gym.make(sc.env_id, max_episode_steps=sc.episode_steps, **sc.env_kwargs)
    ctrl = _controller(controller, "full", sc)
    alone = rollout(env, ctrl, seeds, [sc.initial_state(s) for s in seeds])
    assert batched[0].trajectory is not None
    exact = controller != "ppo"
    if exact:
        np.testing.assert_array_equal(batched[0].trajectory.state, alone[0].state)
    for res, tr in zip(batched, alone, strict=True):
        m = episode_result(sc, "full", tr)
        assert res.metrics["success"] == m["success"]
        for key, value in res.metrics.items():
            if key.startswith("decision") or (np.isnan(value) and np.isnan(m[key])):
                continue
            if exact:
                assert value == m[key], key
            else:
                assert value == pytest.approx(m[key], rel=1e-4, abs=1e-6), key


@pytest.mark.slow
def test_ray_backend_gives_the_local_results(tmp_path):
    """--backend ray (a local Ray on the loopback) returns what the local run returns."""
    pytest.importorskip("ray")
    argv = ["--controllers", "pid", "--scenarios", "paper-flip", "fast-flip", "--episodes", "3"]
    assert main([*argv, "--output", str(tmp_path / "local"), "--no-plots"]) == 0
    assert main([*argv, "--output", str(tmp_path / "ray"), "--no-plots", "--backend", "ray"]) == 0
    local = json.loads((tmp_path / "local" / "metrics.json").read_text())["episodes"]
    remote = json.loads((tmp_path / "ray" / "metrics.json").read_text())["episodes"]
    assert len(local) == len(remote) == 6
    for a, b in zip(local, remote, strict=True):
        assert {k: v for k, v in a.items() if not k.startswith("decision")} == {
            k: v for k, v in b.items() if not k.startswith("decision")
        }


def test_cells_split_seeds_into_batches_but_never_a_duration_search():
    from evaluate.runner import BATCH, make_cells

    cells = make_cells(["pid", "tabulated"], ["robust-flip", "limit-flip"], "full", None)
    robust = [c for c in cells if c.scenario == "robust-flip"]
    assert {len(c.seeds) for c in robust} == {BATCH}
    assert sorted(s for c in robust if c.controller == "pid" for s in c.seeds) == list(range(1000))
    search = [c for c in cells if c.scenario == "limit-flip"]
    assert [len(c.seeds) for c in search] == [100, 100]  # all seeds judged together


def test_rollout_refuses_a_mismatched_batch():
    import gymnasium as gym

    from controllers.rollout import rollout

    venv = gym.make_vec("quad_env/Hover-v1", num_envs=3, vectorization_mode="vector_entry_point")
    ctrl = controllers.make("pid", venv)
    with pytest.raises(ValueError, match="3 sub-envs for 2 seeds"):
        rollout(venv, ctrl, [0, 1])
    with pytest.raises(ValueError, match="one initial state per seed"):
        rollout(venv, ctrl, [0, 1, 2], states=[np.zeros(17)])
    with pytest.raises(ValueError, match="at least one seed"):
        rollout(gym.make("quad_env/Hover-v1"), ctrl, [])


def test_limit_columns_cover_pitch_and_two_turns():
    from evaluate.runner import flip_limit, zero_loss_limit

    assert flip_limit("x", "full") == 0.39444 and flip_limit("x", "ideal") == 0.36063
    assert flip_limit("y", "full") == 0.49041 and flip_limit("y", "ideal") == 0.45868
    assert flip_limit("x", "full", 2) == 0.59085 and flip_limit("y", "full", 2) == 0.73602
    assert np.isnan(flip_limit("y", "ideal", 2)) and np.isnan(flip_limit("x", "full", 3))
    assert zero_loss_limit("x", 1, 1.0) == 0.0 and np.isnan(zero_loss_limit("x", 1, 0.3))
    assert zero_loss_limit("x", 2, 0.6) == 0.0 and np.isnan(zero_loss_limit("y", 1, 1.0))


@pytest.mark.parametrize(
    ("scenario", "spread", "tau", "delay"),
    [("robust-flip", 0.2, (0.01, 0.04), 1), ("robust-wide-flip", 0.4, (0.01, 0.08), 2)],
)
def test_robust_scenarios_draw_the_vehicles_and_latencies_they_describe(
    scenario, spread, tau, delay
):
    """Over 400 seeds the env of a robust scenario draws mass and inertia factors that fill
    1 ± spread, motor time constants that fill the stated range, and every latency from 0 to
    the stated number of steps; the plan and the controllers keep the nominal vehicle."""
    import gymnasium as gym

    from evaluate.scenarios import SCENARIOS
    from quad_env import QuadrotorParams

    sc = SCENARIOS[scenario]
    nominal = sc.vehicle
    assert nominal.mass == QuadrotorParams().mass
    env = gym.make(sc.env_id, **sc.env_kwargs)
    factors, taus, delays = [], [], set()
    for seed in range(400):
        _, info = env.reset(seed=seed)
        v = info["vehicle"]
        factors.append([v[k] / getattr(nominal, k) for k in ("mass", "Ix", "Iy", "Iz")])
        taus.append(v["motor_tau"])
        sensors = env.unwrapped.pipeline.sensors
        delays.add((int(sensors.obs_delay[0]), int(sensors.act_delay[0])))
    factors = np.array(factors)
    assert factors.min() >= 1 - spread - 1e-12 and factors.max() <= 1 + spread + 1e-12
    assert factors.min() < 1 - 0.9 * spread and factors.max() > 1 + 0.9 * spread
    assert tau[0] - 1e-12 <= min(taus) < tau[0] * 1.1 and tau[1] * 0.95 < max(taus) <= tau[1]
    assert delays == {(i, j) for i in range(delay + 1) for j in range(delay + 1)}


def test_generalization_scenarios_draw_what_they_describe():
    """Over 200 seeds: the family spans 30 g to 2.5 kg, the weak rotor 60–100 % of its
    thrust (every rotor), the any-axis flip every 45° axis, the recovery tilts past 160°."""
    import gymnasium as gym

    from evaluate.scenarios import SCENARIOS
    from quad_env.sim import rotations

    def draws(name, key):
        sc = SCENARIOS[name]
        env = gym.make(sc.env_id, **sc.env_kwargs)
        return [key(env, env.reset(seed=seed)[1]) for seed in range(200)]

    masses = draws("family-planned-flip", lambda env, info: info["vehicle"]["mass"])
    assert 0.03 <= min(masses) < 0.04 and 2.0 < max(masses) <= 2.5
    fault = draws("weak-rotor-hover", lambda env, info: info["fault"])
    weak = [(f["rotor"], f["rotor_efficiency"]) for f in fault]
    assert {r for r, _ in weak} == {1, 2, 3, 4}
    assert 0.6 <= min(e for _, e in weak) < 0.62 and 0.98 < max(e for _, e in weak) <= 1.0
    axes = draws("any-axis-planned-flip", lambda env, info: env.unwrapped.task_params[0])
    assert set(axes) == {0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0}
    tilts = draws(
        "recovery-any-attitude",
        lambda env, info: np.degrees(np.arccos(rotations.body_z_axis(info["state"][6:10])[2])),
    )
    assert max(tilts) > 160.0 and SCENARIOS["recovery-any-attitude"].episode_steps == 500
    for name in ("weak-rotor-hover", "recovery-any-attitude"):  # the env draws the start
        assert SCENARIOS[name].initial_state(0) is None


@given(st.integers(0, 130))
@settings(max_examples=60, deadline=None)
def test_the_limit_search_finds_the_shortest_completed_duration(margin):
    # a stand-in for the episodes: every seed completes exactly the durations from the plan's
    # shortest + margin periods on (monotone, as the search assumes); the search must return
    # that duration (or inf beyond 1.5 s) in a few trials: high, low, then an exponential
    # search and a bisection of its last bracket (2 + 2 log2(margin) + 1 at most)
    from evaluate import runner
    from evaluate.runner import Result
    from quad_env import TS
    from quad_env.planning.planner import shortest_duration

    sc = runner.SCENARIOS["limit-flip"]
    low = round(shortest_duration("x") / TS)
    target = low + margin
    trials = []

    def fly(cell, trial):
        steps = round(trial.env_kwargs["flip_duration"] / TS)
        trials.append(steps)
        ok = float(steps >= target)
        return [Result(job, {"success": ok}, None) for job in cell.jobs()]

    cell = Cell("geometric", "limit-flip", (0, 1), "full")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(runner, "fly", fly)
        results = runner.shortest_flip(cell, sc)
    high = round(1.5 / TS)
    if target > high:
        assert trials == [high] and results[0].metrics["shortest_flip_s"] == float("inf")
        return
    assert results[0].metrics["shortest_flip_s"] == pytest.approx(target * TS)
    assert len(trials) <= 3 + 2 * max(1, int(np.ceil(np.log2(max(margin, 1))))) + 1
