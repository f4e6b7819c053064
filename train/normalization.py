"""``python -m train.normalization FOLDER --trust-pickle``: a run's vecnormalize.pkl as JSON.

An observation normalisation stored as SB3's pickled ``VecNormalize`` (``vecnormalize.pkl``)
is read by the ``sb3:`` loader only with ``trust_pickle``: reading a pickle can run code. This
command reads it once (you vouch for the file with ``--trust-pickle``) and writes
``normalization.json`` next to it; it refuses to overwrite one, and leaves the pickle where it
is (``--remove-pickle`` deletes it).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from controllers.sb3 import (
    NORMALIZATION_FILE,
    PICKLE_FILE,
    load_pickled_vecnormalize,
    save_normalization,
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m train.normalization", description=__doc__)
    parser.add_argument("folder", type=Path, help="run folder holding vecnormalize.pkl")
    parser.add_argument(
        "--trust-pickle", action="store_true", help="you trust the pickle (required)"
    )
    parser.add_argument(
        "--remove-pickle", action="store_true", help="delete vecnormalize.pkl afterwards"
    )
    args = parser.parse_args(argv)
    source, target = args.folder / PICKLE_FILE, args.folder / NORMALIZATION_FILE
    if not source.is_file():
        parser.error(f"no {source}")
    if target.exists():
        parser.error(f"{target} exists already; nothing to do")
    if not args.trust_pickle:
        parser.error(
            f"reading {source} unpickles it, which can run any code it holds: pass "
            "--trust-pickle if you made or trust this file"
        )
    save_normalization(load_pickled_vecnormalize(source), target)  # vouched: --trust-pickle
    if args.remove_pickle:
        source.unlink()
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
