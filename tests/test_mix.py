"""The task mix (TaskMix-v1) and its new tasks: random sine tracking and reorientation recovery."""

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import quad_env
from quad_env import OBS, QuadrotorParams
from quad_env.envs.mix import DEFAULT_WEIGHTS
from quad_env.planning.planner import simulate, simulate_many
from quad_env.planning.references import reorientation_reference, tracking_reference
from quad_env.sim.rotations import geodesic_angle, quat_conj, quat_exp, quat_mul, rpy_to_quat

P = QuadrotorParams()
#: Cheap mixes for tests: no planning, or three planned durations.
UNPLANNED = {k: w for k, w in DEFAULT_WEIGHTS.items() if not k.startswith("planned")}
COARSE = {"duration_step": 0.5}
REF_Z = quad_env.sim.observation.REF_LAYOUT.slices["z_ref"].start


def body_rates(q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Ω = 2 (q* ⊗ q̇) by central differences."""
    dq = np.gradient(q, t, axis=0)
    return 2.0 * quat_mul(quat_conj(q), dq)[:, 1:]


@given(
    amp=st.lists(st.floats(0.0, 0.7), min_size=3, max_size=3),
    ph=st.lists(st.floats(0.0, 6.28), min_size=3, max_size=3),
    w=st.floats(0.5, 2.0),
)
def test_random_sine_reference_is_the_euler_sines_with_exact_rates(amp, ph, w):
    t = np.linspace(0.0, 3.0, 3001)
    n = t.size
    ref = tracking_reference(
        t, P, np.tile(amp, (n, 1)), np.tile(ph, (n, 1)), np.full((n, 1), w), altitude=2.0
    )
    rpy = np.asarray(amp) * np.sin(w * t[:, None] - np.asarray(ph))
    assert np.allclose(ref[:, 0:4], rpy_to_quat(rpy), atol=1e-12)
    omega = ref[:, 4:7]
    assert np.abs(body_rates(ref[:, 0:4], t) - omega)[2:-2].max() < 1e-4
    assert np.abs(np.gradient(omega, t, axis=0) - ref[:, 7:10])[2:-2].max() < 1e-4


def test_attitude_tracking_defaults_stay_the_papers_test_and_ranges_draw_sines():
    paper = gym.make("quad_env/AttitudeTracking-v1")
    same = gym.make("quad_env/AttitudeTracking-v1", amplitude=(0.5, 0.5), frequency=(1.0, 1.0))
    for env in (paper, same):
        env.reset(seed=0)
    for k in (0, 57, 999):
        assert np.array_equal(paper.unwrapped.reference_at(k), same.unwrapped.reference_at(k))
    sines = gym.make("quad_env/AttitudeTracking-v1", amplitude=(0.1, 0.6), phases="random")
    firsts = set()
    for seed in range(5):
        _, info = sines.reset(seed=seed)
        row = sines.unwrapped.task_params
        assert np.all((row[0:3] >= 0.1) & (row[0:3] <= 0.6)) and row[3] == 1.0
        firsts.add(tuple(np.round(info["reference"]["q"], 9)))
    assert len(firsts) == 5
    with pytest.raises(ValueError, match="phases"):
        gym.make("quad_env/AttitudeTracking-v1", phases="sine")
    with pytest.raises(ValueError, match="amplitude"):
        gym.make("quad_env/AttitudeTracking-v1", amplitude=(0.6, 0.1))


@given(
    rot=st.lists(st.floats(-2.2, 2.2), min_size=3, max_size=3),
    yaw=st.floats(-3.1, 3.1),
    T=st.floats(0.2, 1.5),
)
def test_reorientation_reference_starts_at_the_tilt_ends_level_with_exact_rates(rot, yaw, T):
    t = np.linspace(0.0, T + 0.3, 4001)
    n = t.size
    target = np.tile(quat_exp(np.array([0.0, 0.0, yaw])), (n, 1))
    rotvec = np.tile(rot, (n, 1))
    ref = reorientation_reference(t, P, target, rotvec, T, 2.5)
    start = quat_mul(target[:1], quat_exp(rotvec[:1]))
    assert geodesic_angle(ref[:1, 0:4], start)[0] < 1e-9
    assert np.all(geodesic_angle(ref[t >= T, 0:4], target[t >= T]) < 1e-9)
    omega = ref[:, 4:7]
    assert np.abs(body_rates(ref[:, 0:4], t) - omega)[2:-2].max() < 1e-3 * (1 + np.abs(omega).max())
    # the peak rate of the minimum-jerk turn: 15/8 ‖r‖/T
    assert np.isclose(np.linalg.norm(omega, axis=1).max(), 1.875 * np.linalg.norm(rot) / T, 1e-3)


def test_recovery_from_any_attitude_starts_on_its_reference():
    env = gym.make(
        "quad_env/Hover-v1", max_tilt=np.pi, max_rate=3.0, recovery_time=(0.3, 1.0),
        max_attitude_error=np.pi / 2,
    )  # fmt: skip
    tilts = []
    for seed in range(30):
        obs, _info = env.reset(seed=seed)
        assert np.abs(OBS.get(obs, "rot_err")).max() < 1e-9
        tilts.append(np.degrees(np.arccos(1 - 2 * np.sum(OBS.get(obs, "q")[1:3] ** 2))))
    assert max(tilts) > 150.0  # upside down included
    level = gym.make("quad_env/Hover-v1", max_tilt=1.0)
    obs, _ = level.reset(seed=0)
    assert np.abs(OBS.get(obs, "rot_err")).max() > 0.01  # without: the reference is level
    with pytest.raises(ValueError, match="recovery_time"):
        gym.make("quad_env/Hover-v1", recovery_time=0.0)


def test_simulate_many_is_simulate_of_each():
    rng = np.random.default_rng(0)
    commands = [rng.uniform(0.3, 0.7, size=(n, 4)) for n in (7, 20, 13)]
    for plant in ("full", "rate"):
        many = simulate_many(commands, P, plant)
        for c, sim in zip(commands, many, strict=True):
            one = simulate(c, P, plant)
            for key in one:
                assert np.array_equal(one[key], sim[key]), (plant, key)


def test_mix_draws_tasks_with_their_weights_and_forces_one_by_option():
    weights = {"tracking": 3.0, "hover": 1.0}
    env = gym.make("quad_env/TaskMix-v1", weights=weights)
    task = env.unwrapped.task
    names = []
    for seed in range(400):
        env.reset(seed=seed)
        names.append(task.split(env.unwrapped.task_params)[0])
    share = names.count("tracking") / len(names)
    assert abs(share - 0.75) < 0.08  # binomial sd 0.022
    env.reset(seed=0, options={"task": "hover"})
    assert task.split(env.unwrapped.task_params)[0] == "hover"
    with pytest.raises(ValueError, match="options\\['task'\\]"):
        env.reset(options={"task": "recovery"})
    with pytest.raises(ValueError, match="unknown task"):
        gym.make("quad_env/TaskMix-v1", weights={"flips": 1.0})
    with pytest.raises(ValueError, match="all be zero"):
        gym.make("quad_env/TaskMix-v1", weights={"hover": 0.0})


def test_mix_references_are_those_of_the_single_task_envs():
    env = gym.make("quad_env/TaskMix-v1", weights={**UNPLANNED, "planned-roll": 1.0}, **COARSE)
    env.reset(seed=0, options={"task": "paper-tracking"})
    paper = gym.make("quad_env/AttitudeTracking-v1")
    paper.reset(seed=0)
    for k in (0, 100, 349):
        assert np.array_equal(env.unwrapped.reference_at(k), paper.unwrapped.reference_at(k))
    task = env.unwrapped.task
    for seed in range(6):
        env.reset(seed=seed, options={"task": "planned-roll"})
        _, _, own = task.split(env.unwrapped.task_params)
        flip = gym.make(
            "quad_env/Flip-v1",
            reference="planned",
            flip_duration=float(own[3]),
            max_episode_steps=350,
        )
        flip.reset(seed=0)
        for k in (0, 60, 120, 349):
            assert np.array_equal(env.unwrapped.reference_at(k), flip.unwrapped.reference_at(k))


def test_mix_vector_env_episodes_are_the_single_env_episodes():
    kwargs = {"weights": {**UNPLANNED, "planned-roll": 1.0}, "max_attitude_error": 1.0, **COARSE}
    n, steps = 6, 400
    vec = gym.make_vec(
        "quad_env/TaskMix-v1", num_envs=n, vectorization_mode="vector_entry_point",
        autoreset_mode="SameStep", **kwargs,
    )  # fmt: skip
    singles = [gym.make("quad_env/TaskMix-v1", **kwargs) for _ in range(n)]
    obs, _ = vec.reset(seed=list(range(n)))
    single_obs = [e.reset(seed=i)[0] for i, e in enumerate(singles)]
    assert np.array_equal(obs, np.array(single_obs))
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(steps):
        a = P.hover_action + rng.normal(0.0, 0.05, size=(n, 4))
        obs, reward, _term, _trunc, _ = vec.step(a)
        for i, e in enumerate(singles):
            o, r, te, tr, _ = e.step(a[i])
            if te or tr:
                ends += 1
                o, _ = e.reset()
            assert np.array_equal(obs[i], o) and reward[i] == r
    assert ends >= n  # every sub-env went through an autoreset into a new task


def test_mix_time_limit_must_hold_the_longest_flip():
    with pytest.raises(ValueError, match="max_episode_steps >= 350"):
        gym.make_vec(
            "quad_env/TaskMix-v1", num_envs=2, vectorization_mode="vector_entry_point",
            weights=UNPLANNED, max_episode_steps=100,
        )  # fmt: skip
    assert "quad_env/TaskMix-v1" in quad_env.ENV_IDS


@pytest.mark.parametrize("task", ["tracking", "recovery"])
def test_doing_the_mix_new_tasks_earns_clearly_more_than_hovering(task):
    """Random sines and recovery from any attitude: the model-based controllers earn clearly
    more than holding hover (tracking: every episode, 337.7 against at most 305.5 of 350;
    recovery: on average, 293.7 against at most −29.7: a 0.3 s turn from upside down is
    beyond every controller on a few seeds, and hovering there falls)."""
    import controllers
    from controllers.rollout import rollout

    kw = {"weights": {task: 1.0}}
    env = gym.make("quad_env/TaskMix-v1", **kw)

    def returns(name):
        ctrl = controllers.make(name, env)
        venv = gym.make_vec(
            "quad_env/TaskMix-v1", num_envs=16, vectorization_mode="vector_entry_point", **kw
        )
        return np.array([tr.reward.sum() for tr in rollout(venv, ctrl, range(16))])

    hover = returns("hover").max()
    for name in ("geometric", "pid"):
        doer = returns(name)
        worst = doer.min() if task == "tracking" else doer.mean()
        assert worst - hover > 0.03 * 350, (name, worst, hover)


def test_extra_tasks_draw_any_attitude_and_are_off_by_default():
    from quad_env.envs.mix import EXTRA_TASKS
    from quad_env.sim.rotations import body_z_axis

    assert not set(EXTRA_TASKS) & set(DEFAULT_WEIGHTS)  # the shipped policies' mix unchanged
    env = gym.make("quad_env/TaskMix-v1", weights={"recovery-any": 1.0})
    tilts, rates = [], []
    for seed in range(200):
        _, info = env.reset(seed=seed)
        tilts.append(np.degrees(np.arccos(body_z_axis(info["state"][6:10])[2])))
        rates.append(np.abs(info["state"][10:13]).max())
        # the reference starts at the initial attitude: no error at the reset
        assert geodesic_angle(info["state"][6:10], info["reference"]["q"]) < 1e-9
    assert max(tilts) > 160.0 and 9.0 < max(rates) <= 10.0


@pytest.mark.slow
def test_planned_any_axis_task_draws_every_axis():
    env = gym.make("quad_env/TaskMix-v1", weights={"planned-any-axis": 1.0}, **COARSE)
    axes = set()
    for seed in range(80):
        env.reset(seed=seed)
        axes.add(float(env.unwrapped.task_params[1]))  # the flip's own parameters follow the index
    assert axes == {0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0}


def test_an_altitude_range_flies_each_episode_the_same_task_higher():
    """The plant does not depend on altitude (but for the ground): a lifted episode, flown by
    the same controller, is the episode at the tasks' altitude moved up by its lift."""
    import controllers

    kw = {"weights": {"tumble": 1.0, "paper-flip": 1.0, "tracking": 1.0}}
    low = gym.make("quad_env/TaskMix-v1", **kw)
    high = gym.make("quad_env/TaskMix-v1", altitude=(2.5, 30.0), **kw)
    lifts = []
    for seed in range(6):
        paths = []
        for env in (low, high):
            ctrl = controllers.make("geometric", env)
            obs, info = env.reset(seed=seed)
            ctrl.reset()
            states = [info["state"]]
            for _ in range(150):
                obs, _, term, trunc, info = env.step(ctrl.predict(obs)[0])
                states.append(info["state"])
                assert not (term or trunc)
            paths.append(np.array(states))
        lift = paths[1][0, 2] - 2.5
        assert 0.0 <= lift <= 27.5
        assert high.unwrapped.reference_at(100)[REF_Z] == pytest.approx(
            low.unwrapped.reference_at(100)[REF_Z] + lift, abs=1e-6
        )
        moved = paths[1].copy()
        moved[:, 2] -= lift
        # the float32 observation of a higher altitude is coarser: the paths part by at most
        # 5.4e-7 of a state's scale in 1.5 s
        scale = np.maximum(np.abs(paths[0]).max(axis=0), 1.0)
        assert (np.abs(moved - paths[0]) / scale).max() < 2e-6, seed
        lifts.append(lift)
    assert max(lifts) - min(lifts) > 5.0  # drawn per episode


def test_tumble_starts_anywhere_on_so3_spinning_with_a_level_reference():
    from quad_env.sim.rotations import body_z_axis

    env = gym.make("quad_env/TaskMix-v1", weights={"tumble": 1.0})
    tilts, errors = [], []
    for seed in range(200):
        _, info = env.reset(seed=seed)
        tilts.append(np.degrees(np.arccos(body_z_axis(info["state"][6:10])[2])))
        assert abs(body_z_axis(info["reference"]["q"])[2] - 1.0) < 1e-12  # level at once
        errors.append(np.degrees(geodesic_angle(info["state"][6:10], info["reference"]["q"])))
    # cos(tilt) uniform on [-1, 1]: the mean tilt is 90°, a quarter of the starts beyond 120°
    assert abs(np.mean(tilts) - 90.0) < 8.0 and max(tilts) > 160.0
    assert abs(np.mean(np.array(tilts) > 120.0) - 0.25) < 0.08
    assert np.allclose(tilts, errors, atol=1e-9)  # the error is the tilt: the heading is kept


def test_an_altitude_range_must_lie_above_the_ground():
    with pytest.raises(ValueError, match="above the ground"):
        gym.make("quad_env/TaskMix-v1", altitude=(0.0, 10.0))
    with pytest.raises(ValueError, match="low <= high"):
        gym.make("quad_env/TaskMix-v1", altitude=(10.0, 2.0))


def _durations(draw: str, task: str, episodes: int = 3000, **kw) -> np.ndarray:
    env = gym.make("quad_env/TaskMix-v1", weights={task: 1.0}, duration_draw=draw, **kw)
    out = []
    for seed in range(episodes):
        env.reset(seed=seed)
        out.append(env.unwrapped.task.split(env.unwrapped.task_params)[2][3])
    return np.array(out)


def test_a_rate_draw_is_uniform_in_the_flips_mean_rate():
    """The paper flips' durations T on [0.5, 1.5] s drawn uniformly in 1/T: the mean of 1/T
    is (2 + 2/3)/2 = 4/3 s⁻¹, and P(T < 0.75 s) = (2 − 4/3)/(2 − 2/3) = 1/2 (closed forms);
    the duration draw gives 1/T a mean of ln 3 = 1.0986 s⁻¹ and P = 1/4."""
    rate = _durations("rate", "paper-flip")
    uniform = _durations("duration", "paper-flip")
    assert rate.min() >= 0.5 - 1e-12 and rate.max() <= 1.5 + 1e-12
    se = 0.3 / np.sqrt(rate.size)  # 1/T spans 4/3 ± 2/3: std ≈ 0.38
    assert np.mean(1 / rate) == pytest.approx(4 / 3, abs=4 * se)
    assert np.mean(rate < 0.75) == pytest.approx(0.5, abs=0.04)
    assert np.mean(1 / uniform) == pytest.approx(np.log(3), abs=4 * se)
    assert np.mean(uniform < 0.75) == pytest.approx(0.25, abs=0.04)


def test_a_rate_draw_weights_each_planned_duration_by_one_over_its_square():
    draws = _durations("rate", "planned-roll", duration_step=0.04)
    grid = np.unique(np.round(draws, 6))
    assert grid[0] == pytest.approx(0.41) and grid[-1] == pytest.approx(1.49)
    expected = grid**-2.0 / np.sum(grid**-2.0)
    seen = np.array([np.mean(np.isclose(draws, d)) for d in grid])
    chi2 = draws.size * np.sum((seen - expected) ** 2 / expected)
    assert chi2 < 2.5 * grid.size, (chi2, grid.size)  # the 99.9 % point of χ²(27) is 55
    assert seen[0] / seen[-1] == pytest.approx((1.49 / 0.41) ** 2, rel=0.5)  # 13 : 1


def test_an_unknown_duration_draw_is_refused():
    with pytest.raises(ValueError, match=r"draw must be one of \['duration', 'rate'\]"):
        gym.make("quad_env/TaskMix-v1", duration_draw="speed")
    with pytest.raises(ValueError, match=r"duration_draw must be one of"):  # no flip drawn
        gym.make("quad_env/TaskMix-v1", weights={"hover": 1.0}, duration_draw="speed")
