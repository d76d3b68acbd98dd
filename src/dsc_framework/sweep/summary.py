"""Summaries of a sweep's recorded runs: statistics per group
(:func:`summarize`), tables (:func:`format_table`) and the files beside the
results (:func:`write_summary`)."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..fileio import LOCK_OWNER, MANIFEST, atomic_write_text
from .groups import group_labels, natural_key, to_float
from .plots import PLOT_FILES, write_plots
from .results import csv_line, read_results
from .runs import Sweep

__all__ = ["SUMMARY_FILES", "check_results_name", "format_table", "summarize", "write_summary"]

#: The files :func:`write_summary` writes beside the results file.
SUMMARY_FILES = ("summary.csv", "summary.md", *PLOT_FILES)

#: (title, results column, statistic, unit factor, format, short title of the text table)
_SUMMARY_STATS = (
    ("max tip err median [mm]", "max_tip_error_m", "median", 1e3, ".3f", "tip med"),
    ("max tip err p90 [mm]", "max_tip_error_m", "p90", 1e3, ".3f", "tip p90"),
    ("max tip err max [mm]", "max_tip_error_m", "max", 1e3, ".3f", "tip max"),
    ("steady tip err median [mm]", "steady_max_tip_error_m", "median", 1e3, ".3f", "steady tip"),
    ("rms joint err median [mrad]", "rms_joint_error_rad", "median", 1e3, ".3f", "rms joint"),
    ("TV(u) median [N m]", "torque_tv_Nm", "median", 1.0, ".4g", "TV(u)"),
    ("peak u median [N m]", "peak_torque_Nm", "median", 1.0, ".4g", "peak u"),
    ("max friction use median", "max_friction_use", "median", 1.0, ".4f", "fric med"),
    ("max friction use max", "max_friction_use", "max", 1.0, ".4f", "fric max"),
)
#: Short titles of the text table's other columns, and the legend printed under it.
_SHORT = {"disturbance_scale": "scale", "slipped share": "slipped", **{s[0]: s[5] for s in _SUMMARY_STATS}}
_LEGEND = (
    "tip: max tip error [mm], median/p90/max over the ok runs (steady: after the transient);\n"
    "rms joint [mrad], TV(u) and peak u [N m]: medians; fric: max friction use (> 1: slip)"
)


def check_results_name(name: str) -> None:
    """:class:`ConfigError` if the results file ``name`` is one the summary
    writes, or dsc-sim's own manifest or lock file."""
    taken = (*SUMMARY_FILES, MANIFEST, LOCK_OWNER)
    if name in taken:
        whose = "dsc-sim's own manifest" if name == MANIFEST else "dsc-sim's lock file" if name == LOCK_OWNER else ""
        why = whose or "would be overwritten by the summary"
        raise ConfigError(
            f"the results file {name!r} {'is ' + why if whose else why}; "
            f"choose a [sweep] results name other than {', '.join(taken)}",
            key="sweep.results",
            value=name,
            valid=f"a file name other than {', '.join(taken)}",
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
    labels = group_labels(rows)
    scales = {to_float(r["disturbance_scale"]) for r in rows}
    by_scale = 1 < len(scales) <= 12 and all(r["draw"] == "" for r in rows)  # a grid axis, not random draws
    groups: dict[tuple[str, float], list[dict[str, str]]] = {}  # scale -inf: not grouped by it
    for label, r in zip(labels, rows, strict=True):
        gkey = (label, to_float(r["disturbance_scale"]) if by_scale else -math.inf)
        groups.setdefault(gkey, []).append(r)
    out = []
    for (label, scale), members in sorted(groups.items(), key=lambda kv: (natural_key(kv[0][0]), kv[0][1])):
        ok = [r for r in members if r["status"] == "ok"]
        entry: dict[str, Any] = {
            "group": label,
            "disturbance_scale": scale if by_scale else float("nan"),
            "runs": len(members),
            "ok": len(ok),
            "failed": len(members) - len(ok),
            "slipped share": (sum(to_float(r["slip_ticks"]) > 0 for r in ok) / len(ok)) if ok else float("nan"),
        }
        for title, key, how, unit, *_ in _SUMMARY_STATS:
            vals = np.array([to_float(r[key]) for r in ok])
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
    cols += [(title, fmt) for title, _, _, _, fmt, _ in _SUMMARY_STATS]
    return cols


def _fmt(value: Any, fmt: str) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "-"
    return format(value, fmt)


def format_table(summary: list[dict[str, Any]], markdown: bool = False, width: int = 100) -> str:
    """The summary as a markdown table (full titles), or as aligned text in
    short titles, split into blocks of at most ``width`` columns that each
    repeat the group (and scale) columns, with a legend (our layout)."""
    cols = _summary_columns(summary)
    cells = [[_fmt(e[c], f) for c, f in cols] for e in summary]
    if markdown:
        heads = [c for c, _ in cols]
        lines = ["| " + " | ".join(heads) + " |", "|" + "|".join("---" for _ in heads) + "|"]
        lines += ["| " + " | ".join(row) + " |" for row in cells]
        return "\n".join(lines)
    heads = [_SHORT.get(c, c) for c, _ in cols]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(heads)]
    n_keys = 2 if cols[1][0] == "disturbance_scale" else 1
    blocks: list[list[int]] = []
    for i in range(n_keys, len(cols)):
        block = blocks[-1] if blocks else None
        used = sum(widths[j] + 2 for j in range(n_keys)) + sum(widths[j] + 2 for j in block or [])
        if block is None or used + widths[i] > width:
            blocks.append([i])
        else:
            block.append(i)
    out: list[str] = []
    for block in blocks:
        idx = [*range(n_keys), *block]
        row_lines = [
            "  ".join(row[j].rjust(widths[j]) if j else row[j].ljust(widths[j]) for j in idx) for row in [heads, *cells]
        ]
        if out:
            out.append("")
        out += [row_lines[0], "-" * len(row_lines[0]), *row_lines[1:]]
    out.append(_LEGEND)
    return "\n".join(out)


def write_summary(sweep: Sweep, out: str | os.PathLike[str]) -> tuple[list[dict[str, Any]], list[Path]]:
    """Summaries of the sweep's recorded runs, written atomically beside the
    results file: ``summary.csv``, ``summary.md`` and the PNG plots.

    Returns the summary (see :func:`summarize`) and the files written.
    """
    out = Path(out)
    check_results_name(sweep.results)
    ours = set(sweep.run_ids())
    rows = [r for r in read_results(out / sweep.results) if r["run_id"] in ours]
    table = summarize(rows)
    written = []
    cols = _summary_columns(table)
    text = csv_line([c for c, _ in cols]) + "".join(
        csv_line([repr(e[c]) if isinstance(e[c], float) else str(e[c]) for c, _ in cols]) for e in table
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
        written += write_plots(rows, out)
    return table, written
