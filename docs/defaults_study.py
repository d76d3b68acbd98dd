"""The measurements behind the defaults derived from the model (docs/defaults.md):
writes ``docs/records/defaults.json`` and the page's generated tables (between
its ``gen:defaults.<block>`` markers).

* ``cases``: five robots as a new user writes them (a robot, a path, a seed;
  no disturbance size, no gain): every controller's tool and joint error and
  wall time, and whether it holds the zoo's bounds;
* ``disturbance``: the xArm7's zero-config run under the derived disturbance,
  under 1 % of its effort limits, and under the paper's scale 1 on every joint;
* ``layer``: the UR3's zero-config SMC with the boundary layer phi = 1e-10
  (a sign function), k dt, 2 k dt (ours) and 10 k dt: error and torque variation;
* ``fast``: TIAGo's wrist roll (arm_7_joint, damping 1 N m s/rad over 4e-6
  kg m^2) given armature so that x = B dt / M is 252 (none), 50, 20, 10, 5, 2;
* ``adaptive``: the UR10's zero-config run of the adaptive controller at the
  derived gains and at the class's own (kd = 100, gamma = 5).

    python docs/defaults_study.py [--engine native|python|auto]
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import json
import math
import os
import platform
import sys
import time
import warnings
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "docs" / "records" / "defaults.json"
PAGE = ROOT / "docs" / "defaults.md"
ERD = "example-robot-data:"

#: The five cases, as TOML (no disturbance size, no gain).
CASES: dict[str, str] = {
    "talos_left_arm, q_seed = neutral": """
[robot]
urdf = "example-robot-data:talos_left_arm"
tool_frames = ["wrist_left_ft_tool_link"]
[reference]
kind = "task"
[reference.frames.wrist_left_ft_tool_link]
origin = "initial"
orientation = "hold"
segments = [{ kind = "line", end = [0.05, 0.0, 0.0], duration = 1.0 }]
[simulation]
duration = 1.5
""",
    "talos_left_arm, q_seed = (0.5, 0.5, -1, 0, 0, 0, 0)": """
[robot]
urdf = "example-robot-data:talos_left_arm"
tool_frames = ["wrist_left_ft_tool_link"]
[reference]
kind = "task"
q_seed = [0.5, 0.5, -1.0, 0.0, 0.0, 0.0, 0.0]
[reference.frames.wrist_left_ft_tool_link]
origin = "initial"
orientation = "hold"
segments = [{ kind = "line", end = [0.05, 0.0, 0.0], duration = 1.0 }]
[simulation]
duration = 1.5
""",
    "talos_left_arm, q_seed = (0.3, 0, -1.5, 0, 0, 0, 0)": """
[robot]
urdf = "example-robot-data:talos_left_arm"
tool_frames = ["wrist_left_ft_tool_link"]
[reference]
kind = "task"
q_seed = [0.3, 0.0, -1.5, 0.0, 0.0, 0.0, 0.0]
[reference.frames.wrist_left_ft_tool_link]
origin = "initial"
orientation = "hold"
segments = [{ kind = "line", end = [0.05, 0.0, 0.0], duration = 1.0 }]
[simulation]
duration = 1.5
""",
    "ur3, a 5 cm circle": """
[robot]
urdf = "example-robot-data:ur3"
tool_frames = ["tool0"]
[reference]
kind = "task"
q_seed = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
[reference.frames.tool0]
origin = "initial"
orientation = "hold"
segments = [
  { kind = "circle", center = [0.0, 0.0, 0.05], axis = [1.0, 0.0, 0.0], duration = 2.0, profile = "min-jerk" },
]
[simulation]
duration = 2.0
torque_limit = "urdf"
""",
    "tiago_no_hand (path form), a 5 cm circle": """
[robot]
urdf = "example-robot-data:tiago_description/robots/tiago_no_hand.urdf"
tool_frames = ["arm_tool_link"]
[reference]
kind = "task"
q_seed = [0.15, 1.0, 0.0, -1.0, 1.5, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0]
[reference.frames.arm_tool_link]
origin = "initial"
orientation = "hold"
segments = [
  { kind = "circle", center = [0.0, 0.0, 0.05], axis = [1.0, 0.0, 0.0], duration = 2.0, profile = "min-jerk" },
]
[simulation]
duration = 2.0
""",
    "the same TIAGo, with the armature its warning names": """
[robot]
urdf = "example-robot-data:tiago_description/robots/tiago_no_hand.urdf"
tool_frames = ["arm_tool_link"]
armature = { arm_7_joint = 0.0002 }
[reference]
kind = "task"
q_seed = [0.15, 1.0, 0.0, -1.0, 1.5, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0]
[reference.frames.arm_tool_link]
origin = "initial"
orientation = "hold"
segments = [
  { kind = "circle", center = [0.0, 0.0, 0.05], axis = [1.0, 0.0, 0.0], duration = 2.0, profile = "min-jerk" },
]
[simulation]
duration = 2.0
""",
    "two SO-101 arms, a 50 g box (contact plant)": "examples/dual_so101_box.toml",
    "two UR3 arms, a 0.5 kg box (contact plant)": "examples/dual_ur3_box.toml",
}


def _summary(res: Any, prepared: Any) -> dict[str, Any]:
    from dsc_framework.results import metrics as mt

    if not res.meta.get("success", True):
        return {"success": False, "message": str(res.meta.get("message", ""))[:200]}
    m = mt.summary_record(res, prepared.scenario.metrics.transient)
    return {
        "success": True,
        "tip_m": float(m["max_tip_error_m"]),
        "joint_rad": float(max(m["max_joint_error_rad"])),
        "worst_joint": res.meta.get("robot", {}).get("joint_names", [""] * len(m["max_joint_error_rad"]))[
            int(max(range(len(m["max_joint_error_rad"])), key=lambda i: m["max_joint_error_rad"][i]))
        ],
        "tv_Nm": float(sum(m["torque_total_variation_Nm"])),
        "dropped": bool(m.get("dropped", False)) if prepared.grasp is not None else None,
    }


def _runs(scn: Any, engine: str, controllers: tuple[str, ...] = ("dsc", "smc", "ctc")) -> dict[str, Any]:
    from dsc_framework.config import prepare, run

    out: dict[str, Any] = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t0 = time.perf_counter()
        prepared = prepare(scn)
        out["prepare_s"] = time.perf_counter() - t0
        for c in controllers:
            t1 = time.perf_counter()
            res = run(prepared, c, engine=engine, on_failure="return")
            out[c] = {**_summary(res, prepared), "wall_s": time.perf_counter() - t1}
    out["warnings"] = [str(w.message)[:160] for w in caught]
    out["substeps"] = prepared.substeps
    out["q_seed"] = list(prepared.scenario.reference.q_seed)
    return out


def _scenario(text_or_file: str) -> Any:
    from dsc_framework.config import load_scenario

    if text_or_file.endswith(".toml") and "\n" not in text_or_file:
        return load_scenario(ROOT / text_or_file)
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "case.toml"
        p.write_text(text_or_file, encoding="utf-8")
        return load_scenario(p)


def measure(engine: str) -> dict[str, Any]:
    from dsc_framework.config.zero_config import zero_config

    figures: dict[str, Any] = {"cases": {}, "disturbance": {}, "layer": {}, "fast": {}, "adaptive": {}}
    for name, text in CASES.items():
        try:
            figures["cases"][name] = _runs(_scenario(text), engine)
        except Exception as exc:  # a failure is a result of the study
            figures["cases"][name] = {"error": f"{type(exc).__name__}: {exc}"[:300]}
        print(f"case {name}: done", flush=True)
    xarm = zero_config(ERD + "xarm7").scenario
    for label, dist in (
        ("derived from the model", None),
        ("1 % of the effort limits", {"kind": "multisine", "scale": 0.01, "relative_to": "effort_limit"}),
        ("the paper's scale 1 on every joint", {"kind": "multisine", "scale": 1.0}),
    ):
        from dsc_framework.config import DisturbanceSection

        scn = xarm if dist is None else xarm.with_options(disturbance=DisturbanceSection.from_dict(dist))
        figures["disturbance"][label] = _runs(scn, engine)
    print("disturbance: done", flush=True)
    ur3 = zero_config(ERD + "ur3").scenario
    dt = 1.0 / ur3.simulation.control_rate
    for label, phi in (
        ("1e-10 (sign)", 1e-10),
        ("k dt", 50 * dt),
        ("2 k dt (ours)", 2 * 50 * dt),
        ("10 k dt", 500 * dt),
    ):
        scn = ur3.with_options(controllers={"run": ("smc",), "settings": {"smc": {"k": 50.0, "phi": phi}}})
        figures["layer"][label] = _runs(scn, engine, ("smc",))
    print("layer: done", flush=True)
    tiago = zero_config(ERD + "tiago_description/robots/tiago_no_hand.urdf").scenario
    joints = (*tiago.robot.joints, "arm_7_joint")
    base = tiago.with_options(
        robot={"joints": joints},
        reference={"q_seed": (*tiago.reference.q_seed, 0.0)},
    )
    inertia, damping = 3.97e-6, 1.0
    for x in (252.0, 50.0, 20.0, 10.0, 5.0, 2.0):
        arm = max(0.0, damping * dt / x - inertia)
        scn = base.with_options(robot={"armature": {"arm_7_joint": arm} if arm > 0 else {}})
        row = _runs(scn, engine)
        row["x"], row["armature"], row["retained"] = x, arm, -math.expm1(-x) / x
        figures["fast"][f"{x:g}"] = row
    print("fast: done", flush=True)
    ur10 = zero_config(ERD + "ur10", controllers=("adaptive",)).scenario
    figures["adaptive"]["derived (kd = 20 M_j, gamma = 0.01)"] = _runs(ur10, engine, ("adaptive",))
    own = ur10.with_options(controllers={"settings": {"adaptive": {"lam": 20.0, "kd": 100.0, "gamma": 5.0}}})
    figures["adaptive"]["the class's own (kd = 100, gamma = 5)"] = _runs(own, engine, ("adaptive",))
    print("adaptive: done", flush=True)
    meta = {
        "command": "python docs/defaults_study.py" + (f" --engine {engine}" if engine != "auto" else ""),
        "date": datetime.date.today().isoformat(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "engine": engine,
    }
    return {"meta": meta, "figures": figures}


def _cell(e: dict[str, Any], key: str, scale: float = 1e3) -> str:
    if not e.get("success"):
        return "fail"
    return f"{e[key] * scale:.3g}"


def render(record: dict[str, Any]) -> dict[str, str]:
    """The page's generated blocks from the record."""
    f = record["figures"]
    blocks: dict[str, str] = {}
    lines = [
        "| case | tip [mm] dsc / smc / ctc | joint [mrad] dsc / smc / ctc | wall [s] dsc / smc / ctc | notes |",
        "| --- | ---: | ---: | ---: | --- |",
    ]
    for name, r in f["cases"].items():
        if "error" in r:
            lines.append(f"| {name} | - | - | - | error: {r['error'][:120]} |")
            continue
        cs = ("dsc", "smc", "ctc")
        tip = " / ".join(_cell(r[c], "tip_m") for c in cs)
        joint = " / ".join(_cell(r[c], "joint_rad") for c in cs)
        wall = " / ".join(f"{r[c]['wall_s']:.2g}" for c in cs)
        notes = [w.split(" (")[0].split(":")[0][:60] for w in r["warnings"]]
        note = "; ".join(sorted(set(notes))) or "-"
        lines.append(f"| {name} | {tip} | {joint} | {wall} | {note} |")
    blocks["cases"] = "\n".join(lines)
    lines = ["| disturbance | joint [mrad] dsc / smc / ctc | worst joint (dsc) |", "| --- | ---: | --- |"]
    for name, r in f["disturbance"].items():
        joint = " / ".join(_cell(r[c], "joint_rad") for c in ("dsc", "smc", "ctc"))
        lines.append(f"| {name} | {joint} | {r['dsc'].get('worst_joint', '-')} |")
    blocks["disturbance"] = "\n".join(lines)
    lines = ["| phi | joint [mrad] | tip [mm] | torque variation [N m] |", "| --- | ---: | ---: | ---: |"]
    for name, r in f["layer"].items():
        e = r["smc"]
        lines.append(f"| {name} | {_cell(e, 'joint_rad')} | {_cell(e, 'tip_m')} | {_cell(e, 'tv_Nm', 1.0)} |")
    blocks["layer"] = "\n".join(lines)
    lines = [
        "| x = B dt / M | armature [kg m^2] | r(x) | joint [mrad] dsc / smc / ctc | worst joint (dsc) | substeps |",
        "| ---: | ---: | ---: | ---: | --- | ---: |",
    ]
    for _, r in f["fast"].items():
        joint = " / ".join(_cell(r[c], "joint_rad") for c in ("dsc", "smc", "ctc"))
        lines.append(
            f"| {r['x']:g} | {r['armature']:.2g} | {r['retained']:.3f} | {joint} | {r['dsc'].get('worst_joint', '-')} "
            f"| {r['substeps']} |"
        )
    blocks["fast"] = "\n".join(lines)
    lines = ["| adaptive gains | joint [mrad] | tip [mm] |", "| --- | ---: | ---: |"]
    for name, r in f["adaptive"].items():
        e = r["adaptive"]
        lines.append(f"| {name} | {_cell(e, 'joint_rad')} | {_cell(e, 'tip_m')} |")
    blocks["adaptive"] = "\n".join(lines)
    return blocks


def write_page(record: dict[str, Any], page: Path = PAGE) -> None:
    """Rewrite the page's generated blocks from the record."""
    text = page.read_text(encoding="utf-8")
    for block, body in render(record).items():
        begin, end = f"<!-- gen:defaults.{block}:begin -->", f"<!-- gen:defaults.{block}:end -->"
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        text = f"{head}{begin}\n{body}\n{end}{tail}"
    page.write_text(text, encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--engine", default="auto", choices=["auto", "native", "python"])
    parser.add_argument("--render", action="store_true", help="only rewrite the page's tables from the record")
    args = parser.parse_args(argv)
    if args.render:
        write_page(json.loads(RECORD.read_text(encoding="utf-8")))
        return 0
    from dsc_framework.simulation.native import resolve_engine

    with contextlib.redirect_stdout(io.StringIO()):
        engine = resolve_engine(None if args.engine == "auto" else args.engine, verbose=False)[0]
    t0 = time.perf_counter()
    record = measure(engine)
    record["meta"]["total_s"] = time.perf_counter() - t0
    RECORD.parent.mkdir(parents=True, exist_ok=True)
    RECORD.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")  # the cases in their order
    write_page(json.loads(RECORD.read_text(encoding="utf-8")))  # the page from the record as stored
    print(f"wrote {RECORD.relative_to(ROOT)} and {PAGE.relative_to(ROOT)} ({record['meta']['total_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
