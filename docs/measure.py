"""Re-measure the figures README.md and docs/*.md publish: write the
measurement records (docs/records/*.json), then rewrite the generated blocks
and the marked figures from them.

Usage (from the repository's root, with the environment that runs the project)::

    python docs/measure.py                   # the stable parts (STABLE: all but contact, compile, speed, suite)
    python docs/measure.py --part contact,speed
    python docs/measure.py --all             # every part, the other scripts' records, then every block
    python docs/measure.py --render          # measure nothing: rewrite every block and figure from the records

How long each part took is its record's ``meta.wall_s``; ``--all`` is their sum:
about 45 minutes on a 2-core machine at a load average of 7 (other jobs
sharing it), most of it the compile, the benchmarks and the test suite.

Parts, each measured by running the shipped commands in subprocesses, each
writing one record ``docs/records/<topic>.json``:

* ``paper``: ``dsc-sim run --plant-load actual`` and ``reference`` (the paper's
  model of the load: the tables, every controller's metrics), the figures of
  README.md (docs/img/) from the "actual" run, ``lyapunov.png`` from a DSC
  run that starts off the reference (Table 1's theta(0), no disturbance) with
  the decades V falls before the grasp, and the largest squeeze safety factor
  the arc runs with on the "actual" model;
* ``contact`` (topic ``paper_contact``): the default ``dsc-sim run`` (the
  contact plant) on the native engine, its table as printed, and the same on the
  Python engine; the contact plant's runs at safety 1.5 (line: DSC, SMC, CTC;
  arc: DSC) and with the box released at the grasp start (``[contact]
  release_window = 0``), each on both engines. The figures that round-off moves
  (the drop time and the slip of a box on the friction cone's edge) are kept
  per engine, ``[native, python]``, and printed to the digits on which the
  engines agree (:func:`agreed`);
* ``examples``: the five robot files of docs/robots.md (``dsc-sim run
  examples/X.toml``: what it prints, its warnings, its metrics), the variants
  docs/robots.md quotes (:data:`VARIANTS`: other gains; the xArm7's disturbance
  sized by its effort limits) and the disturbance's sizing (effective
  inertias, M^-1 W along each reference);
* ``montecarlo``: ``dsc-sim sweep examples/paper_montecarlo.toml`` (its time
  and summary);
* ``adaptive_study``: ``python docs/adaptive_study.py`` (which writes its own
  record);
* ``appendix``: ``python examples/appendix_crosscheck.py`` (Pinocchio against
  the paper's appendix; the printed c11's power balance);
* ``controllers``: docs/controllers.md's adaptive laws on the paper's scenario
  (the gamma scans, the exact model, a heavier load than expected);
* ``speed``: ``python benchmarks/run.py --json`` (the whole benchmark suite;
  besides README's two tables its record renders ``loops``, the compiled loop
  against the Python loop and the peers, and ``ticks``, one tick's parts);
* ``suite``: the README's test command's suite (``python -m pytest``) on this
  environment's native cache (its summary line and status are recorded);
* ``compile``: ``docs/measure_compile.py`` where it exists, else
  ``dsc-sim build-native --force`` into an empty cache: its wall time and the
  peak memory of the compiler's processes.

The convention (docs/published.py): a record's ``meta.script`` names the
script under docs/ that wrote it and renders its blocks: a block
``<!-- gen:<topic>.<block>:begin -->`` is rendered by ``render(record)`` of
``docs/<meta.script>.py``; a record without ``script`` names its script by
the ``docs/<name>.py`` its ``meta.command`` runs, else it is ``docs/<topic>.py``
(:func:`published.script_of`). This script writes several topics (``meta.script = "measure"``,
``meta.topic`` the topic), and its :func:`render` dispatches on the topic.
``--all`` also runs every other script that a record names (e.g.
``docs/contact_tables.py``, ``docs/robot_zoo.py``), then re-renders every
block and marked figure of every page from every record. tests/test_docs.py
fails when a page differs from its records.

Times are wall-clock on the machine that runs this; each record says which
machine, and its 1-minute load average when the part started.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import published  # noqa: E402  (docs/published.py, beside this script)

ROOT = published.ROOT
DOCS = published.DOCS
IMG = DOCS / "img"
PY = sys.executable
CONTROLLERS = ("dsc", "smc", "ctc")
ENGINES = ("native", "python")
ROBOT_EXAMPLES = ("xarm7_reach", "baxter_box", "ur10_circle", "kinova_line", "z1_reach")
STABLE = ("paper", "examples", "montecarlo", "adaptive_study", "appendix", "controllers")
PARTS = ("compile", "paper", "contact", "examples", "montecarlo", "adaptive_study", "appendix", "controllers")
PARTS += ("speed", "suite")
#: The topic each part writes (the part's name where not listed).
TOPIC = {"contact": "paper_contact"}


# --- running the shipped commands -------------------------------------------


def run(args: list[str], env: dict[str, str] | None = None, ok: tuple[int, ...] = (0,)) -> tuple[float, str, str]:
    """Run ``args`` from the repository's root; (seconds, stdout, stderr). Fails
    loudly on an exit status not in ``ok``."""
    t0 = time.perf_counter()
    proc = subprocess.run(args, cwd=ROOT, env={**os.environ, **(env or {})}, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode not in ok:
        raise RuntimeError(f"{' '.join(args)} failed (rc {proc.returncode}):\n{proc.stderr[-3000:]}")
    return wall, proc.stdout, proc.stderr


#: ``dsc-sim run``'s exit status when a controller lost its track, diverged or failed: its
#: files, table and metrics are written all the same, and the outcome is a result to record.
RUN_NOT_TRACKED = 1


def dsc_sim(*args: str, env: dict[str, str] | None = None) -> tuple[float, str, str]:
    ok = (0, RUN_NOT_TRACKED) if args[:1] == ("run",) else (0,)
    return run([PY, "-m", "dsc_framework", *args], env, ok)


def transcript(stdout: str) -> str:
    """What a command printed, without the lines naming this machine's temporary folders."""
    return "\n".join(line for line in stdout.rstrip().splitlines() if not line.startswith("wrote ")).strip("\n")


def warnings_of(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("dsc-sim: warning:")]


def metrics_of(folder: Path) -> dict[str, Any]:
    controllers: dict[str, Any] = json.loads((folder / "metrics.json").read_text())["controllers"]
    return controllers


def compact(m: dict[str, Any]) -> dict[str, Any]:
    """A run's metrics with the scalars README and docs print (SI units)."""
    out = dict(m)
    out["max_joint_error_rad_max"] = max(m["max_joint_error_rad"])
    out["rms_joint_error_rad_max"] = max(m["rms_joint_error_rad"])
    out["torque_total_variation_Nm_sum"] = sum(m["torque_total_variation_Nm"])
    out["peak_torque_Nm_max"] = max(m["peak_torque_Nm"])
    if "saturation_fraction" in m:
        out["saturation_fraction_max"] = max(m["saturation_fraction"])
    if m.get("max_orientation_error_rad"):
        out["max_orientation_error_rad_max"] = max(v for v in m["max_orientation_error_rad"] if v is not None)
    return out


def agreed(values: list[float], decimals: int) -> str:
    """Values of one figure from several engines printed to the digits they agree
    on (at most ``decimals``), or as a range "lo-hi" where they disagree already
    in the units digit (our rule for figures that round-off moves)."""
    for d in range(decimals, -1, -1):
        shown = {f"{v:.{d}f}" for v in values}
        if len(shown) == 1:
            return shown.pop()
    return f"{min(values):.0f}-{max(values):.0f}"


# --- the parts ----------------------------------------------------------------


def measure_paper(tmp: Path) -> dict[str, Any]:
    """The paper's model of the load: the tables, the figures, V's decrease."""
    from dsc_framework.results.result import SimulationResult

    figures: dict[str, Any] = {}
    for mode in ("actual", "reference"):
        out = tmp / mode
        extra = [] if mode == "actual" else ["--no-figures"]
        _, stdout, _ = dsc_sim("run", "--plant-load", mode, "--no-html", *extra, "--out", str(out))
        ms = {k: compact(v) for k, v in metrics_of(out).items()}
        figures[mode] = {"table": transcript(stdout), "controllers": ms}
    for name in ("fig3_disturbance", "fig4_joints", "fig5_tip_paths", "torques", "errors", "friction_use"):
        shutil.copyfile(tmp / "actual" / f"{name}.png", IMG / f"{name}.png")
    actual = figures["actual"]["controllers"]
    tv = {name: actual[name]["torque_total_variation_Nm_sum"] for name in CONTROLLERS}
    figures["tv_ratio_smc_dsc"] = tv["smc"] / tv["dsc"]
    off = tmp / "off"
    args = ["--controller", "dsc", "--initial", "paper-literal", "--disturbance-scale", "0", "--plant-load", "actual"]
    dsc_sim("run", *args, "--no-html", "--quiet", "--out", str(off))
    shutil.copyfile(off / "lyapunov.png", IMG / "lyapunov.png")
    r = SimulationResult.load(off / "dsc.npz")
    v = np.asarray(r.lyapunov)
    before = (r.t < 2.0) & (v > 0)
    figures["lyapunov"] = {
        "command": f"dsc-sim run {' '.join(args)}",
        "V0": float(v[0]),
        "V_min_before_grasp": float(v[before].min()),
        "decades_before_grasp": float(np.log10(v[0] / v[before].min())),
    }
    figures["arc_safety"] = arc_safety_scan()
    return figures


#: The squeeze safety factors tried on the arc with the "actual" load model (ours: steps of 0.05).
ARC_SAFETIES = tuple(round(1.0 + 0.05 * k, 2) for k in range(13))


def arc_safety_scan() -> dict[str, Any]:
    """The arc path with the "actual" load model (DSC): which squeeze safety
    factors run, and which stop because the grasp relation has no bounded
    solution (:class:`GraspUnbounded`, its loop gain >= 1)."""
    import warnings

    from dsc_framework.config import Scenario, prepare
    from dsc_framework.config import run as run_scenario
    from dsc_framework.errors import DSCError

    runs: dict[str, Any] = {}
    for safety in ARC_SAFETIES:
        scn = Scenario().with_options(
            reference={"path": "arc"}, load={"safety": safety}, simulation={"plant_load": "actual"}
        )
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = run_scenario(prepare(scn), "dsc")
            runs[f"{safety:g}"] = {"runs": bool(r.success), "message": r.message}
        except DSCError as e:
            runs[f"{safety:g}"] = {"runs": False, "message": str(e).splitlines()[0]}
    ok = [s for s in ARC_SAFETIES if runs[f"{s:g}"]["runs"]]
    return {"runs": runs, "largest_that_runs": max(ok) if ok else None}


#: The contact plant's runs beside the default one: (name, scenario file text).
CONTACT_RUNS = {
    "held_line": '[load]\nsafety = 1.5\n\n[controllers]\nrun = ["dsc", "smc", "ctc"]\n',
    "held_arc": '[reference]\npath = "arc"\n\n[load]\nsafety = 1.5\n\n[controllers]\nrun = ["dsc"]\n',
    "released": (
        "[load]\nsafety = 1.5\n\n[contact]\nrelease_window = 0.0\n\n"
        '[controllers]\nrun = ["dsc", "smc", "smc_phi", "ctc"]\n\n[controllers.smc_phi]\nclass = "smc"\nphi = 0.01\n'
    ),
}


def _contact_ticks(folder: Path) -> dict[str, tuple[int, int | None]]:
    """Per run: (the ticks from the grasp start on, those with a contact in the solver's
    "slip" state), from the recorded ``contact_state`` signal (docs/contact.md's count)."""
    from dsc_framework.physics.contact_state import STATES
    from dsc_framework.results.result import SimulationResult

    out: dict[str, tuple[int, int | None]] = {}
    for path in sorted(folder.glob("*.npz")):
        r = SimulationResult.load(path)
        k0 = int(np.flatnonzero(r.grasp_active)[0])
        state = r.signals.get("contact_state")
        slipping = None if state is None else int(np.any(state[k0:] == STATES.index("slip"), axis=1).sum())
        out[path.stem] = (r.t.size - k0, slipping)
    return out


def _per_engine(runs: dict[str, dict[str, Any]], ticks: dict[str, tuple[int, int | None]]) -> dict[str, Any]:
    """Per controller: the round-off-moved figures as [native, python], and both engines' metrics."""
    out: dict[str, Any] = {}
    for name in runs["native"]:
        pair = [runs[e][name] for e in ENGINES]
        dropped = [m["load_dropped"] for m in pair]
        out[name] = {
            "slip_m": [m["max_load_slip_m"] for m in pair],
            "dropped_s": dropped if all(d is not None for d in dropped) else None,
            "held": all(d is None for d in dropped),
            "tip_m": [m["max_tip_error_m"] for m in pair],
            "ticks_carried": ticks[name][0],
            "ticks_slipping": ticks[name][1],
            "native": compact(pair[0]),
            "python": compact(pair[1]),
        }
    return out


def measure_contact(tmp: Path) -> dict[str, Any]:
    """The contact plant (the default): the default run on both engines, the held and released runs."""
    out = tmp / "default"
    wall, stdout, _ = dsc_sim("run", "--engine", "native", "--out", str(out))
    shutil.copyfile(out / "contact_forces.png", IMG / "contact_forces.png")
    runs = {"native": metrics_of(out)}
    py = tmp / "default-python"
    dsc_sim("run", "--engine", "python", "--no-html", "--no-figures", "--out", str(py))
    runs["python"] = metrics_of(py)
    figures: dict[str, Any] = {
        "default": {
            "table": transcript(stdout),
            "command_wall_s": wall,
            "playback_MB": (out / "playback.html").stat().st_size / 1e6,
            "controllers": _per_engine(runs, _contact_ticks(out)),
        }
    }
    for name, text in CONTACT_RUNS.items():
        scenario = tmp / f"{name}.toml"
        scenario.write_text(text)
        runs = {}
        for engine in ENGINES:
            dest = tmp / f"{name}-{engine}"
            dsc_sim(
                "run", str(scenario), "--engine", engine, "--no-html", "--no-figures", "--quiet", "--out", str(dest)
            )
            runs[engine] = metrics_of(dest)
        figures[name] = {"scenario": text, **_per_engine(runs, _contact_ticks(tmp / f"{name}-native"))}
    return figures


def measure_examples(tmp: Path) -> dict[str, Any]:
    """The five robot files of docs/robots.md, as ``dsc-sim run`` prints them."""
    from dsc_framework.results.result import SimulationResult

    figures: dict[str, Any] = {}
    for name in ROBOT_EXAMPLES:
        out = tmp / name
        wall, stdout, stderr = dsc_sim("run", f"examples/{name}.toml", "--no-html", "--no-figures", "--out", str(out))
        first = SimulationResult.load(sorted(out.glob("*.npz"))[0])
        figures[name] = {
            "table": transcript(stdout),
            "warnings": warnings_of(stderr),
            "controllers": {k: compact(v) for k, v in metrics_of(out).items()},
            "substeps": int(first.meta.get("substeps", 1)),
            "command_wall_s": wall,
        }
    sat = [m["saturation_fraction_max"] for m in figures["baxter_box"]["controllers"].values()]
    figures["baxter_box"]["saturation_range"] = [min(sat), max(sat)]
    tips = [figures[name]["controllers"]["adaptive"]["max_tip_error_m"] for name in ROBOT_EXAMPLES]
    figures["adaptive_tip_range_m"] = [min(tips), max(tips)]
    figures["variants"] = {name: _variant(tmp, name, *v) for name, v in VARIANTS.items()}
    figures["sizing"] = sizing()
    figures["effort_limit"] = effort_limit_run()
    return figures


def sizing() -> dict[str, Any]:
    """docs/robots.md's disturbance sizing: the multisine's components' peaks per
    unit scale; per robot file the joints' effective inertias 1 / (M^-1)_jj at
    ``q_seed`` [kg m^2], and the peak over the reference (sampled every 10 ms)
    of each joint's acceleration M^-1 W [rad/s^2] under the file's disturbance."""
    from dsc_framework.config import load_scenario, prepare
    from dsc_framework.config.build import build_disturbance
    from dsc_framework.physics.disturbance import MultiSine

    t = np.arange(0.0, 4.0, 1e-3)
    w = np.array([MultiSine.components(x) for x in t])
    out: dict[str, Any] = {"multisine_peak_Nm": [float(v) for v in np.abs(w).max(axis=0)], "robots": {}}
    ratios, first, last = {}, [], []
    for name in ROBOT_EXAMPLES:
        scn = load_scenario(ROOT / "examples" / f"{name}.toml")
        p = prepare(scn)
        model, ref = p.model, p.reference
        inertia = 1.0 / np.diag(model.minverse(np.array(scn.reference.q_seed, dtype=float)))
        W = build_disturbance(scn, model)
        every = max(1, round(0.01 / float(ref.t[1] - ref.t[0])))
        acc = np.array([model.minverse(ref.q[k]) @ W(float(ref.t[k])) for k in range(0, ref.t.size, every)])
        peak = np.abs(acc).max(axis=0)
        out["robots"][name] = {
            "effective_inertia_kgm2": [float(x) for x in inertia],
            "acceleration_peak_range": [float(peak.min()), float(peak.max())],
        }
        for arm in np.split(inertia, 2 if name == "baxter_box" else 1):  # Baxter: two arms of 7 joints
            first += list(arm[:3])
            last += list(arm[3:])
            ratios[name] = max(ratios.get(name, 0.0), float(arm.max() / arm.min()))
    widest = max(ratios, key=lambda n: ratios[n])
    arm_inertia = out["robots"][widest]["effective_inertia_kgm2"]
    out["widest_ratio"] = {"robot": widest, "ratio": ratios[widest], "range": [min(arm_inertia), max(arm_inertia)]}
    out["first_three_range"] = [float(min(first)), float(max(first))]
    out["last_joints_range"] = [float(min(last)), float(max(last))]
    peaks = [v for r in out["robots"].values() for v in r["acceleration_peak_range"]]
    out["acceleration_peak_range_all"] = [min(peaks), max(peaks)]
    return out


def effort_limit_run() -> dict[str, Any]:
    """The xArm7 with its multisine sized to 1 % of its effort limits (``relative_to =
    "effort_limit"``, scale 0.01): the last joint's error and saturation per controller."""
    import warnings

    from dsc_framework.config import DisturbanceSection, load_scenario, prepare, run
    from dsc_framework.results import metrics as mt

    scn = load_scenario(ROOT / "examples" / "xarm7_reach.toml")
    scn = scn.with_options(disturbance=DisturbanceSection("multisine", {"scale": 0.01, "relative_to": "effort_limit"}))
    p = prepare(scn)
    out: dict[str, Any] = {"last_joint_effort_limit_Nm": float(p.model.effort_limits[-1])}
    for name in CONTROLLERS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = run(p, name)
        s = mt.summary_record(r)
        out[name] = {
            "last_joint_error_rad": float(s["max_joint_error_rad"][-1]),
            "last_joint_saturation": float(s.get("saturation_fraction", [0.0])[-1]),
        }
    return out


#: docs/robots.md's variants of the robot files: (file, controller, its gains' changes, keep the file's gains).
VARIANTS: dict[str, tuple[str, str, dict[str, float], bool]] = {
    "xarm7_smc_default": ("xarm7_reach", "smc", {}, False),
    "xarm7_adaptive_default": ("xarm7_reach", "adaptive", {}, False),
    "ur10_adaptive_gamma5": ("ur10_circle", "adaptive", {"gamma": 5.0}, True),
    "kinova_smc_k50": ("kinova_line", "smc", {"k": 50.0}, True),
    "z1_smc_k20": ("z1_reach", "smc", {"k": 20.0}, True),
}


def _toml_value(v: Any) -> str:
    return "[" + ", ".join(_toml_value(x) for x in v) + "]" if isinstance(v, list) else json.dumps(v)


def _variant(tmp: Path, name: str, example: str, controller: str, changes: dict[str, float], keep: bool) -> dict:
    """One controller of a robot file with other gains (a controller table added to a copy of the file)."""
    import tomllib

    text = (ROOT / "examples" / f"{example}.toml").read_text()
    gains = dict(tomllib.loads(text).get("controllers", {}).get(controller, {})) if keep else {}
    gains = {**gains, **changes, "class": controller}
    table = f"\n[controllers.{name}]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in gains.items())
    scenario = ROOT / "examples" / f".measure-{name}.toml"  # beside the file: its relative paths hold
    scenario.write_text(text + table)
    out = tmp / name
    try:
        proc = subprocess.run(
            [PY, "-m", "dsc_framework", "run", str(scenario), "--controller", name, "--no-html", "--no-figures"]
            + ["--out", str(out), "--quiet"],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
    finally:
        scenario.unlink()
    # exit 1: a controller lost its track or diverged, a result (metrics.json holds it); 2: bad input
    if proc.returncode not in (0, 1) or not (out / "metrics.json").exists():
        return {"gains": gains, "failed": (proc.stderr.strip().splitlines() or ["?"])[-1]}
    return {"gains": gains, **compact(metrics_of(out)[name])}


def _number(text: str) -> Any:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def measure_montecarlo(tmp: Path) -> dict[str, Any]:
    """The 100-run Monte Carlo: its wall time (the whole process), the sweep's
    session (from starting its workers to the last run recorded, as it reports
    it) and the summary per group."""
    out = tmp / "mc"
    wall, stdout, stderr = dsc_sim("sweep", "examples/paper_montecarlo.toml", "--out", str(out), "--quiet")
    found = re.search(r"sweep complete: (\d+) runs .* in ([0-9.]+) s \(([0-9.]+) runs/s", stdout + stderr)
    if found is None:
        raise SystemExit("dsc-sim sweep did not report its session ('sweep complete: ... runs/s')")
    with (out / "summary.csv").open() as f:
        groups = {row["group"]: {k: _number(v) for k, v in row.items()} for row in csv.DictReader(f)}
    return {
        "wall_s": wall,
        "runs": int(found.group(1)),
        "session_s": float(found.group(2)),
        "runs_per_s": float(found.group(3)),
        "groups": groups,
    }


def measure_adaptive_study(tmp: Path) -> None:
    """docs/adaptive_study.py writes its own record and blocks."""
    run([PY, str(DOCS / "adaptive_study.py")])


def measure_speed(tmp: Path) -> dict[str, Any]:
    """The whole benchmark suite (benchmarks/run.py), its JSON as the figures."""
    out = tmp / "bench.json"
    run([PY, str(ROOT / "benchmarks" / "run.py"), "--json", str(out)])
    figures: dict[str, Any] = json.loads(out.read_text())
    return with_derived_speed(figures)


def with_derived_speed(figures: dict[str, Any]) -> dict[str, Any]:
    """The benchmark's figures and the scalars README quotes, derived from them."""
    paper = figures["paper"]
    figures["engine_difference_max_rad"] = max(  # the paper's model of the load: the engines' largest difference
        d for mode in ("actual", "reference") for d in paper[mode]["engine_difference_rad"].values()
    )
    figures["baseline_trajectory_difference_max_rad"] = max(
        a["max_trajectory_difference_rad"] for a in figures["agreement"]
    )
    figures["ticks_us"] = {f"{s['engine']}_{s['nv']}": s["tick_us"] for s in figures["scaling"]}
    figures["speedup"] = {  # how many times faster the project's native engine is than each baseline
        f"{key}_{mode}": 1.0 / b["ratio_project_run"]
        for key, modes in figures["baselines"].items()
        for mode, b in modes.items()
    }
    return figures


def _adaptive_run(prepared: Any, name: str, **gains: float) -> dict[str, Any]:
    """One run of a controller with these gains: bounded or where it diverged, its errors and peak torque."""
    import warnings

    from dsc_framework.config import run as run_scenario
    from dsc_framework.control import make_controller
    from dsc_framework.results import metrics as mt

    ctrl = make_controller(name, prepared.model, 1.0 / prepared.scenario.simulation.control_rate, **gains)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = run_scenario(prepared, ctrl)
    out: dict[str, Any] = {"gains": gains, "bounded": bool(r.success)}
    if not r.success:
        out["diverged_at_s"] = float(r.t[-1])
        return out
    e = np.asarray(r.joint_error)
    late = r.t >= r.t[-1] - 0.5 + 1e-9
    out.update(
        rms_joint_error_rad_max=float(mt.rms_joint_error(r).max()),
        rms_overall_rad=float(np.sqrt(np.mean(e**2))),
        rms_last_half_second_rad=float(np.sqrt(np.mean(e[late] ** 2))),
        peak_torque_Nm=float(np.abs(r.tau).max()),
    )
    if "load_scale" in r.signals:
        out["load_scale_end"] = float(r.signals["load_scale"][-1])
    return out


#: The gains of docs/controllers.md's stability scans (ours: the steps around where the runs stop being bounded).
ADAPTIVE_GAMMAS = (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0)
RBF_GAMMAS = (500.0, 1e3, 2e3, 5e3, 1e4, 2e4, 5e4, 1e5, 2e5, 5e5, 1e6)


def measure_controllers(tmp: Path) -> dict[str, Any]:
    """docs/controllers.md's adaptive laws on the paper's scenario (its "actual" load model):
    the gamma scans, the exact model without disturbance, a 1.5 kg load expected as 1 kg."""
    from dsc_framework.config import PlantSection, Scenario, prepare
    from dsc_framework.config.sections import DisturbanceSection

    paper = Scenario().with_options(simulation={"plant_load": "actual"})
    p = prepare(paper)
    figures: dict[str, Any] = {
        "adaptive_gamma": {f"{g:g}": _adaptive_run(p, "adaptive", gamma=g) for g in ADAPTIVE_GAMMAS},
        "rbf_gamma": {f"{g:g}": _adaptive_run(p, "rbf_dsc", gamma=g) for g in RBF_GAMMAS},
    }
    for name, gammas in (("adaptive", ADAPTIVE_GAMMAS), ("rbf", RBF_GAMMAS)):
        scan = figures[f"{name}_gamma"]
        first_out = [g for g in gammas if not scan[f"{g:g}"]["bounded"]]
        figures[f"{name}_diverges_at"] = min(first_out) if first_out else None
        figures[f"{name}_bounded_up_to"] = max(g for g in gammas if g < min(first_out, default=np.inf))
    quiet = prepare(paper.with_options(disturbance=DisturbanceSection("none", {})))
    figures["no_disturbance"] = {name: _adaptive_run(quiet, name) for name in ("adaptive", "ctc")}
    heavy = prepare(
        paper.with_options(disturbance=DisturbanceSection("none", {}), plant=PlantSection(load_mass_factor=1.5))
    )
    figures["heavy_load"] = {f"gamma_{g:g}": _adaptive_run(heavy, "adaptive", gamma=g) for g in (0.0, 5.0)}
    return figures


def measure_appendix(tmp: Path) -> dict[str, Any]:
    """examples/appendix_crosscheck.py: Pinocchio against the paper's appendix, and the printed c11's power balance."""
    _, stdout, _ = run([PY, str(ROOT / "examples" / "appendix_crosscheck.py"), "--states", "300"])
    values = {}
    for line in stdout.splitlines():
        parts = line.rsplit(None, 1)
        if len(parts) == 2 and parts[0].strip() and published.NUMBER.fullmatch(parts[1]):
            values[parts[0].strip()] = float(parts[1])
    printed = {}
    for line in stdout.splitlines():  # "  corrected c11/c31 1.07e-14   printed c11/c31 21.8"
        if "corrected" in line and "printed" in line:
            words = line.split()
            printed = {"corrected_W": float(words[2]), "printed_W": float(words[-1])}
    return {
        "states": 300,
        "M": values["M"],
        "C_qdot": values["C q'"],
        "JT_F": values["J^T F"],
        **printed,
        "output": stdout.strip(),
    }


def measure_suite(tmp: Path) -> dict[str, Any]:
    """The README's test command's suite (the quick one), on this environment's
    native cache (a cold cache adds the compile: the compile record)."""
    args = [PY, "-m", "pytest", "-q", "-p", "no:cacheprovider"]
    t0 = time.perf_counter()
    proc = subprocess.run(args, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    summary = (proc.stdout.strip().splitlines() or [""])[-1]
    failed = [line for line in proc.stdout.splitlines() if line.startswith(("FAILED", "ERROR"))]
    return {"quick_warm_s": wall, "summary": summary, "returncode": proc.returncode, "failed": failed}


def measure_compile(tmp: Path) -> dict[str, Any] | None:
    """The native module's compile into an empty cache: wall time [s] and the
    compiler processes' peak resident memory [GB] (getrusage of the children of
    one wrapper process, so that no other child of this script counts)."""
    if (DOCS / "measure_compile.py").exists():
        run([PY, str(DOCS / "measure_compile.py")])
        return None
    wrapper = (
        "import resource, subprocess, sys, time\n"
        "t0 = time.perf_counter()\n"
        "subprocess.run([sys.executable, '-m', 'dsc_framework', 'build-native', '--force'], check=True)\n"
        "print(time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
    )
    load = published.load_average()
    _, stdout, _ = run([PY, "-c", wrapper], {"DSC_FRAMEWORK_CACHE": str(tmp / "compile-cache")})
    wall, rss_kb = stdout.split()[-2:]
    return {"wall_s": float(wall), "peak_memory_GB": float(rss_kb) * 1024 / 1e9, "load_average": load}


MEASURE: dict[str, Callable[[Path], dict[str, Any] | None]] = {
    "compile": measure_compile,
    "paper": measure_paper,
    "contact": measure_contact,
    "examples": measure_examples,
    "montecarlo": measure_montecarlo,
    "adaptive_study": measure_adaptive_study,
    "speed": measure_speed,
    "suite": measure_suite,
    "appendix": measure_appendix,
    "controllers": measure_controllers,
}
#: What each part runs, for its record's meta.
COMMANDS = {
    "compile": "dsc-sim build-native --force, into an empty cache",
    "paper": "dsc-sim run --plant-load actual|reference",
    "contact": "dsc-sim run (the contact plant) --engine native|python, and at safety 1.5",
    "examples": "dsc-sim run examples/X.toml",
    "montecarlo": "dsc-sim sweep examples/paper_montecarlo.toml",
    "speed": "python benchmarks/run.py --json",
    "suite": "python -m pytest -q",
    "appendix": "python examples/appendix_crosscheck.py --states 300",
    "controllers": "config.run of the adaptive laws on the paper's scenario (actual), in this process",
}


# --- rendering ----------------------------------------------------------------


def _code(*lines: str) -> str:
    return "\n".join(["```", *lines, "```"])


def _rows(table: str) -> list[str]:
    """A printed run table's header, rule and controller rows (no scenario line, no note)."""
    return [line for line in table.splitlines() if not line.startswith(("scenario:", "("))]


def render_paper(f: dict[str, Any]) -> dict[str, str]:
    actual, reference = _rows(f["actual"]["table"]), _rows(f["reference"]["table"])
    tables = _code(
        "$ dsc-sim run --plant-load actual      # the load's acceleration: the tips' actual mean (eq. 3-7)",
        *actual,
        "",
        "$ dsc-sim run --plant-load reference   # the load's acceleration: the reference's",
        *reference[2:],
    )
    return {
        "tables": tables,
        "actual": _code("$ dsc-sim run --plant-load actual", f["actual"]["table"]),
        "reference": _code("$ dsc-sim run --plant-load reference", f["reference"]["table"]),
    }


def _contact_cell(c: dict[str, Any], ticks: bool) -> str:
    """One cell of README's contact table: dropped, or held with its slip (and tip error)."""
    if c["dropped_s"] is not None:
        return f"dropped at {agreed(c['dropped_s'], 3)} s"
    if not c["held"]:
        return "dropped on one engine only"
    slip = c["slip_m"]
    if max(slip) < 1e-4:
        return f"held, slip {agreed([1e6 * s for s in slip], 2)} um, tip error {1e3 * c['tip_m'][0]:.1f} mm"
    where = (
        f" ({c['ticks_slipping']} of {c['ticks_carried']} ticks)" if ticks and c["ticks_slipping"] is not None else ""
    )
    return f"held, slides {agreed([1e3 * s for s in slip], 1)} mm{where}"


def render_paper_contact(f: dict[str, Any]) -> dict[str, str]:
    d = f["default"]["controllers"]

    def one(name: str) -> str:
        c = d[name]
        slip = f"{name.upper()} {1e3 * c['slip_m'][0]:.3f} and {1e3 * c['slip_m'][1]:.3f} mm"
        if c["dropped_s"] is not None:
            return f"{slip}, dropped at {c['dropped_s'][0]:.3f} and {c['dropped_s'][1]:.3f} s"
        return f"{slip}, held" if c["held"] else f"{slip}, dropped on one engine only"

    each = [one(name) for name in CONTROLLERS]
    slip = max(1e3 * abs(d[n]["slip_m"][0] - d[n]["slip_m"][1]) for n in CONTROLLERS)
    drop = max(
        (1e3 * abs(d[n]["dropped_s"][0] - d[n]["dropped_s"][1]) for n in CONTROLLERS if d[n]["dropped_s"]), default=0.0
    )
    engines = (
        "(The native engine's table, the default. The engines agree to round-off, but a box sliding on the "
        "friction cone's edge turns round-off into millimetres: native and Python engines give "
        + "; ".join(each)
        + f". They differ by up to {slip:.1f} mm and {drop:.0f} ms: only the digits both engines give are "
        "quoted below.)"
    )
    line, arc = f["held_line"], f["held_arc"]
    table = "\n".join(
        [
            "| path, safety | DSC | SMC | CTC |",
            "|---|---|---|---|",
            "| line, 1 (the paper: on the cone's edge) | "
            + " | ".join(_contact_cell(d[n], False) for n in CONTROLLERS)
            + " |",
            "| line, 1.5 | " + " | ".join(_contact_cell(line[n], n == "smc") for n in CONTROLLERS) + " |",
            f"| arc, 1.5 | {_contact_cell(arc['dsc'], False)} | | |",
        ]
    )
    return {"default_table": _code("$ dsc-sim run", f["default"]["table"]), "engines": engines, "table": table}


def render_examples(f: dict[str, Any]) -> dict[str, str]:
    return {
        name: _code(
            f"$ dsc-sim run examples/{name}.toml --no-html --no-figures", *f[name]["warnings"], f[name]["table"]
        )
        for name in ROBOT_EXAMPLES
    }


def render_montecarlo(f: dict[str, Any]) -> dict[str, str]:
    lines = [
        "| group | runs | max tip error median / p90 / max [mm] | TV(u) median [N m] | runs whose grasp would slip |",
        "|---|---|---|---|---|",
    ]
    for name, g in f["groups"].items():
        tip = " / ".join(f"{g[f'max tip err {k} [mm]']:.1f}" for k in ("median", "p90", "max"))
        tv = f"{g['TV(u) median [N m]']:.1e}".replace("e+0", "e")
        lines.append(f"| {name.upper()} | {g['runs']} | {tip} | {tv} | {100 * g['slipped share']:.0f} % |")
    return {"readme_table": "\n".join(lines)}


#: README's rows of the benchmarks' paper runs: (mode, label).
SPEED_ROWS = (
    ("actual", 'plant load "actual"'),
    ("reference", 'plant load "reference"'),
    ("contact", 'plant load "contact" (the default), the paper\'s squeeze'),
    ("contact_held", 'plant load "contact", held (safety 1.5)'),
)


def render_speed(f: dict[str, Any]) -> dict[str, str]:
    paper, base = f["paper"], f["baselines"]
    rows = ["| 4 s paper run, DSC | native | python |", "|---|---|---|"]
    for mode, label in SPEED_ROWS:
        if mode in paper:
            n, p = (paper[mode]["engines"][e]["dsc"] for e in ENGINES)
            rows.append(
                f"| {label} | {1e3 * n['wall_s']:.0f} ms ({n['real_time_factor']:.0f}x real time) "
                f"| {p['wall_s']:.2f} s ({p['real_time_factor']:.1f}x) |"
            )
    lines = ["| baseline, same process (DSC) | baseline | project (native) is |", "|---|---|---|"]
    for key, mode, label in (
        ("plain", "actual", 'plain Pinocchio loop (IK and solves at every step), "actual"'),
        ("plain", "reference", 'plain Pinocchio loop, "reference"'),
        ("mujoco", "reference", 'MuJoCo RK4 plant + the same DSC in Python, "reference"'),
    ):
        b = base.get(key, {}).get(mode)
        if b is not None:
            lines.append(f"| {label} | {b['wall_s']:.2f} s | {f['speedup'][f'{key}_{mode}']:.1f}x faster |")
    blocks = {"paper_table": "\n".join(rows), "baseline_table": "\n".join(lines)}
    if all(v in paper.get("actual", {}).get("engines", {}) for v in LOOP_VARIANTS):
        blocks["loops"] = _render_loops(paper, base)
    ticks = f.get("ticks")
    if isinstance(ticks, dict) and all(isinstance(ticks.get(m), dict) for m in ("actual", "reference")):
        blocks["ticks"] = _render_ticks(ticks)
    return blocks


#: The benchmark suite's variants of the native engine and the Python engine
#: (benchmarks/suite.py's VARIANTS): "native" runs the built-in controllers in
#: the compiled loop, "native_python_loop" the same native plant under the
#: Python tick loop (what a user's controller gets).
LOOP_VARIANTS = {"native": "native, compiled loop", "native_python_loop": "native, Python loop", "python": "python"}
#: One tick of the DSC run, as benchmarks/suite.py's tick_costs splits it.
TICK_ROWS = {
    "compiled_tick_us": "compiled loop: the whole tick",
    "compiled_controller_us": "compiled loop: the controller (law, inverse dynamics, advance)",
    "compiled_plant_us": "compiled loop: the plant's period",
    "compiled_loop_overhead_us": "compiled loop: its own overhead",
    "python_loop_tick_us": "Python loop (native plant): the whole tick",
    "python_controller_us": "Python loop: the controller's calls",
    "python_plant_us": "Python loop: the plant's period, called from Python",
    "python_loop_overhead_us": "Python loop: its own overhead",
}


def _render_loops(paper: dict[str, Any], base: dict[str, Any]) -> str:
    """The paper's DSC run per variant (the compiled loop, the Python loop on the
    native plant, the Python engine), and each peer's time against the two loops."""
    rows = [
        "| 4 s paper run, DSC | " + " | ".join(LOOP_VARIANTS.values()) + " |",
        "|---|" + "---|" * len(LOOP_VARIANTS),
    ]
    for mode, label in SPEED_ROWS:
        if mode in paper:
            cells = []
            for v in LOOP_VARIANTS:
                r = paper[mode]["engines"][v]["dsc"]
                cells.append(f"{1e3 * r['wall_s']:.0f} ms ({r['real_time_factor']:.0f}x real time)")
            rows.append(f"| {label} | " + " | ".join(cells) + " |")
    rows += [
        "",
        "| peer, same process (DSC) | peer | compiled loop is | Python loop is | aim |",
        "|---|---|---|---|---|",
    ]
    for key, mode, label in (
        ("plain", "actual", 'plain Pinocchio loop, "actual"'),
        ("plain", "reference", 'plain Pinocchio loop, "reference"'),
        ("mujoco", "reference", 'MuJoCo RK4 plant + the same DSC in Python, "reference"'),
    ):
        b = base.get(key, {}).get(mode)
        if not isinstance(b, dict) or "speedup_native" not in b:
            continue
        target = b.get("target_speedup")
        aim = "-" if target is None else f"{target:g}x: {'met' if b['target_met'] else 'not met'}"
        rows.append(
            f"| {label} | {b['wall_s']:.2f} s | {b['speedup_native']:.1f}x faster "
            f"| {b['speedup_native_python_loop']:.1f}x faster | {aim} |"
        )
    return "\n".join(rows)


def _render_ticks(ticks: dict[str, Any]) -> str:
    """One tick of the DSC run [us] on "actual" and "reference", split as tick_costs measures it."""
    modes = ("actual", "reference")
    rows = ["| one tick of the DSC run [us] | " + " | ".join(f'"{m}"' for m in modes) + " |", "|---|---|---|"]
    for name, label in TICK_ROWS.items():
        rows.append(f"| {label} | " + " | ".join(f"{ticks[m][name]:.2f}" for m in modes) + " |")
    return "\n".join(rows)


def render_nothing(f: dict[str, Any]) -> dict[str, str]:
    """Records whose figures are only quoted in prose (marked figures)."""
    return {}


RENDER: dict[str, Callable[[dict[str, Any]], dict[str, str]]] = {
    "paper": render_paper,
    "paper_contact": render_paper_contact,
    "examples": render_examples,
    "montecarlo": render_montecarlo,
    "speed": render_speed,
    "suite": render_nothing,
    "compile": render_nothing,
    "appendix": render_nothing,
    "controllers": render_nothing,
}


def render(record: dict[str, Any]) -> dict[str, str]:
    """The blocks of a record this script wrote (its ``meta.topic`` says which)."""
    return RENDER[record["meta"]["topic"]](record["figures"])


def render_all() -> list[Path]:
    """Rewrite every generated block and marked figure of every page from the records; the pages changed."""
    recs = published.records()
    scripts = {topic: published.script_of(topic, rec) for topic, rec in recs.items()}
    changed = []
    for page in published.PAGES:
        text = page.read_text(encoding="utf-8")
        new = text
        for topic, rec in recs.items():
            if f"<!-- gen:{topic}." not in new or not scripts[topic].exists():
                continue
            same = scripts[topic].resolve() == Path(__file__).resolve()
            try:
                blocks = render(rec) if same else published.import_script(scripts[topic]).render(rec)
            except (KeyError, IndexError, TypeError) as e:  # a record older than its renderer: re-measure it
                print(f"measure: cannot render {topic} ({type(e).__name__}: {e}); re-measure it", file=sys.stderr)
                continue
            new = published.replace_blocks(new, topic, blocks)
        new = published.update_figures(new, recs)
        if new != text:
            page.write_text(new, encoding="utf-8")
            changed.append(page)
    return changed


# --- the command ----------------------------------------------------------------


def _default_engine() -> str:
    """The engine "auto" resolves to here (what the runs without --engine used)."""
    code = "from dsc_framework.simulation.native import resolve_engine; print(resolve_engine('auto')[0])"
    return run([PY, "-W", "ignore", "-c", code])[1].strip().splitlines()[-1]


def measure(part: str) -> None:
    """Measure one part and write its record."""
    topic = TOPIC.get(part, part)
    load = published.load_average()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"measure-{part}-") as tmp:
        figures = MEASURE[part](Path(tmp))
    if figures is None:  # the part's own script wrote its record
        print(f"measure: {part}: {time.perf_counter() - t0:.0f} s")
        return
    record = published.make_record(
        figures,
        command=f"python docs/measure.py --part {part} ({COMMANDS[part]})",
        engine=_default_engine(),
        script="measure",
        topic=topic,
        wall_s=round(time.perf_counter() - t0, 1),
    )
    record["meta"]["load_average"] = load
    figures.setdefault("load_average", load)  # in the figures too, so that a page can quote it
    published.write_record(topic, record)
    print(f"measure: {part}: {published.record_path(topic).relative_to(ROOT)} ({record['meta']['wall_s']} s)")


def other_scripts() -> list[Path]:
    """The scripts under docs/ that the records name, other than this one and the parts' own."""
    mine = {Path(__file__).resolve(), (DOCS / "adaptive_study.py").resolve(), (DOCS / "measure_compile.py").resolve()}
    named = {published.script_of(topic, rec).resolve() for topic, rec in published.records().items()}
    return sorted(p for p in named - mine if p.exists())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", help=f"comma-separated parts: {', '.join(PARTS)} (default: {', '.join(STABLE)})")
    parser.add_argument("--all", action="store_true", help="every part, then every other record's script")
    parser.add_argument("--render", action="store_true", help="measure nothing; rewrite the pages from the records")
    args = parser.parse_args(argv)
    parts: list[str] = []
    if not args.render:
        parts = list(PARTS) if args.all else (args.part.split(",") if args.part else list(STABLE))
    unknown = [p for p in parts if p not in MEASURE]
    if unknown:
        parser.error(f"unknown part(s) {unknown}; valid parts: {', '.join(PARTS)}")
    t0 = time.perf_counter()
    failed = []
    for part in parts:
        try:
            measure(part)
        except RuntimeError as e:  # one part failing leaves the others' records written
            failed.append(part)
            print(f"measure: {part} failed: {e}", file=sys.stderr)
    if args.all:
        for script in other_scripts():
            try:
                run([PY, str(script)])
                print(f"measure: ran {script.relative_to(ROOT)}")
            except RuntimeError as e:
                failed.append(script.name)
                print(f"measure: {script.name} failed: {e}", file=sys.stderr)
    for page in render_all():
        print(f"measure: rewrote {page.relative_to(ROOT)}")
    print(f"measure: done in {time.perf_counter() - t0:.0f} s" + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
