r"""Metrics: pure functions of a :class:`SimulationResult`.

All are taken at the control ticks (docs/paper.md, C11). ``after`` [s] restricts a
metric to ticks with t >= after: :func:`summary` reports each figure over the
whole run and over the steady part after the initial transient window
(our choice of window: 0.2 s, ``[metrics] transient``; with the on-reference
start the transient is the filter's and the controllers' first reaction).

* RMS and max joint error per joint [rad]
* max tip error [m] (distance of each tool frame from its reference)
* peak torque per joint [N m]
* total variation of the torque per joint, sum_k |u_k+1 - u_k| [N m] (chattering)
* control energy, sum_k |u_k|^2 dt [N^2 m^2 s]
* max friction use |F_s| / (mu F_i) over the held part of the run (> 1: slip)
* with torque limits: the fraction of ticks each joint saturated, and the
  largest excess of the commanded over the applied torque [N m]
* with orientation references: the largest and RMS orientation error per tool
  frame [rad] (the angle of R_ref^T R)
* with the contact plant (the load a body): the load's largest slip against the
  contact points [m], the deepest contact violation [m], when the load was
  dropped (None: never), and its slips (the rule of
  :data:`~dsc_framework.physics.contact_state.SLIP_DISTANCE`, the one the run's
  warning uses: a run of ticks in the solver's slip state that moves a tip on
  the load by more than 1 um)
* the run's outcome: "tracked", "lost" (:func:`tracking_lost`: a joint's or a
  tool frame's error grew past a bound), "diverged" or "failed" (the run
  stopped early: ``meta["failure"]``)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np

from ..errors import InputError
from ..physics.contact_state import DROP_TICKS, SLIP_DISTANCE, Slip, drop_tick, slips, tips_on_load
from .result import SimulationResult

__all__ = [
    "joint_error",
    "rms_joint_error",
    "max_joint_error",
    "max_tip_error",
    "peak_torque",
    "torque_total_variation",
    "control_energy",
    "max_friction_use",
    "slip_ticks",
    "max_load_slip",
    "max_contact_violation",
    "load_dropped",
    "load_slips",
    "SETTLE_TIME",
    "applied_torque",
    "saturation_fraction",
    "max_saturation",
    "max_orientation_error",
    "rms_orientation_error",
    "max_tip_error_per_frame",
    "tracking_lost",
    "outcome",
    "LOST_JOINT_ERROR",
    "LOST_TIP_ERROR",
    "SUMMARY_COLUMNS",
    "summary",
    "summary_record",
    "summary_rows",
]

#: The load's slip is measured from this long after the grasp start [s] (our
#: choice: the contacts close and the support lets go within it).
SETTLE_TIME = 0.05
#: Tracking is lost when a joint's |error| grows this much [rad] beyond its
#: error at the first tick (our choice: 0.2 rad, about 11 degrees, forty times
#: the paper's DSC error on its own scenario; ``[metrics] lost_joint_error``).
LOST_JOINT_ERROR = 0.2
#: ... or a tool frame's distance from its reference grows this much [m]
#: beyond its first-tick distance (our choice: 10 cm, the 0.2 rad at half a metre; ``[metrics] lost_tip_error``).
LOST_TIP_ERROR = 0.1


def _mask(result: SimulationResult, after: float) -> np.ndarray:
    return result.t >= after - 1e-12


def joint_error(result: SimulationResult) -> np.ndarray:
    """q - q_ref [rad], shape (N, nv): on the configuration manifold for robots
    with continuous or free joints (``SimulationResult.joint_error``)."""
    return result.joint_error


def rms_joint_error(result: SimulationResult, after: float = 0.0) -> np.ndarray:
    """Root-mean-square joint error per joint [rad]."""
    e = joint_error(result)[_mask(result, after)]
    return np.sqrt(np.mean(e * e, axis=0))


def max_joint_error(result: SimulationResult, after: float = 0.0) -> np.ndarray:
    """Largest |q - q_ref| per joint [rad]."""
    return np.max(np.abs(joint_error(result)[_mask(result, after)]), axis=0)


def max_tip_error(result: SimulationResult, after: float = 0.0) -> float:
    """Largest distance of any tool frame from its reference [m] (NaN without task references)."""
    err = result.tip_error[_mask(result, after)]
    return float(np.nanmax(err)) if err.size and np.any(np.isfinite(err)) else float("nan")


def applied_torque(result: SimulationResult) -> np.ndarray:
    """The torque the plant applied [N m], (N, nv): the commanded one clipped to
    the torque limits (the ``tau_applied`` signal), or the commanded one without limits."""
    applied = result.signals.get("tau_applied")
    return np.asarray(applied) if applied is not None else result.tau


def peak_torque(result: SimulationResult, after: float = 0.0) -> np.ndarray:
    """Largest applied |u| per joint [N m] (after saturation, when there are limits)."""
    return np.max(np.abs(applied_torque(result)[_mask(result, after)]), axis=0)


def saturation_fraction(result: SimulationResult) -> np.ndarray:
    """Per joint, the fraction of ticks at which the commanded torque exceeded its limit (zeros without limits)."""
    return np.mean(np.abs(result.tau - applied_torque(result)) > 0.0, axis=0)


def max_saturation(result: SimulationResult) -> float:
    """The largest |commanded - applied| torque over the run [N m] (0 without limits)."""
    return float(np.max(np.abs(result.tau - applied_torque(result)))) if result.tau.size else 0.0


def max_orientation_error(result: SimulationResult, after: float = 0.0) -> list[float | None]:
    """Largest orientation error per tool frame [rad] (None for frames without an orientation reference)."""
    return _per_frame(result, after, np.max)


def rms_orientation_error(result: SimulationResult, after: float = 0.0) -> list[float | None]:
    """RMS orientation error per tool frame [rad] (None for frames without an orientation reference)."""
    return _per_frame(result, after, lambda e, axis: np.sqrt(np.mean(e * e, axis=axis)))


def _per_frame(result: SimulationResult, after: float, reduce: Any) -> list[float | None]:
    err = result.signals.get("orientation_error")
    if err is None:
        return []
    e = np.asarray(err)[_mask(result, after)]
    return [None if np.all(np.isnan(e[:, i])) else float(reduce(e[:, i], axis=0)) for i in range(e.shape[1])]


def max_tip_error_per_frame(result: SimulationResult, after: float = 0.0) -> list[float | None]:
    """Largest tip error per tool frame [m] (None for frames without a position reference)."""
    err = result.tip_error[_mask(result, after)]
    return [None if not np.any(np.isfinite(err[:, i])) else float(np.nanmax(err[:, i])) for i in range(err.shape[1])]


def torque_total_variation(result: SimulationResult, after: float = 0.0) -> np.ndarray:
    """Total variation sum_k |u_{k+1} - u_k| per joint [N m]: large when the torque chatters."""
    u = result.tau[_mask(result, after)]
    return np.sum(np.abs(np.diff(u, axis=0)), axis=0)


def control_energy(result: SimulationResult, after: float = 0.0) -> float:
    """sum_k |u_k|^2 dt [N^2 m^2 s] (the torque held over each period)."""
    u = result.tau[_mask(result, after)][:-1]
    return float(np.sum(u * u) * result.dt)


def max_friction_use(result: SimulationResult, after: float = 0.0) -> float:
    """Largest friction use of either contact while the load is held (0 if never held)."""
    m = _mask(result, after) & result.grasp_active
    return float(np.max(result.friction_use[m])) if np.any(m) else 0.0


def slip_ticks(result: SimulationResult, tol: float = 1e-9) -> np.ndarray:
    """Tick times [s] at which the grasp slips. With the contact plant (the load
    a body): the ticks of the load's slips (:func:`load_slips`). Otherwise: where a
    contact's friction use exceeds 1 + tol (the planned grasp would slip)."""
    found = load_slips(result)
    if found is not None:
        ticks = [np.arange(s.first, s.last + 1) for s in found]
        return result.t[np.concatenate(ticks)] if ticks else result.t[:0]
    m = result.grasp_active & np.any(result.friction_use > 1.0 + tol, axis=1)
    return result.t[m]


def load_slips(result: SimulationResult, distance: float = SLIP_DISTANCE) -> list[Slip] | None:
    """The load's slips with the contact plant: runs of ticks with a contact in
    state "slip" after the support's release and before the drop that moved a
    tip on the load by more than ``distance`` [m]
    (:func:`~dsc_framework.physics.contact_state.slips`; each a ``Slip(first,
    last, distance)`` of tick rows). None unless the load is a body held by two
    recorded tool frames."""
    sig = result.signals
    if not {"contact_state", "load_supported", "load_quaternion"} <= set(sig) or result.tip_positions.shape[1] != 2:
        return None
    return slips(
        sig["contact_state"],
        sig["load_supported"],
        result.tip_positions,
        result.load_position,
        sig["load_quaternion"],
        distance,
    )


def max_load_slip(result: SimulationResult, settle: float = SETTLE_TIME) -> float:
    """The load's largest displacement against the contact points [m]: each
    tool frame's position in the load's own frame, compared with where it was
    ``settle`` seconds after the grasp start, up to the drop if the load was
    dropped (NaN unless the load is a body: the contact plant's
    ``load_quaternion`` signal)."""
    quat = result.signals.get("load_quaternion")
    if quat is None or not result.grasp_active.any() or result.tip_positions.shape[1] != 2:
        return float("nan")
    t0 = float(result.t[np.flatnonzero(result.grasp_active)[0]]) + settle
    m = result.t >= t0 - 1e-12
    dropped = load_dropped(result)
    if dropped is not None:  # a dropped load's fall is not slip: up to the drop
        m &= result.t < dropped
    if not m.any():
        return float("nan")
    in_load = tips_on_load(result.tip_positions[m], result.load_position[m], np.asarray(quat)[m])
    return float(np.max(np.linalg.norm(in_load - in_load[0], axis=-1)))


def max_contact_violation(result: SimulationResult) -> float:
    """The deepest penetration of a tip into the load [m] (NaN without the contact plant)."""
    v = result.signals.get("contact_violation")
    return float(np.max(v)) if v is not None and v.size else float("nan")


def load_dropped(result: SimulationResult, ticks: int = DROP_TICKS) -> float | None:
    """The time [s] from which both contacts stayed open or lost for ``ticks``
    ticks after the support let the load go
    (:func:`~dsc_framework.physics.contact_state.drop_tick`; None: never
    dropped, or not a contact-plant run)."""
    states = result.signals.get("contact_state")
    supported = result.signals.get("load_supported")
    if states is None or supported is None:
        return None
    k = drop_tick(states, supported, ticks)
    return None if k is None else float(result.t[k])


def tracking_lost(
    result: SimulationResult, joint_bound: float = LOST_JOINT_ERROR, tip_bound: float = LOST_TIP_ERROR
) -> dict[str, Any] | Literal[False]:
    """Where the run lost its track, or False.

    Lost at the first tick at which a joint's |q - q_ref| exceeds its value at
    the first tick by more than ``joint_bound`` [rad], or a tool frame's
    distance from its reference exceeds its first-tick distance by more than
    ``tip_bound`` [m] (our rule: relative to the start, so that a run that starts
    off its reference and converges is not lost; a run that stays off is not
    lost either, its errors say so). Returns ``{"time": t [s], "tick": k,
    "joint": name}`` (or ``"frame"``), with the ``"error"`` and the ``"bound"``
    it passed (the first-tick error plus the bound), or False."""
    for name, value in (("joint_bound", joint_bound), ("tip_bound", tip_bound)):
        if not (isinstance(value, (int, float)) and value > 0):
            raise InputError(f"tracking_lost: {name} must be a number > 0, got {value!r}", key=name, value=value)
    found: list[tuple[int, dict[str, Any]]] = []
    e = np.abs(joint_error(result))
    if e.size:
        over = e > e[0] + joint_bound
        if over.any():
            k = int(np.flatnonzero(over.any(axis=1))[0])  # the first tick; at it, the joint furthest past its bound
            j = int(np.argmax(np.where(over[k], e[k] - e[0], -np.inf)))
            names = list(result.meta.get("robot", {}).get("joint_names", []))
            joint = names[j] if len(names) == e.shape[1] else f"v[{j}]"
            found.append((k, {"joint": joint, "error": float(e[k, j]), "bound": float(e[0, j] + joint_bound)}))
    tip = result.tip_error
    if tip.size and np.any(np.isfinite(tip)):
        start = np.nan_to_num(tip[0], nan=0.0)
        over = np.nan_to_num(tip, nan=-np.inf) > start + tip_bound
        if over.any():
            k = int(np.flatnonzero(over.any(axis=1))[0])
            i = int(np.flatnonzero(over[k])[0])
            frames = result.tool_frames
            frame = frames[i] if i < len(frames) else f"frame {i}"
            found.append((k, {"frame": frame, "error": float(tip[k, i]), "bound": float(start[i] + tip_bound)}))
    if not found:
        return False
    k, where = min(found, key=lambda item: item[0])
    return {"time": float(result.t[k]), "tick": k, **where}


def outcome(result: SimulationResult, lost: dict[str, Any] | Literal[False] | None = None) -> str:
    """The run's outcome: "diverged" or "failed" (it stopped early: ``meta["failure"]``'s
    kind "diverged", or a controller's or the plant's failure), "lost"
    (``lost``, default :func:`tracking_lost` with the run's bounds), or "tracked"."""
    if not result.success:
        failure = result.meta.get("failure") or {}
        return "diverged" if failure.get("kind", "diverged") == "diverged" else "failed"
    if lost is None:
        lost = tracking_lost(result, *_bounds(result))
    return "lost" if lost else "tracked"


def _bounds(result: SimulationResult) -> tuple[float, float]:
    """The lost-tracking bounds a run was made with (``meta["tracking_bounds"]``), else the defaults."""
    b = result.meta.get("tracking_bounds") or {}
    return float(b.get("joint_error_rad", LOST_JOINT_ERROR)), float(b.get("tip_error_m", LOST_TIP_ERROR))


def summary_record(result: SimulationResult, transient: float = 0.2) -> dict[str, Any]:
    """The figures of metrics.json for one run, over the whole run and after
    ``transient`` [s], and its outcome (``"outcome"``, ``"tracking_lost"`` with
    the bounds of ``meta["tracking_bounds"]`` or the defaults, ``"failure"``):
    a nested dictionary (per-joint figures as lists in the robot's joint order,
    per-frame ones in the tool frames' order, the window's figures under
    ``"after_transient"``), what ``dsc-sim run`` writes and its table reads.
    :func:`summary` is the same figures as a flat table."""

    def figures(after: float) -> dict[str, Any]:
        out = {
            "max_joint_error_rad": max_joint_error(result, after).tolist(),
            "rms_joint_error_rad": rms_joint_error(result, after).tolist(),
            "max_tip_error_m": max_tip_error(result, after),
            "max_tip_error_per_frame_m": max_tip_error_per_frame(result, after),
            "peak_torque_Nm": peak_torque(result, after).tolist(),
            "torque_total_variation_Nm": torque_total_variation(result, after).tolist(),
            "control_energy": control_energy(result, after),
            "max_friction_use": max_friction_use(result, after),
        }
        if "orientation_error" in result.signals:
            out["max_orientation_error_rad"] = max_orientation_error(result, after)
            out["rms_orientation_error_rad"] = rms_orientation_error(result, after)
        return out

    out = figures(0.0)
    out["slip_ticks"] = int(slip_ticks(result).size)
    if "tau_applied" in result.signals:
        out["saturation_fraction"] = saturation_fraction(result).tolist()
        out["max_saturation_Nm"] = max_saturation(result)
        out["max_saturation_per_joint_Nm"] = np.max(np.abs(result.tau - applied_torque(result)), axis=0).tolist()
    if "contact_state" in result.signals:
        out["max_load_slip_m"] = max_load_slip(result)
        out["max_contact_violation_m"] = max_contact_violation(result)
        out["load_dropped"] = load_dropped(result)
    lost = tracking_lost(result, *_bounds(result)) if result.success else False
    out["outcome"] = outcome(result, lost)
    out["tracking_lost"] = lost
    out["failure"] = result.meta.get("failure")
    out["wall_time_s"] = float(result.meta.get("wall_time_s", float("nan")))
    # A run shorter than the window: the window shrinks to leave the last half of the run (reported).
    window = transient if transient < float(result.t[-1]) else 0.5 * float(result.t[-1])
    out["after_transient"] = {"window_s": window, **figures(window)}
    return out


#: The columns of :func:`summary`'s table.
SUMMARY_COLUMNS = ("run", "window", "metric", "item", "value")
#: Figures listed per tool frame (the others that are lists are per joint).
_PER_FRAME = {"max_tip_error_per_frame_m", "max_orientation_error_rad", "rms_orientation_error_rad"}


def _items(result: SimulationResult, metric: str, n: int) -> list[str]:
    """The names of a list figure's entries: tool frames, joints, else their indices."""
    frames = result.tool_frames
    joints = [str(j) for j in (result.meta.get("robot", {}).get("joint_names") or [])]
    if metric in _PER_FRAME and len(frames) == n:
        return [str(f) for f in frames]
    if len(joints) == n:
        return joints
    return [str(i) for i in range(n)]


def _cell(value: Any) -> Any:
    """A figure as a table cell: a number (None -> NaN, a bool -> 0 or 1) or its text."""
    if value is None:
        return float("nan")
    if isinstance(value, (bool, int, float, np.integer, np.floating)):
        return float(value)
    return value if isinstance(value, str) else str(value)


def summary_rows(result: SimulationResult, transient: float = 0.2, name: str | None = None) -> list[dict[str, Any]]:
    """The figures of :func:`summary_record` as flat records, one per number:
    ``run`` (``name``, default the run's :attr:`~.SimulationResult.name`),
    ``window`` ("run": the whole run; "after_transient": from the window's
    start), ``metric`` (the record's key, e.g. "max_joint_error_rad"),
    ``item`` (the joint or tool frame of a per-joint or per-frame figure, the
    key inside a figure that is a table, else "") and ``value`` (a number,
    NaN for none; or the text of a text figure)."""
    run = result.name if name is None else name
    rows: list[dict[str, Any]] = []

    def add(window: str, record: dict[str, Any]) -> None:
        for metric, value in record.items():
            if metric == "after_transient" and isinstance(value, dict):
                continue
            if isinstance(value, (list, tuple, np.ndarray)):
                values = list(value)
                for item, v in zip(_items(result, metric, len(values)), values, strict=True):
                    rows.append({"run": run, "window": window, "metric": metric, "item": item, "value": _cell(v)})
            elif isinstance(value, dict):
                for item, v in value.items():
                    rows.append({"run": run, "window": window, "metric": metric, "item": str(item), "value": _cell(v)})
            else:
                rows.append({"run": run, "window": window, "metric": metric, "item": "", "value": _cell(value)})

    record = summary_record(result, transient)
    add("run", record)
    if isinstance(record.get("after_transient"), dict):
        add("after_transient", record["after_transient"])
    return rows


def summary(
    results: SimulationResult | Sequence[SimulationResult] | Mapping[str, SimulationResult], transient: float = 0.2
) -> Any:
    """The figures of one or several runs as one flat table, one row per
    number (:func:`summary_rows`; columns :data:`SUMMARY_COLUMNS`): a pandas
    ``DataFrame`` when pandas is installed, else the list of records.

    ``results``: a run, a list of runs (named by their :attr:`~.SimulationResult.name`),
    or a mapping name -> run. The nested form that metrics.json holds is
    :func:`summary_record`.

    .. code-block:: python

        table = metrics.summary([dsc, smc])
        table[table.metric == "max_joint_error_rad"].pivot(index="item", columns="run", values="value")
    """
    if isinstance(results, SimulationResult):
        named: list[tuple[str | None, SimulationResult]] = [(None, results)]
    elif isinstance(results, Mapping):
        named = [(str(k), r) for k, r in results.items()]
    else:
        named = [(None, r) for r in results]
    for _, r in named:
        if not isinstance(r, SimulationResult):
            raise InputError(
                f"metrics.summary takes runs (SimulationResult), got {type(r).__name__}",
                key="results",
                value=r,
                valid="a SimulationResult, a list of them, or a mapping name -> SimulationResult",
            )
    rows = [row for name, r in named for row in summary_rows(r, transient, name)]
    try:
        import pandas as pd
    except ImportError:
        return rows
    return pd.DataFrame(rows, columns=list(SUMMARY_COLUMNS))
