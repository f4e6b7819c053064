"""The native vector env: exactly what SyncVectorEnv returns, in every autoreset mode; errors."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode

import quad_env
from quad_env import QuadrotorParams
from quad_env.envs.mix import UNPLANNED

P = QuadrotorParams()
#: The task mix without its planned flips in these generic tests (they would plan hundreds
#: of durations in the fresh cache; tests/test_mix.py covers them).
KW = {"quad_env/TaskMix-v1": {"weights": dict.fromkeys(UNPLANNED, 1.0)}}
RANDOMIZE = {
    "mass": (0.8, 1.2),
    "Ix": (0.8, 1.2),
    "motor_tau": (0.5, 2.0),
    "gyro_noise_std": (0.0, 0.03),
}


def make_vec(env_id, n, **kwargs):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def assert_same(a, b, where="info"):
    """Equal values, dtypes, shapes and keys, recursively (object arrays element by element)."""
    if isinstance(a, dict):
        assert isinstance(b, dict), where
        assert sorted(a) == sorted(b), f"{where}: keys {sorted(a)} != {sorted(b)}"
        for key in a:
            assert_same(a[key], b[key], f"{where}[{key!r}]")
        return
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape, (
        f"{where}: {a.dtype}{a.shape} != {b.dtype}{b.shape}"
    )
    if a.dtype == object:
        for x, y in zip(a, b, strict=True):
            assert (x is None) == (y is None), where
            if x is not None:
                assert_same(x, y, where)
    else:
        np.testing.assert_array_equal(a, b, err_msg=where)


CASES = [
    ("quad_env/Hover-v1", {"gyro_noise_std": 0.02, "max_episode_steps": 70}),
    ("quad_env/Hover-v1", {"randomize": RANDOMIZE, "max_attitude_error": 1.0}),
    (
        "quad_env/Flip-v1",
        {
            "axis": "random",
            "flip_duration": (0.6, 1.2),
            "randomize": RANDOMIZE,
            "max_episode_steps": 180,
        },
    ),
    (
        "quad_env/AttitudeTracking-v1",
        {"plant": "ideal", "gyro_noise_std": 0.01, "max_episode_steps": 70},
    ),
    (
        "quad_env/Hover-v1",
        {
            "params": "crazyflie",
            "wind": {"speed": (0.0, 4.0), "turbulence": "moderate", "torque_arm": 0.01},
            "kicks": {"rate": 3.0, "force": 0.05, "torque": 2e-5, "duration": 0.03},
            "sensors": {
                "attitude_noise": 0.01,
                "observation_delay": (0, 2),
                "action_delay": (0, 1),
            },
            "randomize": {"mass": (0.9, 1.1)},
        },
    ),
    (
        "quad_env/Hover-v1",
        {
            "randomize": {"family": {"mass": (0.05, 2.0)}},
            "faults": {
                "rotor_loss": (0.0, 0.4),
                "battery_sag": (0.0, 0.2),
                "payload": (0.0, 0.4),
                "payload_time": (0.0, 0.5),
                "payload_offset": 0.03,
            },
        },
    ),
]


@pytest.mark.parametrize("mode", list(AutoresetMode))
@pytest.mark.parametrize(("env_id", "kwargs"), CASES)
def test_native_vector_env_returns_what_sync_vector_env_returns(env_id, kwargs, mode):
    n, steps = 5, 400
    common = {"max_episode_steps": 70, **kwargs}
    native = make_vec(env_id, n, autoreset_mode=mode, **common)
    sync = gym.make_vec(
        env_id, n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **common
    )
    assert native.metadata == sync.metadata
    assert native.observation_space == sync.observation_space
    for out_n, out_s in zip(native.reset(seed=3), sync.reset(seed=3), strict=True):
        assert_same(out_n, out_s, "reset")
    rng = np.random.default_rng(0)
    ends = 0
    for k in range(steps):
        # mostly near hover, with bursts that crash, tumble or lose track
        actions = P.hover_action + rng.normal(0, 0.05 if k % 50 < 35 else 0.9, size=(n, 4))
        out_n, out_s = native.step(actions), sync.step(actions)
        for name, x, y in zip(
            ("obs", "reward", "terminated", "truncated", "info"), out_n, out_s, strict=True
        ):
            assert_same(x, y, f"step {k} {name}")
        done = out_n[2] | out_n[3]
        ends += int(done.sum())
        if mode is AutoresetMode.DISABLED and done.any():
            opts = {"reset_mask": done}
            seeds = [100 + k + i if d else None for i, d in enumerate(done)]
            assert_same(
                native.reset(seed=seeds, options=opts),
                sync.reset(seed=seeds, options=dict(opts)),
                "reset_mask",
            )
    assert ends >= 2 * n  # terminations and truncations happened
    assert_same(native.np_random_seed, sync.np_random_seed, "seeds")
    assert native.get_attr("dt") == sync.get_attr("dt")
    np.testing.assert_array_equal(
        np.array(native.get_attr("state")), np.array(sync.call("get_wrapper_attr", "state"))
    )


@pytest.mark.parametrize("kwargs", [{}, CASES[4][1]])
def test_the_actions_of_restarting_sub_envs_are_ignored_even_when_not_finite(kwargs):
    """In the NextStep mode a sub-env that ended is reset by the next step, whose action for
    it SyncVectorEnv ignores: NaN or inf there is no error and changes nothing; a NaN action
    of a sub-env that steps is still refused."""
    env_id, n = "quad_env/Hover-v1", 3
    kw = {**kwargs, "max_episode_steps": 3}
    native, sync = make_vec(env_id, n, **kw), gym.make_vec(env_id, n, "sync", **kw)
    mask = np.array([False, True, False])
    for venv in (native, sync):
        venv.reset(seed=4)
        venv.step(np.full((n, 4), P.hover_action))
        venv.reset(seed=[None, 9, None], options={"reset_mask": mask.copy()})
        for _ in range(2):
            venv.step(np.full((n, 4), P.hover_action))  # sub-envs 0 and 2 reach the limit
    actions = np.full((n, 4), P.hover_action)
    actions[0, 1], actions[2] = np.nan, np.inf  # theirs: ignored
    bad = actions.copy()
    bad[1, 3] = np.nan  # sub-env 1 steps: refused
    with pytest.raises(ValueError, match=r"env\(s\) \[1\] contain NaN or inf; no state"):
        native.step(bad)
    assert_same(native.step(actions), sync.step(actions), "restart step")
    assert_same(native.step(actions[[1, 1, 1]]), sync.step(actions[[1, 1, 1]]), "next step")


def test_seeds_lists_and_partial_resets_match_sync():
    kw = {"gyro_noise_std": 0.01}
    native = make_vec("quad_env/Hover-v1", 3, **kw)
    sync = gym.make_vec("quad_env/Hover-v1", 3, vectorization_mode="sync", **kw)
    assert_same(
        native.reset(seed=[5, None, 9])[0][[0, 2]], sync.reset(seed=[5, None, 9])[0][[0, 2]]
    )
    mask = np.array([False, True, False])
    assert_same(
        native.reset(seed=[0, 1, 2], options={"reset_mask": mask}),
        sync.reset(seed=[0, 1, 2], options={"reset_mask": mask.copy()}),
    )
    with pytest.raises(ValueError, match="length must match num_envs=3"):
        native.reset(seed=[1, 2])
    with pytest.raises(TypeError, match=r"reset_mask.*numpy array"):
        native.reset(options={"reset_mask": [True, False, True]})


def test_randomised_vehicles_differ_per_sub_env_and_are_hidden():
    venv = make_vec("quad_env/Flip-v1", 4, randomize={"mass": (0.7, 1.3), "Ix": (0.7, 1.3)})
    obs, info = venv.reset(seed=0)
    masses = info["vehicle"]["mass"]
    assert len(set(masses.tolist())) == 4 and np.all(np.abs(masses / P.mass - 1) <= 0.3)
    # the observation is the nominal one: same initial observation whatever the vehicle
    np.testing.assert_array_equal(obs, np.repeat(obs[:1], 4, axis=0))
    torque = quad_env.OBS.get(obs, "torque_ref")
    np.testing.assert_array_equal(torque, 0.0)
    a = np.full((4, 4), P.hover_action)
    for _ in range(50):
        obs, *_ = venv.step(a)
    vz = quad_env.OBS.get(obs, "vel")[:, 2]
    # heavier vehicles sink under the nominal hover command: the draw shows only as motion
    assert np.all(np.diff(vz[np.argsort(masses)]) < 0)


def test_vector_env_truncates_and_autoresets_next_step():
    venv = make_vec("quad_env/Flip-v1", 2)
    assert venv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    venv.reset(seed=0)
    a = np.full((2, 4), P.hover_action)
    for _ in range(299):
        _, _, term, trunc, _ = venv.step(a)
        assert not trunc.any() and not term.any()
    _, _, _, trunc, info = venv.step(a)
    assert trunc.all()
    _obs, reward, term, trunc, info = venv.step(a)
    np.testing.assert_array_equal(reward, 0.0)
    np.testing.assert_array_equal(info["t"], 0.0)
    assert not trunc.any() and info["_vehicle"].all() and info["_reward_alive"].all()
    np.testing.assert_array_equal(info["reward_alive"], 0.0)  # a reset's terms: no step yet


def test_vector_env_bad_input():
    venv = make_vec("quad_env/Hover-v1", 4)
    with pytest.raises(ResetNeeded, match="reset"):
        venv.step(np.zeros((4, 4)))
    venv.reset(seed=0)
    before = venv.unwrapped.state
    with pytest.raises(ValueError, match=r"actions must have shape \(4, 4\)"):
        venv.step(np.zeros((3, 4)))
    bad = np.zeros((4, 4))
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"env\(s\) \[2\] contain NaN or inf; no state changed"):
        venv.step(bad)
    np.testing.assert_array_equal(venv.unwrapped.state, before)
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        make_vec("quad_env/Hover-v1", 2, autoreset_mode="sometimes")
    with pytest.raises(TypeError, match="unknown keyword"):
        make_vec("quad_env/Hover-v1", 2, colour="red")
    for steps in (0, -2, 1.5, True):
        with pytest.raises(ValueError, match="max_episode_steps must be an integer >= 1, or -1"):
            make_vec("quad_env/Hover-v1", 2, max_episode_steps=steps)
    assert make_vec("quad_env/Hover-v1", 2, max_episode_steps=-1).max_episode_steps is None
    with pytest.raises(ValueError, match=r"flip ends at .* 5\.5 s.*max_episode_steps >= 700"):
        make_vec("quad_env/Flip-v1", 2, flip_duration=5.0)
    with pytest.raises(ValueError, match="fixed when the batch was built"):
        venv.set_attr("reward_weights", None)
    venv.set_attr("tag", [1, 2, 3, 4])
    assert venv.get_attr("tag") == (1, 2, 3, 4)


def test_vector_env_disabled_autoreset_refuses_to_step_an_ended_env():
    venv = make_vec("quad_env/Flip-v1", 2, autoreset_mode="Disabled")
    venv.reset(seed=0)
    a = np.array([[-1.0] * 4, [P.hover_action] * 4])
    for _ in range(200):
        _, _, term, _, _ = venv.step(a)
        if term.any():
            break
    with pytest.raises(ResetNeeded, match=r"sub-env\(s\) \[0\] have ended"):
        venv.step(a)
    venv.reset(options={"reset_mask": term})
    venv.step(a)


def test_vector_env_is_seeded_and_renders():
    a = make_vec("quad_env/Hover-v1", 5).reset(seed=4)[0]
    b = make_vec("quad_env/Hover-v1", 5).reset(seed=4)[0]
    c = make_vec("quad_env/Hover-v1", 5).reset(seed=5)[0]
    assert a.tobytes() == b.tobytes() != c.tobytes()
    venv = make_vec("quad_env/Flip-v1", 2, render_mode="rgb_array")
    venv.reset(seed=0)
    frames = venv.render()
    assert len(frames) == 2 and frames[0].shape == (400, 400, 3)


@pytest.mark.parametrize("env_id", list(quad_env.ENV_IDS))
def test_specs_serialise(env_id):
    spec = gym.spec(env_id)
    assert gym.envs.registration.EnvSpec.from_json(spec.to_json()) == spec
    kw = KW.get(env_id, {})
    env = gym.make(env_id, params={"mass": 0.55}, randomize={"Ix": [0.9, 1.1]}, **kw)
    assert "mass" in env.spec.to_json()
    venv = make_vec(env_id, 2, **kw)
    assert venv.spec.to_json()


def _arrays(tree, path=""):
    """Every array of a (nested) info, by its path."""
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from _arrays(value, f"{path}/{key}")
    elif isinstance(tree, np.ndarray) and tree.dtype != object:
        yield path, tree


@pytest.mark.parametrize("env_id", ["quad_env/Flip-v1", "quad_env/Hover-v1"])
def test_an_info_handed_out_never_changes_afterwards(env_id):
    """Steps, autoresets and masked resets replace what an earlier info holds; they never
    write into it (the arrays are reused inside the env only until they are handed out)."""
    env = make_vec(env_id, 4)
    rng = np.random.default_rng(0)
    kept = []

    def keep(info):  # the info and a copy of it as it was handed out
        kept.append((info, {p: a.copy() for p, a in _arrays(info)}))

    keep(env.reset(seed=0)[1])
    for k in range(120):
        mask = np.array([True, False, k % 2 == 0, False])
        if k % 17 == 5:
            keep(env.reset(options={"reset_mask": mask})[1])
        else:
            keep(env.step(rng.uniform(-1, 1, (4, 4)))[4])  # crashes: autoresets
    env.reset(options={"reset_mask": np.array([False, True, True, False])})
    for info, copy in kept:
        for path, array in _arrays(info):
            np.testing.assert_array_equal(array, copy[path], err_msg=path)
