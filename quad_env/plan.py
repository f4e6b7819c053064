"""``python -m quad_env.plan``: plan a flip, or a bank of durations, and print what it is.

``--ship-bank`` writes the plans the package ships (``quad_env/data/plans``): every planned
flip of the task mixes of :data:`SHIPPED_MIXES` (one and two rolls and pitches, from the
shortest plan to 1.5 s, and where a mix has them the flips about every 45° axis) with their
shortest durations: the default mix of the paper's vehicle on both plants (every period), and
the mix the shipped general policy and the student train on. To make them
anew: ``rm -r quad_env/data/plans`` and run it with an empty ``QUAD_CACHE_DIR`` (about 860
solves). ``--ship-cache`` adds every plan of the cache the bank lacks: after
``QUAD_CACHE_DIR=$(mktemp -d) python -m evaluate``, the plans the default evaluation solves
beyond the mixes (the vehicle zoo's limit searches, the drag vehicle's limits), so that its
first run solves none.
"""

from __future__ import annotations

import argparse
import sys

from quad_env.infra.cache import cache_dir
from quad_env.planning.planner import (
    BANK_DIR,
    OBJECTIVE,
    grid_durations,
    plan_bank,
    plan_flip,
    ship_bank,
    ship_cache,
    shortest_duration,
)
from quad_env.planning.references import FLIP_AXES, axis_degrees
from quad_env.sim.params import QuadrotorParams
from quad_env.sim.plant import PLANTS


def main(argv: list[str] | None = None) -> int:
    """``python -m quad_env.plan``: plan a flip (or a bank of them) and print it."""
    parser = argparse.ArgumentParser(
        prog="python -m quad_env.plan", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--axis", default="x", help="x, y or degrees from x toward y")
    parser.add_argument("--turns", type=int, default=1)
    parser.add_argument("--duration", type=float, default=1.0, help="s (whole periods)")
    parser.add_argument("--plant", choices=PLANTS, default=None, help="full (default) or ideal")
    parser.add_argument("--objective", choices=("band", "loss", "time"), default=OBJECTIVE)
    parser.add_argument("--vehicle", default="paper", help="a QuadrotorParams preset")
    parser.add_argument(
        "--bank", nargs=2, type=float, metavar=("LOW", "HIGH"), help="plan every duration"
    )
    parser.add_argument(
        "--ship-bank",
        action="store_true",
        help=f"write the plans of the shipped task mixes (SHIPPED_MIXES) into {BANK_DIR}",
    )
    parser.add_argument(
        "--ship-cache",
        action="store_true",
        help=f"copy every plan of the cache that {BANK_DIR} lacks into it",
    )
    args = parser.parse_args(argv)
    if args.ship_cache:
        written = ship_cache()
        print(f"{len(written)} entries of {cache_dir() / 'plans'} written to {BANK_DIR}")
        return 0
    if args.ship_bank:
        for fields, plant, step, any_axis in SHIPPED_MIXES:
            if args.plant and plant != args.plant:
                continue
            params = QuadrotorParams().replace(**fields)
            written = ship_bank(mix_requests(params, plant, step, any_axis), params, plant)
            print(f"{fields or 'paper vehicle'}, {plant} plant, every {step:g} s: "
                  f"{len(written)} entries written to {BANK_DIR}")  # fmt: skip
        return 0
    args.plant = args.plant or "full"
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


#: The task mixes whose plans the package ships: (nominal vehicle's fields other than the
#: paper's, plant, duration_step, with the any-axis flips). The paper's vehicle on both plants
#: at every period, and the mix of ``models/ppo_general`` and ``models/ppo_student`` (their
#: rotor drag; the student's any-axis task; ``tests/test_plan_bank.py`` checks that every
#: shipped policy's TaskMix is here), so that making it solves nothing.
SHIPPED_MIXES: tuple[tuple[dict[str, float], str, float, bool], ...] = (
    ({}, "full", 0.01, False),
    ({}, "ideal", 0.01, False),
    ({"rotor_drag_xy": 0.000133, "rotor_drag_z": 9.8e-05}, "full", 0.04, True),
)


def mix_requests(
    params: QuadrotorParams, plant: str, duration_step: float = 0.01, any_axis: bool = False
) -> list[tuple[str | float, int, list[float]]]:
    """(axis, turns, durations) of every planned flip kind of a task mix of ``params``: from
    the shortest plan to the longest flip, ``duration_step`` apart (as the mix draws them);
    ``any_axis``: also the one-turn flips about every axis of ``planned-any-axis``, from the
    slowest axis's shortest plan."""
    from quad_env.envs.mix import ANY_AXIS, LONGEST_FLIP, shortest_planned

    kinds: list[tuple[tuple[str | float, ...], int]] = [(("x",), 1), (("y",), 1), (("x",), 2)]
    kinds += [(("y",), 2)] + ([(ANY_AXIS, 1)] if any_axis else [])
    requests: list[tuple[str | float, int, list[float]]] = []
    for axes, turns in kinds:
        low = shortest_planned(axes, turns, params, plant)
        durations = grid_durations(low, LONGEST_FLIP, duration_step).tolist()
        requests += [(a, turns, durations) for a in axes]
    return requests


def default_mix_requests(plant: str) -> list[tuple[str | float, int, list[float]]]:
    """(axis, turns, durations) of every planned flip kind of the default task mix."""
    return mix_requests(QuadrotorParams(), plant)


if __name__ == "__main__":
    raise SystemExit(main())
