"""Control steps per second of the envs and their integration error against solve_ivp.

Run: ``.venv/bin/python benchmarks/env_throughput.py`` (or ``make bench``). Prints, for the
default physics sub-stepping (4 RK4 steps per 10 ms) and for one RK4 step per control step
(the setting of the C++ Learning-to-Fly simulator):

* one env through ``gym.make`` (all of Gymnasium's default wrappers), steps/s;
* the native vector env at 1, 64 and 1024 envs, env-steps/s;
* the vector env at 1024 envs of Flip, AttitudeTracking and Hover under seeded random actions
  (autoreset on: episodes end, and new ones are drawn and started, all the time), env-steps/s;
* the pure-NumPy twin of the dynamics at 1024 envs, env-steps/s (integration alone);
* the error after an aggressive 2 s manoeuvre against ``scipy.integrate.solve_ivp``
  (DOP853, rtol 1e-10) of the same model.

Each number is the median of ``--repeats`` runs (5 by default).

``--wind`` measures what the disturbances cost to step: the vector env at 1, 64 and 1024
envs with every option off, with wind (5 m/s mean, moderate Dryden turbulence at the physics
rate), and with wind, kicks and one step of latency each way, interleaved in one process,
every sub-env started at 60 m so that no episode ends (and resets) in the timed steps; the
ratios are the slowdowns (the issue's goal: wind under 1.5× at 1024 envs).

``--kernel`` splits a step of Flip at 1024 envs and 1 RK4 substep with resets: the compiled
step (its integration and its observation timed alone on the same states) against the whole
``VectorEnv.step`` (the API's checks, references, info and resets are the difference), µs per
step of all 1024 and the env-steps/s each part alone would allow.

``--baseline REV`` measures the throughput of the git revision REV side by side with the
working tree: a temporary worktree of REV, then ``--repeats`` rounds that each run one fresh
process per tree in turn (so drift of the machine hits both alike); it prints the medians and
their ratio.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import gymnasium as gym
import numpy as np
from scipy.integrate import solve_ivp

import quad_env
from quad_env import QuadrotorParams, dynamics, rotations

# the newest Flip id this quad_env has (a baseline revision may only know an older one)
ENV_ID = max(i for i in gym.registry if i.startswith("quad_env/Flip-v"))
P = QuadrotorParams()

#: Quoted in issue 2 (measured by its author on this kind of machine), not measured here.
PEERS = [
    ("PyFlyt", "single", 4_400),
    ("RotorPy", "single", 1_300),
    ("RotorPy gym env", "single", 430),
    ("crazyflow", "single", 9_300),
    ("crazyflow", "batched", 1_400_000),
    ("Learning-to-Fly (Python loop)", "single", 36_000),
    ("Learning-to-Fly (batched, 1 thread)", "batched", 3_700_000),
]


def _actions(n_steps: int, n_envs: int | None = None) -> np.ndarray:
    rng = np.random.default_rng(0)
    shape = (n_steps, 4) if n_envs is None else (n_steps, n_envs, 4)
    return (P.hover_action + rng.uniform(-0.05, 0.05, size=shape)).astype(np.float32)


def single_env_rate(substeps: int, steps: int, repeats: int) -> float:
    env = gym.make(ENV_ID, physics_substeps=substeps)
    actions = _actions(steps)
    env.reset(seed=0)
    for a in actions[:100]:
        env.step(a)  # compile and warm up
    rates = []
    for _ in range(repeats):
        env.reset(seed=0)
        t0 = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        rates.append(steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def vector_env_rate(n_envs: int, substeps: int, steps: int, repeats: int) -> float:
    venv = gym.make_vec(
        ENV_ID,
        num_envs=n_envs,
        vectorization_mode="vector_entry_point",
        physics_substeps=substeps,
    )
    actions = _actions(steps, n_envs)
    venv.reset(seed=0)
    for a in actions[:20]:
        venv.step(a)
    rates = []
    for _ in range(repeats):
        venv.reset(seed=0)
        t0 = time.perf_counter()
        for a in actions:
            venv.step(a)
        rates.append(steps * n_envs / (time.perf_counter() - t0))
    return statistics.median(rates)


def numpy_twin_rate(n_envs: int, substeps: int, steps: int, repeats: int) -> float:
    states = np.tile(dynamics.hover_state(P), (n_envs, 1))
    cmds = np.full((n_envs, 4), P.hover_omega)
    params = P.as_array()
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        s = states
        for _ in range(steps):
            s = dynamics.integrate(s, cmds, params, quad_env.TS, substeps, True)
        rates.append(steps * n_envs / (time.perf_counter() - t0))
    return statistics.median(rates)


def manoeuvre() -> np.ndarray:
    """2 s of aggressive commands: a roll-torque burst and its reverse, with yaw and pitch."""
    t = np.arange(200) * quad_env.TS
    a = np.full((200, 4), P.hover_action)
    roll = 0.3 * np.sin(2 * np.pi * t / 0.8) * (t < 1.6)
    a += np.stack([roll, roll, -roll, -roll], 1)
    a += 0.2 * np.sin(2 * np.pi * t / 0.5)[:, None] * np.array([-1, 1, 1, -1])
    a += 0.1 * np.sin(2 * np.pi * t / 0.3)[:, None] * np.array([-1, 1, -1, 1])
    return np.clip(a, -1, 1)


def integration_error(plant: str, substeps: int) -> tuple[float, float, float]:
    """(max position error m, max attitude error deg, peak body rate rad/s) over 2 s."""
    motor = plant == "full"
    env = gym.make(ENV_ID, plant=plant, physics_substeps=substeps, max_episode_steps=1000)
    x0 = dynamics.hover_state(P, 50.0)  # 2 s of manoeuvre stay clear of the ground
    env.reset(seed=0, options={"state": x0})

    def rhs(_t, x, cmd):
        return dynamics.derivative(x, cmd, P, motor)

    x = x0.copy()
    worst_p = worst_q = peak = 0.0
    for a in manoeuvre():
        cmd = P.omega_max * (a.astype(np.float64) + 1) / 2
        if not motor:
            x[13:] = cmd
        sol = solve_ivp(
            rhs, (0, quad_env.TS), x, args=(cmd,), method="DOP853", rtol=1e-10, atol=1e-12
        )
        x = sol.y[:, -1]
        x[6:10] /= np.linalg.norm(x[6:10])
        env.step(a)
        s = env.unwrapped.state
        worst_p = max(worst_p, float(np.abs(s[:3] - x[:3]).max()))
        worst_q = max(worst_q, float(np.degrees(rotations.geodesic_angle(s[6:10], x[6:10]))))
        peak = max(peak, float(np.linalg.norm(x[10:13])))
    return worst_p, worst_q, peak


#: The ids whose resets are measured (the newest version of each this quad_env has).
RESET_IDS = [
    max(i for i in gym.registry if i.startswith(f"quad_env/{name}-v"))
    for name in ("Flip", "AttitudeTracking", "Hover")
]
RATE_ROWS = (
    ["one env via gym.make"]
    + [f"vector env, {n} envs" for n in (1, 64, 1024)]
    + [f"with resets: {i.split('/')[1]}, 1024" for i in RESET_IDS]
)


def resets_rate(env_id: str, substeps: int, steps: int, repeats: int) -> tuple[float, int]:
    """Env-steps/s of 1024 sub-envs under seeded random actions (autoreset on), which end
    episodes all the time (crashes at random moments), and the episode ends counted: the
    cost of drawing and starting episodes beside that of stepping."""
    n = 1024
    venv = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", physics_substeps=substeps
    )
    actions = [np.random.default_rng(k).uniform(-1, 1, (n, 4)) for k in range(50)]
    rates, ends = [], 0
    for _ in range(repeats):
        venv.reset(seed=0)
        for a in actions:  # warm-up: the ends spread out
            venv.step(a)
        ends = 0
        t0 = time.perf_counter()
        for k in range(steps):
            _, _, term, trunc, _ = venv.step(actions[k % 50])
            ends += int((term | trunc).sum())
        rates.append(steps * n / (time.perf_counter() - t0))
    return statistics.median(rates), ends


def rates(steps: int, repeats: int) -> dict[str, list[float]]:
    """Every throughput row, for 4 and 1 RK4 substeps."""
    out = {RATE_ROWS[0]: [single_env_rate(s, steps, repeats) for s in (4, 1)]}
    for n, row in zip((1, 64, 1024), RATE_ROWS[1:4], strict=True):
        n_steps = max(200, 200_000 // n) if n > 1 else steps
        out[row] = [vector_env_rate(n, s, n_steps, repeats) for s in (4, 1)]
    for env_id, row in zip(RESET_IDS, RATE_ROWS[4:], strict=True):
        out[row] = [resets_rate(env_id, s, 400, repeats)[0] for s in (4, 1)]
    return out


#: The vehicle of the wind rows: the paper's with rotor drag (wind acts through drag only).
DRAGGY = {"params": {"rotor_drag_xy": 1.33e-4, "rotor_drag_z": 9.8e-5}}
WIND_CASES = {
    "off": DRAGGY,
    "wind": {**DRAGGY, "wind": {"speed": (5.0, 5.0), "turbulence": "moderate"}},
    "wind+kicks+latency": {
        **DRAGGY,
        "wind": {"speed": (5.0, 5.0), "turbulence": "moderate", "torque_arm": 0.02},
        "kicks": {"rate": 1.0, "force": 1.0, "torque": 0.01},
        "sensors": {"observation_delay": 1, "action_delay": 1},
    },
}


def _stepping_rate(n: int, substeps: int, rounds: int, **kwargs: object) -> float:
    """Env-steps/s of stepping alone: every sub-env starts at 60 m and none ends in the
    200 timed steps (so wind that blows vehicles down does not add resets to its cost)."""
    venv = gym.make_vec(
        ENV_ID,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        physics_substeps=substeps,
        **kwargs,
    )
    params = venv.unwrapped.single_env.params  # type: ignore[attr-defined]
    start = np.tile(dynamics.hover_state(params, 60.0), (n, 1))
    actions = _actions(220, n)
    rates = []
    for _ in range(rounds):
        venv.reset(seed=0, options={"state": start})
        for a in actions[:20]:
            venv.step(a)
        t0 = time.perf_counter()
        for a in actions[20:]:
            _, _, term, trunc, _ = venv.step(a)
            assert not (term.any() or trunc.any()), "a sub-env ended: the rate would count resets"
        rates.append(200 * n / (time.perf_counter() - t0))
    return statistics.median(rates)


def wind_cost(repeats: int, substeps: int = 4) -> None:
    """Vector-env throughput with the disturbances off and on, interleaved, and the ratios."""
    print(f"env {ENV_ID}, {substeps} RK4 substeps, median of {repeats} interleaved runs\n")
    print(f"{'envs':>6s} " + " ".join(f"{c:>20s}" for c in WIND_CASES) + "   slowdown")
    for n in (1, 64, 1024):
        rounds = max(3, 512 // n)
        got: dict[str, list[float]] = {c: [] for c in WIND_CASES}
        for _ in range(repeats):
            for case, kwargs in WIND_CASES.items():
                got[case].append(_stepping_rate(n, substeps, rounds, **kwargs))
        med = {c: statistics.median(v) for c, v in got.items()}
        slow = " ".join(f"{med['off'] / med[c]:.2f}×" for c in list(WIND_CASES)[1:])
        print(f"{n:6d} " + " ".join(f"{med[c]:20,.0f}" for c in WIND_CASES) + f"   {slow}")


def kernel_parts(repeats: int) -> None:
    """µs per step of 1024 Flip envs (1 substep): the compiled parts alone and the whole step."""
    from quad_env.sim import _kernel

    n = 1024
    venv = gym.make_vec(
        ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", physics_substeps=1
    )
    actions = [np.random.default_rng(k).uniform(-1, 1, (n, 4)) for k in range(50)]
    venv.reset(seed=0)
    for a in actions:  # the episodes' ends spread out; states of random flights
        venv.step(a)
    pipe = venv.unwrapped.pipeline  # type: ignore[attr-defined]
    plant = pipe.plant
    start, refs, every = plant.state.copy(), pipe.refs.copy(), np.arange(n)

    def timed(fn: object, reps: int = 300) -> float:
        """Median over ``repeats`` of µs per call, the states restored before each call."""
        out = []
        for _ in range(repeats):
            t = 0.0
            for _ in range(reps):
                plant.state[:] = start
                t0 = time.perf_counter()
                fn()  # type: ignore[operator]
                t += time.perf_counter() - t0
            out.append(t / reps * 1e6)
        return statistics.median(out)

    a = actions[0]
    parts = {
        "integration (RK4, 1 substep)": timed(
            lambda: _kernel.integrate(
                plant.state, plant.cmd, plant.params, plant.settings, _kernel.still_air()
            )
        ),
        "observation, reward, flags": timed(
            lambda: _kernel.observe_rows(plant.batch, every, refs, plant.settings)
        ),
        "compiled step (both, actions clipped)": timed(
            lambda: _kernel.env_step(a, plant.batch, refs, plant.settings)
        ),
    }
    venv.reset(seed=0)
    for a in actions:
        venv.step(a)
    whole = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(400):
            venv.step(actions[k % 50])
        whole.append((time.perf_counter() - t0) / 400 * 1e6)
    parts["VectorEnv.step with resets (all of it)"] = statistics.median(whole)
    print(f"{ENV_ID}, 1024 envs, 1 RK4 substep, median of {repeats}\n")
    print(f"{'part':42s} {'µs per step':>12s} {'env-steps/s alone':>18s}")
    for name, us in parts.items():
        print(f"{name:42s} {us:12.1f} {n / us * 1e6:18,.0f}")


def compare(baseline: str, steps: int, repeats: int) -> None:
    """Throughput of revision ``baseline`` and of the working tree, interleaved, with ratios."""
    from _trees import ROOT, baseline_tree, worker

    runs: dict[str, list[dict[str, list[float]]]] = {"baseline": [], "this tree": []}
    with baseline_tree(baseline) as base:
        for _ in range(repeats):
            for name, tree in (("baseline", base), ("this tree", ROOT)):
                runs[name].append(worker(__file__, tree, ["--steps", str(steps)]))
    print(f"throughput, median of {repeats} interleaved runs: baseline {baseline} vs this tree\n")
    print(f"{'what':38s} {'substeps':>8s} {'baseline':>12s} {'this tree':>12s} {'ratio':>6s}")
    for row in RATE_ROWS:
        for j, sub in enumerate((4, 1)):
            b = statistics.median(r[row][j] for r in runs["baseline"])
            c = statistics.median(r[row][j] for r in runs["this tree"])
            print(f"{row:38s} {sub:8d} {b:12,.0f} {c:12,.0f} {c / b:6.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=20_000, help="single-env steps per run")
    parser.add_argument("--baseline", metavar="REV", help="compare with this git revision")
    parser.add_argument("--wind", action="store_true", help="cost of wind, kicks, latency")
    parser.add_argument("--kernel", action="store_true", help="the compiled step's parts")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.wind:
        wind_cost(args.repeats)
        return
    if args.kernel:
        kernel_parts(args.repeats)
        return
    if args.worker:  # one measurement round of the quad_env on PYTHONPATH, as JSON
        print(json.dumps(rates(args.steps, 1)))
        return
    if args.baseline:
        compare(args.baseline, args.steps, args.repeats)
        return

    print(f"env {ENV_ID}, median of {args.repeats} runs\n")
    print(f"{'what':42s} {'4 RK4 substeps':>16s} {'1 RK4 substep':>16s}")
    for name, row in rates(args.steps, args.repeats).items():
        print(f"{name + ' (steps/s)':42s} {row[0]:16,.0f} {row[1]:16,.0f}")
    row = [numpy_twin_rate(1024, s, 50, args.repeats) for s in (4, 1)]
    print(f"{'NumPy twin, 1024 envs, dynamics only':42s} {row[0]:16,.0f} {row[1]:16,.0f}")

    print("\nintegration error over a 2 s aggressive manoeuvre vs solve_ivp (DOP853, rtol 1e-10)")
    print(f"{'plant':8s} {'substeps':>8s} {'max |Δp| (m)':>14s} {'max attitude (deg)':>19s}")
    for plant in ("ideal", "full"):
        for s in (4, 1):
            dp, dq, peak = integration_error(plant, s)
            print(f"{plant:8s} {s:8d} {dp:14.2e} {dq:19.2e}   (peak |Ω| {peak:.1f} rad/s)")

    print("\npeers quoted in issue 2 (their authors' numbers, not measured here):")
    for name, kind, rate in PEERS:
        print(f"  {name:40s} {kind:8s} {rate:>12,d} steps/s")


if __name__ == "__main__":
    main()
