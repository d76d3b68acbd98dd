"""The published-figures convention: measurement records, generated blocks and
marked figures (used by docs/measure.py and the other scripts under docs/, and
checked by tests/test_docs.py).

* A **record** is ``docs/records/<topic>.json``: ``{"meta": {"command": ...,
  "date": ..., "machine": ..., "engine": ..., "script": ...}, "figures": {...}}``.
  ``figures`` maps keys to numbers, strings, lists or nested objects. ``script``
  names the script under docs/ that wrote it and renders its blocks
  (``docs/<script>.py``); without it, the ``docs/<name>.py`` that ``command``
  runs, else ``docs/<topic>.py`` (:func:`script_of`).
* A **generated block** sits in a markdown file between
  ``<!-- gen:<topic>.<block>:begin -->`` and ``<!-- gen:<topic>.<block>:end -->``;
  the record's script has ``render(record: dict) -> dict[str, str]`` mapping
  block names to their markdown, and the test re-renders every block.
* A **marked figure** is a number inside prose:
  ``<!-- fig:<topic>.<key path> -->3.4 mm<!-- /fig -->``, the key path a
  dotted path into the record's ``figures`` (list items by index; a flat key
  with dots or slashes in it, whole). Every
  number printed between the markers is checked against the record at the
  precision it is printed with: "3.4" holds a value in [3.35, 3.45], "9.3e5"
  one in [9.25e5, 9.35e5], "250" one in [249.5, 250.5]. A figure that is a list
  prints as many numbers (a range "0.17-0.18" is the list [0.17, 0.18]). A
  unit after the key, ``<!-- fig:run.actual.dsc.max_tip_error_m|mm -->``,
  converts the record's value (SI) to the printed unit (:data:`UNITS`). One
  number for a list (a figure per engine) says that every value prints so;
  where they do not, :func:`update_text` prints their range.

:func:`update_figures` re-prints every marked figure from its record with the
digits it is printed with now, so re-measuring rewrites prose as well as
blocks.
"""

from __future__ import annotations

import datetime as _dt
import importlib.util
import json
import math
import os
import platform
import re
from pathlib import Path
from types import ModuleType
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
RECORDS = DOCS / "records"
#: The markdown files that publish figures.
PAGES = (ROOT / "README.md", *sorted(DOCS.glob("*.md")))

BLOCK = re.compile(
    r"<!-- gen:(?P<topic>[A-Za-z0-9_]+)\.(?P<block>[A-Za-z0-9_.-]+):begin -->\n"
    r"(?P<body>.*?)"
    r"<!-- gen:(?P=topic)\.(?P=block):end -->",
    re.S,
)
FIGURE = re.compile(
    r"<!-- fig:(?P<topic>[A-Za-z0-9_]+)\.(?P<key>[A-Za-z0-9_./-]+)(?:\|(?P<unit>[A-Za-z%]+))? -->"
    r"(?P<text>.*?)<!-- /fig -->",
    re.S,
)
#: A printed number: a sign only at the start of a word ("6.5-7.2" is two numbers).
NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?|\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")
#: Printed units a marked figure may convert to from the record's SI value.
UNITS = {"mm": 1e-3, "um": 1e-6, "nm": 1e-9, "mrad": 1e-3, "ms": 1e-3, "us": 1e-6, "%": 1e-2, "MB": 1e6, "GB": 1e9}


def machine() -> str:
    """This machine, as a record's meta says it."""
    return f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"


def load_average() -> float | None:
    """The 1-minute load average (None where the system has none)."""
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def make_record(figures: dict[str, Any], *, command: str, engine: str, script: str, **meta: Any) -> dict[str, Any]:
    """A record: ``figures`` with the meta the convention asks for (date, machine, load)."""
    return {
        "meta": {
            "command": command,
            "date": _dt.date.today().isoformat(),
            "machine": machine(),
            "load_average": load_average(),
            "engine": engine,
            "script": script,
            **meta,
        },
        "figures": figures,
    }


def record_path(topic: str) -> Path:
    return RECORDS / f"{topic}.json"


def write_record(topic: str, record: dict[str, Any]) -> Path:
    """Write ``docs/records/<topic>.json`` (sorted keys, so reruns diff cleanly)."""
    path = record_path(topic)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path


def load_record(topic: str) -> dict[str, Any]:
    path = record_path(topic)
    if not path.is_file():
        raise LookupError(f"no record {path.relative_to(ROOT)}")
    record: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    return record


def records() -> dict[str, dict[str, Any]]:
    """Every record under docs/records, by topic."""
    return {p.stem: load_record(p.stem) for p in sorted(RECORDS.glob("*.json"))}


def script_of(topic: str, record: dict[str, Any]) -> Path:
    """The script that wrote a record and renders its blocks: ``docs/<meta.script>.py``;
    without ``meta.script``, the ``docs/<name>.py`` that ``meta.command`` runs; else
    ``docs/<topic>.py``."""
    meta = record.get("meta", {})
    if meta.get("script"):
        return DOCS / f"{meta['script']}.py"
    named = re.search(r"\bdocs/(\w+)\.py\b", str(meta.get("command", "")))
    return DOCS / f"{named.group(1) if named else topic}.py"


def import_script(path: Path) -> ModuleType:
    """Import a script under docs/ by its path (its ``main`` does not run)."""
    spec = importlib.util.spec_from_file_location(f"docs_{path.stem}", path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def lookup(figures: Any, key: str) -> Any:
    """The value at a dotted key path (``a.b.0.c``) in a record's figures; a
    flat key that holds dots itself (``table/line/1.5/dsc/wall_s``) is found whole."""
    value = figures
    parts = key.split(".")
    for i, part in enumerate(parts):
        rest = ".".join(parts[i:])
        if isinstance(value, dict) and rest in value:
            return value[rest]
        if isinstance(value, list) and part.lstrip("-").isdigit():
            value = value[int(part)]
        elif isinstance(value, dict) and part in value:
            value = value[part]
        else:
            raise KeyError(key)
    return value


def printed_numbers(text: str) -> list[tuple[float, float, str]]:
    """The numbers printed in ``text``: (value, half a unit of the last printed digit, the text)."""
    out = []
    for m in NUMBER.finditer(text):
        s = m.group(0)
        mantissa, _, exponent = s.lower().partition("e")
        decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
        half = 0.5 * 10.0 ** (-decimals + (int(exponent) if exponent else 0))
        out.append((float(s), half, s))
    return out


def _values(value: Any, unit: str | None, where: str) -> list[float]:
    items = value if isinstance(value, list) else [value]
    scale = 1.0
    if unit is not None:
        if unit not in UNITS:
            raise ValueError(f"{where}: unknown unit {unit!r}; valid units: {list(UNITS)}")
        scale = UNITS[unit]
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
        raise ValueError(f"{where}: the record's value {value!r} is not a number or a list of numbers")
    return [float(v) / scale for v in items]


def check_figure(value: Any, text: str, unit: str | None = None, where: str = "") -> str | None:
    """Why the printed ``text`` does not show ``value`` at its printed precision, or None."""
    try:
        want = _values(value, unit, where)
    except ValueError as e:
        return str(e)
    shown = printed_numbers(text)
    if len(shown) == 1 and len(want) > 1:  # one figure for several values (engines): each must print so
        shown = shown * len(want)
    if len(shown) != len(want):
        return f"{where}: {text!r} prints {len(shown)} number(s), the record has {len(want)}: {value!r}"
    if _ascending(shown):  # a range "lo-hi" of the values
        want = sorted(want)
    for v, (printed, half, s) in zip(want, shown, strict=True):
        if not math.isfinite(v) or abs(v - printed) > half * (1 + 1e-9) + 1e-12 * abs(v):
            return f"{where}: printed {s}, the record says {v:.6g} (at the printed precision: {fmt_like(v, s)})"
    return None


def _ascending(shown: list[tuple[float, float, str]]) -> bool:
    return len(shown) > 1 and all(a[0] <= b[0] for a, b in zip(shown, shown[1:], strict=False))


def fmt_like(value: float, like: str) -> str:
    """``value`` printed with the digits and notation of the printed number ``like``."""
    mantissa, _, exponent = like.lower().partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    if exponent:
        exp = math.floor(math.log10(abs(value))) if value != 0 and math.isfinite(value) else int(exponent)
        m = round(value / 10.0**exp, decimals)
        if abs(m) >= 10:  # rounding carried into the next decade
            exp += 1
            m = round(value / 10.0**exp, decimals)
        sign = "+" if exponent.startswith("+") else ""
        width = len(exponent.lstrip("+-"))
        e_text = f"{'-' if exp < 0 else sign}{abs(exp):0{width}d}"
        return f"{m:.{decimals}f}e{e_text}"
    return f"{value:.{decimals}f}"


def update_text(value: Any, text: str, unit: str | None = None) -> str:
    """``text`` with its printed numbers replaced by ``value``'s, at the same digits."""
    want = _values(value, unit, "")
    shown = list(NUMBER.finditer(text))
    if len(shown) == 1 and len(want) > 1:  # one figure for several values (engines)
        like = shown[0].group(0)
        printed = {fmt_like(v, like) for v in want}
        # the one figure they all print, else their range at the same digits
        new = printed.pop() if len(printed) == 1 else f"{fmt_like(min(want), like)}-{fmt_like(max(want), like)}"
        return text[: shown[0].start()] + new + text[shown[0].end() :]
    if len(shown) > 1 and all(float(a.group(0)) <= float(b.group(0)) for a, b in zip(shown, shown[1:], strict=False)):
        want = sorted(want)
    if len(shown) != len(want):
        raise ValueError(f"{text!r} prints {len(shown)} number(s), the record has {len(want)}")
    out, last = [], 0
    for v, m in zip(want, shown, strict=True):
        out += [text[last : m.start()], fmt_like(v, m.group(0))]
        last = m.end()
    return "".join(out) + text[last:]


def update_figures(page: str, recs: dict[str, dict[str, Any]]) -> str:
    """``page`` with every marked figure whose record is in ``recs`` re-printed from it."""

    def one(m: re.Match[str]) -> str:
        rec = recs.get(m.group("topic"))
        try:
            value = lookup(rec["figures"], m.group("key")) if rec is not None else None
            new = update_text(value, m.group("text"), m.group("unit")) if value is not None else None
        except (KeyError, IndexError, ValueError):  # left as it is: tests/test_docs.py names it
            new = None
        return m.group(0) if new is None else m.group(0).replace(m.group("text"), new, 1)

    return FIGURE.sub(one, page)


def replace_blocks(page: str, topic: str, blocks: dict[str, str]) -> str:
    """``page`` with the generated blocks of ``topic`` that ``blocks`` has rewritten."""

    def one(m: re.Match[str]) -> str:
        if m.group("topic") != topic or m.group("block") not in blocks:
            return m.group(0)
        body = blocks[m.group("block")].strip("\n")
        return f"<!-- gen:{topic}.{m.group('block')}:begin -->\n{body}\n<!-- gen:{topic}.{m.group('block')}:end -->"

    return BLOCK.sub(one, page)


def publish(topic: str, record: dict[str, Any], blocks: dict[str, str], pages: tuple[Path, ...] = PAGES) -> list[Path]:
    """Write the record, then rewrite its blocks and marked figures in every page; the pages changed."""
    write_record(topic, record)
    changed = []
    for page in pages:
        text = page.read_text(encoding="utf-8")
        new = update_figures(replace_blocks(text, topic, blocks), {topic: record})
        if new != text:
            page.write_text(new, encoding="utf-8")
            changed.append(page)
    return changed
