"""Measure the contact plant's tables of docs/contact.md and write them.

The paper's scenario (4 s, 1 kHz, the multisine disturbance, the grasp at 2 s)
on the contact plant, each controller with its default gains:

* ``table``: DSC, SMC and CTC at safety 1 (the paper's squeeze) and 1.5, on
  the line and the arc, on the default engine; the figures that round-off
  moves (the slip, the drop time) also on the other engine, printed beside
  them (the engines' spread);
* ``release``: the line, the box let go at the grasp start
  (``[contact] release_window = 0``, how independent simulations of the
  experiment start), against the support's default.

It writes the record ``docs/records/contact.json`` (``{"meta": ..., "figures":
...}``) and rewrites the blocks between ``<!-- gen:contact.<block>:begin -->``
and ``<!-- gen:contact.<block>:end -->`` of docs/contact.md from it.
``render(record)`` gives the blocks' markdown (a test re-renders them).

Usage (from the project's root)::

    PYTHONPATH=src python docs/contact_tables.py            # measure, write the record and the page
    PYTHONPATH=src python docs/contact_tables.py --render   # only rewrite the page from the record
    PYTHONPATH=src python docs/contact_tables.py --no-spread  # the default engine only
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "docs" / "records" / "contact.json"
PAGE = ROOT / "docs" / "contact.md"
PATHS = ("line", "arc")
SAFETIES = (1.0, 1.5)
CONTROLLERS = ("dsc", "smc", "ctc")
#: The figures that round-off moves: measured on both engines.
SENSITIVE = ("max_load_slip_m", "load_dropped_s")


def measure(path: str, safety: float, name: str, engine: str, contact: dict[str, Any] | None = None) -> dict[str, Any]:
    """One run's figures: the paper's scenario on the contact plant."""
    from dsc_framework.config import Scenario, prepare, run
    from dsc_framework.results import metrics as mt

    scn = Scenario().with_options(
        reference={"path": path},
        load={"safety": safety},
        simulation={"plant_load": "contact"},
        contact=dict(contact or {}),
    )
    prepared = prepare(scn)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # slips and drops are the figures here
        t0 = time.perf_counter()
        r = run(prepared, name, engine=engine)
        wall = time.perf_counter() - t0
    s = mt.summary_record(r)
    k0 = int(np.flatnonzero(r.grasp_active)[0])
    free = np.flatnonzero(~np.asarray(r.signals["load_supported"][k0:], dtype=bool))
    return {
        "engine": r.meta["engine"],
        "max_tip_error_m": float(s["max_tip_error_m"]),
        "max_load_slip_m": float(s["max_load_slip_m"]),
        "load_dropped_s": s["load_dropped"],
        "released_after_s": float(free[0] * r.dt) if free.size else None,
        "slip_ticks": int(s["slip_ticks"]),
        "ticks": int(r.t.size - k0),
        "wall_s": wall,
    }


def _key(*parts: object) -> str:
    return "/".join(f"{p:g}" if isinstance(p, float) else str(p) for p in parts)


def measure_all(spread: bool) -> dict[str, Any]:
    from dsc_framework.simulation.native import resolve_engine

    engine = resolve_engine(None)[0]  # the default engine: native where it builds
    other = "python" if engine == "native" else "native"
    figures: dict[str, Any] = {}
    for path in PATHS:
        for safety in SAFETIES:
            for name in CONTROLLERS:
                row = measure(path, safety, name, engine)
                print(f"{path} {safety:g} {name} [{row['engine']}]: {row}", file=sys.stderr)
                for field, value in row.items():
                    figures[_key("table", path, safety, name, field)] = value
                if spread:
                    twin = measure(path, safety, name, other)
                    for field in (*SENSITIVE, "engine"):
                        figures[_key("table", path, safety, name, other, field)] = twin[field]
    for safety in SAFETIES:
        for name in CONTROLLERS:
            row = measure("line", safety, name, engine, {"release_window": 0.0})
            print(f"line {safety:g} {name} release_window 0 [{row['engine']}]: {row}", file=sys.stderr)
            for field, value in row.items():
                figures[_key("release", "line", safety, name, field)] = value
    return {
        "meta": {
            "command": "PYTHONPATH=src python docs/contact_tables.py" + ("" if spread else " --no-spread"),
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "machine": f"{platform.node()} ({platform.machine()}, {os.cpu_count()} cores, {platform.python_version()})",
            "engine": engine,
            "other_engine": other if spread else None,
        },
        "figures": figures,
    }


# ---------------------------------------------------------------- rendering
def _length(x: float | None) -> str:
    if x is None or not np.isfinite(x):
        return "n/a"
    if abs(x) >= 1e-4:
        return f"{1e3 * x:.3g} mm"
    return f"{1e6 * x:.3g} um"


def _drop(x: float | None) -> str:
    return "no" if x is None else f"{x:.3f} s"


def _with_other(f: dict[str, Any], key: str, field: str, show: Any, other: str | None) -> str:
    text = show(f[f"{key}/{field}"])
    twin = f.get(f"{key}/{other}/{field}") if other else None
    if other and f"{key}/{other}/{field}" in f:
        text += f" ({other}: {show(twin)})"
    return text


def render(record: dict[str, Any]) -> dict[str, str]:
    """The page's blocks, by name, from a record."""
    f, meta = record["figures"], record["meta"]
    other = meta.get("other_engine")
    head = (
        "| path | safety | controller | max tip error | max_load_slip_m | load_dropped | support let go after "
        "| slip ticks | wall |\n|---|---|---|---|---|---|---|---|---|"
    )
    rows = []
    for path in PATHS:
        for safety in SAFETIES:
            for name in CONTROLLERS:
                key = _key("table", path, safety, name)
                released = f[f"{key}/released_after_s"]
                rows.append(
                    f"| {path} | {safety:g} | {name.upper()} | {_length(f[f'{key}/max_tip_error_m'])} "
                    f"| {_with_other(f, key, 'max_load_slip_m', _length, other)} "
                    f"| {_with_other(f, key, 'load_dropped_s', _drop, other)} "
                    f"| {'never' if released is None else f'{1e3 * released:.0f} ms'} "
                    f"| {f[f'{key}/slip_ticks']} of {f[f'{key}/ticks']} | {f[f'{key}/wall_s']:.2f} s |"
                )
    note = (
        f"\n\n(Measured on the {meta['engine']} engine"
        + (f", the slip and the drop also on the {other} one, in brackets" if other else "")
        + f"; `{meta['command']}`, {meta['date'][:10]}, {meta['machine']}. Wall: `run` from Python, one run each,"
        " on a machine shared with other jobs.)"
    )
    table = "\n".join([head, *rows]) + note
    head2 = (
        "| safety | controller | load_dropped: let go at the grasp start | with the support | "
        "max_load_slip_m: let go at the grasp start | with the support |\n|---|---|---|---|---|---|"
    )
    rows2 = []
    for safety in SAFETIES:
        for name in CONTROLLERS:
            a, b = _key("release", "line", safety, name), _key("table", "line", safety, name)
            rows2.append(
                f"| {safety:g} | {name.upper()} | {_drop(f[f'{a}/load_dropped_s'])} "
                f"| {_drop(f[f'{b}/load_dropped_s'])} "
                f"| {_length(f[f'{a}/max_load_slip_m'])} | {_length(f[f'{b}/max_load_slip_m'])} |"
            )
    release = "\n".join([head2, *rows2]) + f"\n\n(The line, the {meta['engine']} engine.)"
    return {"table": table, "release": release}


def _filler(body: str) -> Any:
    """A replacement for a block's match: its markers around ``body``."""

    def fill(m: re.Match[str]) -> str:
        return m.group(1) + body + "\n" + m.group(2)

    return fill


def write_page(record: dict[str, Any], page: Path = PAGE) -> None:
    """Rewrite the page's ``contact.<block>`` blocks from the record."""
    text = page.read_text(encoding="utf-8")
    for name, body in render(record).items():
        pattern = re.compile(
            rf"(<!-- gen:contact\.{name}:begin -->\n)(?:.*?\n)?(<!-- gen:contact\.{name}:end -->)", re.S
        )
        if not pattern.search(text):
            raise SystemExit(f"{page}: no block gen:contact.{name} (its begin and end markers)")
        text = pattern.sub(_filler(body), text)
    page.write_text(text, encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--render", action="store_true", help="only rewrite the page from the record")
    parser.add_argument("--no-spread", action="store_true", help="measure on the default engine only")
    args = parser.parse_args(argv)
    if args.render:
        record = json.loads(RECORD.read_text(encoding="utf-8"))
    else:
        record = measure_all(spread=not args.no_spread)
        RECORD.parent.mkdir(parents=True, exist_ok=True)
        RECORD.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    write_page(record)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
