"""Errors that name the sweep file, line and setting: finding a key's line
in a TOML file and the type checks of its values."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .runs import _json


def _line_of(source: str | None, key: str | None, section: str | None) -> int | None:
    """1-based line of ``key =`` in ``[section]`` of a TOML file (or in a
    sub-table of it, or as a dotted key); the section's header line when the
    key is not found; None without a file."""
    if not source:
        return None
    try:
        lines = Path(source).read_text(encoding="utf-8").splitlines()
    except OSError:
        return None
    header_re = re.compile(r"^\s*\[+\s*([^\]]+?)\s*\]+")
    key_re = re.compile(rf"^\s*(?:[\w\"'*-]+\s*\.\s*)*[\"']?{re.escape(key)}[\"']?\s*=") if key is not None else None
    current = ""
    header = None
    nested = None
    for i, line in enumerate(lines, start=1):
        m = header_re.match(line)
        if m:
            current = m.group(1).replace('"', "").replace(" ", "")
            if section is not None and current == section and header is None:
                header = i
            continue
        if key_re is None or not key_re.match(line):
            continue
        if section is None or current == section:
            return i
        if nested is None and current.startswith(section + "."):
            nested = i
    return nested or header


class _Reader:
    """Type checks with errors that name the file, line and setting."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, message: str, key: str | None = None, section: str | None = None) -> ConfigError:
        line = _line_of(self.source, key, section)
        while line is None and section:  # an inline table: the line of its key in the parent
            section, _, leaf = section.rpartition(".")
            line = _line_of(self.source, leaf, section or None)
        return ConfigError(message, self.source, line)

    def fail_table(self, message: str, table: str, parent: str | None, key: str) -> ConfigError:
        """An error about a whole table: its ``[header]`` line, else its ``key =`` line in ``parent``."""
        line = _line_of(self.source, None, table) or _line_of(self.source, key, parent)
        return ConfigError(message, self.source, line)

    def table(self, value: Any, name: str, key: str | None, section: str | None) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(f"{name} must be a table, got {value!r}", key, section)
        return value

    def keys(self, table: dict[str, Any], valid: Sequence[str], section: str) -> None:
        for key in table:
            if key not in valid:
                raise self.fail(f"unknown key {key!r} in [{section}]; valid keys: {sorted(valid)}", key, section)

    def number(
        self, value: Any, what: str, key: str, section: str, *, low: float | None = None, strict: bool = False
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(f"{what} must be a number, got {value!r}", key, section)
        x = float(value)
        if not math.isfinite(x):
            raise self.fail(f"{what} must be a finite number, got {value!r}", key, section)
        if low is not None and (x <= low if strict else x < low):
            raise self.fail(f"{what} must be {'>' if strict else '>='} {low:g}, got {value!r}", key, section)
        return x

    def integer(self, value: Any, what: str, key: str, section: str, low: int = 0) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(f"{what} must be an integer, got {value!r}", key, section)
        if value < low:
            raise self.fail(f"{what} must be >= {low}, got {value!r}", key, section)
        return value

    def string(self, value: Any, what: str, key: str, section: str) -> str:
        if not isinstance(value, str):
            raise self.fail(f"{what} must be a string, got {value!r}", key, section)
        return value

    def values(self, value: Any, what: str, key: str, section: str) -> list[Any]:
        if not isinstance(value, list) or not value:
            raise self.fail(f"{what} must be a non-empty list of values, got {value!r}", key, section)
        seen = set()
        for v in value:
            r = _json(v)
            if r in seen:
                raise self.fail(f"{what} lists {v!r} twice", key, section)
            seen.add(r)
        return value

    def bounds(self, value: Any, what: str, key: str, section: str, *, low: float, strict: bool) -> tuple[float, float]:
        if not isinstance(value, list) or len(value) != 2:
            raise self.fail(f"{what} must be [lo, hi] (uniform draws), got {value!r}", key, section)
        lo, hi = (self.number(v, what, key, section, low=low, strict=strict) for v in value)
        if lo > hi:
            raise self.fail(f"{what} must be [lo, hi] with lo <= hi, got {value!r}", key, section)
        return lo, hi
