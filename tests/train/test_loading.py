"""The sb3 loader: plain SB3 zips of every supported algorithm; nothing unpickled untrusted."""

import base64
import json
import pickle
import shutil
import warnings
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import controllers
from controllers.sb3 import NORMALIZATION_FILE, PICKLE_FILE, SB3Controller
from train.normalization import main as convert

SHIPPED = Path(__file__).resolve().parents[2] / "models" / "ppo_flip"


class Payload:
    """Unpickling this creates ``marker``: a stand-in for code a crafted file would run."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def payload(marker: Path) -> str:
    return base64.b64encode(pickle.dumps(Payload(marker))).decode()


def rewrite_data(zip_path: Path, edit) -> None:
    """Rewrite the ``data`` entry of an SB3 zip in place."""
    with zipfile.ZipFile(zip_path) as src:
        entries = {name: src.read(name) for name in src.namelist()}
    data = json.loads(entries["data"])
    edit(data)
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(zip_path, "w") as dst:
        for name, blob in entries.items():
            dst.writestr(name, blob)


@pytest.fixture(scope="module")
def plain_zips(tmp_path_factory):
    """Zips saved by plain SB3 (no metadata, no normalisation) on the hover task."""
    from stable_baselines3 import A2C, PPO, SAC, TD3

    root = tmp_path_factory.mktemp("plain")
    env = gym.make("quad_env/Hover-v1", max_episode_steps=20)

    def small():  # fresh each time: SB3 adds its own entries to policy_kwargs
        return {"policy_kwargs": {"net_arch": [16]}, "seed": 0, "device": "cpu"}

    off = {"buffer_size": 200, "learning_starts": 16, "batch_size": 8}
    models = {
        "ppo": PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, **small()),
        "a2c": A2C("MlpPolicy", env, n_steps=8, **small()),
        "sac": SAC("MlpPolicy", env, **off, **small()),
        "td3": TD3("MlpPolicy", env, **off, **small()),
    }
    paths = {}
    for name, model in models.items():
        model.learn(32)
        paths[name] = root / f"{name}.zip"
        model.save(paths[name])
    return paths


@pytest.mark.parametrize("algo", ["ppo", "a2c", "sac", "td3"])
def test_plain_sb3_zips_load_and_act_as_sb3_does(plain_zips, algo):
    from stable_baselines3 import A2C, PPO, SAC, TD3

    cls = {"ppo": PPO, "a2c": A2C, "sac": SAC, "td3": TD3}[algo]
    reference = cls.load(plain_zips[algo], device="cpu")  # SB3's own (unpickling) load
    with pytest.warns(UserWarning, match="raw observations"):
        ctrl = controllers.make(f"sb3:{plain_zips[algo]}")
    assert ctrl.algo == algo
    obs = np.stack([gym.make("quad_env/Flip-v1").reset(seed=s)[0] for s in range(5)])
    expected, _ = reference.predict(obs, deterministic=True)
    actions, _ = ctrl.predict(obs)
    np.testing.assert_allclose(actions, np.clip(expected, -1, 1), atol=1e-6)


def test_a_pickled_schedule_is_replaced_not_unpickled(plain_zips, tmp_path):
    marker = tmp_path / "ran"
    pickle.loads(base64.b64decode(payload(tmp_path / "live")))  # the payload is live code
    assert (tmp_path / "live").exists()
    crafted = tmp_path / "crafted.zip"
    shutil.copy(plain_zips["ppo"], crafted)
    rewrite_data(crafted, lambda d: d["lr_schedule"].update({":serialized:": payload(marker)}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctrl = controllers.make(f"sb3:{crafted}")
    assert not marker.exists()
    level = gym.make("quad_env/Flip-v1").reset(seed=0)[0]
    assert ctrl.predict(level)[0].shape == (4,)


def test_an_unknown_pickled_entry_is_refused_unless_trusted(plain_zips, tmp_path):
    marker = tmp_path / "ran"
    crafted = tmp_path / "crafted.zip"
    shutil.copy(plain_zips["ppo"], crafted)
    evil = {":type:": "<class 'object'>", ":serialized:": payload(marker)}
    rewrite_data(crafted, lambda d: d.update({"helper": evil}))
    with pytest.raises(ValueError, match=r"'helper' is pickled.*REDUCE.*refused.*trust_pickle="):
        controllers.make(f"sb3:{crafted}")
    assert not marker.exists()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        SB3Controller(crafted, trust_pickle=True)  # the user vouched for it: SB3 unpickles
    assert marker.exists()


def test_another_observation_space_is_refused(tmp_path):
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", gym.make("Pendulum-v1"), n_steps=32, batch_size=32, device="cpu")
    model.save(tmp_path / "pendulum.zip")
    with pytest.raises(ValueError, match=r"trained for observations \(3,\) and actions \(1,\)"):
        controllers.make(f"sb3:{tmp_path / 'pendulum.zip'}")


def test_bounds_of_another_layout_are_refused(plain_zips, tmp_path):
    crafted = tmp_path / "other.zip"
    shutil.copy(plain_zips["ppo"], crafted)
    high = "[" + " ".join(["2."] * 37) + "]"
    rewrite_data(crafted, lambda d: d["observation_space"].update({"high": high}))
    with pytest.raises(ValueError, match="high bounds are not those of"):
        controllers.make(f"sb3:{crafted}")


@pytest.fixture
def shipped_copy(tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(SHIPPED, copy)
    return copy


def test_a_run_without_its_normalisation_fails_loudly(shipped_copy):
    (shipped_copy / NORMALIZATION_FILE).unlink()
    with pytest.raises(FileNotFoundError, match=r"no normalization\.json.*normalised"):
        controllers.make(f"sb3:{shipped_copy}")


def test_a_zip_whose_weights_are_garbage_is_refused_in_one_clear_error(shipped_copy):
    from tests.train.test_train import _garble_weights

    _garble_weights(shipped_copy / "model.zip")
    with pytest.raises(ValueError, match=r"policy\.pth in the zip\) cannot be read") as err:
        controllers.make(f"sb3:{shipped_copy}")
    assert "weights_only" not in str(err.value)  # torch's advice would run what the file holds


def _vecnormalize_pickle(path):
    """SB3's own VecNormalize over the flip env, its statistics moved by 40 steps, saved."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    norm = VecNormalize(DummyVecEnv([lambda: gym.make("quad_env/Flip-v1")]), clip_obs=7.0)
    norm.reset()
    rng = np.random.default_rng(0)
    for _ in range(40):
        norm.step(rng.uniform(-1, 1, (1, 4)))
    norm.save(str(path))


def test_a_pickled_normalisation_is_read_as_inert_records(shipped_copy, tmp_path):
    """rl-zoo3's vecnormalize.pkl loads without trust: the statistics SB3's own unpickling
    gives, and a crafted pickle in its place never runs."""
    (shipped_copy / NORMALIZATION_FILE).unlink()
    _vecnormalize_pickle(shipped_copy / PICKLE_FILE)
    inert = controllers.make(f"sb3:{shipped_copy}")
    trusted = controllers.make(f"sb3:{shipped_copy}", trust_pickle=True)  # pickle.load
    np.testing.assert_array_equal(inert.mean, trusted.mean)
    np.testing.assert_array_equal(inert.std, trusted.std)
    assert inert.clip == trusted.clip == 7.0 and np.ptp(inert.mean) > 0
    marker = tmp_path / "ran"
    (shipped_copy / PICKLE_FILE).write_bytes(pickle.dumps(Payload(marker)))
    with pytest.raises(ValueError, match=r"not a readable VecNormalize.*not a VecNormalize"):
        controllers.make(f"sb3:{shipped_copy}")
    assert not marker.exists()
    (shipped_copy / PICKLE_FILE).write_bytes(pickle.dumps(Huge()))  # 8 TB if it were called
    with pytest.raises(ValueError, match="not a VecNormalize"):
        controllers.make(f"sb3:{shipped_copy}")


class Huge:
    """Unpickling this would allocate 8 TB through numpy.ndarray."""

    def __reduce__(self):
        return (np.ndarray, ((10**12,),))


def test_converter_writes_the_json_the_loader_reads_and_never_overwrites(shipped_copy, tmp_path):
    """A VecNormalize pickled by SB3, converted once (trusted), gives the same actions."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    stats = json.loads((shipped_copy / NORMALIZATION_FILE).read_text())
    norm = VecNormalize(DummyVecEnv([lambda: gym.make("quad_env/Flip-v1")]), clip_obs=10.0)
    norm.obs_rms.mean, norm.obs_rms.var = np.array(stats["mean"]), np.array(stats["var"])
    norm.obs_rms.count = stats["count"]
    before = controllers.make(f"sb3:{shipped_copy}")
    (shipped_copy / NORMALIZATION_FILE).unlink()
    norm.save(str(shipped_copy / PICKLE_FILE))
    with pytest.raises(SystemExit):
        convert([str(shipped_copy)])  # without --trust-pickle: refused, nothing written
    assert not (shipped_copy / NORMALIZATION_FILE).exists()
    assert convert([str(shipped_copy), "--trust-pickle", "--remove-pickle"]) == 0
    assert not (shipped_copy / PICKLE_FILE).exists()
    obs = gym.make("quad_env/Flip-v1").reset(seed=3)[0]
    after = controllers.make(f"sb3:{shipped_copy}")
    np.testing.assert_array_equal(after.predict(obs)[0], before.predict(obs)[0])
    (shipped_copy / PICKLE_FILE).write_bytes(b"")
    with pytest.raises(SystemExit):
        convert([str(shipped_copy), "--trust-pickle"])  # normalization.json exists already


@pytest.mark.parametrize("evidence", ["other pickle", "rl-zoo3 config"])
def test_a_normalisation_that_is_expected_but_not_found_is_refused(plain_zips, tmp_path, evidence):
    # an rl-zoo3 run folder <run>/<env>.zip + <run>/<env>/, its VecNormalize under another name
    run = tmp_path / "run"
    (run / "model").mkdir(parents=True)
    shutil.copy(plain_zips["ppo"], run / "model.zip")
    if evidence == "other pickle":
        (run / "model" / "vec_normalize_final.pkl").write_bytes(b"not read")
        match = r"vec_normalize_final\.pkl"
    else:
        (run / "model" / "config.yml").write_text(
            "!!python/object/apply:collections.OrderedDict\n- - - n_timesteps\n    - 1000\n"
            "  - - normalize\n    - true\n"
        )
        match = "trained with `normalize`"
    with pytest.raises(FileNotFoundError, match=match):
        controllers.make(f"sb3:{run / 'model.zip'}")
    (run / "model" / "config.yml").write_text("- - normalize\n    - false\n")
    if evidence == "rl-zoo3 config":  # a run that did not normalise loads, with the warning
        with pytest.warns(UserWarning, match="raw observations"):
            controllers.make(f"sb3:{run / 'model.zip'}")
