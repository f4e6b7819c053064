"""Distilled students: the network's size against flight quality and the decision's cost on a
Cortex-M4.

Run: ``.venv/bin/python benchmarks/student_size.py POLICY [POLICY ...] [--plot PATH]``, each
POLICY a shipped name (``ppo-student``) or ``sb3:PATH`` of a student meant to act alone. For
each: its weights; every default scenario and seed of ``python -m evaluate`` flown alone
(``alone:POLICY``), counted as issue 30 counts it: the scenarios it completes at >= 95 % of
those that some model-based controller completes at >= 95 % (their rows in
``docs/results/summary.json``), and those where its RMS attitude error is within
max(1.5x the best model-based controller's, 1°) (1.2x on paper tracking); and, where the
Cortex-M toolchain is (``make export-target``), its C export without the delay predictor
sized and timed under QEMU (``python -m controllers.export.target POLICY --no-predictor``).
``--plot`` draws both against the weights. Deterministic: one run is the measurement.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUMMARY = ROOT / "docs" / "results" / "summary.json"
MODEL_BASED = ("tabulated", "geometric", "pid", "mpc")


def weights(policy: str) -> tuple[int, str]:
    """Weights and biases of the policy's actor (what its C export holds), and its hidden
    layers' widths (``32×32``)."""
    import controllers
    from controllers.export.policy import layers

    net = layers(controllers.make(policy, None))
    widths = "×".join(str(w.shape[0]) for w, _, _ in net[:-1])
    return sum(w.size + b.size for w, b, _ in net), widths


def flown_alone(policy: str) -> dict[str, dict]:
    """evaluate's summary of ``alone:POLICY`` over every default scenario and seed."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "evaluate", "--controllers", f"alone:{policy}"]
        cmd += ["--no-plots", "--output", str(Path(tmp) / "out")]
        subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)
        summary = json.loads((Path(tmp) / "out" / "metrics.json").read_text())["summary"]
    return {scenario: next(iter(rows.values())) for scenario, rows in summary.items()}


def bars(rows: dict[str, dict]) -> dict[str, int]:
    """Issue 30's counts of the student's ``rows`` against the model-based controllers'."""
    reference = json.loads(SUMMARY.read_text())["summary"]
    out = {"completed": 0, "eligible": 0, "rms_met": 0, "rms_scenarios": 0}
    for scenario, ref in reference.items():
        mine = rows.get(scenario)
        mb = [ref[c] for c in MODEL_BASED if c in ref]
        if mine is None or not mb:
            continue
        if max(r["success_rate"] for r in mb) >= 0.95:
            out["eligible"] += 1
            out["completed"] += mine["success_rate"] >= 0.95
        flying = [r["rms_error_deg_mean"] for r in mb if r["success_rate"] >= 0.5]
        if flying and ("flip" in scenario or scenario == "paper-tracking"):
            best = min(flying)
            bar = 1.2 * best if scenario == "paper-tracking" else max(1.5 * best, 1.0)
            out["rms_scenarios"] += 1
            out["rms_met"] += mine["rms_error_deg_mean"] <= bar
    return out


def on_target(policy: str) -> dict | None:
    """The export without predictor on the Cortex-M4 (None without the toolchain)."""
    if shutil.which("arm-none-eabi-gcc") is None or shutil.which("qemu-system-arm") is None:
        return None
    from controllers.export import without_predictor
    from controllers.export.target import measure
    from quad_env import QuadrotorParams

    return measure(policy, QuadrotorParams(), **without_predictor(policy))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("policies", nargs="+", help="shipped names or sb3:PATH of students")
    p.add_argument("--plot", default=None, help="write the size-quality figure here (PNG)")
    args = p.parse_args()
    print(
        "| student | hidden units | weights | ≥ 95 % alone | RMS bar met | flash (.rodata) KB | "
        "instructions median / max | worst µs at 168 MHz |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    rows = []
    for policy in args.policies:
        (n, widths), counts, m4 = weights(policy), bars(flown_alone(policy)), on_target(policy)
        rows.append((widths, n, counts, m4))
        if m4 is None:
            target = "— | — | —"
        else:
            i = m4["instructions"]
            target = (
                f"{m4['object']['.rodata'] / 1024:.0f} | {i['median']:,.0f} / {i['max']:,.0f} | "
                f"{i['max_us_at_168MHz']:.0f}"
            )
        print(
            f"| {policy} | {widths} | {n:,} | {counts['completed']} of {counts['eligible']} | "
            f"{counts['rms_met']} of {counts['rms_scenarios']} | {target} |",
            flush=True,
        )
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.6))
        n = [r[1] for r in rows]
        left.plot(n, [r[2]["completed"] for r in rows], "o-", label="scenarios at ≥ 95 %")
        left.plot(n, [r[2]["rms_met"] for r in rows], "s--", label="RMS bar met")
        left.axhline(rows[0][2]["eligible"], color="grey", lw=0.8, ls=":", label="eligible")
        for widths, x, counts, _ in rows:
            left.annotate(widths, (x, counts["completed"] + 0.4), fontsize=7, ha="center")
        left.set_xscale("log")
        left.set_xlabel("weights")
        left.set_ylabel("scenarios, flown alone")
        left.set_title("evaluate's default scenarios (issue 30's counts)", fontsize=9)
        left.legend(fontsize=7)
        timed = [(r[1], r[3]["instructions"]["max_us_at_168MHz"]) for r in rows if r[3]]
        if timed:
            right.plot(*zip(*timed, strict=True), "o-")
            right.axhline(10_000, color="red", lw=0.8, ls=":", label="the 10 ms period")
            right.set_yscale("log")
            right.legend(fontsize=7)
        right.set_xscale("log")
        right.set_xlabel("weights")
        right.set_ylabel("worst decision, µs at 168 MHz")
        right.set_title("C export on a Cortex-M4 (one instruction per cycle)", fontsize=9)
        fig.suptitle("distilled students: network size against flight quality and M4 time")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)


if __name__ == "__main__":
    main()
