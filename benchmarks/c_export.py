"""The exported C controllers on the Crazyflie's instruction set: sizes and instructions per
decision (``controllers.export.target``), for each exportable controller and vehicle, and for
the learned policies (with their delay predictor, and the students without it, as they fly).

Run: ``make export-target`` (installs the cross compiler and QEMU, Debian), or
``.venv/bin/python benchmarks/c_export.py [--vehicles paper crazyflie]`` once they are
installed. Instruction counts are deterministic (QEMU ``-icount``): one run is the measurement.
"""

from __future__ import annotations

import argparse

from controllers.export import EXPORTABLE, without_predictor
from controllers.export.target import measure
from quad_env.sim.params import coerce_params


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--vehicles", nargs="+", default=["paper", "crazyflie"])
    p.add_argument("--policies", nargs="*", default=["ppo", "ppo-general", "ppo-student"])
    p.add_argument(
        "--alone",
        nargs="*",
        default=["ppo-student", "ppo-student-small"],
        help="policies measured without the delay predictor (students that act alone)",
    )
    args = p.parse_args()
    print(
        "| controller | vehicle | .text B | .rodata B | state B | image .text B | "
        "instructions median / p99 / max | worst µs at 168 MHz | target vs host |Δa| |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    cells = [(n, v, False) for n in sorted(EXPORTABLE) for v in args.vehicles]
    cells += [(n, "paper", False) for n in args.policies]  # the vehicle they were trained for
    cells += [(n, "paper", True) for n in args.alone]
    for name, vehicle, alone in cells:
        kwargs = without_predictor(name) if alone else {}
        r = measure(name, coerce_params(vehicle), **kwargs)
        i, o = r["instructions"], r["object"]
        label = f"{name}, no predictor" if alone else name
        print(
            f"| {label} | {vehicle} | {o['.text']} | {o['.rodata']} | {r['state_bytes']} | "
            f"{r['image'].get('.text', 0)} | {i['median']:.0f} / {i['p99']:.0f} / "
            f"{i['max']:.0f} | {i['max_us_at_168MHz']:.1f} | {r['target_vs_host']:.1e} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
