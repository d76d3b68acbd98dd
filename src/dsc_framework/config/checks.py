"""Type checks of settings, shared by scenario sections and sweep files.

Each check returns the checked value or raises :class:`SettingError` carrying
the setting's key path (as in the TOML file), the bad value and what would be
valid; the file readers turn it into a :class:`ConfigError` with the line.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ..errors import InputError, SettingError, dotted_key
from ..names import check_name, shown

__all__ = [
    "KeyPath",
    "is_number",
    "number",
    "integer",
    "string",
    "choice",
    "name",
    "numbers",
    "strings",
    "table",
    "known_keys",
]

KeyPath = tuple[str | int, ...]


def is_number(x: Any) -> bool:
    """A finite int or float (not a bool, not a string)."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _bound_text(low: float | None, high: float | None, strict: bool) -> str:
    parts = []
    if low is not None:
        parts.append(f"{'>' if strict else '>='} {low:g}")
    if high is not None:
        parts.append(f"<= {high:g}")
    return " and ".join(parts)


def number(
    value: Any, keypath: KeyPath, *, low: float | None = None, strict: bool = False, high: float | None = None
) -> float:
    """A finite number, optionally ``> low`` (strict) or ``>= low``, and ``<= high``."""
    bound = _bound_text(low, high, strict)
    valid = "a number" + (f" {bound}" if bound else "")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SettingError(keypath, f"must be {valid}, got {shown(value)}", value=value, valid=valid)
    if not math.isfinite(value):
        raise SettingError(keypath, f"must be a finite number, got {shown(value)}", value=value, valid=valid)
    x = float(value)
    if (low is not None and (x <= low if strict else x < low)) or (high is not None and x > high):
        raise SettingError(keypath, f"must be {bound}, got {shown(value)}", value=value, valid=valid)
    return x


def integer(value: Any, keypath: KeyPath, *, low: int = 0, high: int | None = None, why: str = "") -> int:
    """An integer ``>= low`` and ``<= high`` (not a bool, not a float); ``why``
    is added to the message of a value above ``high`` (e.g. what it would cost)."""
    valid = f"an integer >= {low}" + (f" and <= {high}" if high is not None else "")
    if high is not None and isinstance(value, int) and not isinstance(value, bool) and value > high:
        raise SettingError(keypath, f"must be {valid}, got {shown(value)}{why}", value=value, valid=valid)
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise SettingError(keypath, f"must be {valid}, got {shown(value)}", value=value, valid=valid)
    return value


def string(value: Any, keypath: KeyPath, *, nonempty: bool = False) -> str:
    """A string (non-empty if asked)."""
    if not isinstance(value, str) or (nonempty and not value):
        valid = "a non-empty string" if nonempty else "a string"
        raise SettingError(keypath, f"must be {valid}, got {shown(value)}", value=value, valid=valid)
    return value


def choice(value: Any, keypath: KeyPath, valid: Sequence[str], what: str = "value") -> str:
    """One of ``valid``."""
    if not isinstance(value, str) or value not in valid:
        raise SettingError(
            keypath, f"unknown {what} {shown(value)}; valid: {list(valid)}", value=value, valid=list(valid)
        )
    return value


def numbers(
    value: Any, keypath: KeyPath, *, size: int | None = None, low: float | None = None, strict: bool = False
) -> tuple[float, ...]:
    """A list of finite numbers (of ``size`` entries if given), each bounded as in :func:`number`."""
    count = f"{size} " if size is not None else ""
    valid = f"a list of {count}numbers" + (f" {_bound_text(low, None, strict)}" if low is not None else "")
    if not isinstance(value, (list, tuple)) or (size is not None and len(value) != size):
        raise SettingError(keypath, f"must be {valid}, got {shown(value)}", value=value, valid=valid)
    for i, x in enumerate(value):
        if not is_number(x) or (low is not None and (x <= low if strict else x < low)):
            raise SettingError((*keypath, i), f"must be {valid}, got {shown(list(value))}", value=x, valid=valid)
    return tuple(float(x) for x in value)


def strings(value: Any, keypath: KeyPath, what: str = "names") -> tuple[str, ...]:
    """A list of distinct strings."""
    if not isinstance(value, (list, tuple)) or not all(isinstance(x, str) for x in value):
        raise SettingError(
            keypath, f"must be a list of {what}, got {shown(value)}", value=value, valid=f"a list of {what}"
        )
    if len(set(value)) != len(value):
        twice = next(x for x in value if list(value).count(x) > 1)
        raise SettingError(keypath, f"lists {shown(twice)} twice", value=twice, valid=f"distinct {what}")
    return tuple(value)


def name(value: Any, keypath: KeyPath, what: str = "controller name") -> str:
    """A name that becomes a file name (:func:`dsc_framework.names.check_name`)."""
    where = f"[{keypath[0]}] {dotted_key(keypath[1:])}" if len(keypath) > 1 else dotted_key(keypath) or "the scenario"
    try:
        return check_name(value, what, where)
    except InputError as e:
        raise SettingError(keypath, e.message, value=value, valid=e.valid) from None


def table(value: Any, keypath: KeyPath) -> dict[str, Any]:
    """A table (dict keyed by strings)."""
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise SettingError(keypath, f"must be a table, got {shown(value)}", value=value, valid="a table")
    return value


def known_keys(
    tbl: dict[str, Any], keypath: KeyPath, valid: Sequence[str], renamed: dict[str, str] | None = None
) -> None:
    """Every key of ``tbl`` is in ``valid``; a key in ``renamed`` (old -> new) is
    refused with its new name."""
    for key in tbl:
        if renamed and key in renamed:
            new = renamed[key]
            raise SettingError((*keypath, key), f"was renamed {new!r} (it holds a factor)", value=key, valid=[new])
        if key not in valid:
            where = f"key {key!r} in [{'.'.join(str(k) for k in keypath)}]; valid keys" if keypath else None
            what = where or f"section {key!r}; valid sections"
            raise SettingError((*keypath, key), f"unknown {what}: {sorted(valid)}", value=key, valid=sorted(valid))
