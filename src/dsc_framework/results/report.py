"""The run table ``dsc-sim run`` prints, and its one-line saturation notes:
text from the metrics of :func:`dsc_framework.results.metrics.summary_record`."""

from __future__ import annotations

from typing import Any

__all__ = ["run_table", "saturation_note"]


def run_table(metrics: dict[str, dict[str, Any]], load: bool = True) -> str:
    """The run's table: one line per controller; the columns that apply only
    (friction use with a load, orientation with an orientation reference,
    saturation with torque limits, slip and drop with the contact plant)."""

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
    width = max([4, *(len(n) for n in metrics)])
    head = f"{'ctrl':<{width}} " + " ".join(f"{c:>{w}}" for c, w, _ in cols)
    lines = [head, "-" * len(head)]
    for name, m in metrics.items():
        lines.append(f"{name:<{width}} " + " ".join(f"{f(m):>{w}}" for _, w, f in cols))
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
