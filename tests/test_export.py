"""C export of the controllers: parity with Python, refusals, the CLI, the build."""

import json
import shutil
import subprocess

import gymnasium as gym
import numpy as np
import pytest

import controllers
from controllers.estimation.motor_lag import MotorLagObserver
from controllers.export import (
    export,
    read_manifest,
    without_predictor,
)
from controllers.export.__main__ import main
from controllers.export.host import CController, compiler
from controllers.export.parity import three_builds
from controllers.tabulated.prediction_map import GridSpec
from controllers.tabulated.simplex_search import SimplexSearch
from evaluate.scenarios import ROBUST_WIDE_ENV
from quad_env import QuadrotorParams

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
#: The Cortex-M4 tests run where the cross compiler and QEMU are (`make export-target`).
needs_cortex_m = pytest.mark.skipif(
    shutil.which("arm-none-eabi-gcc") is None or shutil.which("qemu-system-arm") is None,
    reason="no Cortex-M toolchain and QEMU (make export-target installs them)",
)

#: The flights replayed: paper, planned, planned limit 720° and the wide robust flips (a
#: vehicle with drag, ±40 % mass and inertia, 0.5–4× slower motors, wind, 0–2 steps of
#: each latency), 8 seeds each: about 10,500 decisions.
FLIGHTS = [
    {},
    {"reference": "planned"},
    {"reference": "planned", "n_flips": 2, "flip_duration": 0.6},
    {**ROBUST_WIDE_ENV, "reference": "planned"},
    dict(ROBUST_WIDE_ENV),
]


def replay(name, folder, kwargs, seeds, **make):
    """The Python controller flies; the export (a folder, or a function of the env's nominal
    vehicle giving one) decides on the same observations. Both action sequences (T, 4)."""
    env = gym.make("quad_env/Flip-v1", **kwargs)
    if callable(folder):
        folder = folder(env.unwrapped.params)
    ours, theirs = [], []
    for seed in seeds:
        py = controllers.make(name, env, **make)
        c = controllers.make(f"c:{folder}", env)
        obs, _ = env.reset(seed=seed)
        start = np.array([True])
        for k in range(400):
            a_py, _ = py.predict(obs, episode_start=start if k == 0 else None)
            a_c, _ = c.predict(obs, episode_start=start if k == 0 else None)
            ours.append(a_py)
            theirs.append(a_c)
            obs, _, term, trunc, _ = env.step(a_py)
            if term or trunc:
                break
    return np.array(ours), np.array(theirs)


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    """(name, real) → a function of the nominal vehicle giving its export (made once)."""
    root = tmp_path_factory.mktemp("exports")
    made = {}

    def exported(name, real):
        def folder(params=None):
            params = params or QuadrotorParams()
            key = (name, real, params)
            if key not in made:
                made[key] = export(name, root / f"{name}-{real}-{len(made)}", params, real)
            return made[key]

        return folder

    names = ("geometric", "pid", "tabulated")
    return {(n, r): exported(n, r) for n in names for r in ("float", "double")}


#: The keys of :func:`three_builds`' actions.
BUILDS = ("python", "double", "float")


@pytest.mark.parametrize("name", ["geometric", "pid"])
def test_the_export_decides_what_the_python_controller_decides(exports, name):
    # measured on 10,500 decisions (max |Δa| away from zero speed / max |Δ(ω/ω_max)²| of all):
    # double 0 / 0 (bit for bit), float 5.3e-5 / 3.4e-5 (the bound is 1e-4). Within
    # 3e-4 ω_max of zero speed (a thrust below 1e-7 of the rotor's maximum) √ magnifies the
    # float32 rounding of ω²: up to 2.2e-4 in a there (the geometric 720° roll), 5e-8 in thrust
    worst = {}
    for real in ("float", "double"):
        ours, theirs = [], []
        for kwargs in FLIGHTS:
            a, b = replay(name, exports[name, real], kwargs, range(8))
            ours.append(a)
            theirs.append(b)
        ours, theirs = np.concatenate(ours), np.concatenate(theirs)
        assert len(ours) >= 10_000
        gap = np.abs(ours - theirs)
        near_zero = np.minimum(ours, theirs) <= -1 + 6e-4
        thrust = np.abs(((ours + 1) / 2) ** 2 - ((theirs + 1) / 2) ** 2)
        worst[real] = (float(gap[~near_zero].max()), float(thrust.max()))
    print(f"{name}: max |Δa| away from zero speed, max |Δ thrust share| {worst}")
    assert worst["float"][0] <= 1e-4 and worst["float"][1] <= 1e-4
    assert worst["double"] == (0.0, 0.0)


def test_the_tabulated_export_decides_what_its_python_controller_decides(exports):
    # measured on 12,000 decisions of the flights: double 0 (bit for bit); float, from the
    # double's state at every step: median 1.3e-6, p99 1.5e-4, max 2.0, 98.65 % within 1e-4,
    # 0.16 % beyond 0.1 (all beyond 1e-4 where the target is out of reach: the nearest point's
    # weights on an ill-conditioned face, or another face or walk). Face weights read from
    # the vertices' Gram matrix gave 88 % and 5.8 % beyond 1e-3; the measured rates located
    # without the grid's points as hi + lo, a median of 1.1e-5
    folders = exports["tabulated", "double"], exports["tabulated", "float"]
    runs = [three_builds(kwargs, 8, 400, *folders) for kwargs in FLIGHTS]
    ours, theirs, floats = (np.concatenate([r[k] for r in runs]) for k in BUILDS)
    assert len(ours) >= 10_000
    assert np.array_equal(ours, theirs)
    gap = np.abs(floats - theirs).max(axis=1)
    print(
        f"float: median {np.median(gap):.1e}, p99 {np.percentile(gap, 99):.1e}, max "
        f"{gap.max()}, within 1e-4: {np.mean(gap <= 1e-4):.2%} of {len(gap)}"
    )
    assert np.median(gap) <= 5e-6 and np.mean(gap > 0.1) <= 0.005 and np.mean(gap > 1e-4) <= 0.05


@pytest.mark.parametrize(
    ("preset", "beyond"),
    [("crazyflie", 0.015), ("iris", 0.10)],
)
def test_the_tabulated_float_export_decides_as_the_double_for_other_vehicles(
    exports, preset, beyond
):
    # measured (planned flip, 4 seeds, 1,200 decisions, each vehicle's export): double ==
    # Python bit for bit; float beyond 1e-4 of the double on 0.33 % (Crazyflie) and 3.0 %
    # (Iris) of the decisions, median 2.5e-6 and 1.0e-6. With face weights read from the
    # vertices' Gram matrix and the rates located without hi + lo: 6.0 % and 15.3 %
    folders = exports["tabulated", "double"], exports["tabulated", "float"]
    run = three_builds({"params": preset, "reference": "planned"}, 4, 300, *folders)
    ours, theirs, floats = (run[k] for k in BUILDS)
    assert np.array_equal(ours, theirs)
    gaps = np.abs(floats - theirs).max(axis=1)
    assert len(gaps) >= 1000
    print(f"{preset}: float median {np.median(gaps):.1e}, beyond 1e-4 {np.mean(gaps > 1e-4):.2%}")
    assert np.median(gaps) <= 1e-5 and np.mean(gaps > 1e-4) <= beyond


def test_a_tabulated_export_holds_the_map_it_flies(tmp_path):
    out = tmp_path / "tab"
    args = ["--rate-points", "5", "--storage", "float32", "--real", "double", "--search", "15,2,2"]
    assert main(["tabulated", "--out", str(out), *args]) == 0
    manifest = read_manifest(out)
    assert manifest["map"]["grid"]["rate_points"] == 5 and manifest["map"]["storage"] == "float32"
    assert manifest["search"] == {
        "divisions": 8, "max_evaluations": 15, "walk_steps": 2, "max_jumps": 2
    }  # fmt: skip
    # 5³ × 3³ rotation points × 3 rates read + 21² vertical + 33² motor, 4 bytes each
    assert manifest["map"]["bytes"] == (5**3 * 27 * 3 + 21 * 21 + 33 * 33) * 4
    env = gym.make("quad_env/Flip-v1", reference="planned")
    make = {"grid": GridSpec(rate_points=5), "storage": "float32", "progress": False,
            "search": SimplexSearch(max_evaluations=15, walk_steps=2, max_jumps=2)}  # fmt: skip
    py, c = replay("tabulated", out, {"reference": "planned"}, [0], **make)
    assert np.array_equal(py, c)
    assert controllers.make(f"c:{out}", env).params == QuadrotorParams()
    assert read_manifest(out)["plant"] == "full"
    with pytest.raises(ValueError, match="models the 'full' plant, the env is the 'ideal' one"):
        controllers.make(f"c:{out}", gym.make("quad_env/Flip-v1", plant="ideal"))
    ideal = controllers.make("c:tabulated-double", gym.make("quad_env/Flip-v1", plant="ideal"))
    assert ideal.manifest["plant"] == "ideal"  # c:NAME exports for the env's plant


def test_the_float_export_does_no_double_arithmetic(exports):
    # a single-precision FPU (Cortex-M4F) would emulate every double operation in software
    for name in ("geometric", "pid", "tabulated"):
        folder = exports[name, "float"]()
        flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Wdouble-promotion"]
        cmd = [compiler(), *flags, "-Werror", "-c", f"quad_{name}.c", "-o", "/dev/null"]
        done = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, check=False)
        assert done.returncode == 0, done.stderr


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["tabulated", "--search", "10,0"], "--search takes READS,WALK,JUMPS"),
        (["tabulated", "--search", "ten,0,1"], "--search takes READS,WALK,JUMPS"),
        (["tabulated", "--search", "0,0,1"], "max_evaluations must be an integer"),
        (["pid", "--search", "10,0,1"], "settings of the tabulated controller"),
    ],
)
def test_the_export_refuses_bad_search_limits_in_one_line(args, match, tmp_path, capsys):
    with pytest.raises(SystemExit) as done:
        main([*args, "--out", str(tmp_path / "out")])
    assert done.value.code == 2 and match in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_vehicle_export_flies_its_vehicle_and_is_refused_by_another(tmp_path):
    folder = export("geometric", tmp_path / "cf", params=QuadrotorParams.preset("crazyflie"))
    env = gym.make("quad_env/Flip-v1", params="crazyflie", reference="planned")
    py, c = replay("geometric", folder, {"params": "crazyflie", "reference": "planned"}, [0])
    assert np.abs(py - c).max() < 1e-5
    with pytest.raises(ValueError, match="another nominal vehicle than the env's: mass"):
        controllers.make(f"c:{folder}", gym.make("quad_env/Flip-v1"))
    assert controllers.make(f"c:{folder}", env).params == QuadrotorParams.preset("crazyflie")


def test_a_corrupt_or_foreign_export_is_refused(exports, tmp_path):
    folder = shutil.copytree(exports["pid", "float"](), tmp_path / "copy")
    source = folder / "quad_pid.c"
    source.write_text(source.read_text().replace("0.05", "0.06", 1))
    with pytest.raises(ValueError, match="SHA-256 mismatch"):
        CController(folder)
    folder = shutil.copytree(exports["pid", "float"](), tmp_path / "layout")
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["observation_layout"] = "quad_env.obs.v0"
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"observation layout 'quad_env\.obs\.v0'"):
        CController(folder)
    (folder / "manifest.json").unlink()
    with pytest.raises(FileNotFoundError, match="not an export"):
        CController(folder)


def test_the_cli_writes_an_export_and_never_loses_a_file(tmp_path, capsys):
    out = tmp_path / "x500"
    assert main(["geometric", "--out", str(out), "--vehicle", "x500"]) == 0
    manifest = read_manifest(out)
    assert manifest["command"].endswith("geometric --out " + str(out) + " --vehicle x500")
    assert QuadrotorParams(**manifest["vehicle"]) == QuadrotorParams.preset("x500")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(["pid", "--out", str(out)]) == 2  # an earlier export, no --overwrite
    assert "pass --overwrite" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    (out / "notes.txt").write_text("mine")
    assert main(["pid", "--out", str(out), "--overwrite"]) == 2  # a file not of the export
    assert "notes.txt" in capsys.readouterr().err and (out / "notes.txt").read_text() == "mine"
    (out / "notes.txt").unlink()
    assert main(["pid", "--out", str(out), "--overwrite"]) == 0
    assert read_manifest(out)["controller"] == "pid"
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "main.c").write_text("int main(void) { return 0; }")
    assert main(["pid", "--out", str(theirs)]) == 2
    assert sorted(p.name for p in theirs.iterdir()) == ["main.c"]
    with pytest.raises(SystemExit):
        main(["mpc", "--out", str(tmp_path / "t")])
    assert "exportable: geometric, pid, tabulated, ppo, ppo-general, ppo-student, " in (
        capsys.readouterr().err
    )
    with pytest.raises(SystemExit):  # a map setting for a controller without a map
        main(["pid", "--out", str(tmp_path / "t"), "--rate-points", "5"])
    assert "settings of the tabulated controller" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()


@pytest.mark.slow
def test_every_default_scenario_flies_the_same_with_the_export(tmp_path):
    # python -m evaluate, every default scenario and seed, each controller beside its export
    # for the scenario's vehicle: the double export gives the same metrics bit for bit; the
    # float one the same success but in 1 (geometric) and 3 (PID) of 8,296 episodes, all
    # marginal flights of drawn vehicles (final error within 2° of the 5° threshold)
    import csv

    from evaluate.__main__ import main as evaluate

    names = ["geometric", "pid"]
    exported = [f"c:{n}{r}" for n in names for r in ("", "-double")]
    args = ["--controllers", *names, *exported, "--no-plots", "--output", str(tmp_path)]
    assert evaluate(args) == 0
    with open(tmp_path / "metrics.csv") as fh:
        rows = list(csv.DictReader(fh))
    by = {(r["controller"], r["scenario"], r["seed"]): r for r in rows}
    timing = {"decision_median_us", "decision_max_us"}
    for name in names:
        own = {k[1:]: r for k, r in by.items() if k[0] == name}
        assert len(own) == 8296
        double = {k[1:]: r for k, r in by.items() if k[0] == f"c:{name}-double"}
        single = {k[1:]: r for k, r in by.items() if k[0] == f"c:{name}"}
        for key, row in own.items():
            assert {k: v for k, v in row.items() if k not in timing | {"controller"}} == {
                k: v for k, v in double[key].items() if k not in timing | {"controller"}
            }
        differ = [key for key, row in own.items() if row["success"] != single[key]["success"]]
        print(f"{name}: float export differs in success on {len(differ)} episodes: {differ}")
        assert len(differ) <= 15


@pytest.mark.slow
def test_every_default_scenario_flies_the_same_with_the_tabulated_exports(tmp_path):
    # its double export decides bit for bit as its Python controller (above); the float one
    # gave the same success on all but 6 of 8,296 episodes (robust-wide-flip: drawn
    # vehicles and latencies it is not built for, 87.1 % each)
    import csv

    from evaluate.__main__ import main as evaluate

    names = ["c:tabulated", "c:tabulated-double"]
    assert evaluate(["--controllers", *names, "--no-plots", "--output", str(tmp_path)]) == 0
    with open(tmp_path / "metrics.csv") as fh:
        rows = list(csv.DictReader(fh))
    single = {(r["scenario"], r["seed"]): r["success"] for r in rows if r["controller"] == names[0]}
    double = {(r["scenario"], r["seed"]): r["success"] for r in rows if r["controller"] == names[1]}
    assert len(single) == len(double) == 8296
    differ = [key for key in single if single[key] != double[key]]
    print(f"tabulated: the float export differs in success on {len(differ)} episodes: {differ}")
    assert len(differ) <= 30


@needs_cortex_m
def test_the_export_runs_on_a_cortex_m4_as_on_the_host():
    # measured (geometric, paper vehicle, 900 decisions): object .text 5,584 B, .rodata 76 B,
    # state 188 B; instructions median 1,844, max 16,767 (4 steps of latency predicted);
    # target and host actions equal but for one libm rounding (2.4e-7)
    from controllers.export.target import measure

    r = measure("geometric", QuadrotorParams())
    print(r)
    assert r["decisions"] == 900
    assert r["object"][".text"] < 20_000 and r["object"][".data"] == r["object"][".bss"] == 0
    assert r["state_bytes"] < 600
    assert r["instructions"]["median"] < 6_000 and r["instructions"]["max"] < 50_000
    assert r["instructions"]["max"] > 5 * r["instructions"]["median"]  # the prediction's cost
    assert r["target_vs_host"] < 1e-5 and r["host_vs_python"] < 1e-4


@pytest.mark.slow
@needs_cortex_m
def test_the_tabulated_export_fits_a_cortex_m4_and_decides_as_on_the_host():
    # measured (paper vehicle, its 11-point 16-bit map and bounded search, 900 decisions):
    # .rodata 219,170 B (the budget 256 KB), state 200 B (8 KB); instructions
    # median 15,710, max 49,150 (the 50 µs goal would be 8,400); target and host equal
    from controllers.export.target import measure

    r = measure("tabulated", QuadrotorParams())
    print(r)
    assert r["decisions"] == 900
    assert r["object"][".rodata"] <= 256 * 1024 and r["state_bytes"] <= 8 * 1024
    assert r["object"][".data"] == r["object"][".bss"] == 0
    assert r["instructions"]["median"] < 60_000 and r["instructions"]["max"] < 200_000
    assert r["target_vs_host"] == 0.0


@pytest.mark.slow
@needs_cortex_m
def test_a_policy_without_its_predictor_runs_on_a_cortex_m4_as_on_the_host():
    # measured (ppo, a 37-128-128-4 tanh network of 21,632 weights, no predictor, 816
    # decisions): object .text 864 B; instructions median 122,162 (5.6 per weight: 4 per
    # fused multiply-add in four running sums, the rest mostly tanhf; with a product and a
    # sum into one total, about 7.5 per weight); target and host agree to 2.4e-7
    from controllers.export.target import measure

    weights = 37 * 128 + 128 * 128 + 128 * 4
    alone = measure("ppo", QuadrotorParams(), **without_predictor("ppo"))
    print(alone)
    assert alone["object"][".text"] < 3_000  # no predictor in it
    assert alone["instructions"]["max"] < 1.5 * alone["instructions"]["median"]
    assert 3 * weights < alone["instructions"]["median"] < 6.5 * weights
    assert alone["target_vs_host"] < 1e-5 and alone["host_vs_python"] < 1e-4


def test_a_policy_export_decides_what_the_policy_decides(tmp_path):
    # ppo-general (a 37-256-256-4 tanh network): acting alone, on every flight, and with the
    # delay predictor on the flights without latency, the export's actions equal the policy's
    # but for float32 summation order (measured at most 1.2e-6). With latency the predictor
    # feeds the network's 1e-6 back into its estimate of the rotors' lag, which amplifies it
    # over tens of steps (an open-loop replay drifts); flown closed loop the export gives
    # the same outcomes (the slow test below)
    alone = MotorLagObserver(enabled=False)
    gaps = []
    for i, kwargs in enumerate(FLIGHTS):
        env = gym.make("quad_env/Flip-v1", **kwargs)
        params = env.unwrapped.params
        folder = export("ppo-general", tmp_path / f"alone-{i}", params, latency=alone)
        assert read_manifest(folder)["predictor"] is False
        a, b = replay("ppo-general", folder, kwargs, range(8), latency=alone)
        gaps.append(np.abs(a - b).max())
        if "sensors" not in kwargs:
            folder = export("ppo-general", tmp_path / f"with-{i}", params)
            a, b = replay("ppo-general", folder, kwargs, range(2))
            gaps.append(np.abs(a - b).max())
    print(f"ppo-general: max |Δa| per flight {gaps}")
    assert max(gaps) < 1e-5


def test_a_policy_with_a_memory_exports_and_decides_what_the_policy_decides(tmp_path, capsys):
    # ppo-student (a 93-256-256-4 network over the observation and its last 8 actions and
    # rates): alone, on every flight, its export keeps the same memory and gives the same
    # actions but for float32 summation order; so with the predictor on a flight without
    # latency. Measured at most 1.4e-5 (the student fitted with --teacher-loss box; the
    # previous student, fitted by plain least squares to the same lag-inverting teacher, had
    # a higher gain and 1.2e-4)
    alone = MotorLagObserver(enabled=False)
    gaps = []
    for i, kwargs in enumerate(FLIGHTS):
        env = gym.make("quad_env/Flip-v1", **kwargs)
        folder = export("ppo-student", tmp_path / f"alone-{i}", env.unwrapped.params, latency=alone)
        a, b = replay("ppo-student", folder, kwargs, range(4), latency=alone)
        gaps.append(np.abs(a - b).max())
    folder = export("ppo-student", tmp_path / "with")
    a, b = replay("ppo-student", folder, {}, range(2))
    gaps.append(np.abs(a - b).max())
    print(f"ppo-student: max |Δa| per flight {gaps}")
    assert max(gaps) < 6e-5
    # the memory matters: the policy restarting its memory at every step decides otherwise
    env = gym.make("quad_env/Flip-v1")
    py = controllers.make("ppo-student", env, latency=alone)
    c = controllers.make(f"c:{tmp_path / 'alone-0'}", env)
    obs, _ = env.reset(seed=0)
    forgetful = []
    for k in range(150):
        a_c, _ = c.predict(obs, episode_start=np.array([k == 0]))
        a_py, _ = py.predict(obs, episode_start=np.array([True]))
        forgetful.append(np.abs(a_c - a_py).max())
        obs, *_ = env.step(a_c)
    print(f"without its memory: max |Δa| {max(forgetful):.3f}")
    assert max(forgetful) > 100 * max(gaps)
    assert main(["ppo-student", "--out", str(tmp_path / "onnx"), "--format", "onnx"]) == 2
    assert "export it as C" in capsys.readouterr().err
    assert not (tmp_path / "onnx").exists()


def test_a_memory_of_rotor_speeds_exports_and_decides_what_the_policy_decides(tmp_path):
    # a smoke run whose memory keeps the rates and the measured rotor speeds (7 readings per
    # step, in that order): its export remembers the same entries
    from tests.train.test_train import SMOKE
    from train.__main__ import main as train

    args = [*SMOKE, "--history", "3", "--history-obs", "omega", "rotor"]
    assert train([*args, "--output-dir", str(tmp_path), "--run-name", "rotors"]) == 0
    name, alone = f"sb3:{tmp_path / 'rotors'}", MotorLagObserver(enabled=False)
    folder = export(name, tmp_path / "c", QuadrotorParams(), latency=alone)
    gaps = [np.abs(np.subtract(*replay(name, folder, kwargs, range(2), latency=alone))).max()
            for kwargs in FLIGHTS[:2]]  # fmt: skip
    assert max(gaps) < 1e-5
    header = next(folder.glob("*.h")).read_text()
    assert "_N_SEEN 7" in header and "past_seen[3][7]" in header


@pytest.mark.slow
def test_policy_exports_fly_the_robust_scenarios_as_the_policies(tmp_path):
    # with the delay predictor, 3,200 episodes each of the paper, planned and robust flips:
    # the same success on every one (measured for ppo, ppo-general and ppo-student, whose
    # memory the export keeps)
    import csv

    from evaluate.__main__ import main as evaluate

    scenarios = ["paper-flip", "planned-flip", "robust-flip", "robust-planned-flip"]
    scenarios += ["robust-wide-flip"]
    names = ["ppo-general", "c:ppo-general", "ppo", "c:ppo", "ppo-student", "c:ppo-student"]
    argv = ["--controllers", *names, "--scenarios", *scenarios, "--no-plots", "--output"]
    assert evaluate([*argv, str(tmp_path)]) == 0
    with open(tmp_path / "metrics.csv") as fh:
        rows = list(csv.DictReader(fh))
    by = {(r["controller"], r["scenario"], r["seed"]): r["success"] for r in rows}
    for name in ("ppo-general", "ppo", "ppo-student"):
        own = {k[1:]: v for k, v in by.items() if k[0] == name}
        assert len(own) == 3200
        differ = [k for k, v in own.items() if v != by[("c:" + name, *k)]]
        assert len(differ) <= 5, differ


def test_a_policy_exports_to_onnx_and_flies_as_the_policy(tmp_path, capsys):
    # the network alone (normalisation, actor, clipping), run by onnxruntime: measured at
    # most 1.2e-6 from the policy alone over the replayed flights
    pytest.importorskip("onnxruntime")
    out = tmp_path / "onnx"
    assert main(["ppo-general", "--out", str(out), "--format", "onnx"]) == 0
    manifest = read_manifest(out)
    assert manifest["kind"] == "onnx" and manifest["predictor"] is False
    assert list(manifest["files"]) == ["quad_ppo_general.onnx"]
    alone = MotorLagObserver(enabled=False)
    a, b = replay("ppo-general", out, {"reference": "planned"}, range(2), latency=alone)
    assert np.abs(a - b).max() < 1e-5
    assert main(["pid", "--out", str(tmp_path / "pid"), "--format", "onnx"]) == 2
    assert "only learned policies export to ONNX" in capsys.readouterr().err
    assert not (tmp_path / "pid").exists()


def test_the_worked_example_flies_a_paper_flip_from_a_c_loop(tmp_path, capsys):
    from controllers.export.example import main as example

    folder = export("pid", tmp_path / "pid")
    assert example([str(folder)]) == 0
    assert "300 periods, flip completed" in capsys.readouterr().out


def test_the_commands_refuse_a_missing_model_or_export_in_one_line(tmp_path, capsys):
    from controllers.export.example import main as example
    from controllers.export.target import main as target

    missing = tmp_path / "nothing"
    assert main([f"sb3:{missing}", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "error: no trained model at" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
    assert target([f"sb3:{missing}"]) == 2  # refused before any toolchain is looked for
    assert "error: no trained model at" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        target(["pid", "--vehicle", "no-such-preset"])
    assert "--vehicle:" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        example([str(missing)])
    assert "holds no manifest.json" in capsys.readouterr().err


def test_a_c_controller_refuses_a_keyword_it_does_not_take(tmp_path):
    env = gym.make("quad_env/Flip-v1")
    folder = tmp_path / "nothing-exported"  # refused before the export is looked for
    for name in ("c:geometric", f"c:{folder}"):
        with pytest.raises(TypeError, match="no keyword argument 'gains'; it takes params, plant"):
            controllers.make(name, env, gains={"kp": 1.0})
    assert not folder.exists()


def test_the_cached_export_follows_the_controller(tmp_path, monkeypatch):
    # c:NAME's export is kept under the hash of what it holds: a new version of the gains
    # gives a new export, never the stale one
    from controllers import classical
    from controllers.export.host import cached_export

    monkeypatch.setenv("QUAD_CACHE_DIR", str(tmp_path))
    first = cached_export("pid", QuadrotorParams())
    assert cached_export("pid", QuadrotorParams()) == first
    monkeypatch.setattr(classical, "TUNED_NATURAL_FREQUENCY", 25.0)
    second = cached_export("pid", QuadrotorParams())
    assert second != first
    assert "quad_pid_K_Q ((quad_pid_real)13.88888" in (second / "quad_pid.h").read_text()


def test_a_policy_given_its_vehicle_exports_with_that_vehicle_and_decides_as_the_policy(
    tmp_path, capsys
):
    # a smoke run given its vehicle (--given-vehicle): its export for the Crazyflie holds the
    # Crazyflie's entries as constants, and decides what the policy built for it decides
    from tests.train.test_train import SMOKE
    from train.__main__ import main as train

    args = [*SMOKE, "--history", "2", "--given-vehicle"]
    assert train([*args, "--output-dir", str(tmp_path), "--run-name", "given"]) == 0
    name, alone = f"sb3:{tmp_path / 'given'}", MotorLagObserver(enabled=False)
    crazyflie = QuadrotorParams.preset("crazyflie")
    folder = export(name, tmp_path / "c", crazyflie, latency=alone)
    kwargs = {"params": "crazyflie", "reference": "planned"}
    gap = np.abs(np.subtract(*replay(name, folder, kwargs, range(2), latency=alone))).max()
    assert gap < 1e-5
    header, source = next(folder.glob("*.h")).read_text(), next(folder.glob("*.c")).read_text()
    assert "_N_GIVEN 9" in header
    assert f"{np.log(crazyflie.mass / 0.506):.6f}"[:8] in source  # its mass, given
    paper = export(name, tmp_path / "paper", QuadrotorParams(), latency=alone)
    assert next(paper.glob("*.c")).read_text() != source  # another vehicle, other constants
    assert main([name, "--out", str(tmp_path / "onnx"), "--format", "onnx"]) == 2
    assert "export it as C" in capsys.readouterr().err
