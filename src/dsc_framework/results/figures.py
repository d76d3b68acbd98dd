"""Figures with matplotlib (Agg backend; nothing opens a window).

* :func:`plot_disturbance` — W(t) as in the paper's Fig. 3.
* :func:`plot_joints` — joint angles with their references (Fig. 4).
* :func:`plot_tip_paths` — both tips' paths with the references (Fig. 5): the xy plane,
  or three views (xy, xz, yz) when the tips move out of a plane.
* :func:`plot_torques`, :func:`plot_errors`, :func:`plot_friction_use`, :func:`plot_lyapunov`.
* :func:`plot_contact_forces` — with the contact plant: each contact's friction
  force against the friction cone's limit mu N.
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
    "plot_contact_forces",
    "write_figures",
]

# Runs that overlap (DSC and CTC often do, to the pixel) stay distinguishable:
# every run has its own colour, line style and marker (our choice of styles).
_STYLE = {"dsc": ("tab:blue", "-", "o"), "smc": ("tab:red", "--", "s"), "ctc": ("tab:green", ":", "^")}
_OTHER_LINES = ("-.", (0, (5, 1, 1, 1)), (0, (1, 1)), (0, (3, 1, 1, 1, 1, 1)))
_OTHER_MARKERS = ("D", "v", "P", "X", "*")
_MARKERS_PER_LINE = 12


def _line_style(name: str, i: int) -> tuple[str, Any, str]:
    """Colour, line style and marker of run ``i`` named ``name``."""
    if name in _STYLE:
        return _STYLE[name]
    return f"C{(i + 3) % 10}", _OTHER_LINES[i % len(_OTHER_LINES)], _OTHER_MARKERS[i % len(_OTHER_MARKERS)]


def _label(result: SimulationResult) -> str:
    """A run's name in the legends: the scenario's run name ("smc_tuned"); a run
    named after its controller in capitals as in the paper's figures ("DSC");
    with how and when it failed, for a run that did ("SMC (diverged at 0.412 s)").
    Drawn literally (:func:`_literal`)."""
    name = _literal(result.name.upper() if result.name == result.controller else result.name)
    failure = result.meta.get("failure")
    if isinstance(failure, dict) and failure.get("kind"):
        kind = {"physics": "physics failed", "controller": "controller failed"}.get(failure["kind"], failure["kind"])
        at = failure.get("time")
        return f"{name} ({kind}" + (f" at {at:.3g} s)" if isinstance(at, (int, float)) else ")")
    if not result.success:
        return f"{name} (stopped at {float(result.t[-1]):.3g} s)" if result.t.size else f"{name} (failed)"
    return name


def _run_kwargs(name: str, i: int, n: int) -> dict[str, Any]:
    """Line keywords of run ``i`` among ``n`` samples: colour, style, and sparse
    markers offset per run so that overlapping lines show each marker."""
    c, ls, marker = _line_style(name, i)
    every = max(1, n // _MARKERS_PER_LINE)
    return {
        "color": c,
        "ls": ls,
        "marker": marker,
        "ms": 4,
        "markevery": (min(i * every // 4, n - 1), every),
        "mfc": "none",
    }


def _literal(text: str) -> str:
    """``text`` drawn as written: a ``$`` in a joint, frame or run name is
    escaped, so that matplotlib does not parse it as mathtext (which may fail)."""
    return str(text).replace("$", r"\$")


def _joint_labels(result: SimulationResult) -> list[str]:
    names = result.meta.get("robot", {}).get("joint_names") or []
    if len(names) == result.q.shape[1]:
        return [_literal(n) for n in names]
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
    """The disturbance torques W(t) [N m] on every joint (Fig. 3). Joints with the
    same disturbance are drawn with different line styles so that each shows."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    W = result.disturbance
    labels = _joint_labels(result)
    for i in range(W.shape[1]):
        kw = _run_kwargs(labels[i], i + 3, result.t.size)  # a style per joint
        ax.plot(result.t, W[:, i], lw=1.0, label=f"W on {labels[i]}", **kw)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("W [N m]")
    ax.set_title("External disturbance")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=7, ncol=2 if W.shape[1] > 4 else 1)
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
            ax.plot(r.t, r.q[:, j], lw=1.1, label=_label(r), **_run_kwargs(r.name, i, r.t.size))
        ax.set_title(f"({chr(97 + j)}) {labels[j]}", fontsize=10)
        ax.set_ylabel("angle [rad]")
        ax.grid(True, alpha=0.3)
    return _finish_grid(fig, axes, "Motion of the joints")


#: Out-of-plane motion [m] above which the tip paths are drawn in three views.
PLANAR_TOLERANCE = 1e-3


def _views(results: Sequence[SimulationResult]) -> list[tuple[int, int]]:
    """The coordinate pairs to draw: xy alone when every path (tips and
    references) stays within :data:`PLANAR_TOLERANCE` of one z, else xy, xz, yz."""
    zs = [r.tip_positions[..., 2] for r in results] + [results[0].tip_references[..., 2]]
    spread = max((float(np.nanmax(z) - np.nanmin(z)) for z in zs if np.any(np.isfinite(z))), default=0.0)
    return [(0, 1)] if spread <= PLANAR_TOLERANCE else [(0, 1), (0, 2), (1, 2)]


def plot_tip_paths(results: Sequence[SimulationResult]) -> Figure:
    """Tool-frame paths with their references (Fig. 5): the xy plane for planar
    tasks (the paper's), three views (xy, xz, yz) when a path leaves its plane."""
    first = results[0]
    frames = first.tool_frames
    views = _views(results)
    fig, axes = plt.subplots(1, len(views), figsize=(7 if len(views) == 1 else 15, 5), squeeze=False)
    axis_names = "xyz"
    for ax, (a, b) in zip(axes.flat, views, strict=True):
        for k in range(len(frames)):
            ref = first.tip_references[:, k]
            ax.plot(ref[:, a], ref[:, b], color="k", lw=3, alpha=0.3, label="reference" if k == 0 else None)
            ax.plot(ref[0, a], ref[0, b], "ko", ms=4)
        for i, r in enumerate(results):
            kw = _run_kwargs(r.name, i, r.t.size)
            for k in range(len(frames)):
                p = r.tip_positions[:, k]
                ax.plot(p[:, a], p[:, b], lw=1.1, label=_label(r) if k == 0 else None, **kw)
        if np.any(np.isfinite(first.load_reference)):
            lr = first.load_reference[first.grasp_active]
            if lr.size:
                ax.plot(lr[:, a], lr[:, b], color="tab:purple", lw=1, alpha=0.6, label="load centre (reference)")
        ax.set_xlabel(f"{axis_names[a]} [m]")
        ax.set_ylabel(f"{axis_names[b]} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    title = "Trajectories of the end effectors: " + ", ".join(_literal(f) for f in frames)
    if len(views) == 1:
        axes.flat[0].set_title(title)
    else:
        fig.suptitle(title + " (three views)")
    fig.tight_layout()
    return fig


def plot_torques(results: Sequence[SimulationResult]) -> Figure:
    """Commanded joint torques [N m] of each run."""
    first = results[0]
    labels = _joint_labels(first)
    fig, axes = _grid(first.tau.shape[1])
    for j, ax in enumerate(axes.flat[: first.tau.shape[1]]):
        for i, r in enumerate(results):
            # A chattering controller's band is drawn behind the smooth ones.
            behind = np.sum(np.abs(np.diff(r.tau[:, j]))) > 20 * np.ptp(r.tau[:, j])
            kw = _run_kwargs(r.name, i, r.t.size)
            if behind:  # a chattering band: no markers, they would vanish in it
                kw = {"color": kw["color"], "ls": "-"}
            ax.plot(r.t, r.tau[:, j], lw=0.8, alpha=0.8, label=_label(r), zorder=1 if behind else 3, **kw)
        ax.set_title(labels[j], fontsize=10)
        ax.set_ylabel("u [N m]")
        ax.grid(True, alpha=0.3)
    return _finish_grid(fig, axes, "Control torques")


def plot_errors(results: Sequence[SimulationResult]) -> Figure:
    """Joint errors [rad] (log scale) and tip errors [m] of each run."""
    first = results[0]
    n = first.joint_error.shape[1]
    names = first.meta.get("robot", {}).get("joint_names") or []
    labels = [_literal(x) for x in names] if len(names) == n else [f"v{i + 1}" for i in range(n)]
    fig, axes = _grid(n + 1)
    for j, ax in enumerate(axes.flat[:n]):
        series = [np.abs(r.joint_error[:, j]) for r in results]
        for i, (r, err) in enumerate(zip(results, series, strict=True)):
            ax.semilogy(r.t, err, lw=0.9, label=_label(r), **_run_kwargs(r.name, i, r.t.size))
        _log_floor(ax, series)
        ax.set_title(f"|error| {labels[j]}", fontsize=10)
        ax.set_ylabel("[rad]")
        ax.grid(True, alpha=0.3)
    tip_ax: Any = axes.flat[n]
    ax = tip_ax
    tips = [np.nanmax(r.tip_error, axis=1) if r.tip_error.size else np.full(r.t.size, np.nan) for r in results]
    for i, (r, err) in enumerate(zip(results, tips, strict=True)):
        ax.semilogy(r.t, err, lw=0.9, label=_label(r), **_run_kwargs(r.name, i, r.t.size))
    _log_floor(ax, tips)
    ax.set_title("max tip error", fontsize=10)
    ax.set_ylabel("[m]")
    ax.grid(True, alpha=0.3)
    for a in axes.flat:
        a.set_xlabel("t [s]")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle("Tracking errors")
    fig.tight_layout()
    return fig


#: Decades below an error plot's largest value that its log axis shows (our choice).
LOG_DECADES = 4.0


def _log_floor(ax: Any, series: Sequence[np.ndarray]) -> None:
    """Start a log error axis where the data means something: at the smallest
    error reached after the first sample (a run that starts on its reference has
    error 0 there) but no more than :data:`LOG_DECADES` below the largest."""
    values = np.concatenate([np.asarray(s, float)[1:] for s in series]) if series else np.zeros(0)
    values = values[np.isfinite(values) & (values > 0)]
    if values.size == 0:  # nothing to show on a log axis (no error, or no tool frames)
        ax.set_yscale("linear")
        return
    top = float(values.max())
    bottom = max(float(np.percentile(values, 1)), top * 10.0**-LOG_DECADES)
    ax.set_ylim(bottom=0.5 * bottom, top=2.0 * top)


def plot_friction_use(results: Sequence[SimulationResult]) -> Figure:
    """Friction use |F_s| / (mu F_i) of both contacts; above 1 the grasp slips."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for i, r in enumerate(results):
        kw = _run_kwargs(r.name, i, r.t.size)
        held = r.grasp_active
        for k, ls in ((0, "-"), (1, "--")):
            use = np.where(held, r.friction_use[:, k], np.nan)
            ax.plot(r.t, use, lw=1, label=f"{_label(r)} contact {k + 1}", **{**kw, "ls": ls})
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("friction use")
    ax.set_title("Friction use (1 = edge of the friction cone)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def plot_lyapunov(results: Sequence[SimulationResult]) -> Figure:
    """The dynamic surface controller's V (eq. 21), log scale; a tick where V
    is exactly 0 is left out (no floor is added, so the axis shows V's own range)."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for i, r in enumerate(results):
        if np.all(np.isnan(r.lyapunov)):
            continue
        v = np.where(r.lyapunov > 0, r.lyapunov, np.nan)
        ax.semilogy(r.t, v, label=_label(r), **_run_kwargs(r.name, i, r.t.size))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("V")
    starts = {str(r.meta.get("scenario", {}).get("reference", {}).get("initial", "")) for r in results}
    start = f"; start: {', '.join(sorted(s for s in starts if s))}" if any(starts) else ""
    ax.set_title(f"Lyapunov function V = (S1'S1 + S2'S2)/2 (eq. 21){start}")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def plot_contact_forces(results: Sequence[SimulationResult]) -> Figure:
    """The contact plant's forces: per contact, the friction force |f_t| [N]
    against the cone's limit mu f_n (solid vs dashed); above the limit is
    impossible, on it the contact slides."""
    runs = [r for r in results if "contact_normal" in r.signals]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.4), sharey=True, squeeze=False)
    for k, ax in enumerate(axes.flat):
        for i, r in enumerate(runs):
            mu = float(r.meta.get("load", {}).get("mu", float("nan")))
            kw = _run_kwargs(r.name, i, r.t.size)
            held = r.grasp_active
            ft = np.where(held, r.signals["contact_tangential"][:, k], np.nan)
            limit = np.where(held, mu * r.signals["contact_normal"][:, k], np.nan)
            ax.plot(r.t, ft, lw=1.0, label=f"{_label(r)} |f_t|", **kw)
            ax.plot(r.t, limit, lw=0.9, alpha=0.7, color=kw["color"], ls="--", label=f"{_label(r)} mu f_n")
        ax.set_title(f"contact {k + 1}", fontsize=10)
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
    limits = [mu_n for r in runs for mu_n in np.ravel(r.signals["contact_normal"][r.grasp_active])]
    if limits:  # the axis for the held load, not for the impulses of an impact (our choice)
        top = float(np.percentile(limits, 99)) * float(max(r.meta.get("load", {}).get("mu", 1.0) for r in runs))
        if top > 0:
            axes.flat[0].set_ylim(0.0, 2.0 * top)
    axes.flat[0].set_ylabel("force [N]")
    axes.flat[0].legend(fontsize=7, ncol=2)
    fig.suptitle("Friction force against the friction cone's limit (contact plant; impacts off the scale)")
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
    if any("contact_normal" in r.signals for r in results):
        out.append(_save(plot_contact_forces(results), folder / "contact_forces.png"))
    return out
