"""What breaks the robust flips: model error alone, then + wind, + latency, one at a time.

Run: ``.venv/bin/python benchmarks/robust_ablation.py [--episodes 200] [--wide]
[--controllers tabulated geometric pid]``. It registers variants of ``robust-flip`` and
``robust-planned-flip`` (same vehicles, drawn by the env from the seeds) that switch the wind
and the latencies on one at a time, runs them through ``python -m evaluate`` and prints each
variant's success rate with its Wilson 95 % interval. ``--wide`` starts instead from the
robust scenarios as they are and widens one range at a time to the wide scenarios'
(``robust-wide-flip``, ``robust-wide-planned-flip``).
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
_WIDE = S.ROBUST_WIDE
#: --wide: the robust scenarios' env, one range at a time widened to the wide scenarios'.
WIDE_VARIANTS = {
    "the robust scenarios (±20 %, τ ≤ 2×, ≤ 1 step)": {},
    "+ mass and inertia ±40 %": {
        "randomize": dataclasses.replace(
            S.ROBUST, mass=_WIDE.mass, Ix=_WIDE.Ix, Iy=_WIDE.Iy, Iz=_WIDE.Iz
        )
    },
    "+ motor τ 0.01–0.08 s": {
        "randomize": dataclasses.replace(S.ROBUST, motor_tau=_WIDE.motor_tau)
    },
    "+ 0–2 steps of both latencies": {"sensors": S.ROBUST_WIDE_ENV["sensors"]},
    "all three (the wide scenarios)": {
        "randomize": _WIDE,
        "sensors": S.ROBUST_WIDE_ENV["sensors"],
    },
}
CONTROLLERS = ("tabulated", "geometric", "pid")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200, help="vehicles per variant")
    parser.add_argument(
        "--wide", action="store_true", help="widen the robust scenarios' ranges one at a time"
    )
    parser.add_argument(
        "--controllers", nargs="+", default=list(CONTROLLERS), help="controllers to fly"
    )
    args = parser.parse_args()
    controllers = tuple(args.controllers)
    names: dict[str, tuple[str, str]] = {}
    base_env = S.ROBUST_ENV if args.wide else {"params": S.DRAG_VEHICLE, "randomize": S.ROBUST}
    for label, extra in (WIDE_VARIANTS if args.wide else VARIANTS).items():
        for base in ("robust-flip", "robust-planned-flip"):
            sc = S.SCENARIOS[base]
            kwargs = {**base_env, **extra}
            if "reference" in sc.env_kwargs:
                kwargs["reference"] = sc.env_kwargs["reference"]
            name = f"{base}/{len(names)}"
            S.SCENARIOS[name] = dataclasses.replace(sc, name=name, env_kwargs=kwargs)
            names[name] = (label, base)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        argv = ["--scenarios", *names, "--controllers", *controllers, "--no-plots"]
        evaluate([*argv, "--episodes", str(args.episodes), "--output", str(out)])
        summary = json.loads((out / "metrics.json").read_text())["summary"]
    print(f"\nsuccess over {args.episodes} vehicles each ({' / '.join(controllers)}):\n")
    for name, (label, base) in names.items():
        cells = []
        for c in controllers:
            a = summary[name][c]
            lo, hi = a["success_ci_low"], a["success_ci_high"]
            cells.append(f"{a['success_rate']:.0%} [{lo:.0%}–{hi:.0%}]")
        print(f"{base:20s} {label:48s} " + "  ".join(cells))


if __name__ == "__main__":
    main()
