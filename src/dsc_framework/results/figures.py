"""Figures with matplotlib (Agg backend; nothing opens a window).

* :func:`plot_disturbance` — W(t) as in the paper's Fig. 3.
* :func:`plot_joints` — joint angles with their references (Fig. 4).
* :func:`plot_tip_paths` — both tips' paths in the xy plane with the references (Fig. 5).
* :func:`plot_torques`, :func:`plot_errors`, :func:`plot_friction_use`, :func:`plot_lyapunov`.
* :func:`write_figures` — all of them into a folder, as PNG, each written atomically.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..fileio import atomic_path  # noqa: E402
from .result import SimulationResult  # noqa: E402

__all__ = [
    "plot_disturbance",
    "plot_joints",
    "plot_tip_paths",
    "plot_torques",
    "plot_errors",
    "plot_friction_use",
    "plot_lyapunov",
    "write_figures",
]

_STYLE = {"dsc": ("tab:blue", "-"), "smc": ("tab:red", "--"), "ctc": ("tab:green", ":")}


def _style(name: str, i: int) -> tuple[str, str]:
    return _STYLE.get(name, (f"C{i + 3}", "-."))


def _joint_labels(result: SimulationResult) -> list[str]:
    names = result.meta.get("robot", {}).get("joint_names") or []
    if len(names) == result.q.shape[1]:
        return list(names)
    return [f"q{i + 1}" for i in range(result.q.shape[1])]


def _grid(n: int) -> tuple[Figure, np.ndarray]:
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5.5 * cols, 2.8 * rows), squeeze=False, sharex=True)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, axes


def _finish_grid(fig: Figure, axes: np.ndarray, title: str) -> Figure:
    """Time axis labels on the bottom row, the legend, the title, a tight layout."""
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_disturbance(result: SimulationResult) -> Figure:
    """The disturbance torques W(t) [N m] (Fig. 3)."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    W = result.disturbance
    labels = _joint_labels(result)
    shown = [0, 1] if W.shape[1] >= 2 and np.allclose(W[:, 0::2], W[:, [0]]) else range(W.shape[1])
    for i in shown:
        ax.plot(result.t, W[:, i], label=f"W on {labels[i]}" if W.shape[1] > 2 else f"w{i + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("W [N m]")
    ax.set_title("External disturbance")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig


def plot_joints(results: Sequence[SimulationResult]) -> Figure:
    """Joint angles [rad] of each run with the reference (Fig. 4)."""
    first = results[0]
    labels = _joint_labels(first)
    fig, axes = _grid(first.q.shape[1])
    for j, ax in enumerate(axes.flat[: first.q.shape[1]]):
        ax.plot(first.t, first.q_ref[:, j], color="k", lw=2.2, alpha=0.35, label="reference")
        for i, r in enumerate(results):
            c, ls = _style(r.controller, i)
            ax.plot(r.t, r.q[:, j], color=c, ls=ls, lw=1.1, label=r.controller.upper())
        ax.set_title(f"({chr(97 + j)}) {labels[j]}", fontsize=10)
        ax.set_ylabel("angle [rad]")
        ax.grid(True, alpha=0.3)
    return _finish_grid(fig, axes, "Motion of the joints")


def plot_tip_paths(results: Sequence[SimulationResult]) -> Figure:
    """Tool-frame paths in the xy plane with their references (Fig. 5)."""
    fig, ax = plt.subplots(figsize=(7, 5))
    first = results[0]
    frames = first.tool_frames
    for k in range(len(frames)):
        ref = first.tip_references[:, k]
        ax.plot(ref[:, 0], ref[:, 1], color="k", lw=3, alpha=0.3, label="reference" if k == 0 else None)
        ax.plot(ref[0, 0], ref[0, 1], "ko", ms=4)
    for i, r in enumerate(results):
        c, ls = _style(r.controller, i)
        for k in range(len(frames)):
            p = r.tip_positions[:, k]
            ax.plot(p[:, 0], p[:, 1], color=c, ls=ls, lw=1.1, label=r.controller.upper() if k == 0 else None)
    if np.any(np.isfinite(first.load_reference)):
        lr = first.load_reference[first.grasp_active]
        if lr.size:
            ax.plot(lr[:, 0], lr[:, 1], color="tab:purple", lw=1, alpha=0.6, label="load centre (reference)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("Trajectories of the end effectors: " + ", ".join(frames))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_torques(results: Sequence[SimulationResult]) -> Figure:
    """Commanded joint torques [N m] of each run."""
    first = results[0]
    labels = _joint_labels(first)
    fig, axes = _grid(first.tau.shape[1])
    for j, ax in enumerate(axes.flat[: first.tau.shape[1]]):
        for i, r in enumerate(results):
            c, ls = _style(r.controller, i)
            # A chattering controller's band is drawn behind the smooth ones.
            behind = np.sum(np.abs(np.diff(r.tau[:, j]))) > 20 * np.ptp(r.tau[:, j])
            ax.plot(r.t, r.tau[:, j], color=c, lw=0.8, alpha=0.8, label=r.controller.upper(), zorder=1 if behind else 3)
        ax.set_title(labels[j], fontsize=10)
        ax.set_ylabel("u [N m]")
        ax.grid(True, alpha=0.3)
    return _finish_grid(fig, axes, "Control torques")


def plot_errors(results: Sequence[SimulationResult]) -> Figure:
    """Joint errors [rad] (log scale) and tip errors [m] of each run."""
    first = results[0]
    n = first.joint_error.shape[1]
    names = first.meta.get("robot", {}).get("joint_names") or []
    labels = list(names) if len(names) == n else [f"v{i + 1}" for i in range(n)]
    fig, axes = _grid(n + 1)
    for j, ax in enumerate(axes.flat[:n]):
        for i, r in enumerate(results):
            c, ls = _style(r.controller, i)
            err = np.abs(r.joint_error[:, j]) + 1e-12
            ax.semilogy(r.t, err, color=c, ls=ls, lw=0.9, label=r.controller.upper())
        ax.set_title(f"|error| {labels[j]}", fontsize=10)
        ax.set_ylabel("[rad]")
        ax.grid(True, alpha=0.3)
    tip_ax: Any = axes.flat[n]
    ax = tip_ax
    for i, r in enumerate(results):
        c, ls = _style(r.controller, i)
        ax.semilogy(r.t, np.nanmax(r.tip_error, axis=1) + 1e-12, color=c, ls=ls, lw=0.9, label=r.controller.upper())
    ax.set_title("max tip error", fontsize=10)
    ax.set_ylabel("[m]")
    ax.grid(True, alpha=0.3)
    for a in axes.flat:
        a.set_xlabel("t [s]")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle("Tracking errors")
    fig.tight_layout()
    return fig


def plot_friction_use(results: Sequence[SimulationResult]) -> Figure:
    """Friction use |F_s| / (mu F_i) of both contacts; above 1 the grasp slips."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for i, r in enumerate(results):
        c, _ = _style(r.controller, i)
        held = r.grasp_active
        for k, ls in ((0, "-"), (1, "--")):
            use = np.where(held, r.friction_use[:, k], np.nan)
            ax.plot(r.t, use, color=c, ls=ls, lw=1, label=f"{r.controller.upper()} contact {k + 1}")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("friction use")
    ax.set_title("Friction use (1 = edge of the friction cone)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def plot_lyapunov(results: Sequence[SimulationResult]) -> Figure:
    """The dynamic surface controller's V (eq. 21), log scale."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for i, r in enumerate(results):
        if np.all(np.isnan(r.lyapunov)):
            continue
        c, ls = _style(r.controller, i)
        ax.semilogy(r.t, r.lyapunov + 1e-16, color=c, ls=ls, label=r.controller.upper())
    ax.set_xlabel("t [s]")
    ax.set_ylabel("V")
    ax.set_title("Lyapunov function V = (S1'S1 + S2'S2)/2 (eq. 21)")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def _save(fig: Figure, path: Path) -> Path:
    try:
        with atomic_path(path, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=120)
    finally:
        plt.close(fig)
    return path


def write_figures(results: Sequence[SimulationResult], folder: str | os.PathLike[str]) -> list[Path]:
    """Write every figure for ``results`` (runs of one scenario) into ``folder`` as PNG."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = [
        _save(plot_disturbance(results[0]), folder / "fig3_disturbance.png"),
        _save(plot_joints(results), folder / "fig4_joints.png"),
        _save(plot_tip_paths(results), folder / "fig5_tip_paths.png"),
        _save(plot_torques(results), folder / "torques.png"),
        _save(plot_errors(results), folder / "errors.png"),
    ]
    if any(r.grasp_active.any() for r in results):
        out.append(_save(plot_friction_use(results), folder / "friction_use.png"))
    if any(not np.all(np.isnan(r.lyapunov)) for r in results):
        out.append(_save(plot_lyapunov(results), folder / "lyapunov.png"))
    return out
