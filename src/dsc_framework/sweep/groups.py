"""Group labels of result rows: the controller with the gains that vary
across its runs, sorted naturally."""

from __future__ import annotations

import json
import re
from typing import Any

from .runs import canonical_json


def to_float(x: str) -> float:
    try:
        return float(x)
    except ValueError:
        return float("nan")


def group_labels(rows: list[dict[str, str]]) -> list[str]:
    """Group labels: the controller, with the gains that vary across its runs."""
    varying: dict[str, set[str]] = {}
    seen: dict[str, dict[str, set[str]]] = {}
    for r in rows:
        g = json.loads(r["gains"] or "{}")
        for k, v in g.items():
            seen.setdefault(r["controller"], {}).setdefault(k, set()).add(canonical_json(v))
    for c, gains in seen.items():
        varying[c] = {k for k, vals in gains.items() if len(vals) > 1}
    labels = []
    for r in rows:
        g = json.loads(r["gains"] or "{}")
        keys = sorted(varying.get(r["controller"], set()))
        labels.append(" ".join([r["controller"], *(f"{k}={_short(g.get(k))}" for k in keys)]))
    return labels


def natural_key(label: str) -> list[Any]:
    """Sort key that orders the numbers inside a label by value ("c1=25" before "c1=100")."""
    parts = re.split(r"(\d+(?:\.\d*)?(?:e[-+]?\d+)?)", label)
    return [(0, float(p), "") if i % 2 else (1, 0.0, p) for i, p in enumerate(parts)]


def _short(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "[" + ",".join(_short(x) for x in v) + "]"
    return str(v)
