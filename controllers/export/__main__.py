"""``python -m controllers.export NAME --out DIR``: write a controller as portable C99."""

from __future__ import annotations

import argparse
import json
import shlex
import sys

from controllers.export import (
    FORMATS,
    PRECISIONS,
    TABULATED_MAP,
    TABULATED_SEARCH,
    export,
    exportable,
    exportable_names,
    without_predictor,
)
from controllers.tabulated.prediction_map import STORAGES, GridSpec
from controllers.tabulated.simplex_search import SimplexSearch
from quad_env import PLANTS
from quad_env.sim.params import coerce_params
from quad_env.sim.presets import PRESET_NAMES


def parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="python -m controllers.export",
        description="Write a controller for one nominal vehicle as portable C99 (one header, "
        "one source, manifest.json): no dynamic allocation, only math.h. Compile it with "
        "any C99 compiler; `controllers.make('c:DIR', env)` flies it from Python.",
    )
    p.add_argument(
        "name",
        help=f"the controller: {exportable_names()} (sb3:PATH: a PPO / A2C MlpPolicy)",
    )
    p.add_argument("--out", required=True, help="the folder to write (new or empty)")
    p.add_argument(
        "--vehicle",
        default=None,
        help=f"the nominal vehicle: a preset ({', '.join(sorted(PRESET_NAMES))}) or a JSON "
        "object of QuadrotorParams fields (default: the paper's)",
    )
    p.add_argument(
        "--real", default="float", choices=PRECISIONS, help="arithmetic (default: float)"
    )
    p.add_argument(
        "--format",
        default="c",
        choices=FORMATS,
        help="c (default; every controller) or onnx (a learned policy's network alone)",
    )
    p.add_argument(
        "--no-predictor",
        action="store_true",
        help="leave out the delay predictor / motor-lag observer (the controller acts on the "
        "observation as measured and sends its commands as found)",
    )
    p.add_argument(
        "--rate-points",
        type=int,
        default=None,
        help="tabulated: points per body-rate axis of the prediction map (default "
        f"{TABULATED_MAP['rate_points']}; the Python controller's default map has 21)",
    )
    p.add_argument(
        "--storage",
        default=None,
        choices=STORAGES,
        help=f"tabulated: how the map's values are held (default {TABULATED_MAP['storage']}: "
        "16 bits per value)",
    )
    p.add_argument(
        "--search",
        default=None,
        metavar="READS,WALK,JUMPS",
        help="tabulated: the simplex search's limits, map reads, walk steps and quasi-gradient "
        "jumps (default {max_evaluations},{walk_steps},{max_jumps}: one jump, a bounded "
        "decision; the Python controller's default is 32,8,3)".format(**TABULATED_SEARCH),
    )
    p.add_argument(
        "--plant",
        default=None,
        choices=PLANTS,
        help="tabulated: the plant its map models (default full: rotors that lag)",
    )
    p.add_argument("--overwrite", action="store_true", help="replace an earlier export in --out")
    args = p.parse_args(argv)
    if not exportable(args.name):
        p.error(f"cannot export {args.name!r}; exportable: {exportable_names()}")
    try:
        vehicle = args.vehicle
        if vehicle is not None and vehicle.lstrip().startswith("{"):
            vehicle = json.loads(vehicle)
        args.params = coerce_params(vehicle)
    except ValueError as exc:
        p.error(f"--vehicle: {exc}")
    tabulated_only = (args.rate_points, args.storage, args.plant, args.search)
    if args.name != "tabulated" and any(v is not None for v in tabulated_only):
        p.error(
            "--rate-points, --storage, --search and --plant are settings of the tabulated "
            "controller"
        )
    if args.search is not None:
        try:
            reads, walk, jumps = (int(v) for v in args.search.split(","))
            args.search = SimplexSearch(max_evaluations=reads, walk_steps=walk, max_jumps=jumps)
        except ValueError as exc:
            why = str(exc) if "must be" in str(exc) else "three integers"
            p.error(f"--search takes READS,WALK,JUMPS (e.g. 10,0,1): {why}")
    if args.rate_points is not None and args.rate_points < 2:
        p.error(f"--rate-points must be an integer >= 2, got {args.rate_points}")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    try:
        command = shlex.join(["python", "-m", "controllers.export", *(argv or sys.argv[1:])])
        kwargs: dict = {}
        if args.no_predictor:
            kwargs |= without_predictor(args.name)
        if args.rate_points is not None:
            kwargs["grid"] = GridSpec(rate_points=args.rate_points)
        if args.storage is not None:
            kwargs["storage"] = args.storage
        if args.plant is not None:
            kwargs["plant"] = args.plant
        if args.search is not None:
            kwargs["search"] = args.search
        out = export(
            args.name,
            args.out,
            args.params,
            args.real,
            args.overwrite,
            command,
            args.format,
            **kwargs,
        )
    except (FileExistsError, FileNotFoundError, ValueError, RuntimeError) as exc:
        print(f"python -m controllers.export: error: {exc}", file=sys.stderr)
        return 2
    files = sorted(p.name for p in out.iterdir())
    vehicle = args.vehicle or "the paper vehicle"
    print(f"{args.name} for {vehicle} ({args.real}): {', '.join(files)} in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
