"""The tabulated controller's cost and tracking, side by side with an online one-step solver.

Run: ``.venv/bin/python benchmarks/tabulated_controller.py [--plant full|ideal]``. Prints

* the prediction-map build time (median of ``--repeats`` fresh builds) and the table memory;
* the time of one decision for one observation over 2,000 steps of 1 s flips (median and
  maximum, through ``predict`` and for the compiled step alone), with the walk's iterations;
* the same figures for an *online* controller that solves the same one-step problem, eq. (9),
  every step by RK4 integration of the model (:func:`quad_env.sim.dynamics.integrate`) inside
  ``scipy.optimize.minimize`` (L-BFGS-B, bounds = the rotor box), with the same observer,
  internal references and adaptation (the compiled blocks of the tabulated controller);
* both controllers' tracking errors on the paper's two tests.

``--baseline REV`` times the decision of this tree and of the git revision REV side by side
(a temporary worktree, ``--repeats`` rounds of one fresh process per tree in turn): the
compiled step alone and through ``predict`` over the same flip, median and maximum, and
the tracking error, which must agree.

``--tail 100000`` prints instead the p50/p99/p99.9/max of the decision time over that many
decisions of flips of every kind (the paper's "completely bounded" execution time), beside
the same figures for a fixed amount of work (what the machine adds) and the map reads per
decision against the search's budget.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from scipy.optimize import minimize

import controllers
import quad_env
from controllers.tabulated.controller import TabulatedController
from controllers.tabulated.error_adaptation import adapt
from controllers.tabulated.internal_reference import reference_targets
from controllers.tabulated.observer import X_RATE, X_ROTOR, X_SIZE, X_VZ, observe_outputs
from controllers.tabulated.prediction_map import PredictionMap
from controllers.tabulated.simplex_search import DIAGNOSTICS
from quad_env import OBS_DIM, TS, dynamics, rotations
from quad_env.infra.jit import njit as _jit

ROOT = Path(__file__).resolve().parent.parent


class OnlineController:
    """Figure 3 with "Prediction M" and "Search U" replaced by an online optimisation.

    Each step minimises ``||W (y^g − (y(u) − ε̄))||²`` over u ∈ [0, 1]⁴, where y(u) integrates
    the model over Ts from the observed state by RK4 (``substeps`` steps).
    """

    def __init__(self, tab: TabulatedController, substeps: int = 4) -> None:
        self.tab = tab
        self.params = tab.params
        self.motor = tab.map.motor is not None
        self.substeps = substeps
        self.evaluations = 0
        self.reset()

    def reset(self) -> None:
        self.u = np.full(4, (self.params.hover_omega / self.params.omega_max) ** 2)
        self.eps = np.zeros(4)
        self.pred: np.ndarray | None = None

    def outputs(self, state: np.ndarray, u: np.ndarray) -> np.ndarray:
        self.evaluations += 1
        cmd = self.params.omega_max * np.sqrt(np.clip(u, 0.0, 1.0))
        nxt = dynamics.integrate(state, cmd, self.params, TS, self.substeps, self.motor)
        return np.r_[nxt[10:13], nxt[5]]

    def predict(self, obs: np.ndarray, state=None, episode_start=None, deterministic=True):
        tab = self.tab
        cfg = tab._settings[0]  # the tabulated controller's settings record
        idx, scale = cfg["idx"], cfg["scale"]
        xs = np.zeros(X_SIZE)
        z = observe_outputs(obs.astype(np.float64), idx, scale, xs)
        if self.pred is not None:
            adapt(self.eps, self.pred, xs[: X_VZ + 1], tab.adaptation.alpha)
        target = np.empty(4)
        w = tab._weights.copy()
        w[3] = cfg["vertical_weights"][1 if quad_env.OBS.get(obs, "thrust_ref")[0] > 0 else 0]
        reference_targets(
            obs.astype(np.float64),
            idx,
            scale,
            xs,
            z,
            cfg["decays"],
            cfg["altitude_gains"],
            w,
            target,
        )
        plant = np.zeros(17)
        plant[3:6] = quad_env.OBS.get(obs, "vel")
        plant[6:10] = quad_env.OBS.get(obs, "q")
        plant[10:13] = xs[X_RATE : X_RATE + 3]
        plant[13:] = xs[X_ROTOR : X_ROTOR + 4] * self.params.omega_max

        def cost(u: np.ndarray) -> float:
            r = target - w * (self.outputs(plant, u) - self.eps)
            return float(r @ r)

        res = minimize(cost, self.u, method="L-BFGS-B", bounds=[(0.0, 1.0)] * 4)
        self.u = np.clip(res.x, 0.0, 1.0)
        self.pred = self.outputs(plant, self.u)
        return (2.0 * np.sqrt(self.u) - 1.0).astype(np.float32), state


def run(env, ctrl, steps: int, seed: int = 0) -> dict[str, float]:
    """Episodes until ``steps`` decisions; per-decision times and attitude errors (deg)."""
    times, errors, after_2s = [], [], []
    k = 0
    while k < steps:
        obs, _ = env.reset(seed=seed)
        ctrl.reset()
        done, t = False, 0
        while not done and k < steps:
            t0 = time.perf_counter_ns()
            action, _ = ctrl.predict(obs)
            times.append(time.perf_counter_ns() - t0)
            obs, _, term, trunc, info = env.step(action)
            err = np.degrees(rotations.geodesic_angle(info["state"][6:10], info["reference"]["q"]))
            errors.append(err)
            if t >= 200:
                after_2s.append(err)
            done, k, t = term or trunc, k + 1, t + 1
    us = np.array(times) / 1e3
    e = np.array(after_2s if after_2s else errors)
    return {
        "median_us": float(np.median(us)),
        "max_us": float(us.max()),
        "rms_deg": float(np.sqrt(np.mean(e**2))),
        "max_deg": float(np.max(errors)),
    }


def kernel_times(ctrl: TabulatedController, env, steps: int) -> tuple[float, float, list[int]]:
    """Time of the compiled decision alone (no Python around it) over a flip's observations."""
    obs_log = []
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    while len(obs_log) < steps:
        obs_log.append(obs.astype(np.float64))
        action, _ = ctrl.predict(obs)
        obs, _, term, trunc, _ = env.step(action)
        if term or trunc:
            obs, _ = env.reset(seed=0)
            ctrl.reset()
    ctrl.reset()
    times, reads = [], []
    a, diag = np.empty(4), np.empty(DIAGNOSTICS)
    for o in obs_log:
        t0 = time.perf_counter_ns()
        ctrl.decide_row(0, o, a, diag)
        times.append(time.perf_counter_ns() - t0)
        reads.append(int(diag[4]))
    us = np.array(times) / 1e3
    return float(np.median(us)), float(us.max()), reads


@_jit
def _fixed_work(n: int) -> float:  # pragma: no cover - compiled
    """A compiled loop of fixed work: what the machine adds to a constant amount of it."""
    s = 0.0
    for i in range(n):
        s += math.sqrt(i + 0.5)
    return s


def _calibrate(target_us: float) -> int:
    """Loop length of :func:`_fixed_work` whose median time is about ``target_us``."""
    n = 1000
    _fixed_work(n)
    for _ in range(3):
        times = []
        for _ in range(200):
            t0 = time.perf_counter_ns()
            _fixed_work(n)
            times.append(time.perf_counter_ns() - t0)
        n = max(1, int(n * target_us * 1e3 / float(np.median(times))))
    return n


def tail_latency(plant: str, decisions: int) -> None:
    """Percentiles of the decision time over ``decisions`` decisions after a warm-up.

    Flips of every kind evaluate runs (paper and planned, roll and pitch, 0.5–1.5 s) one after
    another through ``predict`` (one observation, as on a vehicle); a twin controller makes
    the same decision through the compiled step alone, timed by the wall clock and by the
    thread's CPU clock (which does not count time the OS gave to other work). Beside them, a
    compiled loop of fixed work of about the median decision's length shows what this
    machine adds to a constant amount of work (its own tail is the machine's, not the
    controller's). The garbage collector is off while timing (a control loop would not let
    it run mid-decision); it runs between flips. Prints p50, p99, p99.9 and the maximum, µs,
    and the map reads per decision against the search's budget.
    """
    env = gym.make(
        "quad_env/Flip-v1", plant=plant, axis="random", flip_duration=(0.5, 1.5),
        reference="planned",
    )  # fmt: skip
    paper = gym.make("quad_env/Flip-v1", plant=plant, axis="random", flip_duration=(0.5, 1.5))
    tab = controllers.make("tabulated", env, progress=False)
    twin = controllers.make("tabulated", env, progress=False)  # the compiled step alone
    columns = ("through predict", "compiled step alone", "compiled step, CPU clock", "fixed work")
    times = np.empty((len(columns), decisions))
    reads = np.empty(decisions)
    a, diag = np.empty(4), np.empty(DIAGNOSTICS)
    k, episode, n_work = -2000, 0, 0  # the first 2000 decisions warm up
    wall, cpu = time.perf_counter_ns, time.thread_time_ns
    while k < decisions:
        if k >= 0 and n_work == 0:
            n_work = _calibrate(float(np.median(times[1, :k])) if k > 100 else 30.0)
        e = (env, paper)[episode % 2]
        obs, _ = e.reset(seed=episode)
        tab.reset()
        twin.reset()
        twin.prepare(1)
        episode += 1
        done = False
        gc.collect()
        gc.disable()
        while not done and k < decisions:
            o = obs.astype(np.float64)
            t0 = wall()
            action, _ = tab.predict(obs)
            t1 = wall()
            c1 = cpu()
            twin.decide_row(0, o, a, diag)  # the same decision by a twin, compiled step only
            c2 = cpu()
            t2 = wall()
            _fixed_work(n_work)
            t3 = wall()
            if k >= 0 and n_work:
                times[:, k] = (t1 - t0, t2 - t1, c2 - c1, t3 - t2)
                reads[k] = diag[4]
            obs, _, term, trunc, _ = e.step(action)
            done = term or trunc
            k += 1 if (k < 0 or n_work) else 0
        gc.enable()
    times /= 1e3
    print(
        f"decision time over {decisions:,} decisions ({episode} flips, plant={plant}, "
        f"garbage collector off while timing), µs:"
    )
    print(f"{'':26s} {'p50':>8s} {'p99':>8s} {'p99.9':>8s} {'max':>8s}")
    for name, t in zip(columns, times, strict=True):
        p = np.percentile(t, [50, 99, 99.9])
        print(f"{name:26s} {p[0]:8.1f} {p[1]:8.1f} {p[2]:8.1f} {t.max():8.1f}")
    p = np.percentile(reads, [50, 99, 99.9])
    budget = tab.search.max_evaluations
    print(
        f"{'map reads per decision':26s} {p[0]:8.0f} {p[1]:8.0f} {p[2]:8.0f} {reads.max():8.0f}"
        f"  (budget {budget})"
    )
    # the longest decisions the budget allows: the bound on the work, timed
    heavy = reads >= budget - budget // 8
    if heavy.any():
        t = times[1, heavy]
        p = np.percentile(t, [50, 99])
        print(
            f"the {heavy.sum()} decisions with >= {budget - budget // 8} map reads, compiled "
            f"step: p50 {p[0]:.1f}, p99 {p[1]:.1f}, max {t.max():.1f} µs (CPU clock p50 "
            f"{np.median(times[2, heavy]):.1f})"
        )


def decision_times(plant: str, steps: int) -> dict[str, float]:
    """One round of ``--baseline``: the decision times of the quad_env/controllers on the
    path (compiled step alone; through ``predict``) and the tracking error of a flip."""
    flip = gym.make("quad_env/Flip-v1", plant=plant)
    tab = controllers.make("tabulated", flip, progress=False)
    kernel_times(tab, flip, 200)  # warm-up (compiled code loaded, caches touched)
    med, mx, _ = kernel_times(tab, flip, steps)
    f = run(flip, tab, steps)
    return {
        "compiled median": med,
        "compiled max": mx,
        "predict median": f["median_us"],
        "predict max": f["max_us"],
        "flip max error deg": f["max_deg"],
    }


def compare(revision: str, plant: str, steps: int, repeats: int) -> None:
    """Decision times of ``revision`` and of this tree, interleaved, with their ratios."""
    from _trees import baseline_tree, worker

    runs: dict[str, list[dict[str, float]]] = {"baseline": [], "this tree": []}
    with baseline_tree(revision) as base:
        for _ in range(repeats + 1):  # the first round compiles each tree's code: dropped
            for name, tree in (("baseline", base), ("this tree", ROOT)):
                runs[name].append(worker(__file__, tree, ["--plant", plant, "--steps", str(steps)]))
    print(
        f"tabulated decision ({plant} plant, {steps} steps of a 1 s flip), µs, median of "
        f"{repeats} interleaved runs: baseline {revision} vs this tree\n"
    )
    print(f"{'what':22s} {'baseline':>10s} {'this tree':>10s} {'ratio':>6s}")
    for key in runs["baseline"][0]:
        b = statistics.median(r[key] for r in runs["baseline"][1:])
        c = statistics.median(r[key] for r in runs["this tree"][1:])
        print(f"{key:22s} {b:10.2f} {c:10.2f} {c / b:6.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", metavar="REV", help="time beside this git revision")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--plant", default="full", choices=quad_env.PLANTS)
    parser.add_argument("--repeats", type=int, default=3, help="fresh map builds to time")
    parser.add_argument("--steps", type=int, default=2000, help="decisions to time")
    parser.add_argument("--online-steps", type=int, default=2000)
    parser.add_argument(
        "--tail", type=int, default=0, metavar="N",
        help="only the decision-time percentiles over N decisions (e.g. 100000)",
    )  # fmt: skip
    args = parser.parse_args()
    plant = args.plant
    if args.worker:  # one round of --baseline for the packages on PYTHONPATH, as JSON
        print(json.dumps(decision_times(plant, args.steps)))
        return
    if args.baseline:
        compare(args.baseline, plant, args.steps, args.repeats)
        return
    if args.tail:
        tail_latency(plant, args.tail)
        return

    flip = gym.make("quad_env/Flip-v1", plant=plant)
    tab = controllers.make("tabulated", flip, progress=False)
    tau = tab.map.motor_tau
    builds = []
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            PredictionMap.load_or_build(tab.params, tab.map.spec, tau, tmp, progress=False)
            builds.append(time.perf_counter() - t0)
    print(
        f"plant={plant}  map: {tab.map.rotation.values.shape[0]:,} + "
        f"{tab.map.vertical.values.shape[0]} + "
        f"{0 if tab.map.motor is None else tab.map.motor.values.shape[0]} grid points, "
        f"{tab.map.nbytes / 2**20:.1f} MiB of tables, build {statistics.median(builds):.2f} s "
        f"(median of {len(builds)})"
    )

    med, mx, reads = kernel_times(tab, flip, args.steps)
    print(
        f"compiled decision alone over {args.steps} flip steps: median {med:.1f} µs, "
        f"max {mx:.1f} µs; map reads median {np.median(reads):.0f}, max {max(reads)} "
        f"(budget {tab.search.max_evaluations})"
    )

    online = OnlineController(tab)
    rows = []
    for name, ctrl, steps in (
        ("tabulated", tab, args.steps),
        ("online RK4 + minimize", online, args.online_steps),
    ):
        f = run(flip, ctrl, steps)
        track_env = gym.make("quad_env/AttitudeTracking-v1", plant=plant)
        t = run(track_env, ctrl, 1000)
        rows.append((name, f, t))
    print(
        f"\n{'controller':24s} {'decision µs (median / max)':>28s} "
        f"{'flip max err°':>14s} {'tracking RMS° after 2 s':>24s}"
    )
    for name, f, t in rows:
        print(
            f"{name:24s} {f['median_us']:14.1f} / {f['max_us']:9.1f}   {f['max_deg']:12.2f}  "
            f"{t['rms_deg']:20.3f}"
        )
    ratio = rows[1][1]["median_us"] / rows[0][1]["median_us"]
    print(
        f"\nthe tabulated decision is {ratio:.0f}x faster (median); online model evaluations "
        f"per decision: {online.evaluations / (args.online_steps + 1000):.0f}"
    )
    assert OBS_DIM == quad_env.OBS.dim


if __name__ == "__main__":
    main()
