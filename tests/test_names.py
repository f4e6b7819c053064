"""One prefix family per meaning: the short prefixes that name slots, columns and flags
(``S_`` state slots, ``F_`` failure flags, ``TF_`` turbulence-filter columns, …) are each
defined in one module of the project, so a name never means two things in two files."""

from __future__ import annotations

import ast
import re
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("quad_env", "controllers", "train", "evaluate", "benchmarks")
#: Module-level constants named PREFIX_REST with a prefix of one or two capitals.
SHORT = re.compile(r"_?([A-Z]{1,2})_[A-Z0-9_]+")
#: Prefixes that are words, with one meaning wherever they appear.
WORDS = {"N": "a count: the number of …", "NO": "none of …"}


def module_constants(path: Path) -> list[str]:
    """The names a module assigns at its top level (tuple unpacking included)."""
    names = []
    for node in ast.parse(path.read_text()).body:
        targets = node.targets if isinstance(node, ast.Assign) else []
        if isinstance(node, ast.AnnAssign):
            targets = [node.target]
        for target in targets:
            elts = target.elts if isinstance(target, ast.Tuple) else [target]
            names += [e.id for e in elts if isinstance(e, ast.Name)]
    return names


def families() -> dict[str, dict[str, list[str]]]:
    """prefix → module → the names of that prefix it defines."""
    out: dict[str, dict[str, list[str]]] = defaultdict(lambda: defaultdict(list))
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for name in module_constants(path):
                match = SHORT.fullmatch(name)
                if match:
                    out[match.group(1)][str(path.relative_to(ROOT))].append(name)
    return out


def test_every_short_prefix_is_defined_in_one_module():
    shared = {
        prefix: dict(modules)
        for prefix, modules in families().items()
        if len(modules) > 1 and prefix not in WORDS
    }
    assert not shared, f"one prefix, several modules (rename one family): {shared}"


def test_the_check_sees_the_families_it_guards():
    """The scan finds the kernel's slot families (so an empty result means no collision,
    not a scan that found nothing)."""
    found = families()
    assert {"S_P", "S_Q", "S_W"} <= set(found["S"]["quad_env/sim/_kernel.py"])
    assert {"F_CRASHED", "F_LOST"} <= set(found["F"]["quad_env/sim/_kernel.py"])
    assert "TF_MEAN" in found["TF"]["quad_env/disturbances/wind.py"]
    assert SHORT.fullmatch("S_W") and not SHORT.fullmatch("RATE_LIMIT")
