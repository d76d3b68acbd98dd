"""Errors that name the sweep file, line and setting: the type checks of a
sweep file's values (the scenario's checks, :mod:`dsc_framework.config.checks`)
with the line of the setting (:mod:`dsc_framework.config.tomlpos`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..config import checks
from ..config.checks import KeyPath
from ..config.tomlpos import config_error, line_of
from ..errors import ConfigError, SettingError
from .runs import canonical_json

__all__ = ["Reader", "keypath_of"]


def keypath_of(key: str | None, section: str | None) -> KeyPath:
    """The TOML key path of ``key`` in the dotted ``section`` (either may be None)."""
    parts: tuple[str | int, ...] = tuple(section.split(".")) if section else ()
    return (*parts, key) if key is not None else parts


class Reader:
    """Type checks with errors that name the file, line and setting."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(
        self,
        message: str,
        key: str | None = None,
        section: str | None = None,
        *,
        value: object = None,
        valid: object = None,
    ) -> ConfigError:
        """A :class:`ConfigError` at ``key`` of ``[section]`` (its header when the key is absent)."""
        keypath = keypath_of(key, section)
        dotted = ".".join(str(k) for k in keypath) or None
        return ConfigError(message, self.source, line_of(self.source, keypath), key=dotted, value=value, valid=valid)

    def setting(self, e: SettingError) -> ConfigError:
        """A :class:`SettingError` of this file as a :class:`ConfigError` with its line."""
        return config_error(self.source, e)

    def table(self, value: Any, key: str | None, section: str | None) -> dict[str, Any]:
        try:
            return checks.table(value, keypath_of(key, section))
        except SettingError as e:
            raise self.setting(e) from None

    def keys(
        self, table: dict[str, Any], valid: Sequence[str], section: str, renamed: dict[str, str] | None = None
    ) -> None:
        try:
            checks.known_keys(table, keypath_of(None, section), valid, renamed)
        except SettingError as e:
            raise self.setting(e) from None

    def number(self, value: Any, key: KeyPath, *, low: float | None = None, strict: bool = False) -> float:
        try:
            return checks.number(value, key, low=low, strict=strict)
        except SettingError as e:
            raise self.setting(e) from None

    def integer(self, value: Any, key: str, section: str, low: int = 0) -> int:
        try:
            return checks.integer(value, keypath_of(key, section), low=low)
        except SettingError as e:
            raise self.setting(e) from None

    def string(self, value: Any, key: str, section: str) -> str:
        try:
            return checks.string(value, keypath_of(key, section))
        except SettingError as e:
            raise self.setting(e) from None

    def values(self, value: Any, key: str, section: str) -> list[Any]:
        """A non-empty list of distinct values (a grid axis)."""
        if not isinstance(value, list) or not value:
            raise self.fail(
                f"{key} must be a non-empty list of values, got {value!r}", key, section, value=value, valid="a list"
            )
        seen = set()
        for v in value:
            r = canonical_json(v)
            if r in seen:
                raise self.fail(f"{key} lists {v!r} twice", key, section, value=v, valid="distinct values")
            seen.add(r)
        return value

    def bounds(self, value: Any, key: str, section: str, *, low: float, strict: bool) -> tuple[float, float]:
        """``[lo, hi]`` of uniform draws, each bounded as in :func:`checks.number`."""
        if not isinstance(value, list) or len(value) != 2:
            raise self.fail(
                f"{key} must be [lo, hi] (uniform draws), got {value!r}", key, section, value=value, valid="[lo, hi]"
            )
        where = keypath_of(key, section)
        lo, hi = (self.number(v, (*where, i), low=low, strict=strict) for i, v in enumerate(value))
        if lo > hi:
            raise self.fail(f"{key} must be [lo, hi] with lo <= hi, got {value!r}", key, section, value=value)
        return lo, hi
