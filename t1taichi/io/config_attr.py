"""The run's configuration as a trajectory stores it: plain JSON values, and how two differ.

The recorder writes ``plain(sim.config_dict())`` as the ``config`` attribute, takes the
``seed`` attribute from it with :func:`find_key`, and on resuming names the first key in
which the stored configuration and the simulation's differ (:func:`first_difference`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping

import numpy as np

__all__ = ["plain", "find_key", "first_difference", "short"]


def plain(value):
    """JSON-compatible copy of ``value`` (numpy scalars and arrays, tuples, paths converted)."""
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise TypeError(f"configuration value {value!r} of type {type(value).__name__} cannot be "
                    "written as JSON")


def find_key(table, name: str):
    """First value stored under ``name`` in a nested dict (depth first), or ``None``."""
    if not isinstance(table, Mapping):
        return None
    if name in table:
        return table[name]
    for value in table.values():
        found = find_key(value, name)
        if found is not None:
            return found
    return None


def _same(a, b) -> bool:
    """Equality of two plain (JSON) values, with NaN equal to NaN and booleans not numbers."""
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def first_difference(stored, given, where: str = ""):
    """``(key, stored value, given value)`` of the first difference of two plain trees, or
    ``None`` where they are equal."""
    if isinstance(stored, dict) and isinstance(given, dict):
        for key in list(stored) + [k for k in given if k not in stored]:
            name = f"{where}.{key}" if where else key
            if key not in stored:
                return name, "<absent>", given[key]
            if key not in given:
                return name, stored[key], "<absent>"
            found = first_difference(stored[key], given[key], name)
            if found:
                return found
        return None
    if isinstance(stored, list) and isinstance(given, list) and len(stored) == len(given):
        for i, (a, b) in enumerate(zip(stored, given, strict=True)):
            found = first_difference(a, b, f"{where}[{i}]")
            if found:
                return found
        return None
    return None if _same(stored, given) else (where or "<root>", stored, given)


def short(value, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters for an error message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
