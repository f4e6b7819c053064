"""The step pipeline: episodes drawn in batch are the episodes drawn one at a time, the single
env is a batch of one, and the reference tables follow the rows' task parameters."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import quad_env
from quad_env.envs.pipeline import Pipeline
from quad_env.envs.task import standard_uniforms, uniform

P = quad_env.QuadrotorParams()

finite = st.floats(-1e6, 1e6, allow_nan=False)


@given(low=finite, width=st.floats(0.0, 1e6), seed=st.integers(0, 2**32 - 1))
def test_uniform_of_standard_uniforms_is_generator_uniform_bit_for_bit(low, width, seed):
    """``Generator.uniform(low, high)`` is ``low + (high − low) u`` of the next double u: a
    batch of raw draws transformed at once gives the numbers a call per episode gives."""
    high = low + width
    want = np.random.default_rng(seed).uniform(low, high, size=5)
    got = uniform(low, high, standard_uniforms([np.random.default_rng(seed)], 5)[0])
    assert np.array_equal(got, want)


def one_task(env_id: str, **kwargs):
    return gym.make(env_id, **kwargs).unwrapped


TASKS = [
    ("quad_env/Hover-v1", {}),
    ("quad_env/Hover-v1", {"recovery_time": (0.5, 2.0), "max_tilt": 3.0}),
    ("quad_env/AttitudeTracking-v1", {"phases": "random", "amplitude": (0.2, 0.6)}),
    ("quad_env/Flip-v1", {"axis": "random", "n_flips": (1, 2), "flip_duration": (0.8, 1.5)}),
    ("quad_env/TaskMix-v1", {}),
]


@pytest.mark.parametrize(("env_id", "kwargs"), TASKS)
def test_a_batch_of_episodes_is_the_episodes_drawn_one_at_a_time(env_id, kwargs):
    """Row i of a batch draws from generator i only, in the same order whatever the batch:
    the batch's states and task parameters equal n draws of one, and every generator ends
    in the same state."""
    env = one_task(env_id, **kwargs)
    task = env.task
    seeds = list(range(40))
    batch = [np.random.default_rng(s) for s in seeds]
    states, params = task.sample(batch, P, {})
    for i, s in enumerate(seeds):
        rng = np.random.default_rng(s)
        one_state, one_params = task.sample([rng], P, {})
        np.testing.assert_array_equal(states[i], one_state[0])
        np.testing.assert_array_equal(params[i], one_params[0])
        assert rng.bit_generator.state == batch[i].bit_generator.state
    assert states.shape == (len(seeds), 17) and params.shape[0] == len(seeds)


def test_the_single_env_is_a_batch_of_one_and_the_vector_env_a_batch_of_n():
    single = quad_env.HoverEnv()
    vector = gym.make_vec("quad_env/Hover-v1", 3, vectorization_mode="vector_entry_point")
    assert isinstance(single.pipeline, Pipeline) and single.pipeline.n == 1
    assert isinstance(vector.unwrapped.pipeline, Pipeline) and vector.unwrapped.pipeline.n == 3


def test_steady_references_are_tabulated_once_per_row():
    """Level hover does not change with time: one reference row per sub-env, read at every
    step, equal to the task's reference at any time."""
    venv = gym.make_vec("quad_env/Hover-v1", 4, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    pipe = venv.unwrapped.pipeline
    assert pipe.steady and pipe.table_steps() == 1
    for _ in range(3):
        venv.step(np.zeros((4, 4)))
    t = np.full(4, 0.03)
    np.testing.assert_array_equal(pipe.refs, venv.unwrapped.task.reference(t, pipe.task_params, P))
    recovery = gym.make_vec(
        "quad_env/Hover-v1", 2, vectorization_mode="vector_entry_point", recovery_time=1.0
    )
    assert not recovery.unwrapped.pipeline.steady  # its reference turns the vehicle level


def test_rows_share_a_table_until_their_parameters_differ():
    """Equal task parameters share one table; a reset that draws different ones gives every
    row its own; a reset of every row back to equal ones shares again."""
    venv = gym.make_vec("quad_env/Flip-v1", 3, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    pipe = venv.unwrapped.pipeline
    assert pipe._shared_table is not None and pipe._tables is None
    mask = np.array([True, False, False])
    venv.reset(options={"reset_mask": mask, "flip_duration": 0.8})
    assert pipe._shared_table is None and pipe._tables is not None
    k = pipe.k.copy() + 1
    want = venv.unwrapped.task.reference(k * quad_env.TS, pipe.task_params, P)
    np.testing.assert_array_equal(pipe.references(k), want)
    venv.reset(seed=1)
    assert pipe._shared_table is not None


def _plant_batch(n: int, seed: int):
    from quad_env.envs.config import PlantConfig
    from quad_env.sim.plant import PlantBatch
    from quad_env.sim.reward import RewardWeights

    plant = PlantBatch(n, PlantConfig("full", P), RewardWeights(), 2.0)
    rng = np.random.default_rng(seed)
    plant.state[:] = quad_env.dynamics.hover_state(P, 1.0)
    q = rng.normal(size=(n, 4))
    plant.state[:, 6:10] = q / np.linalg.norm(q, axis=1, keepdims=True)
    plant.state[:, 10:13] = rng.normal(0, 20, (n, 3))
    plant.last_action[:] = rng.uniform(-1, 1, (n, 4))
    return plant, rng


@given(seed=st.integers(0, 2**32 - 1), k=st.integers(1, 9))
def test_observing_some_rows_writes_what_observing_all_writes_there_and_nothing_else(seed, k):
    """The compiled observation of a subset of rows (a reset) is the whole batch's, row by row:
    it reads each row's state, noise and vehicle, and leaves the other rows as they were."""
    n = 9
    plant, rng = _plant_batch(n, seed)
    refs = rng.normal(size=(n, quad_env.REF_LAYOUT.dim))
    plant.observe(refs)
    whole = plant.obs.copy(), plant.terms.copy(), plant.flags.copy()
    rows = np.sort(rng.choice(n, k, replace=False))
    plant.obs[:], plant.terms[:], plant.flags[:] = 7.0, 7.0, True
    plant.observe(refs[rows], rows)
    others = np.setdiff1d(np.arange(n), rows)
    assert np.array_equal(plant.obs[rows], whole[0][rows])
    assert np.array_equal(plant.terms[:, rows], whole[1][:, rows])
    assert np.array_equal(plant.flags[:, rows], whole[2][:, rows])
    assert (plant.obs[others] == 7.0).all() and (plant.terms[:, others] == 7.0).all()
    assert plant.flags[:, others].all()


def test_the_compiled_batch_follows_replaced_vehicle_rows_and_refuses_missing_arrays():
    from quad_env.sim import _kernel

    plant, _ = _plant_batch(2, 0)
    heavy = P.replace(mass=2 * P.mass)
    plant.set_vehicle(np.array([1]), [heavy])  # one row per vehicle from now on: a new array
    plant.cmd[:] = P.hover_omega
    plant.state[:] = quad_env.dynamics.hover_state(P, 1.0)
    assert plant.step(np.full((2, 4), P.hover_action), np.zeros((2, quad_env.REF_LAYOUT.dim)))
    vz = plant.state[:, 5]
    assert abs(vz[0]) < 1e-9 and vz[1] < -0.04  # the heavy one sinks: g/2 over 10 ms
    with pytest.raises(TypeError, match="Batch needs exactly the arrays"):
        _kernel.Batch(state=plant.state)


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 40),
    limit=st.integers(-1, 6),
    restart=st.booleans(),
)
def test_a_steps_outcome_is_the_flags_and_the_time_limit(seed, n, limit, restart):
    """The compiled outcome of a vector env's step against its definition in NumPy:
    terminated = crashed | diverged | lost, truncated = k >= limit (no limit when negative),
    the restarting rows 0 and False."""
    from quad_env.sim import _kernel

    rng = np.random.default_rng(seed)
    terms = rng.normal(size=(_kernel.T_TOTAL + 1, n))
    flags = rng.random((_kernel.N_FLAGS, n)) < 0.2
    k = rng.integers(0, 8, n)
    restarting = rng.random(n) < 0.3 if restart else np.zeros(0, dtype=np.bool_)
    reward, terminated, truncated, done, any_done = _kernel.step_outcome(
        terms, flags, k, limit, restarting
    )
    want_term = flags[_kernel.F_CRASHED] | flags[_kernel.F_DIVERGED] | flags[_kernel.F_LOST]
    want_trunc = k >= limit if limit >= 0 else np.zeros(n, dtype=np.bool_)
    want_reward = terms[_kernel.T_TOTAL].copy()
    if restart:
        want_term, want_trunc = want_term & ~restarting, want_trunc & ~restarting
        want_reward[restarting] = 0.0
    assert np.array_equal(reward, want_reward)
    assert np.array_equal(terminated, want_term) and np.array_equal(truncated, want_trunc)
    assert np.array_equal(done, want_term | want_trunc) and any_done == bool(done.any())
    assert not np.shares_memory(reward, terms)


def test_reference_rows_are_the_tables_rows_and_say_when_a_step_lies_past_it():
    from quad_env.sim import _kernel

    table = np.arange(12.0).reshape(4, 3)
    rows, within = _kernel.table_rows(table, np.array([3, 0, 0, 2]))
    assert within and np.array_equal(rows, table[[3, 0, 0, 2]])
    for k in ([0, 4], [-1], [7, 1]):
        assert not _kernel.table_rows(table, np.array(k))[1]
