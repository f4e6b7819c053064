"""The compiled boundaries, enforced: what Python hands to compiled code is named.

DESIGN: no positional tuple of more than a handful of entries crosses a compiled boundary;
named records (``numpy`` record arrays, numba namedtuples, ``numba`` structrefs) carry the
rest. Read from the sources: a compiled function (``@_jit``/``@njit``, not the inlined
helpers) that Python code calls is an entry point, and its positional parameters are counted.
A call through a module outside the project (``re.search``) is not one.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The most positional parameters an entry point takes (each a named array or record).
MOST = 5
COMPILED = {"_jit", "njit", "jit"}
#: The named records' own compiled constructors: they take the fields in order, and are
#: called only by the record's keyword constructor (``_kernel.Batch(state=..., ...)``).
CONSTRUCTORS = {"_new_batch", "_new_air"}


def _decorators(fn: ast.FunctionDef) -> set[str]:
    names = set()
    for d in fn.decorator_list:
        target = d.func if isinstance(d, ast.Call) else d
        names.add(target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", ""))
    return names


def _sources() -> list[tuple[Path, ast.Module]]:
    files = [
        p
        for pkg in ("quad_env", "controllers", "train", "evaluate")
        for p in (ROOT / pkg).rglob("*.py")
    ]
    return [(p, ast.parse(p.read_text())) for p in files]


def _foreign_modules(tree: ast.Module) -> set[str]:
    """The names a file binds to modules outside the project (``import re``, ``import numpy
    as np``)."""
    ours = ("quad_env", "controllers", "train", "evaluate")
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] not in ours:
                    names.add(alias.asname or alias.name.split(".")[0])
    return names


def entry_points() -> dict[str, tuple[str, int]]:
    """Compiled functions called from Python code: name → (file, positional parameters)."""
    trees = _sources()
    compiled: dict[str, tuple[str, int]] = {}
    for path, tree in trees:
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and _decorators(node) & COMPILED:
                compiled[node.name] = (str(path.relative_to(ROOT)), len(node.args.args))
    called: dict[str, tuple[str, int]] = {}
    for _path, tree in trees:
        foreign = _foreign_modules(tree)
        python_code = [
            n
            for n in ast.walk(tree)
            if isinstance(n, ast.FunctionDef)
            and not _decorators(n) & (COMPILED | {"_jit_inline", "njit_inline"})
        ]
        for fn in python_code:
            for call in ast.walk(fn):
                if isinstance(call, ast.Call):
                    f = call.func
                    name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
                    if isinstance(f, ast.Attribute) and getattr(f.value, "id", None) in foreign:
                        continue
                    if name in compiled and name not in CONSTRUCTORS:
                        called[name] = compiled[name]
    return called


def test_the_compiled_entry_points_take_a_handful_of_named_arguments():
    found = entry_points()
    assert {"env_step", "observe_rows", "integrate", "decide_batch", "_search_packed"} <= set(found)
    assert "search" not in found, "re.search is not the compiled search"
    widest = max(found.items(), key=lambda kv: kv[1][1])
    too_many = {name: where for name, where in found.items() if where[1] > MOST}
    assert not too_many, (
        f"compiled entry points with more than {MOST} positional arguments: {too_many}; "
        "pass a record or structref of named fields instead"
    )
    assert found["env_step"][1] <= 4, "the env's step takes the batch, not its arrays"
    print(f"widest entry point: {widest[0]} ({widest[1][0]}), {widest[1][1]} arguments")
