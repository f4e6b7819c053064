"""Entry point of ``python -m train`` / ``quad-train``: train an SB3 policy on a quad_env task."""

from __future__ import annotations

import json
import sys


def main(argv: list[str] | None = None) -> int:
    from controllers.sb3 import import_sb3
    from train.config import parse_args
    from train.run import Interrupted, sweep, train

    try:
        import_sb3()
    except ImportError as exc:  # one clear line naming the extra, no traceback
        print(f"error: {exc}", file=sys.stderr)
        return 2
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    try:
        if args.seeds:
            folders = sweep(args, argv)
            for folder in folders:
                meta = json.loads((folder / "metadata.json").read_text())
                final = meta["final_evaluation"]
                print(
                    f"seed {meta['seed']}: {folder}, success {final['success_rate']:.0%}, "
                    f"mean return {final['mean_return']:.1f}"
                )
            return 0
        folder = train(args, argv)
    except Interrupted as stop:
        folder, steps = stop.args
        print(
            f"interrupted at {steps} steps; checkpoint in {folder}. Continue with the same "
            f"arguments and --resume --run-name {folder.name}",
            file=sys.stderr,
        )
        return 130
    except (ValueError, FileExistsError, FileNotFoundError) as exc:  # nothing was written
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"saved {folder}/model.zip, metadata.json and normalization.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
