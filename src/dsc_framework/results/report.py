"""The run table ``dsc-sim run`` prints (with each run's outcome), its one-line
saturation notes, and ``metrics.json``'s text: text from the metrics of
:func:`dsc_framework.results.metrics.summary_record`."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

__all__ = ["metrics_json", "outcome_text", "run_table", "saturation_note", "strict_json"]


def strict_json(value: Any) -> Any:
    """``value`` as plain JSON data: a NaN or infinite float (an undefined
    figure, e.g. an orientation error without an orientation reference) is
    ``None``, numpy numbers and arrays are Python's, tuples are lists."""
    if isinstance(value, dict):
        return {str(k): strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    if isinstance(value, np.ndarray):
        return strict_json(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def metrics_json(doc: dict[str, Any]) -> str:
    """``metrics.json``'s text: strict JSON (``null`` for an undefined value, never a bare ``NaN``)."""
    return json.dumps(strict_json(doc), indent=2, allow_nan=False) + "\n"


def outcome_text(m: dict[str, Any], failure: dict[str, Any] | None = None, end_time: float | None = None) -> str:
    """A run's outcome in a few words: "tracked", "lost at 0.3 s", "diverged
    at 0.412 s", "failed at 0.1 s" (``m["outcome"]``, default "tracked"; the
    time from ``m["tracking_lost"]`` for a lost track, else from the run's
    ``failure`` record, else ``end_time``, the last tick of a run that stopped)."""
    outcome = str(m.get("outcome", "tracked"))
    if outcome == "tracked":
        return outcome
    lost = m.get("tracking_lost")
    time: Any = None
    if outcome == "lost" and isinstance(lost, dict):
        time = lost.get("time")
    elif isinstance(failure, dict):
        time = failure.get("time")
    if time is None and outcome != "lost":
        time = end_time
    return f"{outcome} at {time:.3g} s" if isinstance(time, (int, float)) else outcome


def run_table(metrics: dict[str, dict[str, Any]], load: bool = True, outcomes: dict[str, str] | None = None) -> str:
    """The run's table: one line per controller; the columns that apply only
    (friction use with a load, orientation with an orientation reference,
    saturation with torque limits, slip and drop with the contact plant), and
    last each run's outcome (``outcomes``: name -> its text, default
    :func:`outcome_text` of its metrics). A run without a figure (one that
    failed before its first tick) shows "-" there."""

    def finite_max(values: list[Any]) -> float:
        nums = [v for v in values if v is not None]
        return max(nums) if nums else float("nan")

    cols: list[tuple[str, int, Any]] = [
        ("max|e| [mrad]", 14, lambda m: f"{1e3 * max(m['max_joint_error_rad']):.3f}"),
        ("rms|e| [mrad]", 14, lambda m: f"{1e3 * max(m['rms_joint_error_rad']):.3f}"),
        ("tip [mm]", 9, lambda m: f"{1e3 * m['max_tip_error_m']:.3f}"),
    ]
    ms = list(metrics.values())
    if any("max_orientation_error_rad" in m for m in ms):
        cols.append(("orient [mrad]", 14, lambda m: f"{1e3 * finite_max(m.get('max_orientation_error_rad', [])):.3f}"))
    cols += [
        ("peak u [Nm]", 12, lambda m: f"{max(m['peak_torque_Nm']):.1f}"),
        ("TV(u) [Nm]", 12, lambda m: f"{sum(m['torque_total_variation_Nm']):.4g}"),
        ("energy", 10, lambda m: f"{m['control_energy']:.4g}"),
    ]
    if any("saturation_fraction" in m for m in ms):
        cols.append(("sat. [%]", 9, lambda m: f"{100 * max(m.get('saturation_fraction', [0.0])):.1f}"))
    if load:
        cols.append(("fric.use", 9, lambda m: f"{m['max_friction_use']:.4f}"))
    if any("max_load_slip_m" in m for m in ms):
        cols.append(("slip [mm]", 10, lambda m: f"{1e3 * m.get('max_load_slip_m', float('nan')):.3f}"))
        cols.append(("dropped", 9, lambda m: "no" if m.get("load_dropped") is None else f"{m['load_dropped']:.3f}s"))
    cols.append(("wall [s]", 9, lambda m: f"{m['wall_time_s']:.2f}"))
    texts = {name: (outcomes or {}).get(name) or outcome_text(m) for name, m in metrics.items()}
    width = max([4, *(len(n) for n in metrics)])
    last = max([7, *(len(t) for t in texts.values())])
    head = f"{'ctrl':<{width}} " + " ".join(f"{c:>{w}}" for c, w, _ in cols) + f"  {'outcome':<{last}}"
    lines = [head.rstrip(), "-" * len(head.rstrip())]

    def cell(f: Any, m: dict[str, Any]) -> str:
        try:
            return str(f(m))
        except (KeyError, ValueError, TypeError):  # a run without figures
            return "-"

    for name, m in metrics.items():
        row = f"{name:<{width}} " + " ".join(f"{cell(f, m):>{w}}" for _, w, f in cols) + f"  {texts[name]}"
        lines.append(row.rstrip())
    note = "(max/rms over joints and the whole run; TV(u) = torque total variation summed over joints"
    if any("saturation_fraction" in m for m in ms):
        note += "; sat. = ticks at a torque limit, worst joint; peak u is the applied torque"
    lines.append(note + ")")
    return "\n".join(lines)


def saturation_note(name: str, m: dict[str, Any], joints: list[str]) -> str | None:
    """One line when a controller's torque hit a limit: the joint, how often, by how much."""
    frac = m.get("saturation_fraction")
    if not frac or max(frac) == 0.0:
        return None
    j = max(range(len(frac)), key=lambda i: frac[i])
    joint = joints[j] if j < len(joints) else f"#{j}"
    return (
        f"{name}: the torque limits were hit: {joint!r} saturated {100 * frac[j]:.1f} % of the ticks, "
        f"commanded up to {m.get('max_saturation_per_joint_Nm', [m['max_saturation_Nm']] * len(frac))[j]:.4g} N m "
        "beyond its limit"
    )
