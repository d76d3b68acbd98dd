"""Summaries of a sweep's recorded runs: statistics per group
(:func:`summarize`), tables (:func:`format_table`) and the files beside the
results (:func:`write_summary`)."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import atomic_write_text
from .groups import _float, _labels, _natural
from .plots import _plots
from .results import _csv_line, read_results
from .runs import Sweep

__all__ = ["format_table", "summarize", "write_summary"]

_SUMMARY_STATS = (
    ("max tip err median [mm]", "max_tip_error_m", "median", 1e3, ".3f"),
    ("max tip err p90 [mm]", "max_tip_error_m", "p90", 1e3, ".3f"),
    ("max tip err max [mm]", "max_tip_error_m", "max", 1e3, ".3f"),
    ("steady tip err median [mm]", "steady_max_tip_error_m", "median", 1e3, ".3f"),
    ("rms joint err median [mrad]", "rms_joint_error_rad", "median", 1e3, ".3f"),
    ("TV(u) median [N m]", "torque_tv_Nm", "median", 1.0, ".4g"),
    ("peak u median [N m]", "peak_torque_Nm", "median", 1.0, ".4g"),
    ("max friction use median", "max_friction_use", "median", 1.0, ".4f"),
    ("max friction use max", "max_friction_use", "max", 1.0, ".4f"),
)


def summarize(rows: list[dict[str, str]]) -> list[dict[str, Any]]:
    """Statistics per group (controller and varied gains; and per disturbance
    scale when it is a grid axis of at most 12 values) of the rows of a results file.

    Each entry: ``group``, ``disturbance_scale`` (NaN when not grouped by it),
    ``runs``, ``ok``, ``failed``, ``slipped share`` (ok runs whose grasp slipped:
    max friction use > 1, as a fraction) and the :data:`_SUMMARY_STATS`
    figures over the ok runs.
    """
    if not rows:
        return []
    labels = _labels(rows)
    scales = {_float(r["disturbance_scale"]) for r in rows}
    by_scale = 1 < len(scales) <= 12 and all(r["draw"] == "" for r in rows)  # a grid axis, not random draws
    groups: dict[tuple[str, float], list[dict[str, str]]] = {}  # scale -inf: not grouped by it
    for label, r in zip(labels, rows, strict=True):
        gkey = (label, _float(r["disturbance_scale"]) if by_scale else -math.inf)
        groups.setdefault(gkey, []).append(r)
    out = []
    for (label, scale), members in sorted(groups.items(), key=lambda kv: (_natural(kv[0][0]), kv[0][1])):
        ok = [r for r in members if r["status"] == "ok"]
        entry: dict[str, Any] = {
            "group": label,
            "disturbance_scale": scale if by_scale else float("nan"),
            "runs": len(members),
            "ok": len(ok),
            "failed": len(members) - len(ok),
            "slipped share": (sum(_float(r["slip_ticks"]) > 0 for r in ok) / len(ok)) if ok else float("nan"),
        }
        for title, key, how, unit, _ in _SUMMARY_STATS:
            vals = np.array([_float(r[key]) for r in ok])
            vals = vals[np.isfinite(vals)]
            if vals.size == 0:
                entry[title] = float("nan")
            elif how == "median":
                entry[title] = float(np.median(vals)) * unit
            elif how == "p90":
                entry[title] = float(np.percentile(vals, 90)) * unit
            else:
                entry[title] = float(np.max(vals)) * unit
        out.append(entry)
    return out


def _summary_columns(summary: list[dict[str, Any]]) -> list[tuple[str, str]]:
    cols = [("group", "s")]
    if summary and any(math.isfinite(e["disturbance_scale"]) for e in summary):
        cols.append(("disturbance_scale", "g"))
    cols += [("runs", "d"), ("ok", "d"), ("failed", "d"), ("slipped share", ".3f")]
    cols += [(title, fmt) for title, _, _, _, fmt in _SUMMARY_STATS]
    return cols


def _fmt(value: Any, fmt: str) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "-"
    return format(value, fmt)


def format_table(summary: list[dict[str, Any]], markdown: bool = False) -> str:
    """The summary as an aligned text table (or a markdown table)."""
    cols = _summary_columns(summary)
    cells = [[_fmt(e[c], f) for c, f in cols] for e in summary]
    heads = [c for c, _ in cols]
    if markdown:
        lines = ["| " + " | ".join(heads) + " |", "|" + "|".join("---" for _ in heads) + "|"]
        lines += ["| " + " | ".join(row) + " |" for row in cells]
        return "\n".join(lines)
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(heads)]
    lines = ["  ".join(h.rjust(w) if i else h.ljust(w) for i, (h, w) in enumerate(zip(heads, widths, strict=True)))]
    lines.append("-" * len(lines[0]))
    for row in cells:
        lines.append(
            "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(row, widths, strict=True)))
        )
    return "\n".join(lines)


def write_summary(sweep: Sweep, out: str | os.PathLike[str]) -> tuple[list[dict[str, Any]], list[Path]]:
    """Summaries of the sweep's recorded runs, written atomically beside the
    results file: ``summary.csv``, ``summary.md`` and the PNG plots.

    Returns the summary (see :func:`summarize`) and the files written.
    """
    out = Path(out)
    ours = set(sweep.run_ids())
    rows = [r for r in read_results(out / sweep.results) if r["run_id"] in ours]
    table = summarize(rows)
    written = []
    cols = _summary_columns(table)
    text = _csv_line([c for c, _ in cols]) + "".join(
        _csv_line([repr(e[c]) if isinstance(e[c], float) else str(e[c]) for c, _ in cols]) for e in table
    )
    written.append(atomic_write_text(out / "summary.csv", text))
    n_ok = sum(r["status"] == "ok" for r in rows)
    md = (
        f"# Sweep {sweep.name}\n\n{len(rows)} of {len(sweep.runs)} runs recorded ({n_ok} ok, "
        f"{len(rows) - n_ok} failed); base scenario: {sweep.base.source or 'the paper (built-in)'}, "
        f"{sweep.base.simulation.duration:g} s.\n\nFigures over the ok runs; tip error in mm; "
        "TV(u) = torque total variation "
        "summed over the joints; slipped share = ok runs whose max friction use exceeds 1.\n\n"
        + format_table(table, markdown=True)
        + "\n"
    )
    written.append(atomic_write_text(out / "summary.md", md))
    if rows:
        written += _plots(rows, out)
    return table, written
