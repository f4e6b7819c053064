"""Entry point of ``python -m train`` / ``quad-train``: train an SB3 policy on a quad_env task."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    from controllers.sb3 import import_sb3
    from train.config import parse_args
    from train.run import train

    try:
        import_sb3()
    except ImportError as exc:  # one clear line naming the extra, no traceback
        print(f"error: {exc}", file=sys.stderr)
        return 2
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    folder = train(args, argv)
    print(f"saved {folder}/model.zip, metadata.json and vecnormalize.pkl")
    return 0


if __name__ == "__main__":
    sys.exit(main())
