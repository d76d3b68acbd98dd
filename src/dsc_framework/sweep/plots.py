"""The summary plots: tip error and torque total variation against the
disturbance scale per group, and friction use (matplotlib, no display)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..fileio import atomic_path
from .groups import group_labels, natural_key, to_float

__all__ = ["PLOT_FILES", "write_plots"]

#: The plot files :func:`write_plots` writes.
PLOT_FILES = ("tip_error_vs_disturbance.png", "torque_tv_vs_disturbance.png", "friction_use.png")


def write_plots(rows: list[dict[str, str]], out: Path) -> list[Path]:
    """Max tip error and torque TV vs disturbance scale per group, and friction use."""
    from matplotlib.figure import Figure

    labels = group_labels(rows)
    groups = sorted(set(labels), key=natural_key)
    ok = [(lab, r) for lab, r in zip(labels, rows, strict=True) if r["status"] == "ok"]
    colors = [f"C{i % 10}" for i in range(len(groups))]
    written = []

    def scatter(key: str, unit: float, ylabel: str, fname: str, logy: bool) -> Path:
        fig = Figure(figsize=(7, 4.5), layout="constrained")
        ax = fig.add_subplot()
        for g, color in zip(groups, colors, strict=True):
            x = np.array([to_float(r["disturbance_scale"]) for lab, r in ok if lab == g])
            y = np.array([to_float(r[key]) * unit for lab, r in ok if lab == g])
            if x.size == 0:
                continue
            ax.scatter(x, y, s=12, alpha=0.6, color=color, label=g)
            xs, ys = _binned_median(x, y)
            ax.plot(xs, ys, color=color, lw=1.5)
        ax.set_xlabel("disturbance scale")
        ax.set_ylabel(ylabel)
        if logy:
            ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(f"{ylabel} vs disturbance scale (lines: medians)", fontsize=10)
        path = out / fname
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=110)
        return path

    written.append(scatter("max_tip_error_m", 1e3, "max tip error [mm]", PLOT_FILES[0], True))
    written.append(scatter("torque_tv_Nm", 1.0, "torque total variation [N m]", PLOT_FILES[1], True))
    fig = Figure(figsize=(9, 4), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2, width_ratios=[2, 1])
    shares = []
    for g, color in zip(groups, colors, strict=True):
        x = np.array([to_float(r["disturbance_scale"]) for lab, r in ok if lab == g])
        y = np.array([to_float(r["max_friction_use"]) for lab, r in ok if lab == g])
        if x.size:
            ax1.scatter(x, y, s=12, alpha=0.6, color=color, label=g)
        slipped = [to_float(r["slip_ticks"]) > 0 for lab, r in ok if lab == g]
        shares.append(100.0 * sum(slipped) / len(slipped) if slipped else 0.0)
    ax1.axhline(1.0, color="k", lw=1, ls="--")
    ax1.set_xlabel("disturbance scale")
    ax1.set_ylabel("max friction use (> 1: slip)")
    ax1.grid(True, alpha=0.3)
    ax1.legend(fontsize=8)
    ax2.bar(range(len(groups)), shares, color=colors)
    ax2.set_xticks(range(len(groups)), groups, rotation=30, ha="right", fontsize=8)
    ax2.set_ylabel("runs whose grasp slipped [%]")
    ax2.set_ylim(0, 100)
    path = out / PLOT_FILES[2]
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    written.append(path)
    return written


def _binned_median(x: np.ndarray, y: np.ndarray, bins: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Medians of y per distinct x (at most 12 of them) or per equal-width bin of x."""
    ux = np.unique(x)
    if ux.size <= 12:
        return ux, np.array([np.median(y[x == v]) for v in ux])
    edges = np.linspace(float(x.min()), float(x.max()), bins + 1)
    idx = np.clip(np.digitize(x, edges) - 1, 0, bins - 1)
    xs, ys = [], []
    for b in range(bins):
        m = idx == b
        if np.any(m):
            xs.append(0.5 * (edges[b] + edges[b + 1]))
            ys.append(float(np.median(y[m])))
    return np.array(xs), np.array(ys)
