"""The tabulated controller's float C export against its double one, decision by decision.

Run: ``.venv/bin/python benchmarks/float_parity.py [--seeds 8] [--vehicles crazyflie iris]``.
Both exports of the controller the export holds (11 rate points, 16-bit values, the bounded
search) decide on the observations of the Python controller's own flights, the float export's
state set from the double's at every step (``controllers.export.parity.three_builds``): on
the paper vehicle the flights of ``tests/test_export.py`` (paper, planned, planned 720° limit
roll, the wide robust flips), on each other vehicle its planned flip. For each flight: the
decisions, whether the double export equals Python bit for bit, the float export's largest
action difference (median / p99 / max), the share within 1e-4 and beyond 0.1, the share whose
chosen u agrees to 1e-4 (the action magnifies u's difference near zero speed) and the median
difference of the prediction at the chosen input (Prediction M). Deterministic: one run is
the measurement.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from controllers.export import export
from controllers.export.parity import three_builds
from evaluate.scenarios import ROBUST_WIDE_ENV

#: The paper vehicle's flights (those of tests/test_export.py).
PAPER_FLIGHTS = {
    "paper flip": {},
    "planned flip": {"reference": "planned"},
    "planned 720° at 0.6 s": {"reference": "planned", "n_flips": 2, "flip_duration": 0.6},
    "wide robust planned flip": {**ROBUST_WIDE_ENV, "reference": "planned"},
    "wide robust flip": dict(ROBUST_WIDE_ENV),
}


def compare(kwargs: dict, seeds: int, folder: Path, steps: int = 400) -> dict:
    """One flight's decisions by Python, the double and the float export (see the module)."""
    run = three_builds(
        kwargs, seeds, steps,
        lambda params: export("tabulated", folder / "double", params, "double"),
        lambda params: export("tabulated", folder / "float", params, "float"),
    )  # fmt: skip
    g = np.abs(run["float"] - run["double"]).max(axis=1)
    u_gap = np.abs(run["u_float"] - run["u_double"]).max(axis=1)
    pred_gap = np.abs(run["pred_float"] - run["pred_double"]).max(axis=1)
    return {
        "decisions": len(g), "double == Python": np.array_equal(run["python"], run["double"]),
        "median": np.median(g), "p99": np.percentile(g, 99), "max": g.max(),
        "within 1e-4": np.mean(g <= 1e-4), "beyond 0.1": np.mean(g > 0.1),
        "u within 1e-4": np.mean(u_gap <= 1e-4), "prediction median": np.median(pred_gap),
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument(
        "--vehicles", nargs="*", default=["crazyflie", "iris", "x500"],
        help="presets flown besides the paper's vehicle (their planned flip)",
    )  # fmt: skip
    args = parser.parse_args()
    flights = {f"paper: {k}": v for k, v in PAPER_FLIGHTS.items()}
    flights.update(
        {f"{v}: planned flip": {"params": v, "reference": "planned"} for v in args.vehicles}
    )
    print("| flight | decisions | double == Python | float vs double median / p99 / max | "
          "within 1e-4 | beyond 0.1 | u within 1e-4 | Prediction M median |")  # fmt: skip
    print("|---|---:|---|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as work:
        for i, (name, kwargs) in enumerate(flights.items()):
            r = compare(kwargs, args.seeds, Path(work) / str(i))
            print(
                f"| {name} | {r['decisions']} | {'yes' if r['double == Python'] else 'NO'} | "
                f"{r['median']:.1e} / {r['p99']:.1e} / {r['max']:.2g} | "
                f"{r['within 1e-4']:.2%} | {r['beyond 0.1']:.2%} | {r['u within 1e-4']:.2%} | "
                f"{r['prediction median']:.1e} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
