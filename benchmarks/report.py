"""The benchmark report as a readable table (from the JSON data of :mod:`suite`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

__all__ = ["format_report", "table"]


def table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A plain-text table, columns right-aligned except the first."""
    cells = [[str(h) for h in headers]] + [[_cell(x) for x in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]

    def line(r: list[str]) -> str:
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True)))

    out = [line(cells[0]), "  ".join("-" * w for w in widths)]
    out += [line(r) for r in cells[1:]]
    return "\n".join(out)


def _cell(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "NO"
    if isinstance(x, float):
        if x == 0:
            return "0"
        if abs(x) >= 100:
            return f"{x:.0f}"
        if abs(x) >= 1:
            return f"{x:.3g}" if abs(x) < 10 else f"{x:.1f}"
        return f"{x:.3g}"
    return str(x)


def _ms(x: float | None) -> float | None:
    return None if x is None else 1e3 * x


def format_report(data: dict[str, Any]) -> str:
    """All sections of a benchmark report, as text."""
    meta = data["meta"]
    parts = [
        f"dsc_framework benchmarks ({'quick' if meta['quick'] else 'full'}) — {meta['date']}",
        f"{meta['cpu']} ({meta['cpu_count']} CPUs), Python {meta['python']}, numpy {meta['numpy']}, "
        f"pinocchio {meta['pinocchio']}, mujoco {meta['mujoco'] or 'not installed'}, commit {meta['commit']}",
    ]
    d = meta["settings"]["paper_duration"]
    parts.append(f"\n1. Paper scenario ({d:g} s, control 1 kHz, RK4 plant), best of {meta['settings']['repeats']}")
    rows = []
    for mode, sec in data["paper"].items():
        for engine, ctrls in sec.get("engines", {sec.get("engine", "python"): sec["controllers"]}).items():
            for ctrl, r in ctrls.items():
                rows.append(
                    [
                        f"{ctrl} / {mode} / {engine}",
                        _ms(r["wall_s"]),
                        r["real_time_factor"],
                        _ms(r["loop_wall_s"]),
                        r.get("tick_us"),
                        _ms(sec["prepare_s"]),
                        1e3 * r["max_joint_error_rad"],
                        None if r["max_joint_error_grasp_rad"] is None else 1e3 * r["max_joint_error_grasp_rad"],
                    ]
                )
    parts.append(
        table(
            [
                "controller / plant load / engine",
                "run [ms]",
                "real-time x",
                "loop [ms]",
                "tick [us]",
                "prepare [ms]",
                "max |e| [mrad]",
                "grasp |e| [mrad]",
            ],
            rows,
        )
    )
    for mode, sec in data["paper"].items():
        if sec.get("engine_difference_rad"):
            diffs = ", ".join(f"{c} {d:.1e}" for c, d in sec["engine_difference_rad"].items())
            parts.append(f"   {mode}: max |q_native - q_python| [rad]: {diffs}")
        if sec.get("loop_difference_rad"):
            diffs = ", ".join(f"{c} {d:.1e}" for c, d in sec["loop_difference_rad"].items())
            parts.append(f"   {mode}: max |q_compiled loop - q_Python loop| [rad] (native plant): {diffs}")
    parts.append(
        "   engines: native = the compiled loop for these built-in controllers; native_python_loop = the "
        "native plant under the Python tick loop (a user's controller); python = the pure-Python engine."
    )

    base = data["baselines"]
    parts.append("\n2. Baselines, same process, interleaved with the runs above (DSC)")
    rows = []
    for mode, r in base["plain"].items():
        rows.append(
            [
                f"plain Pinocchio loop / {mode}",
                _ms(r["wall_s"]),
                r["real_time_factor"],
                r["ratio_project_run"],
                r.get("ratio_python_engine_run"),
                r["ratio_project_prepare_and_run"],
            ]
        )
    if "reference" in base["mujoco"]:
        r = base["mujoco"]["reference"]
        rows.append(
            [
                "MuJoCo RK4 + Python DSC / reference",
                _ms(r["wall_s"]),
                r["real_time_factor"],
                r["ratio_project_run"],
                r.get("ratio_python_engine_run"),
                None,
            ]
        )
    speed_rows = []
    for (peer, mode), r in [(("plain", m), x) for m, x in base["plain"].items()] + [
        (("mujoco", m), x) for m, x in base["mujoco"].items() if isinstance(x, dict)
    ]:
        if "speedup_native" not in r:
            continue
        target = r.get("target_speedup")
        speed_rows.append(
            [
                f"{peer} / {mode}",
                r["speedup_native"],
                r.get("speedup_native_python_loop"),
                r.get("speedup_python"),
                None if target is None else f"{target:g}x",
                r.get("target_met"),
            ]
        )
    main = next(iter(data["paper"].values())).get("engine", "python")
    parts.append(
        table(
            [
                "baseline / plant load",
                "run [ms]",
                "real-time x",
                f"project/baseline ({main})",
                "(python engine)",
                f"(prepare + run, {main})",
            ],
            rows,
        )
    )
    if speed_rows:
        parts.append("   times faster than the baseline (baseline / project, DSC), per project variant:")
        parts.append(
            table(
                ["baseline / plant load", "native (compiled loop)", "native, Python loop", "python", "aim", "met"],
                speed_rows,
            )
        )
    if "actual" in base["plain"]:
        iters = base["plain"]["actual"]["fixed_point_iterations_mean"]
        parts.append(f"   plain / actual: {iters:.1f} fixed-point iterations per grasped plant evaluation (mean).")
    if "skipped" in base["mujoco"]:
        parts.append(f"MuJoCo baseline skipped: {base['mujoco']['skipped']}")
    parts.append(
        "   ratio < 1: the project is faster. MuJoCo feels the grasp forces of the reference load "
        "acceleration, so it is compared with plant load 'reference'."
    )

    parts.append("\n3. Agreement of the tracking errors (DSC; tolerance max(20 % of the project's, 1 mrad))")
    rows = []
    for c in data["agreement"]:
        for key, x in c["checks"].items():
            label = "max |e| over the run" if key == "max_joint_error_rad" else "max |e| while held"
            rows.append(
                [
                    f"{c['baseline']} / {c['plant_load']}: {label}",
                    1e3 * x["project"],
                    1e3 * x["baseline"],
                    1e3 * x["difference"],
                    1e3 * x["tolerance"],
                    x["ok"],
                ]
            )
        rows.append(
            [
                f"{c['baseline']} / {c['plant_load']}: max |q_base - q_project|",
                None,
                None,
                1e3 * c["max_trajectory_difference_rad"],
                None,
                None,
            ]
        )
    parts.append(table(["check", "project [mrad]", "baseline [mrad]", "diff [mrad]", "tol [mrad]", "ok"], rows))

    ticks = data.get("ticks", {})
    if ticks and "skipped" not in ticks:
        parts.append("\n3b. One tick of the paper's DSC run [us] (best of the repeats)")
        labels = {
            "compiled_tick_us": "compiled loop: the whole tick",
            "compiled_controller_us": "compiled loop: the controller (as the loop times it)",
            "compiled_plant_us": "compiled loop: the plant's period (as the loop times it)",
            "compiled_loop_overhead_us": "compiled loop: its own overhead (the rest)",
            "python_loop_tick_us": "Python loop (native plant): the whole tick",
            "python_controller_us": "Python loop: the controller's calls (replayed)",
            "python_plant_us": "Python loop: the plant's period called from Python (replayed)",
            "python_loop_overhead_us": "Python loop: its own overhead (tick - plant - controller)",
        }
        modes = list(ticks)
        rows = [[label, *(ticks[m][key] for m in modes)] for key, label in labels.items()]
        parts.append(table(["per tick", *modes], rows))
    elif ticks:
        parts.append(f"\n3b. Tick costs skipped: {ticks['skipped']}")

    m = data["micro"]
    parts.append(f"\n4. One call, at the paper state t = {m['state_time_s']:g} s (load held), median [us]")
    rows = [[f"controller tick: {name}", r["median_us"], r["min_us"]] for name, r in m["controller_tick"].items()]
    rows += [[f"plant evaluation: {mode}", r["median_us"], r["min_us"]] for mode, r in m["plant_evaluation"].items()]
    for mode, r in m["baselines"]["plain_plant_evaluation"].items():
        extra = f" ({r['fixed_point_iterations']} fixed-point iterations)" if "fixed_point_iterations" in r else ""
        rows.append([f"plain baseline plant evaluation: {mode}{extra}", r["median_us"], r["min_us"]])
    for key, label in (
        ("mujoco_forward", "MuJoCo mj_forward (one evaluation)"),
        ("mujoco_rk4_step", "MuJoCo mj_step (RK4, 4 evaluations)"),
    ):
        if key in m["baselines"]:
            rows.append([label, m["baselines"][key]["median_us"], m["baselines"][key]["min_us"]])
    nat = m.get("native_period", {})
    if "skipped" in nat:
        parts.append(f"   native plant step skipped: {nat['skipped']}")
    for label, r in nat.items():
        if label != "skipped":
            rows.append(
                [f"native plant step, one control period (RK4, 4 evaluations): {label}", r["median_us"], r["min_us"]]
            )
    parts.append(table(["call", "median [us]", "min [us]"], rows))

    parts.append(
        f"\n5. Scaling with the model size (DSC, joint-space sinusoid, {data['scaling'][0]['duration_s']:g} s, no load)"
    )
    rows = [
        [
            r["model"],
            r.get("engine", "python"),
            r["nv"],
            _ms(r["wall_s"]),
            r["cost_per_simulated_s"],
            r["tick_us"],
            r["relative_to_4dof"],
            1e3 * r["max_joint_error_rad"],
        ]
        for r in data["scaling"]
    ]
    parts.append(
        table(["model", "engine", "nv", "run [ms]", "cost [s/sim s]", "tick [us]", "x 4-DOF", "max |e| [mrad]"], rows)
    )

    g = data["durations"]
    parts.append(
        f"\n6. Growth with the duration (paper scenario, DSC, 'actual' load, {g.get('engine', 'python')} engine)"
    )
    rows = [[f"{r['duration_s']:g} s", _ms(r["wall_s"]), r["cost_per_simulated_s"]] for r in g["runs"]]
    parts.append(table(["duration", "run [ms]", "cost [s/sim s]"], rows))
    rows = [[f"{r['from_s']:g} -> {r['to_s']:g} s", r["phase"], r["cost_per_simulated_s"]] for r in g["marginal"]]
    parts.append(table(["marginal", "phase", "cost [s/sim s]"], rows))
    spreads = ", ".join(f"{k} {v:.3g}" for k, v in g["spread_by_phase"].items()) or "n/a"
    parts.append(
        f"   linear growth: {'yes' if g['linear'] else 'NO'} (marginal cost max/min within a phase: "
        f"{spreads}; limit {g['spread_limit']:g}). The transport phase costs more per tick than the "
        "approach (the grasp is solved at every plant evaluation), so the total cost per simulated "
        "second moves with the share of each phase, while the marginal cost within a phase stays flat."
    )
    verdict = "all baselines agree" if data["ok"] else "DISAGREEMENT: the race is not fair"
    parts.append(f"\nAgreement: {verdict}.")
    return "\n".join(parts)
