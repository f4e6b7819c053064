"""The default rewards train the right thing: doing the task beats hovering, crashing, tumbling."""

import gymnasium as gym
import numpy as np
import pytest

import controllers
import quad_env
from controllers.rollout import rollout
from quad_env import QuadrotorParams
from quad_env.envs.mix import UNPLANNED

P = QuadrotorParams()
SEEDS = 16
#: The task mix without its planned flips in these generic tests (they would plan hundreds
#: of durations in the fresh cache; tests/test_mix.py covers them).
KW = {"quad_env/TaskMix-v1": {"weights": dict.fromkeys(UNPLANNED, 1.0)}}


class Constant:
    """A constant action: hover thrust (never flips), rotors off (crash), roll torque (tumble)."""

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float32)

    def predict(self, obs, **_):
        return np.broadcast_to(self.action, (obs.shape[0], 4)), None


def returns(env_id, ctrl):
    """Undiscounted returns of SEEDS episodes (seeds 0 …) of env_id with its default kwargs."""
    venv = gym.make_vec(
        env_id, num_envs=SEEDS, vectorization_mode="vector_entry_point", **KW.get(env_id, {})
    )
    return np.array([tr.reward.sum() for tr in rollout(venv, ctrl, range(SEEDS))])


#: The task mix is left out: its episodes are of different tasks (the paper's double flip,
#: which nobody completes, among them), whose returns do not compare; each of its tasks is
#: tested in its own env, and the two it adds in tests/test_mix.py.
@pytest.mark.parametrize("env_id", [i for i in quad_env.ENV_IDS if i not in KW])
def test_doing_the_task_earns_clearly_more_than_not_doing_it(env_id):
    steps = quad_env.ENV_IDS[env_id][1]
    env = gym.make(env_id, **KW.get(env_id, {}))
    doers = {
        name: controllers.make(name, env, **({"progress": False} if name == "tabulated" else {}))
        for name in ("geometric", "pid", "tabulated")
    }
    h = P.hover_action
    others = {
        "hover": controllers.make("hover", env),
        "crash": Constant(np.full(4, -1.0)),
        "tumble": Constant([h + 0.3, h + 0.3, h - 0.3, h - 0.3]),
    }
    worst_doer = min(returns(env_id, c).min() for c in doers.values())
    best_other = max(returns(env_id, c).max() for c in others.values())
    # Flip-v1 (the tightest): PID 288.2, geometric 288.6, tabulated 290.6 against hovering
    # 253.4 of 300, a margin of 34.8 (0.116 per step); the bound sits ~4x below it
    assert worst_doer - best_other > 0.03 * steps, (worst_doer, best_other)


def test_reward_of_a_step_that_does_not_end_the_episode_lies_in_0_1():
    rng = np.random.default_rng(0)
    for env_id in quad_env.ENV_IDS:
        venv = gym.make_vec(
            env_id, num_envs=64, vectorization_mode="vector_entry_point", **KW.get(env_id, {})
        )
        venv.reset(seed=1)
        for k in range(150):
            actions = (
                rng.uniform(-1, 1, size=(64, 4)) if k % 3 else np.full((64, 4), P.hover_action)
            )
            _, reward, term, _, info = venv.step(actions)
            live = ~term & info.get("_reward_alive", np.ones(64, bool))
            assert np.all(reward[live] >= 0.0) and np.all(reward[live] <= 1.0)
            assert np.all(reward[term] < -90.0)  # the crash penalty
