"""Old module paths of a package kept importable after its modules moved into subpackages."""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable
from importlib.machinery import ModuleSpec
from types import ModuleType


class MovedModules:
    """An import hook: ``<package>.<old path>`` imports the module at its new path.

    ``import quad_env.rotations``, ``from quad_env.params import TS`` and
    ``from quad_env import dynamics`` then give the module that lives at
    ``quad_env.sim.…`` (the same object, so patches and ``isinstance`` agree).
    """

    def __init__(self, package: str, moved: dict[str, str]) -> None:
        self.package = package
        self.moved = dict(moved)

    def find_spec(
        self, fullname: str, path: object = None, target: object = None
    ) -> ModuleSpec | None:
        prefix = self.package + "."
        if not fullname.startswith(prefix) or fullname[len(prefix) :] not in self.moved:
            return None
        return importlib.util.spec_from_loader(fullname, self)  # type: ignore[arg-type]

    def create_module(self, spec: ModuleSpec) -> None:
        return None  # a placeholder; exec_module swaps in the real module

    def exec_module(self, module: ModuleType) -> None:
        old = module.__name__[len(self.package) + 1 :]
        # the import system returns what sys.modules holds under the name once this returns
        sys.modules[module.__name__] = importlib.import_module(f"{self.package}.{self.moved[old]}")

    def attribute(self) -> Callable[[str], ModuleType]:
        """A module ``__getattr__`` for the package: ``package.<old name>`` on first use."""

        def __getattr__(name: str) -> ModuleType:
            if name in self.moved and "." not in name:
                return importlib.import_module(f"{self.package}.{name}")
            raise AttributeError(f"module {self.package!r} has no attribute {name!r}")

        return __getattr__

    def install(self) -> Callable[[str], ModuleType]:
        """Add the hook to ``sys.meta_path`` (once) and return the package's ``__getattr__``."""
        if not any(
            isinstance(f, MovedModules) and f.package == self.package for f in sys.meta_path
        ):
            sys.meta_path.append(self)
        return self.attribute()
