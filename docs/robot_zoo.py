"""The robot zoo: every fixed-base arm of example-robot-data at its zero-config
run (``dsc-sim run --robot ROBOT``: 2 s, DSC, SMC and CTC, every setting
derived from the model), and two compositions of two small arms carrying a box
on the contact plant (``examples/dual_so101_box.toml``, ``examples/dual_ur3_box.toml``:
only their geometry given). Writes ``docs/records/robot_zoo.json`` and the table
of ``docs/robot_zoo.md`` (between its ``gen:robot_zoo.table`` markers).

Every run is held to :data:`BOUNDS` (the largest tool-frame error, the largest
joint error and, with a load, no drop); ``--check`` exits 1 when one breaks it,
or when a robot's run fails (``.ci/robot-zoo`` runs it so in CI).

    python docs/robot_zoo.py [--check] [--engine native|python|auto] [--robots NAME ...]
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import json
import os
import platform
import sys
import time
import traceback
import warnings
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "docs" / "records" / "robot_zoo.json"
PAGE = ROOT / "docs" / "robot_zoo.md"

#: The fixed-base arms of example-robot-data (paths inside its robots/ folder).
ARMS = (
    "panda_description/urdf/panda.urdf",
    "panda_description/urdf/panda_collision.urdf",
    "ur_description/urdf/ur3_robot.urdf",
    "ur_description/urdf/ur3_joint_limited_robot.urdf",
    "ur_description/urdf/ur3_gripper.urdf",
    "ur_description/urdf/ur5_robot.urdf",
    "ur_description/urdf/ur5_joint_limited_robot.urdf",
    "ur_description/urdf/ur5_gripper.urdf",
    "ur_description/urdf/ur10_robot.urdf",
    "ur_description/urdf/ur10_joint_limited_robot.urdf",
    "kinova_description/robots/kinova.urdf",
    "xarm_description/urdf/xarm7.urdf",
    "z1_description/urdf/z1.urdf",
    "so_arm_description/urdf/so100.urdf",
    "so_arm_description/urdf/so101.urdf",
    "talos_data/robots/talos_left_arm.urdf",
    "baxter_description/urdf/baxter.urdf",
    "tiago_description/robots/tiago_no_hand.urdf",
    "tiago_description/robots/tiago.urdf",
    "tiago_description/robots/tiago_dual.urdf",
    "tiago_pro_description/robots/tiago_pro.urdf",
    "pr2_description/urdf/pr2.urdf",
    "finger_edu_description/robots/finger_edu.urdf",
    "asr_twodof_description/urdf/TwoDofs.urdf",
)
#: example-robot-data's other models, and why they are not in the zoo.
NOT_ARMS = {
    "legged robots (a floating base)": "a1, anymal, anymal-kinova, anymal_c, b1, b1-z1, bolt, go1, go2, hyq, laikago, "
    "quadruped, solo, solo12",
    "humanoids (a floating base)": "alex, alexander, centauro, g1, human, icub, romeo, simple_humanoid, talos "
    "(full, reduced)",
    "flying robots": "hector quadrotor, iris, borinot, hextilt",
    "hands": "allegro (left, right)",
    "not a model": "ur_description/urdf/ur3.urdf (an empty <robot/>)",
    "no tool point": "double_pendulum, double_pendulum_continuous, double_pendulum_simple (their last body's "
    "frames sit on its joint's axis; the zero-config run says so and asks for --frame)",
}
#: Compositions of two small arms carrying a box on the contact plant (scenario files).
COMPOSITIONS = ("examples/dual_so101_box.toml", "examples/dual_ur3_box.toml")
#: What every run is held to (our choice: about 10 times the largest error measured
#: over the zoo; a lost track is far beyond them): tool-frame error [m], joint error [rad].
BOUNDS = {"tip_m": 5e-3, "joint_rad": 0.05}
CONTROLLERS = ("dsc", "smc", "ctc")


def _one(name: str, scn: Any, zero_lines: list[str], engine: str) -> dict[str, Any]:
    """Prepare and run one robot's scenario with every controller: its row of the record."""
    from dsc_framework.config import prepare, run
    from dsc_framework.results import metrics as mt

    row: dict[str, Any] = {"robot": name, "controllers": {}}
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        prepared = prepare(scn)
        row["prepare_s"] = time.perf_counter() - t0
        for ctrl in CONTROLLERS:
            t1 = time.perf_counter()
            res = run(prepared, ctrl, engine=engine, on_failure="return")
            wall = time.perf_counter() - t1
            entry: dict[str, Any] = {"wall_s": wall, "success": bool(res.meta.get("success", True))}
            if entry["success"]:
                m = mt.summary_record(res, prepared.scenario.metrics.transient)
                entry["tip_m"] = float(m["max_tip_error_m"])
                entry["joint_rad"] = float(max(m["max_joint_error_rad"]))
                orient = m.get("max_orientation_error_rad")
                entry["orient_rad"] = float(max(orient)) if orient else None
                entry["dropped"] = bool(m.get("dropped", False)) if prepared.grasp is not None else None
            else:
                entry["message"] = str(res.meta.get("message", "failed"))
            row["controllers"][ctrl] = entry
    row["warnings"] = sorted({str(w.message).split(":")[0][:120] for w in caught})
    row["nv"] = prepared.model.nv
    row["substeps"] = prepared.substeps
    row["load"] = prepared.grasp is not None
    row["choices"] = zero_lines
    return row


def _verdict(row: dict[str, Any]) -> list[str]:
    """The ways a row breaks :data:`BOUNDS` (empty: it holds)."""
    if "error" in row:
        return [f"crashed: {row['error']}"]
    bad = []
    for ctrl, e in row["controllers"].items():
        if not e["success"]:
            bad.append(f"{ctrl} failed: {e['message']}")
            continue
        if e["tip_m"] > BOUNDS["tip_m"]:
            bad.append(f"{ctrl}: tip error {e['tip_m'] * 1e3:.3g} mm > {BOUNDS['tip_m'] * 1e3:g} mm")
        if e["joint_rad"] > BOUNDS["joint_rad"]:
            bad.append(f"{ctrl}: joint error {e['joint_rad'] * 1e3:.3g} mrad > {BOUNDS['joint_rad'] * 1e3:g} mrad")
        if e.get("dropped"):
            bad.append(f"{ctrl}: the load is dropped")
    return bad


def measure(engine: str, only: list[str] | None = None) -> dict[str, Any]:
    """Run the zoo; the record (``meta`` and ``figures``: one row per robot)."""
    from dsc_framework.config import load_scenario
    from dsc_framework.config.zero_config import zero_config
    from dsc_framework.model.robots import ERD_PREFIX

    rows = []
    items: list[tuple[str, str]] = [(a, "arm") for a in ARMS] + [(c, "composition") for c in COMPOSITIONS]
    for item, kind in items:
        name = Path(item).stem
        if only and name not in only:
            continue
        t0 = time.perf_counter()
        try:
            if kind == "arm":
                zc = zero_config(ERD_PREFIX + item)
                row = _one(name, zc.scenario, zc.lines()[1:], engine)
            else:
                row = _one(name, load_scenario(ROOT / item), [f"scenario file {item}"], engine)
        except Exception as exc:  # a crash is a result of the zoo, recorded on its row
            row = {"robot": name, "error": f"{type(exc).__name__}: {exc}"[:400]}
            traceback.print_exc()
        row["kind"] = kind
        row["total_s"] = time.perf_counter() - t0
        row["breaks"] = _verdict(row)
        rows.append(row)
        status = "ok" if not row["breaks"] else "; ".join(row["breaks"])
        print(f"{name:<34} {row['total_s']:6.1f} s  {status}", flush=True)
    meta = {
        "command": "python docs/robot_zoo.py" + (f" --engine {engine}" if engine != "auto" else ""),
        "date": datetime.date.today().isoformat(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "engine": engine,
        "bounds": BOUNDS,
    }
    return {"meta": meta, "figures": {"rows": rows}}


def _mm(x: float | None) -> str:
    return "-" if x is None else f"{x * 1e3:.3g}"


def render(record: dict[str, Any]) -> dict[str, str]:
    """The page's generated blocks from the record: ``table`` (one row per robot)."""
    rows = record["figures"]["rows"]
    head = (
        "| robot | DOF | substeps | tip [mm] dsc / smc / ctc | joint [mrad] dsc / smc / ctc "
        "| orient [mrad] dsc / smc / ctc | wall [s] | holds the bounds |"
    )
    lines = [head, "| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    for r in rows:
        if "error" in r:
            lines.append(f"| `{r['robot']}` | - | - | - | - | - | {r['total_s']:.0f} | no: {r['error'][:80]} |")
            continue
        c = r["controllers"]

        def col(key: str, c: dict[str, Any] = c) -> str:
            return " / ".join("fail" if not c[k]["success"] else _mm(c[k].get(key)) for k in CONTROLLERS)

        ok = "yes" if not r["breaks"] else "no: " + "; ".join(r["breaks"])[:80]
        box = " (box)" if r.get("load") else ""
        lines.append(
            f"| `{r['robot']}`{box} | {r['nv']} | {r['substeps']} | {col('tip_m')} | {col('joint_rad')} "
            f"| {col('orient_rad')} | {r['total_s']:.0f} | {ok} |"
        )
    return {"table": "\n".join(lines)}


def write_page(record: dict[str, Any], page: Path = PAGE) -> None:
    """Rewrite the page's generated blocks from the record."""
    text = page.read_text(encoding="utf-8")
    for block, body in render(record).items():
        begin, end = f"<!-- gen:robot_zoo.{block}:begin -->", f"<!-- gen:robot_zoo.{block}:end -->"
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        text = f"{head}{begin}\n{body}\n{end}{tail}"
    page.write_text(text, encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 when a robot breaks the bounds or fails")
    parser.add_argument("--engine", default="auto", choices=["auto", "native", "python"])
    parser.add_argument("--robots", nargs="+", help="only these robots (file stems), for a quick look")
    parser.add_argument("--no-write", action="store_true", help="do not write the record and the page")
    args = parser.parse_args(argv)
    from dsc_framework.simulation.native import resolve_engine

    with contextlib.redirect_stdout(io.StringIO()):
        engine = resolve_engine(None if args.engine == "auto" else args.engine, verbose=False)[0]
    t0 = time.perf_counter()
    record = measure(engine, args.robots)
    record["meta"]["total_s"] = time.perf_counter() - t0
    if not args.no_write and not args.robots:
        RECORD.parent.mkdir(parents=True, exist_ok=True)
        RECORD.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        write_page(json.loads(RECORD.read_text(encoding="utf-8")))  # the page from the record as stored
        print(f"wrote {RECORD.relative_to(ROOT)} and {PAGE.relative_to(ROOT)}")
    broken = [r["robot"] for r in record["figures"]["rows"] if r["breaks"]]
    print(
        f"robot zoo: {len(record['figures']['rows'])} robots, {len(broken)} break the bounds {broken or ''}, "
        f"{record['meta']['total_s']:.0f} s"
    )
    return 1 if args.check and broken else 0


if __name__ == "__main__":
    sys.exit(main())
