"""``python -m quad_env.launch MODULE|SCRIPT [ARGS...]``: run a tool with quad_env's ids registered.

Gymnasium 1.x registers an env package only when it is imported, and some tools give no
way to import one: rl-zoo3's ``record_video`` has no ``--gym-packages``, a CleanRL script
takes only ``--env-id``. This imports :mod:`quad_env` (registering every id) and then runs
the module (``-m`` style, e.g. ``rl_zoo3.record_video``) or the script file (a path ending
in ``.py``) as ``__main__``, with ``ARGS`` as its command line:

    python -m quad_env.launch rl_zoo3.record_video --algo ppo --env quad_env/Hover-v1 -f logs
    python -m quad_env.launch cleanrl/ppo_continuous_action.py --env-id quad_env/Hover-v1

(For tools that take a gym id string only, Gymnasium's ``"quad_env:quad_env/Hover-v1"``
form imports the package too.)
"""

from __future__ import annotations

import importlib.util
import runpy
import sys
from pathlib import Path

import quad_env  # noqa: F401  (registers the ids)

USAGE = "usage: python -m quad_env.launch MODULE|SCRIPT.py [ARGS...]"


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(f"{USAGE}\n\n{__doc__}")
        return 0 if args else 2
    target, rest = args[0], args[1:]
    sys.argv = [target, *rest]
    if target.endswith(".py"):
        if not Path(target).is_file():
            print(f"quad_env.launch: error: no script {target}", file=sys.stderr)
            return 2
        runpy.run_path(target, run_name="__main__")
        return 0
    try:
        found = importlib.util.find_spec(target) is not None
    except (ImportError, ValueError):  # a missing parent package, an empty name
        found = False
    if not found:
        print(
            f"quad_env.launch: error: no module {target} in this environment (a script is "
            "a path ending in .py)",
            file=sys.stderr,
        )
        return 2
    runpy.run_module(target, run_name="__main__", alter_sys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
