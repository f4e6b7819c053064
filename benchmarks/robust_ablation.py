"""What breaks the robust flips: model error alone, then + wind, + latency, one at a time.

Run: ``.venv/bin/python benchmarks/robust_ablation.py [--episodes 200]``. It registers
variants of ``robust-flip`` and ``robust-planned-flip`` (same vehicles, drawn by the env from
the seeds) that switch the wind and the latencies on one at a time, runs them through
``python -m evaluate`` for the tabulated, geometric and PID controllers, and prints each
variant's success rate with its Wilson 95 % interval.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
from pathlib import Path

from evaluate import scenarios as S
from evaluate.__main__ import main as evaluate

VARIANTS = {
    "model error only": {},
    "+ wind": {"wind": S.ROBUST_ENV["wind"]},
    "+ both latencies": {"sensors": S.ROBUST_ENV["sensors"]},
    "+ observation delay": {"sensors": {"observation_delay": (0, 1)}},
    "+ action delay": {"sensors": {"action_delay": (0, 1)}},
    "+ wind + both latencies (the scenarios)": {
        "wind": S.ROBUST_ENV["wind"],
        "sensors": S.ROBUST_ENV["sensors"],
    },
}
CONTROLLERS = ("tabulated", "geometric", "pid")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200, help="vehicles per variant")
    args = parser.parse_args()
    names: dict[str, tuple[str, str]] = {}
    for label, extra in VARIANTS.items():
        for base in ("robust-flip", "robust-planned-flip"):
            sc = S.SCENARIOS[base]
            kwargs = {"params": S.DRAG_VEHICLE, "randomize": S.ROBUST, **extra}
            if "reference" in sc.env_kwargs:
                kwargs["reference"] = sc.env_kwargs["reference"]
            name = f"{base}/{len(names)}"
            S.SCENARIOS[name] = dataclasses.replace(sc, name=name, env_kwargs=kwargs)
            names[name] = (label, base)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        argv = ["--scenarios", *names, "--controllers", *CONTROLLERS, "--no-plots"]
        evaluate([*argv, "--episodes", str(args.episodes), "--output", str(out)])
        summary = json.loads((out / "metrics.json").read_text())["summary"]
    print(f"\nsuccess over {args.episodes} vehicles each ({' / '.join(CONTROLLERS)}):\n")
    for name, (label, base) in names.items():
        cells = []
        for c in CONTROLLERS:
            a = summary[name][c]
            lo, hi = a["success_ci_low"], a["success_ci_high"]
            cells.append(f"{a['success_rate']:.0%} [{lo:.0%}–{hi:.0%}]")
        print(f"{base:20s} {label:42s} " + "  ".join(cells))


if __name__ == "__main__":
    main()
