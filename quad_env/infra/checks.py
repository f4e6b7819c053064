"""The checks of user input every part shares: numbers, ranges and config dataclasses."""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any, TypeVar

import numpy as np


def check_number(
    name: str,
    value: Any,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    unit: str = "",
) -> float:
    """``value`` as a float if it is a real number in [low, high] (or (low, high]).

    Anything else (None, a string, NaN, out of range) raises one ``ValueError`` that names
    the argument and the allowed range.
    """
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    x = float(value) if ok else math.nan
    inside = math.isfinite(x) and x <= high and (x > low if low_open else x >= low)
    if not inside:
        bracket = "(" if low_open else "["
        units = f" {unit}" if unit else ""
        raise ValueError(
            f"{name} must be a finite number in {bracket}{low:g}, {high:g}]{units}, got {value!r}"
        )
    return x


def check_range(
    name: str, value: Any, low: float = -math.inf, high: float = math.inf, *, unit: str = ""
) -> tuple[float, float]:
    """A number or a ``(low, high)`` pair as a checked range (a number x gives (x, x)).

    Each end must lie in [low, high] and the pair be ordered; anything else raises one
    ``ValueError`` that names the argument.
    """
    if isinstance(value, (tuple, list)):
        if len(value) != 2:
            raise ValueError(f"{name} as a range must be (low, high), got {value!r}")
        a, b = (check_number(name, v, low, high, unit=unit) for v in value)
        if a > b:
            raise ValueError(f"{name} range needs low <= high, got {value!r}")
        return a, b
    x = check_number(name, value, low, high, unit=unit)
    return x, x


C = TypeVar("C")


def coerce_config(cls: type[C], value: Any, name: str, example: str) -> C | None:
    """``None``, a ``cls``, or a dict of its fields (checked); else one ``ValueError`` that
    names the keyword ``name`` and shows ``example``."""
    if value is None or isinstance(value, cls):
        return value
    if isinstance(value, dict):
        valid = [f.name for f in fields(cls)]  # type: ignore[arg-type]
        unknown = sorted(set(value) - set(valid))
        if unknown:
            raise ValueError(f"{name}: unknown field(s) {unknown}; valid fields: {valid}")
        return cls(**value)
    raise ValueError(
        f"{name} must be a quad_env.{cls.__name__}, a dict of its fields (e.g. {example}) or "
        f"None, got {type(value).__name__}"
    )
