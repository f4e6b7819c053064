"""The flip planner: the shared physical limits reproduced, plans the plant flies open loop,
inside the rotor limits, cached and refused clearly, and in closed loop."""

import gymnasium as gym
import numpy as np
import pytest

import controllers
from controllers.rollout import rollout
from quad_env import QuadrotorParams, flip_ocp, plan, planner, rotations
from quad_env.envs.flip import flip_completed, flip_turns
from quad_env.planning.planner import MARGIN, physical_limits, plan_flip, shortest_duration

P = QuadrotorParams()
START = 0.5
FREE_END = flip_ocp.EndConditions(altitude=False, hover_rotors=False)


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    """An empty plan cache, on disk and in the process, and no shipped bank."""
    monkeypatch.setenv("QUAD_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(planner, "BANK_DIR", tmp_path / "no-shipped-bank")
    planner.clear_plans()
    planner._shortest.cache_clear()
    yield tmp_path
    planner.clear_plans()
    planner._shortest.cache_clear()


@pytest.mark.parametrize(
    ("motor", "axis", "turns", "intervals", "key"),
    [
        (True, "roll_x", 1, 100, "motor_lag_0.02s_end_at_rest_s"),
        (False, "roll_x", 1, 100, "instant_rotors_end_at_rest_s"),
        (True, "pitch_y", 1, 100, "motor_lag_0.02s_end_at_rest_s"),
        (True, "roll_x_720", 2, 200, "motor_lag_0.02s_end_at_rest_s"),
    ],
)
@pytest.mark.slow
def test_minimum_time_reproduces_the_independent_physical_limits(
    motor, axis, turns, intervals, key
):
    """shared/limits/flip_limits.md, computed and re-simulated independently."""
    limit = physical_limits()[axis][key]
    angle = np.pi / 2 if axis.startswith("pitch") else 0.0
    sol = flip_ocp.solve(P, motor, angle, turns, "time", 0.0, end=FREE_END, intervals=intervals)
    print(f"{axis} {key}: OCP {sol.duration:.5f} s, table {limit} s")
    assert sol.success
    assert sol.duration == pytest.approx(limit, rel=1e-3)  # achieved ≤ 3e-4


@pytest.mark.parametrize("plant", ["ideal", "full"])
@pytest.mark.parametrize(
    ("axis", "turns", "duration"), [("x", 1, 0.5), ("y", 1, 1.0), ("x", 2, 1.5)]
)
def test_the_plans_own_commands_fly_the_plan_open_loop(plant, axis, turns, duration):
    plan = plan_flip(duration, axis, turns, plant=plant)
    env = gym.make(
        "quad_env/Flip-v1",
        plant=plant,
        axis=axis,
        n_flips=turns,
        flip_duration=duration,
        reference="planned",
        max_episode_steps=400,
    )
    env.reset(seed=0, options={"state": _hover(2.5)})
    worst_q = worst_z = 0.0
    hover = np.full(4, P.hover_omega / P.omega_max)
    start = round(START / 0.01)
    for k in range(start + plan.commands.shape[0] + 20):
        i = k - start
        ratio = plan.commands[i] if 0 <= i < plan.commands.shape[0] else hover
        _, _, term, _, info = env.step(2 * ratio - 1)
        assert not term
        s, ref = info["state"], info["reference"]
        worst_q = max(worst_q, np.degrees(rotations.geodesic_angle(s[6:10], ref["q"])))
        worst_z = max(worst_z, abs(s[2] - ref["z"]))
    print(f"{plant} {axis} {turns}x{duration}: worst {worst_q:.2e} deg, {worst_z:.2e} m")
    assert worst_q < 0.05 and worst_z < 1e-4  # float32 actions, open loop: ≤ 0.015 deg, 3e-5 m


def _hover(z: float) -> np.ndarray:
    from quad_env.sim.dynamics import hover_state

    return hover_state(P, z)


@pytest.mark.parametrize("plant", ["ideal", "full"])
@pytest.mark.parametrize(("axis", "turns"), [("x", 1), ("y", 1), ("x", 2)])
def test_plans_turn_through_inverted_end_at_rest_and_keep_the_margin(plant, axis, turns):
    shortest = shortest_duration(axis, turns, plant=plant)
    for duration in (shortest, round(shortest + 0.1, 2), 1.5):
        plan = plan_flip(duration, axis, turns, plant=plant)
        assert plan.passes_inverted and plan.off_plane < 1e-6
        assert plan.angle[-1] == pytest.approx(2 * np.pi * turns, abs=1e-3)
        for name, err in plan.end_error.items():
            assert abs(err) <= planner.END_TOLERANCE[name], (duration, plan.end_error)
        assert 0.0 <= plan.margin <= MARGIN
        assert plan.commands.min() >= plan.margin - 1e-6
        assert plan.commands.max() <= 1 - plan.margin + 1e-6
        if plant == "full":  # thrust joins hover at both ends (rotors back at hover at T)
            assert plan.thrust[0] == pytest.approx(P.mass * P.g, rel=1e-6)
            assert plan.thrust[-1] == pytest.approx(P.mass * P.g, rel=1e-3)
    assert plan_flip(1.5, axis, turns, plant=plant).margin == MARGIN


def test_a_diagonal_axis_flips_in_its_plane():
    plan = plan_flip(1.0, 45.0, 1, plant="full")
    print(f"45° flip: off-plane {np.degrees(plan.off_plane):.4f}°, end {plan.end_error}")
    assert plan.passes_inverted
    assert plan.off_plane < np.radians(0.05)  # achieved 0.001°
    for name, err in plan.end_error.items():
        assert abs(err) <= planner.END_TOLERANCE[name]


@pytest.mark.parametrize("plant", ["ideal", "full"])
def test_altitude_objectives_stay_on_the_right_side_of_physics(plant):
    """The smallest band of a 1 s roll that ends at rest is 0.025 m over the whole rotor
    range (shared limits): no plan can have less. Zero loss is reachable from 0.3607 s on, so
    the loss objective must find nearly none."""
    physics = physical_limits()["roll_smallest_altitude_band_end_at_rest_m"]["1.0"]
    for objective in ("band", "loss"):
        plan = plan_flip(1.0, "x", 1, plant=plant, objective=objective)
        print(
            f"1 s roll, {plant}, {objective}: band {plan.altitude_band:.4f} m, loss "
            f"{plan.altitude_loss:.4f} m (physics: band ≥ {physics}, loss ≥ 0)"
        )
        assert plan.altitude_band >= physics - 1e-3
        if objective == "loss":
            assert plan.altitude_loss <= 1e-3  # achieved 0


def test_shortest_duration_is_near_the_physical_limit_and_refused_below():
    limit = physical_limits()["roll_x"]["motor_lag_0.02s_end_at_rest_s"]
    shortest = shortest_duration("x", 1, plant="full")
    # rotors back at hover at T cost 1.2 % (shared limits), commands held for whole periods
    # up to one more period, and rounding up another
    assert limit < shortest <= limit * 1.012 + 0.02
    with pytest.raises(ValueError, match=rf"needs flip_duration >= {shortest:.2f} s"):
        plan_flip(round(shortest - 0.01, 2), "x")
    with pytest.raises(ValueError, match="needs flip_duration"):
        gym.make("quad_env/Flip-v1", reference="planned", flip_duration=0.2)
    with pytest.raises(ValueError, match=r"whole number of control periods .* use 0\.50"):
        plan_flip(0.5037, "x")
    with pytest.raises(ValueError, match="axis must be 'x', 'y' or an angle"):
        plan_flip(1.0, "z")
    with pytest.raises(ValueError, match=r"plant must be one of \['full', 'ideal'\]"):
        plan_flip(1.0, "x", plant="quick")
    with pytest.raises(ValueError, match=r"reference must be one of \['paper', 'planned'\]"):
        gym.make("quad_env/Flip-v1", reference="optimal")


@pytest.mark.slow
def test_cache_is_keyed_checked_and_rebuilt_when_corrupt(fresh_cache):
    first = plan_flip(0.6, "x", 1, plant="ideal")
    files = sorted((fresh_cache / "plans").glob("flip-*.npz"))
    assert len(files) == 1
    plan_flip(0.6, "x", 1, plant="full")  # another plant, another plan
    plan_flip(0.6, "x", 1, P.replace(mass=0.6), plant="ideal")  # another vehicle
    assert len(list((fresh_cache / "plans").glob("flip-*.npz"))) == 3
    files[0].write_bytes(b"not a plan")
    planner.clear_plans()
    with pytest.warns(UserWarning, match="unusable"):
        again = plan_flip(0.6, "x", 1, plant="ideal")
    np.testing.assert_allclose(again.commands, first.commands, atol=1e-6)
    # a cached plan that no longer ends at rest (edited commands) is solved again
    with np.load(files[0]) as f:
        arrays = dict(f)
    arrays["commands"] = np.full_like(arrays["commands"], 0.5)
    planner.write_npz(files[0], arrays)
    planner.clear_plans()
    fixed = plan_flip(0.6, "x", 1, plant="ideal")
    np.testing.assert_allclose(fixed.commands, first.commands, atol=1e-6)


def test_a_duration_range_draws_only_planned_durations():
    env = gym.make(
        "quad_env/Flip-v1",
        reference="planned",
        flip_duration=(0.595, 0.65),  # the range need not start on a period
        max_episode_steps=300,
    )
    drawn = set()
    for seed in range(30):
        env.reset(seed=seed)
        drawn.add(round(float(env.unwrapped.task_params[3]), 6))
    assert drawn <= {0.6, 0.61, 0.62, 0.63, 0.64, 0.65} and len(drawn) >= 4


def test_a_duration_range_steps_and_leaves_out_what_the_solver_cannot_plan(monkeypatch):
    """``duration_step`` spaces the planned durations; one the solver finds infeasible is
    left out of the draw with a warning (and not solved again), the rest still fly."""
    solve = planner._solve_commands

    def failing(request, *args, **kwargs):
        if request.steps == 64:
            raise planner.InfeasiblePlan("no 0.64 s plan (test)")
        return solve(request, *args, **kwargs)

    planner.clear_plans()
    monkeypatch.setattr(planner, "_solve_commands", failing)
    monkeypatch.setattr(planner, "_known", lambda name: False)  # every request reaches the solver
    kwargs = {"reference": "planned", "flip_duration": (0.6, 0.68), "duration_step": 0.02}
    with pytest.warns(UserWarning, match=r"no plan for the flip durations \[0.64\] s"):
        env = gym.make("quad_env/Flip-v1", **kwargs)
    assert np.allclose(env.unwrapped.task.duration_grid, [0.6, 0.62, 0.66, 0.68])
    drawn = set()
    for seed in range(30):
        env.reset(seed=seed)
        drawn.add(round(float(env.unwrapped.task_params[3]), 6))
    assert drawn == {0.6, 0.62, 0.66, 0.68}
    with pytest.raises(planner.InfeasiblePlan, match=r"0\.64"):
        plan_flip(0.64)
    with pytest.raises(ValueError, match="duration step"):
        gym.make("quad_env/Flip-v1", **{**kwargs, "duration_step": 0.015})
    planner.clear_plans()


def test_physical_limit_table_is_the_shared_one():
    limits = physical_limits()
    assert limits["roll_x"]["motor_lag_0.02s_end_at_rest_s"] == 0.39444
    assert limits["roll_x"]["instant_rotors_end_at_rest_s"] == 0.36063
    assert limits["pitch_y"]["motor_lag_0.02s_end_at_rest_s"] == 0.49041
    assert limits["roll_x_720"]["motor_lag_0.02s_end_at_rest_s"] == 0.59085
    assert limits["pitch_y_720"]["motor_lag_0.02s_end_at_rest_s"] == 0.73602
    torque = 2 * P.kt * P.L * P.omega_max**2
    bang_bang = 2 * np.sqrt(2 * np.pi * P.Ix / torque)  # the closed form quoted with the table
    assert limits["roll_x"]["bang_bang_closed_form_s"] == pytest.approx(bang_bang, abs=1e-6)


@pytest.mark.parametrize(("duration", "max_loss"), [(1.0, 0.02), (0.5, 0.02), (0.41, 0.08)])
def test_tabulated_planned_roll_flip_loses_little_altitude_on_the_full_plant(duration, max_loss):
    env = gym.make("quad_env/Flip-v1", plant="full", flip_duration=duration, reference="planned")
    ctrl = controllers.make("tabulated", env, progress=False)
    (tr,) = rollout(env, ctrl, [0])
    loss = 2.5 - tr.state[:, 2].min()
    print(f"planned {duration} s roll flip, tabulated, full plant: altitude loss {loss:.3f} m")
    assert not tr.failed and flip_completed(tr.state[:, 6:10], "x", 1)
    assert loss <= max_loss  # achieved 0.000, 0.000 and 0.022 m


@pytest.mark.parametrize("reference", ["paper", "planned"])
def test_the_env_flips_about_a_diagonal_axis(reference):
    kwargs = {"axis": 45.0, "reference": reference}
    if reference == "paper":
        kwargs["flip_duration"] = 1.0
    env = gym.make("quad_env/Flip-v1", **kwargs)
    ctrl = controllers.make("geometric", env)
    (tr,) = rollout(env, ctrl, [0])
    q = tr.state[:, 6:10]
    assert not tr.failed and flip_completed(q, 45.0, 1)
    # the reference itself turns about (1, 1, 0)/√2: its vector part stays on that axis
    # (exactly for the paper's; the plan's re-simulation within 0.001°)
    vec = tr.q_ref[:, 1:4]
    assert np.abs(vec[:, 0] - vec[:, 1]).max() < 1e-4 and np.abs(vec[:, 2]).max() < 1e-4


def test_flip_turns_counts_about_any_axis():
    angles = np.linspace(0, 4 * np.pi, 200)
    for deg in (0.0, 30.0, 90.0, 135.0):
        n = np.array([np.cos(np.radians(deg)), np.sin(np.radians(deg)), 0.0])
        quats = np.concatenate([np.cos(angles / 2)[:, None], np.sin(angles / 2)[:, None] * n], 1)
        assert flip_turns(quats, deg) == pytest.approx(2.0, abs=1e-9)
        assert flip_turns(quats, deg + 180.0) == pytest.approx(-2.0, abs=1e-9)
    assert flip_turns(quats, "y") == pytest.approx(flip_turns(quats, 90.0))


def test_planner_cli_prints_the_plan_and_refuses_bad_input(capsys):
    assert plan.main(["--duration", "0.6", "--plant", "ideal"]) == 0
    out = capsys.readouterr().out
    assert "shortest planned flip" in out and "0.60" in out
    assert plan.main(["--duration", "0.2"]) == 2
    assert "needs flip_duration" in capsys.readouterr().err
    assert plan.main(["--axis", "q"]) == 2
    assert "axis must be 'x', 'y' or an angle" in capsys.readouterr().err


def test_a_duration_without_a_plan_is_cached_as_such_and_never_solved_again(
    fresh_cache, monkeypatch
):
    calls = []
    real = flip_ocp.solve

    def infeasible_at_64(*args, **kwargs):
        duration = args[6] if len(args) > 6 else kwargs.get("duration")
        steps = round(duration / 0.01) if duration else None  # None: the shortest's solve
        calls.append(steps)
        if steps == 64:
            raise planner.InfeasiblePlan("no 0.64 s plan (test)")
        return real(*args, **kwargs)

    monkeypatch.setattr(flip_ocp, "solve", infeasible_at_64)
    found = planner.feasible_durations([0.62, 0.64, 0.66], "x", 1, None, "ideal", progress=False)
    assert found == [0.62, 0.66] and calls.count(64) == 1
    planner.clear_plans()  # a new process: only the disk remembers
    again = planner.feasible_durations([0.62, 0.64, 0.66], "x", 1, None, "ideal", progress=False)
    assert again == [0.62, 0.66] and calls.count(64) == 1  # read, not solved


def test_a_vehicle_that_cannot_hover_is_refused_before_anything_is_solved(monkeypatch):
    weak = QuadrotorParams(omega_max=100.0)  # full thrust 0.92 N under a weight of 4.96 N

    def no_solve(*args, **kwargs):
        raise AssertionError("the planner solved a problem for a vehicle that cannot hover")

    monkeypatch.setattr(planner, "_shortest", no_solve)
    monkeypatch.setattr(planner, "_solve_plan", no_solve)
    for ask in (
        lambda: plan_flip(1.0, "x", 1, weak),
        lambda: shortest_duration("y", 1, weak),
        lambda: planner.feasible_durations(np.array([0.8, 1.0]), "x", 1, weak),
        lambda: gym.make("quad_env/Flip-v1", reference="planned", params=weak),
    ):
        with pytest.raises(ValueError, match=r"cannot hover: its full thrust .* 0.92 N"):
            ask()
