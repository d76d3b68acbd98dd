"""Where a setting is in a TOML file: the 1-based line of a key path, for
error messages (``ConfigError`` names the file and line).

``locate(text, ("reference", "frames", "tcp", "segments", 1, "center"))``
finds the ``center`` key of the second segment whether the segments are an
array of tables (``[[reference.frames.tcp.segments]]``) or an inline array
(``segments = [{...}, {...}]``). It is a locator, not a parser: it returns the
deepest place it can find (a table's header when its key is absent) and None
when nothing of the path is in the file.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import tomllib

from ..errors import ConfigError, SettingError

__all__ = ["MAX_DEPTH", "MAX_FILE_BYTES", "locate", "read_text", "parse", "line_of", "config_error"]

KeyPath = Sequence[str | int]

_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\[\]]+?)\s*\]\]?\s*(?:#.*)?$")


def _split_dotted(path: str) -> tuple[str, ...]:
    parts = re.findall(r'"[^"]*"|\'[^\']*\'|[^.]+', path)
    return tuple(p.strip().strip("\"'") for p in parts if p.strip())


def _key_pattern(key: str) -> re.Pattern[str]:
    k = re.escape(key)
    return re.compile(rf"^\s*(?:\"{k}\"|'{k}'|{k})\s*=")


def _skip_ws(text: str, pos: int) -> int:
    while pos < len(text):
        c = text[pos]
        if c in " \t\r\n":
            pos += 1
        elif c == "#":
            nl = text.find("\n", pos)
            pos = len(text) if nl < 0 else nl + 1
        else:
            break
    return pos


def _skip_value(text: str, pos: int) -> int:
    """Position just after the TOML value that starts at ``pos``."""
    pos = _skip_ws(text, pos)
    depth = 0
    while pos < len(text):
        c = text[pos]
        if c in "\"'":
            triple = text.startswith(c * 3, pos)
            end = text.find(c * 3 if triple else c, pos + (3 if triple else 1))
            pos = len(text) if end < 0 else end + (3 if triple else 1)
            continue
        if c == "#":
            nl = text.find("\n", pos)
            pos = len(text) if nl < 0 else nl
            continue
        if c in "[{":
            depth += 1
        elif c in "]}":
            if depth == 0:
                return pos
            depth -= 1
            if depth == 0:
                return pos + 1
        elif depth == 0 and c in ",\n":
            return pos
        pos += 1
    return pos


def _descend(text: str, pos: int, rest: KeyPath) -> int:
    """Follow ``rest`` into the inline value at ``pos``; the deepest position reached."""
    for key in rest:
        pos = _skip_ws(text, pos)
        if pos >= len(text):
            return pos
        if isinstance(key, int):
            if text[pos] != "[":
                return pos
            pos += 1
            for _ in range(key):
                pos = _skip_value(text, pos)
                pos = _skip_ws(text, pos)
                if pos < len(text) and text[pos] == ",":
                    pos += 1
                else:
                    return pos
            pos = _skip_ws(text, pos)
        else:
            if text[pos] != "{":
                return pos
            pos += 1
            found = False
            while pos < len(text):
                pos = _skip_ws(text, pos)
                m = re.match(r"\s*(\"[^\"]*\"|'[^']*'|[A-Za-z0-9_\-]+)\s*=", text[pos:])
                if not m:
                    return pos
                name = m.group(1).strip("\"'")
                if name == key:
                    pos += m.end()
                    found = True
                    break
                pos = _skip_value(text, pos + m.end())
                pos = _skip_ws(text, pos)
                if pos < len(text) and text[pos] == ",":
                    pos += 1
                else:
                    return pos
            if not found:
                return pos
    return _skip_ws(text, pos)


def locate(text: str, keypath: KeyPath) -> int | None:
    """The 1-based line of ``keypath`` in the TOML ``text`` (see the module docstring)."""
    lines = text.splitlines(keepends=True)
    starts = [0]
    for line in lines:
        starts.append(starts[-1] + len(line))
    headers: list[tuple[int, tuple[str | int, ...]]] = []  # (line index, full key path)
    counts: dict[tuple[str, ...], int] = {}
    for i, line in enumerate(lines):
        m = _HEADER.match(line)
        if not m:
            continue
        path = _split_dotted(m.group(2))
        if m.group(1) == "[[":
            n = counts.get(path, 0)
            counts[path] = n + 1
            headers.append((i, (*path, n)))
        else:
            headers.append((i, path))
    kp = tuple(keypath)
    best: tuple[int, int] | None = None  # (header index in headers, length matched); -1 = top level
    for h, (_, full) in enumerate(headers):
        if len(full) <= len(kp) and kp[: len(full)] == full and (best is None or len(full) > best[1]):
            best = (h, len(full))
    if best is None:
        body = (0, headers[0][0] if headers else len(lines))
        rest = kp
        header_line = None
    else:
        h, n = best
        line0 = headers[h][0]
        body = (line0 + 1, headers[h + 1][0] if h + 1 < len(headers) else len(lines))
        rest = kp[n:]
        header_line = line0 + 1
    if not rest:
        return header_line
    if not isinstance(rest[0], str):
        return header_line
    pat = _key_pattern(rest[0])
    # dotted keys inside a table: "a.b = ..." for rest (a, b)
    dotted = (
        re.compile(rf"^\s*{re.escape(rest[0])}\s*\.\s*{re.escape(str(rest[1]))}\s*=")
        if len(rest) > 1 and isinstance(rest[1], str)
        else None
    )
    for i in range(*body):
        if dotted is not None and dotted.match(lines[i]):
            return i + 1
        m = pat.match(lines[i])
        if m:
            if len(rest) == 1:
                return i + 1
            pos = _descend(text, starts[i] + m.end(), rest[1:])
            return text.count("\n", 0, min(pos, len(text))) + 1
    return header_line


#: Largest scenario or sweep file read [bytes] (our choice: such files are a few kB;
#: this keeps a runaway file from filling the memory).
MAX_FILE_BYTES = 8 * 1024 * 1024
#: Deepest nesting of tables and arrays in a scenario or sweep file (our choice:
#: the deepest documented key path has 6 levels; the checks walk the values recursively).
MAX_DEPTH = 32


def _depth(value: Any) -> int:
    """Nesting depth of parsed TOML (tables and arrays), walked without recursion."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(value, 0)]
    while stack:
        item, depth = stack.pop()
        deepest = max(deepest, depth)
        if depth > MAX_DEPTH:
            break
        if isinstance(item, dict):
            stack.extend((v, depth + 1) for v in item.values())
        elif isinstance(item, list):
            stack.extend((v, depth + 1) for v in item)
    return deepest


def read_text(path: str) -> str:
    """A TOML file's text; :class:`ConfigError` naming the file when it is
    missing, unreadable, larger than :data:`MAX_FILE_BYTES` or not UTF-8 text (a binary file)."""
    try:
        size = Path(path).stat().st_size
        if size > MAX_FILE_BYTES:
            raise ConfigError(
                f"the file holds {size / 1e6:.3g} MB; a scenario or sweep file may hold at most "
                f"{MAX_FILE_BYTES / 1e6:.3g} MB",
                path,
            )
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("file not found", path) from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"not a UTF-8 text file (byte {e.start} is not UTF-8): is it a TOML file?", path) from None
    except OSError as e:
        raise ConfigError(f"cannot read the file: {e.strerror}", path) from None


def parse(path: str) -> dict[str, Any]:
    """Read and parse a TOML file; errors name the file (and the line of a syntax error)."""
    text = read_text(path)
    deep = f"tables or arrays nested deeper than {MAX_DEPTH} levels"
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        line = getattr(e, "lineno", None)  # Python >= 3.14 carries it; older: in the message
        if line is None:
            m = re.search(r"line (\d+)", str(e))
            line = int(m.group(1)) if m else None
        raise ConfigError(f"malformed TOML: {e}", path, line) from None
    except RecursionError:
        raise ConfigError(deep, path) from None
    if _depth(raw) > MAX_DEPTH:
        raise ConfigError(deep, path)
    return raw


def line_of(source: str | None, keypath: KeyPath | None) -> int | None:
    """1-based line of a setting in a TOML file (None without a file or a key path)."""
    if not source or keypath is None:
        return None
    try:
        text = Path(source).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None
    line = locate(text, keypath)
    if line is None and len(keypath) > 1 and keypath[0] == "robot" and keypath[1] == "urdf":
        line = locate(text, ("robot", "name"))
    return line


def config_error(source: str | None, e: SettingError) -> ConfigError:
    """A :class:`SettingError` as a :class:`ConfigError` naming the file and the setting's line."""
    return ConfigError(str(e), source, line_of(source, e.keypath), key=e.key, value=e.value, valid=e.valid)
