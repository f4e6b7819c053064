"""The Gymnasium environments: API checks, determinism, pickling, reward terms, bad input."""

import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import quad_env
from quad_env import OBS, QuadrotorParams, dynamics, rotations
from quad_env.envs.mix import UNPLANNED

IDS = list(quad_env.ENV_IDS)
P = QuadrotorParams()
#: The task mix without its planned flips in these generic tests (they would plan hundreds
#: of durations in the fresh cache; tests/test_mix.py covers them).
KW = {"quad_env/TaskMix-v1": {"weights": dict.fromkeys(UNPLANNED, 1.0)}}


@pytest.mark.parametrize("plant", quad_env.PLANTS)
@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_and_sb3_checkers_pass_without_warnings(env_id, plant):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        kw = KW.get(env_id, {})
        gym_check_env(gym.make(env_id, plant=plant, render_mode="rgb_array", **kw).unwrapped)
        sb3_check_env(gym.make(env_id, plant=plant, **kw), warn=True)
    assert [str(w.message) for w in caught] == []


def rollout(env_id, seed, actions, **kwargs):
    env = gym.make(env_id, **kwargs)
    obs, _ = env.reset(seed=seed)
    traj = [obs]
    for a in actions:
        obs, reward, term, _trunc, info = env.step(a)
        traj.append(obs)
        traj.append(np.array([reward]))
        traj.append(info["state"])
        if term:
            obs, _ = env.reset()
            traj.append(obs)
    return np.concatenate([np.ravel(x) for x in traj])


def test_same_seed_and_actions_give_bit_identical_trajectories():
    actions = np.random.default_rng(0).uniform(-0.2, 0.6, size=(120, 4))
    kw = {"gyro_noise_std": 0.01}
    a = rollout("quad_env/Hover-v1", 7, actions, **kw)
    b = rollout("quad_env/Hover-v1", 7, actions, **kw)
    c = rollout("quad_env/Hover-v1", 8, actions, **kw)
    assert a.tobytes() == b.tobytes()
    assert a.tobytes() != c.tobytes()


WINDY = {
    "params": {"rotor_drag_xy": 1.33e-4, "rotor_drag_z": 9.8e-5},
    "wind": {"speed": (3.0, 5.0), "turbulence": "moderate"},
    "kicks": {"rate": 2.0, "force": 1.0},
    "sensors": {"observation_delay": (0, 2), "action_delay": 1, "attitude_noise": 0.01},
}


@pytest.mark.parametrize("kwargs", [{}, WINDY], ids=["still", "wind-kicks-latency"])
def test_env_pickles_and_continues_identically(kwargs):
    """Also through a reset after the copy: every array the step and the draws write is one
    array in the copy too (no view left pointing into the original's)."""
    env = gym.make("quad_env/Flip-v1", gyro_noise_std=0.02, **kwargs)
    env.reset(seed=3)
    for _ in range(60):
        env.step(np.full(4, 0.4))
    clone = pickle.loads(pickle.dumps(env))
    a = np.array([0.5, 0.5, 0.1, 0.1])
    for episode in range(2):
        for _ in range(20):
            o1, r1, *_ = env.step(a)
            o2, r2, *_ = clone.step(a)
        assert o1.tobytes() == o2.tobytes() and r1 == r2
        env.reset(seed=4 + episode)
        clone.reset(seed=4 + episode)


@pytest.mark.parametrize("env_id", IDS)
def test_reward_is_the_sum_of_its_info_terms(env_id):
    env = gym.make(env_id, **KW.get(env_id, {}))
    env.reset(seed=1)
    rng = np.random.default_rng(2)
    for _ in range(50):
        _, reward, term, _, info = env.step(rng.uniform(-1, 1, 4))
        terms = [info[f"reward_{n}"] for n in quad_env.REWARD_TERMS]
        assert reward == sum(terms)
        if term:
            break


def _same_structure(a, b, where="info"):
    """Minari's ``record_infos`` rule: the same keys, types and array shapes, nested."""
    assert a.keys() == b.keys(), f"{where}: {sorted(set(a) ^ set(b))}"
    for key in a:
        x, y = a[key], b[key]
        assert type(x) is type(y), f"{where}[{key!r}]: {type(x)} vs {type(y)}"
        if isinstance(x, dict):
            _same_structure(x, y, f"{where}[{key!r}]")
        elif isinstance(x, np.ndarray):
            assert (x.shape, x.dtype) == (y.shape, y.dtype), f"{where}[{key!r}]"


@pytest.mark.parametrize("env_id", IDS)
def test_reset_and_step_infos_have_one_structure_for_dataset_recorders(env_id):
    env = gym.make(env_id, randomize={"mass": (0.9, 1.1)})
    _, first = env.reset(seed=3)
    assert all(first["reward_" + name] == 0.0 for name in quad_env.REWARD_TERMS)
    _, _, _, _, info = env.step(env.action_space.sample())
    _same_structure(first, info)
    assert info["vehicle"] == first["vehicle"]  # the episode's vehicle, at every step
    info["vehicle"]["mass"] = -1.0  # a copy: the next step's is its own
    _, _, _, _, later = env.step(env.action_space.sample())
    assert later["vehicle"] == first["vehicle"]


def test_reward_terms_match_their_equation():
    env = gym.make("quad_env/AttitudeTracking-v1")
    env.reset(seed=0)
    a0 = np.full(4, P.hover_action)
    env.step(a0)
    a1 = a0 + np.array([0.1, 0.0, -0.1, 0.2])
    _, _, _, _, info = env.step(a1)
    s, ref = info["state"], info["reference"]
    theta = rotations.geodesic_angle(s[6:10], ref["q"])
    w = quad_env.RewardWeights()
    assert info["reward_attitude"] == pytest.approx(-w.attitude * np.sqrt(theta / np.pi), abs=1e-12)
    rate_err = np.linalg.norm(s[10:13] - ref["omega"])
    assert info["reward_rate"] == pytest.approx(-w.rate * min(rate_err / 5, 1), abs=1e-12)
    z_err = abs(s[2] - ref["z"])
    assert info["reward_altitude"] == pytest.approx(-w.altitude * z_err / 2, abs=1e-12)
    assert info["reward_smoothness"] == pytest.approx(-w.smoothness * 0.06 / 16, rel=1e-9)
    assert info["reward_alive"] == 1.0 and info["reward_crash"] == 0.0


def test_observation_fields_read_by_name_are_the_state():
    env = gym.make("quad_env/Hover-v1")
    obs, info = env.reset(seed=5)
    s = info["state"]
    np.testing.assert_allclose(OBS.get(obs, "q"), s[6:10], atol=1e-7)
    np.testing.assert_allclose(OBS.get(obs, "omega"), s[10:13], atol=1e-6)
    np.testing.assert_allclose(OBS.get(obs, "pos"), s[0:3], atol=1e-6)
    np.testing.assert_allclose(OBS.get(obs, "rotor"), s[13:] / P.omega_max, atol=1e-7)
    d = rotations.quat_mul(rotations.quat_conj(info["reference"]["q"]), s[6:10])
    np.testing.assert_allclose(OBS.get(obs, "rot_err"), rotations.quat_log(d), atol=1e-6)
    np.testing.assert_allclose(OBS.get(obs, "q_ref"), info["reference"]["q"], atol=1e-7)
    assert OBS.get(obs, "z_ref")[0] == pytest.approx(2.5, abs=1e-6)


def test_crash_on_the_ground_terminates_with_penalty():
    env = gym.make("quad_env/Flip-v1")
    env.reset(seed=0)
    for _ in range(300):
        _, _reward, term, _trunc, info = env.step(-np.ones(4))  # rotors off: free fall from 2.5 m
        if term:
            break
    assert term and info["crashed"] and not info["diverged"]
    assert info["reward_crash"] == -100.0
    assert info["t"] == pytest.approx(np.sqrt(2 * 2.5 / 9.81), abs=0.03)


def test_divergence_flag_on_excessive_rate():
    env = gym.make("quad_env/Hover-v1")
    x0 = dynamics.hover_state(P)
    x0[10] = 99.9
    env.reset(seed=0, options={"state": x0})
    obs, _, term, _, info = env.step(np.array([1.0, 1.0, -1.0, -1.0]))
    assert term and info["diverged"]
    assert env.observation_space.contains(obs)


def test_state_round_trips_through_reset_option_and_is_a_copy():
    env = gym.make("quad_env/Hover-v1")
    x0 = dynamics.hover_state(P)
    x0[:3] = [1.0, -2.0, 3.0]
    env.reset(options={"state": x0})
    s = env.unwrapped.state
    np.testing.assert_array_equal(s, x0)
    s[0] = 99.0
    assert env.unwrapped.state[0] == 1.0


def test_time_limits_come_from_registration():
    env = gym.make("quad_env/Flip-v1")
    env.reset(seed=0)
    a = np.full(4, P.hover_action)
    for k in range(300):
        _, _, term, trunc, _ = env.step(a)
        assert not term
        assert trunc == (k == 299)
    assert env.unwrapped.dt == 0.01


def test_render_rgb_array_draws_a_frame():
    env = gym.make("quad_env/Flip-v1", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(80):
        env.step(np.array([0.6, 0.6, 0.2, 0.2]))
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    assert (frame < 250).any(axis=2).mean() > 0.005  # something was drawn
    red = (frame[..., 0] > 180) & (frame[..., 1] < 80)
    assert red.any()  # the body x axis


# -- bad input: one clear error each ----------------------------------------------------
def test_nan_action_raises_and_leaves_state_unchanged():
    env = gym.make("quad_env/Hover-v1")
    env.reset(seed=0)
    before = env.unwrapped.state
    with pytest.raises(ValueError, match=r"NaN or inf.*state is unchanged"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.array([0.0, np.inf, 0.0, 0.0]))
    np.testing.assert_array_equal(env.unwrapped.state, before)


def test_wrong_action_shape_raises():
    env = gym.make("quad_env/Hover-v1").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(4,\)"):
        env.step(np.zeros(3))


def test_unknown_keyword_and_plant_name_raise():
    with pytest.raises(TypeError, match=r"unknown keyword argument\(s\) \['colour'\].*plant"):
        gym.make("quad_env/Flip-v1", colour="red")
    with pytest.raises(
        ValueError, match=r"unknown plant 'real'; valid plants: \['full', 'ideal'\]"
    ):
        gym.make("quad_env/Flip-v1", plant="real")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"physics_substeps": 0}, "physics_substeps must be in"),
        ({"physics_substeps": 2.5}, "physics_substeps must be an integer"),
        ({"gyro_noise_std": -1.0}, r"gyro_noise_std must be a finite number in \[0, 1\]"),
        ({"gyro_noise_std": None}, "gyro_noise_std must be a finite number.*got None"),
        ({"flip_start": "soon"}, "flip_start must be a finite number.*got 'soon'"),
        ({"altitude": None}, "altitude must be a finite number"),
        ({"max_attitude_error": "1"}, "max_attitude_error must be a finite number"),
        ({"params": 3}, "params must be a quad_env.QuadrotorParams.*a dict of its fields"),
        ({"params": "pelican"}, r"unknown vehicle preset 'pelican'; presets: \["),
        ({"params": {"mass": 2.0}}, "cannot hover: its full thrust .* is not above its weight"),
        ({"params": {"size": 2.0}}, r"unknown QuadrotorParams field\(s\) \['size'\]"),
        (
            {"randomize": {"mass": (1.0, 4.0)}},
            "randomize: the heaviest, weakest vehicle of the ranges: this vehicle cannot hover",
        ),
        ({"randomize": {"mass": (1.2, 0.8)}}, r"randomize.mass=\(1.2, 0.8\) is invalid"),
        ({"randomize": {"wind": (0, 1)}}, r"randomize: unknown field\(s\) \['wind'\]"),
        (
            {"reward_weights": {"alive": -1.0}},
            r"RewardWeights.alive must be a finite number in \[0, inf\], got -1.0",
        ),
        ({"axis": "z"}, r"axis must be 'x', 'y' or an angle in degrees"),
        ({"n_flips": 0}, "n_flips must be an integer >= 1"),
        ({"n_flips": 10**6}, "peak rate of .* use at most 8 turns in 1 s"),
        ({"flip_duration": -1.0}, r"flip_duration must be a finite number in \[0.05, 20\] s"),
        ({"flip_duration": (1.0, "x")}, "flip_duration must be a finite number"),
        ({"render_mode": "rgb"}, "unknown render_mode"),
    ],
)
@pytest.mark.filterwarnings("ignore:.*render_mode")
def test_invalid_env_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("quad_env/Flip-v1", **kwargs)


def test_invalid_parameters_through_the_env():
    with pytest.raises(ValueError, match=r"QuadrotorParams\.kt="):
        gym.make("quad_env/Hover-v1", params=QuadrotorParams(kt=-1.0))


@pytest.mark.parametrize(
    ("state", "match"),
    [
        (np.zeros(16), r"must have shape \(17,\)"),
        (np.r_[dynamics.hover_state(P)[:6], [1.0, 0.1, 0.0, 0.0], np.zeros(7)], "unit norm"),
        (np.r_[dynamics.hover_state(P)[:16], np.nan], "must be finite"),
        (np.r_[dynamics.hover_state(P)[:16], 400.0], "rotor speeds"),
    ],
)
def test_bad_state_option_raises(state, match):
    env = gym.make("quad_env/Hover-v1")
    with pytest.raises(ValueError, match=match):
        env.reset(options={"state": state})


@pytest.mark.parametrize(
    ("column", "value", "match"),
    [(6, 0.0, "unit norm"), (13, 400.0, "rotor speeds")],
)
def test_a_bad_state_of_many_sub_envs_is_named_in_one_line(column, value, match):
    """Not 1024 values: the first offending rows, their values and how many there are."""
    n = 1024
    venv = gym.make_vec("quad_env/Hover-v1", num_envs=n, vectorization_mode="vector_entry_point")
    states = np.tile(dynamics.hover_state(P), (n, 1))
    states[2:, column] = value
    with pytest.raises(ValueError, match=match) as err:
        venv.reset(options={"state": states})
    message = str(err.value)
    assert "row 2: " in message and "row 1: " not in message
    assert f"({n - 2} rows in all)" in message
    assert len(message) < 400 and "\n" not in message


def test_unknown_reset_option_raises():
    env = gym.make("quad_env/Flip-v1")
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['speed'\]"):
        env.reset(options={"speed": 1})
    _, info = env.reset(options={"flip_duration": 0.6, "axis": "y"})
    assert info["reference"]["q"][0] == 1.0


def test_max_attitude_error_ends_the_episode_as_lost_track():
    env = gym.make("quad_env/Flip-v1", max_attitude_error=0.3)
    env.reset(seed=0)
    for _ in range(300):
        _, _, term, _, info = env.step(np.full(4, P.hover_action))  # ignores the flip
        if term:
            break
    theta = rotations.geodesic_angle(info["state"][6:10], info["reference"]["q"])
    assert term and info["lost_track"] and not info["crashed"] and theta > 0.3
    assert info["reward_crash"] == -100.0
    with pytest.raises(ValueError, match=r"max_attitude_error must be a finite number in \(0,"):
        gym.make("quad_env/Flip-v1", max_attitude_error=4.0)


def test_step_before_reset_and_after_termination_raise():
    env = quad_env.HoverEnv()
    with pytest.raises(gym.error.ResetNeeded, match=r"call env\.reset"):
        env.step(np.zeros(4))
    env.reset(seed=0, options={"state": dynamics.hover_state(P, 0.05)})
    for _ in range(50):
        _, _, term, _, info = env.step(-np.ones(4))
        if term:
            break
    assert term and info["crashed"]
    with pytest.raises(gym.error.ResetNeeded, match=r"episode has ended \(crashed\)"):
        env.step(np.zeros(4))
    env.reset(seed=0)
    env.step(np.zeros(4))


def test_reference_memory_stays_bounded_without_a_reset():
    env = quad_env.FlipEnv()  # no time limit: the episode goes on past its tabulated horizon
    env.reset(seed=0, options={"state": dynamics.hover_state(P, 90.0)})
    pipe = env.pipeline
    tabulated = pipe._shared_table.shape[0]
    a = np.full(4, P.hover_action)
    for _ in range(3 * 1000 + tabulated):
        _, _, term, _, info = env.step(a)
    assert not term
    assert pipe._shared_table.shape[0] == tabulated and pipe._extra[1].shape[0] == 1000
    # past the table the reference is the task's reference, computed for that step
    t = env.time
    ref = env.task.reference(np.array([t]), env.task_params[None], P)[0]
    np.testing.assert_array_equal(info["reference"]["vector"], ref)


def test_params_and_weights_as_dicts_and_vehicle_info():
    env = gym.make("quad_env/Hover-v1", params={"mass": 0.6}, reward_weights={"crash": 50.0})
    _, info = env.reset(seed=0)
    assert env.unwrapped.params.mass == 0.6 and info["vehicle"]["mass"] == 0.6
    assert env.unwrapped.reward_weights.crash == 50.0
    assert info["vehicle"]["gyro_noise_std"] == 0.0


def test_randomised_vehicle_is_drawn_per_episode_and_reaches_only_the_motion():
    kw = {"randomize": quad_env.VehicleRandomization(mass=(0.8, 1.2), Ix=(0.8, 1.2), kt=(0.9, 1.1))}
    env = gym.make("quad_env/Flip-v1", **kw)
    nominal = gym.make("quad_env/Flip-v1")
    obs0, _ = nominal.reset(seed=0)
    vehicles = []
    for seed in range(4):
        obs, info = env.reset(seed=seed)
        np.testing.assert_array_equal(obs, obs0)  # references and start are the nominal ones
        vehicles.append(info["vehicle"])
        assert env.unwrapped.vehicle.mass == info["vehicle"]["mass"]
    assert len({v["mass"] for v in vehicles}) == 4
    assert all(0.8 * P.mass <= v["mass"] <= 1.2 * P.mass for v in vehicles)
    again = gym.make("quad_env/Flip-v1", **kw)
    assert again.reset(seed=2)[1]["vehicle"] == vehicles[2]  # seeded
    # the torque feed-forward of the flip uses the nominal inertia, whatever the true one
    a = np.full(4, P.hover_action)
    env.reset(seed=1)
    nominal.reset(seed=1)
    for _ in range(80):
        o1, *_ = env.step(a)
        o2, *_ = nominal.step(a)
    np.testing.assert_array_equal(OBS.get(o1, "torque_ref"), OBS.get(o2, "torque_ref"))
    assert np.abs(OBS.get(o1, "torque_ref")).max() > 0


def test_env_pages_follow_gymnasium_section_order():
    order = [
        "Description",
        "Action Space",
        "Observation Space",
        "Rewards",
        "Starting State",
        "Episode End",
        "Arguments",
        "Version History",
    ]
    for cls in (quad_env.FlipEnv, quad_env.HoverEnv, quad_env.AttitudeTrackingEnv):
        doc = cls.__doc__
        positions = [doc.index(f"## {title}") for title in order]
        assert positions == sorted(positions)
        for name in OBS.names:
            assert f"| {name} |" in doc
        assert "lost_track" in doc and "√(θ/π)" in doc


def test_a_tool_that_takes_only_an_id_string_finds_the_envs_by_module_and_id():
    # Gymnasium 1.x reads no entry points: "module:id" imports quad_env first, in a process
    # that never imported it (CleanRL's --env-id, SB3's make_vec_env)
    import subprocess
    import sys

    code = (
        "import gymnasium as gym, sys\n"
        "assert 'quad_env' not in sys.modules\n"
        "from stable_baselines3.common.env_util import make_vec_env\n"
        "env = gym.make('quad_env:quad_env/Hover-v1')\n"
        "venv = make_vec_env('quad_env:quad_env/Flip-v1', n_envs=2)\n"
        "print(env.spec.id, venv.num_envs, venv.reset().shape)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["quad_env/Hover-v1", "2", "(2,", "37)"]


@pytest.mark.parametrize("attitude", ["disc", "uniform"])
@pytest.mark.parametrize("max_tilt", [0.0, 0.4, np.pi])
def test_a_hover_reset_is_the_tilt_after_the_heading_drawn_from_the_generators(attitude, max_tilt):
    """The compiled draw against NumPy's rotation maps from the same uniforms, bit for bit."""
    from quad_env.envs.hover import HoverTask

    task = HoverTask(max_tilt, 2.0, 2.5, None, attitude)
    states, rows = task.sample([np.random.default_rng(s) for s in range(64)], P, {})
    u = np.stack([np.random.default_rng(s).random(6) for s in range(64)])
    yaw = -np.pi + 2 * np.pi * u[:, 0]
    direction = -np.pi + 2 * np.pi * u[:, 1]
    if attitude == "disc":
        tilt = max_tilt * np.sqrt(u[:, 2])
    else:  # libm's acos, as the compiled draw calls it: NumPy's own arccos is another
        # function on some CPUs (its AVX-512 build differs from libm by an ulp in 1 draw of 10)
        tilt = np.array([math.acos(1.0 + (math.cos(max_tilt) - 1.0) * x) for x in u[:, 2]])
    tilt_vec = np.stack([np.cos(direction) * tilt, np.sin(direction) * tilt, 0 * tilt], 1)
    heading = np.stack([0 * yaw, 0 * yaw, yaw], 1)
    want = rotations.quat_mul(rotations.quat_exp(tilt_vec), rotations.quat_exp(heading))
    np.testing.assert_array_equal(states[:, 6:10], want)
    np.testing.assert_array_equal(states[:, 10:13], -2.0 + 4.0 * u[:, 3:6])
    np.testing.assert_array_equal(rows[:, 1], yaw)
    # the body z axis is tilted by θ from the vertical, whatever the heading
    z_axis = rotations.quat_to_matrix(states[:, 6:10])[:, :, 2]
    np.testing.assert_allclose(np.arccos(np.clip(z_axis[:, 2], -1, 1)), tilt, atol=1e-7)
