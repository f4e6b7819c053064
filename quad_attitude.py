"""The console scripts ``quad-train`` and ``quad-evaluate``: this project's ``train`` and
``evaluate``, or one clear error when another package's module of that name shadows it."""

from __future__ import annotations

import importlib
import sys


def _ours(name: str) -> None:
    """Exit with what happened unless ``import name`` gives this project's package."""
    try:
        module = importlib.import_module(name)
    except ImportError as exc:
        raise SystemExit(f"quad-{name}: cannot import this project's {name!r} ({exc})") from None
    if not getattr(module, "__quad_attitude__", False):
        where = getattr(module, "__file__", None) or "an unknown place"
        raise SystemExit(
            f"quad-{name}: the module {name!r} found at {where} is not quad-attitude's: another "
            f"package installed a module of the same name (Hugging Face's `{name}` does). Run "
            "quad-attitude in a virtual environment of its own, or uninstall that package and "
            "reinstall quad-attitude."
        )


def train() -> None:
    """``quad-train``: ``python -m train``."""
    _ours("train")
    from train.__main__ import main

    sys.exit(main())


def evaluate() -> None:
    """``quad-evaluate``: ``python -m evaluate``."""
    _ours("evaluate")
    from evaluate.__main__ import cli

    sys.exit(cli())
