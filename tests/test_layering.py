"""The architecture, enforced: every module imports only its own layer and the layers below.

Read from the sources (every ``import`` statement, inside functions too), so a late import
cannot hide an upward dependency. The layers are DESIGN's: ``quad_env`` < ``controllers`` <
``train``, ``evaluate`` (neither of these two imports the other); inside ``quad_env``,
``infra`` < ``sim`` < ``disturbances`` < ``planning`` < ``envs`` < the package itself
(``quad_env/__init__``, and its command-line modules); inside ``controllers``,
``estimation`` sits below the controllers that use it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("quad_env", "controllers", "train", "evaluate")

#: (package, subpackage) → rank; a module may import ranks at most its own.
RANKS = {
    ("quad_env", "infra"): 0,
    ("quad_env", "sim"): 1,
    ("quad_env", "disturbances"): 2,
    ("quad_env", "planning"): 3,
    ("quad_env", "envs"): 4,
    ("quad_env", None): 5,  # quad_env/__init__ (re-exports), launch, plan
    ("controllers", "estimation"): 10,
    ("controllers", None): 11,
    ("train", None): 20,
    ("evaluate", None): 20,
}


def layer(module: str) -> tuple[str, str | None] | None:
    """The layer of a dotted module name of the project (None: not the project's)."""
    parts = module.split(".")
    if parts[0] not in PACKAGES:
        return None
    sub = parts[1] if len(parts) > 1 and (parts[0], parts[1]) in RANKS else None
    return parts[0], sub


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports(path: Path) -> list[tuple[int, str]]:
    """Every module an ``import`` in the file names, with its line (relative ones resolved)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            out.append((node.lineno, base))
            # ``from quad_env import sim`` names a subpackage, not an attribute
            out += [
                (node.lineno, f"{base}.{alias.name}")
                for alias in node.names
                if layer(f"{base}.{alias.name}") != layer(base)
            ]
    return out


def sources() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def upward(path: Path) -> list[str]:
    """The imports of ``path`` that reach above its layer (or across train/evaluate)."""
    own = layer(module_name(path))
    assert own is not None
    bad = []
    for line, target in imports(path):
        other = layer(target)
        if other is None or other == own:
            continue
        across = {own[0], other[0]} == {"train", "evaluate"}
        if across or RANKS[other] > RANKS[own]:
            bad.append(f"{path.relative_to(ROOT)}:{line} imports {target}")
    return bad


def test_no_module_imports_upward():
    bad = [b for path in sources() for b in upward(path)]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from quad_env.envs.base import QuadrotorEnv\n", 1),  # sim importing envs
        ("def f():\n    from quad_env import OBS\n", 1),  # the package from inside: late too
        ("from quad_env.sim.params import TS\nimport numpy\n", 0),
    ],
)
def test_the_check_sees_upward_imports(tmp_path, monkeypatch, source, expected):
    """The check itself: a module of ``quad_env/sim`` that imports ``envs`` (or the package
    ``quad_env``, which imports everything) is reported, an import of its own layer not."""
    fake = ROOT / "quad_env" / "sim" / "_layering_probe.py"
    monkeypatch.setattr(Path, "read_text", lambda self, *a, **k: source)
    assert len(upward(fake)) == expected


def test_every_project_module_has_a_layer():
    for path in sources():
        assert layer(module_name(path)) is not None, path


def test_the_old_flat_paths_still_import_the_moved_modules():
    """User code and the model cards name the flat paths of before the subpackages."""
    import importlib

    import controllers
    import quad_env

    for old, new in quad_env.MOVED_MODULES.items():
        assert importlib.import_module(f"quad_env.{old}") is importlib.import_module(
            f"quad_env.{new}"
        )
        assert getattr(quad_env, old) is importlib.import_module(f"quad_env.{new}")
    for old, new in controllers.MOVED_MODULES.items():
        assert importlib.import_module(f"controllers.{old}") is importlib.import_module(
            f"controllers.{new}"
        )
    from quad_env.params import QuadrotorParams as Old

    from quad_env.sim.params import QuadrotorParams as New

    assert Old is New and quad_env.QuadrotorParams is New
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        _ = quad_env.nothing  # type: ignore[attr-defined]
