"""Reading reference settings: plain dictionaries (from TOML) checked key by key.

Every error is a :class:`~dsc_framework.errors.SettingError` carrying the key
path (e.g. ``("reference", "frames", "tcp", "segments", 0, "center")``), so that
a scenario file can point at the offending line. Shared by :mod:`.paths`,
:mod:`.task` and :mod:`.joint`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import SettingError

__all__ = ["KeyPath", "check_keys", "read_number", "read_vec3", "read_vector"]

#: Where a setting sits in the nested settings: keys and list indices.
KeyPath = tuple[str | int, ...]


def read_number(
    d: Mapping[str, Any], key: str, where: KeyPath, default: Any = None, *, positive: bool = False, nonneg: bool = False
) -> float:
    """``d[key]`` (or ``default`` when absent) as a finite float; ``positive``
    requires > 0, ``nonneg`` >= 0. A missing key without default is an error."""
    value = d.get(key, default)
    if value is None:
        raise SettingError((*where, key), "is required")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SettingError((*where, key), f"must be a finite number, got {value!r}", value=value, valid="a number")
    if positive and value <= 0:
        raise SettingError((*where, key), f"must be > 0, got {value!r}", value=value, valid="> 0")
    if nonneg and value < 0:
        raise SettingError((*where, key), f"must be >= 0, got {value!r}", value=value, valid=">= 0")
    return float(value)


def read_vector(value: Any, n: int, keypath: KeyPath, what: str = "numbers") -> np.ndarray:
    """``value`` (a list of ``n`` finite numbers) as a float array of shape (n,);
    ``what`` names the entries in the error ("numbers [m]", "times [s]" ...)."""
    ok = isinstance(value, (list, tuple, np.ndarray)) and not isinstance(value, str)
    if ok:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            ok = False
    if not ok or arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise SettingError(keypath, f"must be {n} finite {what}, got {value!r}", value=value, valid=f"{n} {what}")
    return arr


def read_vec3(d: Mapping[str, Any], key: str, where: KeyPath, default: Any = None) -> np.ndarray | None:
    """``d[key]`` as 3 finite numbers (a point [m], or an ``axis``), None when absent."""
    value = d.get(key, default)
    if value is None:
        return None
    return read_vector(value, 3, (*where, key), "numbers [m]" if key != "axis" else "numbers")


def check_keys(d: Any, valid: Sequence[str], where: KeyPath, what: str) -> None:
    """``d`` is a table (``what`` names it in the error) whose keys are all in ``valid``."""
    if not isinstance(d, Mapping):
        raise SettingError(where, f"{what} must be a table, got {d!r}", value=d, valid="a table")
    unknown = [k for k in d if k not in valid]
    if unknown:
        raise SettingError(
            (*where, unknown[0]),
            f"unknown key {unknown[0]!r} in {what}; valid keys: {sorted(valid)}",
            value=unknown[0],
            valid=sorted(valid),
        )
