"""Griffe extension of the docs build: docstrings set at import time, and Sphinx roles as code.

The env pages are assembled when their module is imported (``FlipEnv.__doc__ =
env_doc(...)``), so the static docstring is only the summary line: a class whose runtime
docstring starts with its static one gets the runtime text. The docstrings write references
as Sphinx roles (``:func:`name```); Markdown shows them as inline code.
"""

from __future__ import annotations

import importlib
import inspect
import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:func|mod|class|attr|data|meth|obj|exc|const):`~?([^`]+)`")


def _runtime_doc(path: str) -> str | None:
    module, _, name = path.rpartition(".")
    try:
        obj = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError):
        return None
    return inspect.getdoc(obj)


class QuadDocs(griffe.Extension):
    """Fix every docstring of a package once it is loaded."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        self._walk(pkg, set())

    def _walk(self, obj: griffe.Object, seen: set[str]) -> None:
        if obj.path in seen:
            return
        seen.add(obj.path)
        if obj.is_class and obj.docstring is not None:
            runtime = _runtime_doc(obj.path)
            static = obj.docstring.value
            if runtime and runtime != static and runtime.startswith(static.split("\n")[0]):
                obj.docstring.value = runtime
        if obj.docstring is not None:
            obj.docstring.value = _ROLE.sub(r"`\1`", obj.docstring.value)
        for member in obj.members.values():
            if not member.is_alias:
                self._walk(member, seen)  # type: ignore[arg-type]
