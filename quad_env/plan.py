"""``python -m quad_env.plan``: plan a flip, or a bank of durations, and print what it is."""

from __future__ import annotations

import argparse
import sys

from quad_env.params import QuadrotorParams
from quad_env.planner import (
    OBJECTIVE,
    grid_durations,
    plan_bank,
    plan_flip,
    shortest_duration,
)
from quad_env.plant import PLANTS
from quad_env.references import FLIP_AXES, axis_degrees


def main(argv: list[str] | None = None) -> int:
    """``python -m quad_env.plan``: plan a flip (or a bank of them) and print it."""
    parser = argparse.ArgumentParser(
        prog="python -m quad_env.plan", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--axis", default="x", help="x, y or degrees from x toward y")
    parser.add_argument("--turns", type=int, default=1)
    parser.add_argument("--duration", type=float, default=1.0, help="s (whole periods)")
    parser.add_argument("--plant", choices=PLANTS, default="full")
    parser.add_argument("--objective", choices=("band", "loss", "time"), default=OBJECTIVE)
    parser.add_argument("--vehicle", default="paper", help="a QuadrotorParams preset")
    parser.add_argument(
        "--bank", nargs=2, type=float, metavar=("LOW", "HIGH"), help="plan every duration"
    )
    args = parser.parse_args(argv)
    try:
        axis: str | float = args.axis
        if args.axis not in FLIP_AXES:
            try:
                axis = float(args.axis)
            except ValueError:
                axis_degrees(args.axis)  # raises the message that says what an axis is
        params = QuadrotorParams.preset(args.vehicle)
        if args.bank:
            bank = plan_bank(grid_durations(*args.bank), axis, args.turns, params, args.plant)
            plans = list(bank.values())
        else:
            plans = [plan_flip(args.duration, axis, args.turns, params, args.plant, args.objective)]
        shortest = shortest_duration(axis, args.turns, params, args.plant)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"shortest planned flip: {shortest:.2f} s")
    print("duration_s  margin  altitude_loss_m  altitude_band_m  solve_s")
    for p in plans:
        print(
            f"{p.duration:10.2f}  {p.margin:6.3f}  {p.altitude_loss:15.4f}  "
            f"{p.altitude_band:15.4f}  {p.solve_time:7.2f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
