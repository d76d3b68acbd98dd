"""Tool paths as line segments: solid (simplified) or dashed, along their finite stretches."""

from __future__ import annotations

import numpy as np


def fill_nan_rows(points: np.ndarray) -> np.ndarray | None:
    """Rows with NaN replaced by the nearest finite row (None if none is finite)."""
    ok = np.all(np.isfinite(points), axis=1)
    if not np.any(ok):
        return None
    idx = np.where(ok, np.arange(len(points)), -1)
    idx = np.maximum.accumulate(idx)
    first = int(np.argmax(ok))
    idx[idx < 0] = first
    return points[idx]


def path_segments(points: np.ndarray, dash: float | None, tolerance: float = 0.0) -> np.ndarray | None:
    """Line-segment vertex pairs, shape (3, 2 M), along the finite stretches of a
    path: every consecutive pair (solid line) of the points that keep it within
    ``tolerance`` [m] (:func:`_simplify`) or, with ``dash`` [m], dashes of that
    length with gaps of the same length. None when nothing is drawable."""
    ok = np.all(np.isfinite(points), axis=1)
    pairs: list[np.ndarray] = []
    start = None
    for i in range(len(points) + 1):
        if i < len(points) and ok[i]:
            if start is None:
                start = i
            continue
        if start is not None and i - start >= 2:
            pairs.extend(_stretch_segments(points[start:i], dash, tolerance))
        start = None
    if not pairs:
        return None
    return np.concatenate(pairs, axis=0).T.astype(np.float32)


def _stretch_segments(p: np.ndarray, dash: float | None, tolerance: float = 0.0) -> list[np.ndarray]:
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    keep = np.concatenate([[True], step > 1e-9])
    p = p[keep]
    if len(p) < 2:
        return []
    if dash is None:
        p = _simplify(p, tolerance)
        return [np.repeat(p, 2, axis=0)[1:-1]]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    n = int(s[-1] // dash)
    if n < 1:
        return [p[[0, -1]]]
    knots = np.arange(0, 2 * (n // 2) + 2) * dash
    knots = knots[knots <= s[-1]]
    pts = np.column_stack([np.interp(knots, s, p[:, k]) for k in range(3)])
    m = (len(pts) // 2) * 2
    return [pts[:m]] if m else []


def _simplify(p: np.ndarray, tolerance: float) -> np.ndarray:
    """The points of the polyline ``p`` (N, 3) that keep it within ``tolerance``
    of the original (Ramer-Douglas-Peucker): always the ends, then, between two
    kept points, the one farthest from their chord while it is farther than
    ``tolerance``."""
    keep = np.zeros(len(p), dtype=bool)
    keep[[0, -1]] = True
    spans = [(0, len(p) - 1)]
    while tolerance > 0.0 and spans:
        i, j = spans.pop()
        if j - i < 2:
            continue
        chord, rel = p[j] - p[i], p[i + 1 : j] - p[i]
        along = np.clip(rel @ chord / max(float(chord @ chord), 1e-300), 0.0, 1.0)
        off = np.linalg.norm(rel - along[:, None] * chord, axis=1)
        k = int(np.argmax(off))
        if off[k] > tolerance:
            keep[i + 1 + k] = True
            spans += [(i, i + 1 + k), (i + 1 + k, j)]
    return p[keep] if tolerance > 0.0 else p
