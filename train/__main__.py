"""Entry point of ``python -m train`` / ``quad-train`` (Stable-Baselines3 training)."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    """Not available yet: training RL baselines is the work of a later issue."""
    print(
        "quad-train: RL training is not implemented yet in this version; "
        "the environments are ready for Stable-Baselines3 (see README, Quick start).",
        file=sys.stderr,
    )
    return 2


if __name__ == "__main__":
    sys.exit(main())
