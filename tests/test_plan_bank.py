"""The shipped plan bank: the default mix makes without a solve, and holds what a solve gives."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import quad_env  # noqa: F401  (registers the ids)
from quad_env import QuadrotorParams, flip_ocp, planner
from quad_env.plan import default_mix_requests
from quad_env.sim.params import TS


@pytest.fixture
def empty_cache(tmp_path, monkeypatch):
    """A new, empty plan cache and a process that has planned nothing yet."""
    monkeypatch.setenv("QUAD_CACHE_DIR", str(tmp_path))
    planner.clear_plans()
    planner._shortest.cache_clear()
    yield tmp_path
    planner.clear_plans()
    planner._shortest.cache_clear()


def no_solve(*args, **kwargs):
    raise AssertionError("the solver ran: the shipped bank should have held this plan")


@pytest.mark.parametrize("plant", ["full", "ideal"])
def test_the_default_mix_makes_and_flies_from_the_shipped_bank_without_a_solve(
    plant, empty_cache, monkeypatch
):
    monkeypatch.setattr(flip_ocp, "solve", no_solve)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the default mix gives no warning either
        env = gym.make("quad_env/TaskMix-v1", plant=plant)
    for name in ("planned-roll", "planned-pitch", "planned-double-roll", "planned-double-pitch"):
        task = env.unwrapped.task
        grid = task.tasks[task.names.index(name)].duration_grid
        assert grid.size > 50  # every period from the shortest plan to 1.5 s, less what has none
        obs, _ = env.reset(seed=1, options={"task": name})
        assert np.isfinite(obs).all()
    assert not any(empty_cache.rglob("*.npz"))  # nothing had to be solved or written


def test_the_bank_knows_which_durations_have_no_plan(empty_cache, monkeypatch):
    monkeypatch.setattr(flip_ocp, "solve", no_solve)
    for plant in ("full", "ideal"):
        for axis, turns, durations in default_mix_requests(plant):
            found = planner.feasible_durations(durations, axis, turns, None, plant, progress=False)
            assert 0.9 * len(durations) <= len(found) <= len(durations), (plant, axis, turns)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("axis", "turns", "duration", "plant"),
    [("x", 1, 0.41, "full"), ("y", 1, 1.0, "full"), ("x", 2, 0.8, "ideal")],
)
def test_a_shipped_plan_is_what_a_fresh_solve_gives(axis, turns, duration, plant, empty_cache):
    params = QuadrotorParams()
    angle = planner._check(axis, turns, plant, planner.OBJECTIVE, params)
    steps = round(duration / TS)
    request = planner.PlanRequest(steps, angle, turns, params, plant)
    key = request.cache_key()
    with np.load(planner.BANK_DIR / f"flip-{key}.npz") as shipped:
        assert str(shipped["key"]) == key
        commands = shipped["commands"]
    fresh, _, _ = planner._solve_commands(request, use_cache=False)
    np.testing.assert_allclose(fresh, commands, atol=1e-6)


def test_every_shipped_policys_task_mix_is_in_the_bank(empty_cache, monkeypatch):
    """Making a shipped policy's training task (its rotor drag, its duration step) solves
    nothing: train.select --task-from, the printed commands and evaluations start at once."""
    import dataclasses
    import json
    from pathlib import Path

    from quad_env.plan import SHIPPED_MIXES

    monkeypatch.setattr(flip_ocp, "solve", no_solve)
    paper = dataclasses.asdict(QuadrotorParams())
    metas = sorted((Path(__file__).parents[1] / "models").glob("*/metadata.json"))
    mixes = [json.loads(m.read_text()) for m in metas]
    mixes = [m for m in mixes if m["env_id"] == "quad_env/TaskMix-v1"]
    assert mixes  # models/ppo_general
    for meta in mixes:
        kwargs = meta["env_kwargs"]
        params = QuadrotorParams().replace(**kwargs.get("params", {}))
        fields = {k: v for k, v in dataclasses.asdict(params).items() if v != paper[k]}
        entry = (fields, kwargs.get("plant", "full"), kwargs.get("duration_step", TS))
        assert any(entry[0] == f and entry[1] == p and np.isclose(entry[2], s)
                   for f, p, s, _ in SHIPPED_MIXES), entry  # fmt: skip
        made = {k: kwargs[k] for k in ("params", "duration_step", "weights") if k in kwargs}
        env = gym.make("quad_env/TaskMix-v1", **made)  # every duration of every planned task
        for task in kwargs.get("weights", {"planned-double-pitch": 1.0}):
            if task.startswith("planned"):
                env.reset(seed=0, options={"task": task})
    assert not any(empty_cache.rglob("*.npz"))


def test_ship_cache_adds_what_the_bank_lacks_without_solve_times(empty_cache, tmp_path):
    from quad_env.infra.cache import write_npz

    bank = tmp_path / "bank"
    plans = empty_cache / "plans"
    plans.mkdir()
    write_npz(plans / "flip-a.npz", {"key": np.array("a"), "solve_time": np.array(2.0)})
    write_npz(plans / "shortest-b.npz", {"key": np.array("b"), "duration": np.array(0.4)})
    written = planner.ship_cache(bank)
    assert sorted(p.name for p in written) == ["flip-a.npz", "shortest-b.npz"]
    with np.load(bank / "flip-a.npz") as f:
        assert str(f["key"]) == "a" and "solve_time" not in f
    assert planner.ship_cache(bank) == []  # already shipped: nothing again
