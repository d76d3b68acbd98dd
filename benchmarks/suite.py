r"""The benchmark suite's measurements. Each section returns plain data
(dicts of numbers) for the JSON report; :mod:`report` formats it, ``run.py``
is the command line.

Sections
--------
* :func:`paper_and_baselines` — the whole paper scenario per controller and
  plant load mode (wall time, real-time factor, best of N), raced in the same
  loop, repeat by repeat, against the plain Pinocchio loop (:mod:`plain`) and
  MuJoCo (:mod:`mujoco_baseline`), with the tracking-error agreement check.
* :func:`tick_costs` — what one tick of the paper's DSC run costs [us]: the
  compiled loop and the Python loop on the native plant, the plant's period
  and the Python controller's calls replayed on the run's states.
* :func:`micro` — one controller tick and one plant evaluation [us].
* :func:`scaling` — cost per simulated second for 4, 6 and 14 DOF (DSC on a
  joint-space sinusoid).
* :func:`durations` — cost per simulated second for growing durations of the
  paper scenario, with the marginal cost between durations (linear growth).

Only the project's public API is used (``prepare``, ``run``, ``Plant``,
``simulate``, ``RobotModel``, ``make_controller``, the result's arrays).
"""

from __future__ import annotations

import dataclasses
import gc
import math
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import mujoco_baseline
import numpy as np
from models import planar_center, planar_dual_arm_urdf, sinusoidal_reference, spatial_center, spatial_dual_arm_urdf
from plain import PlainPaperSimulation

from dsc_framework import RobotModel, urdf_path
from dsc_framework.config import Prepared, Scenario, SimulationSection, prepare, run
from dsc_framework.control import make_controller
from dsc_framework.physics.disturbance import make_disturbance
from dsc_framework.simulation import Plant, simulate
from dsc_framework.simulation.native import NativeStepper, NativeUnavailable
from dsc_framework.simulation.native import load as load_native
from dsc_framework.simulation.stepper import RunTables

__all__ = ["Settings", "FULL", "QUICK", "paper_and_baselines", "micro", "scaling", "durations", "agreement"]

CONTROLLERS = ("dsc", "smc", "ctc")


#: The project's variants raced, by name: ``run()``'s keywords. "native" is the
#: default (the native engine; for the built-in controllers the compiled loop),
#: "native_python_loop" the native plant under the Python tick loop (what a
#: user's controller gets), "python" the pure-Python engine.
VARIANTS: dict[str, dict[str, str]] = {
    "native": {"engine": "native"},
    "native_python_loop": {"engine": "native", "loop": "python"},
    "python": {"engine": "python"},
}
#: The paper's DSC run with the compiled loop against the peers, measured side by
#: side (the project's aims): at least this many times faster than the naive loop
#: on "actual" and than the MuJoCo peer on "reference".
TARGETS = {("plain", "actual"): 250.0, ("mujoco", "reference"): 15.0}


def engines() -> list[str]:
    """The variants to race (:data:`VARIANTS`): the native ones first (the
    default first), then the pure-Python loop; only "python" if the native
    module cannot be built here."""
    try:
        load_native()
    except NativeUnavailable:
        return ["python"]
    return list(VARIANTS)


LOAD_MODES = ("actual", "reference")
#: The plant load modes of the project's paper runs: the baselines' two, and the
#: contact plant with the paper's squeeze (safety 1: the load slips and drops)
#: and held (safety 1.5: the contacts act all through the 2 s of the grasp).
PROJECT_MODES: dict[str, dict[str, Any]] = {
    "actual": {"simulation": {"plant_load": "actual"}},
    "reference": {"simulation": {"plant_load": "reference"}},
    "contact": {"simulation": {"plant_load": "contact"}},
    "contact_held": {"simulation": {"plant_load": "contact"}, "load": {"safety": 1.5}},
}
#: The grasp begins at 2 s (docs/paper.md, C6); durations up to it are all approach.
T_GRASP = 2.0


@dataclass(frozen=True)
class Settings:
    """How much to measure.

    Attributes:
        repeats: repeats of every whole run (best of them is reported).
        paper_duration: [s] the paper scenario's duration (4 s = the paper).
        durations: [s] the paper scenario durations of the linear-growth check.
        scaling_duration: [s] simulated time of each scaling run.
        micro_calls: calls per timing loop of the micro benchmarks.
        micro_repeats: timing loops per micro benchmark (the median is reported).
        rel_tol: agreement tolerance, relative to the project's max joint error.
        abs_tol: [rad] agreement tolerance, absolute (the larger of the two counts).
    """

    repeats: int = 3
    paper_duration: float = 4.0
    durations: tuple[float, ...] = (1.0, 2.0, 4.0, 8.0, 16.0)
    scaling_duration: float = 4.0
    micro_calls: int = 2000
    micro_repeats: int = 7
    rel_tol: float = 0.2
    abs_tol: float = 1e-3


FULL = Settings()
#: A few seconds: the grasp still begins (2.1 s), one repeat, short sweeps.
QUICK = Settings(
    repeats=1, paper_duration=2.1, durations=(0.25, 0.5, 1.0), scaling_duration=0.25, micro_calls=200, micro_repeats=3
)


def _timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    """(wall time [s], result) of one call, after a garbage collection."""
    gc.collect()
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _best(walls: list[float]) -> dict[str, Any]:
    return {"wall_s": min(walls), "walls_s": walls}


# ---------------------------------------------------------------------- agreement
def _errors(q: np.ndarray, q_ref: np.ndarray, t: np.ndarray) -> dict[str, Any]:
    """Max joint tracking errors [rad]: overall, per joint, and while the load is held."""
    e = np.abs(q - q_ref)
    held = t >= T_GRASP
    return {
        "max_joint_error_rad": float(e.max()),
        "max_joint_error_per_joint_rad": e.max(axis=0).tolist(),
        "max_joint_error_grasp_rad": float(e[held].max()) if held.any() else None,
    }


def agreement(
    name: str, mode: str, project: dict[str, Any], baseline: dict[str, Any], dq: float, s: Settings
) -> dict[str, Any]:
    """Compare a baseline's tracking errors with the project's: they agree when
    |e_baseline - e_project| <= max(rel_tol e_project, abs_tol), for the max joint
    error over the run and over the grasp phase."""
    checks = {}
    for key in ("max_joint_error_rad", "max_joint_error_grasp_rad"):
        ep, eb = project[key], baseline[key]
        if ep is None or eb is None:
            continue
        tol = max(s.rel_tol * ep, s.abs_tol)
        checks[key] = {
            "project": ep,
            "baseline": eb,
            "difference": abs(eb - ep),
            "tolerance": tol,
            "ok": abs(eb - ep) <= tol,
        }
    return {
        "baseline": name,
        "plant_load": mode,
        "checks": checks,
        "max_trajectory_difference_rad": dq,
        "ok": all(c["ok"] for c in checks.values()),
    }


# ---------------------------------------------------------------------- paper scenario + baselines
def paper_and_baselines(s: Settings, log: Callable[[str], None] = print) -> dict[str, Any]:
    """The paper scenario for every controller and load mode, and the baselines,
    interleaved repeat by repeat so that all see the same machine state."""
    prepared: dict[str, Prepared] = {}
    prepare_s: dict[str, float] = {}
    for mode, options in PROJECT_MODES.items():
        scn = Scenario().with_options(**options)
        scn = scn.with_options(simulation={**options["simulation"], "duration": s.paper_duration})
        wall, prepared[mode] = _timed(lambda scn=scn: prepare(scn))
        prepare_s[mode] = wall
    plain_sims = {mode: PlainPaperSimulation(mode) for mode in LOAD_MODES}
    have_mujoco = mujoco_baseline.available()
    mj = mujoco_baseline.MujocoPaperSimulation(prepared["reference"].reference) if have_mujoco else None

    walls: dict[tuple[str, ...], list[float]] = {}
    last: dict[tuple[str, ...], Any] = {}
    loops: dict[tuple[str, ...], list[float]] = {}
    engine_names = engines()
    for rep in range(s.repeats):
        log(f"  paper scenario, repeat {rep + 1}/{s.repeats}")
        for mode in PROJECT_MODES:
            for engine in engine_names:
                for ctrl in CONTROLLERS:
                    wall, res = _timed(
                        lambda mode=mode, ctrl=ctrl, engine=engine: run(prepared[mode], ctrl, **VARIANTS[engine])
                    )
                    walls.setdefault(("project", engine, mode, ctrl), []).append(wall)
                    loops.setdefault((engine, mode, ctrl), []).append(float(res.meta["wall_time_s"]))
                    last[("project", engine, mode, ctrl)] = res
            if mode not in LOAD_MODES:
                continue
            wall, res = _timed(lambda mode=mode: plain_sims[mode].run(s.paper_duration))
            walls.setdefault(("plain", mode), []).append(wall)
            last[("plain", mode)] = res
        if mj is not None:
            wall, res = _timed(mj.run)
            walls.setdefault(("mujoco", "reference"), []).append(wall)
            last[("mujoco", "reference")] = res

    paper: dict[str, Any] = {}
    main = engine_names[0]  # the default engine: the project's figures and ratios
    for mode in PROJECT_MODES:
        by_engine: dict[str, Any] = {}
        for engine in engine_names:
            rows = {}
            for ctrl in CONTROLLERS:
                res = last[("project", engine, mode, ctrl)]
                best = _best(walls[("project", engine, mode, ctrl)])
                loop_wall = min(loops[(engine, mode, ctrl)])
                rows[ctrl] = {
                    **best,
                    "real_time_factor": s.paper_duration / best["wall_s"],
                    "loop_wall_s": loop_wall,
                    "loop": res.meta["loop"],
                    "tick_us": loop_wall / (res.t.size - 1) * 1e6,
                    **_errors(res.q, res.q_ref, res.t),
                }
            by_engine[engine] = rows
        diffs, loop_diffs = {}, {}
        if len(engine_names) > 1:  # the engines solve the same equations: their trajectories coincide
            for ctrl in CONTROLLERS:
                a, b = last[("project", "native", mode, ctrl)], last[("project", "python", mode, ctrl)]
                diffs[ctrl] = float(np.max(np.abs(a.q - b.q)))
                c = last[("project", "native_python_loop", mode, ctrl)]
                loop_diffs[ctrl] = float(np.max(np.abs(a.q - c.q)))  # the same run, the ticks in either loop
        paper[mode] = {
            "prepare_s": prepare_s[mode],
            "engine": main,
            "controllers": by_engine[main],
            "engines": by_engine,
            "engine_difference_rad": diffs,
            "loop_difference_rad": loop_diffs,
        }
    for key in list(last):
        if key[0] == "project" and key[1] == main:
            last[("project", *key[2:])] = last[key]

    baselines: dict[str, Any] = {"plain": {}, "mujoco": {}}
    checks = []
    for mode in LOAD_MODES:
        proj = paper[mode]["controllers"]["dsc"]
        res = last[("plain", mode)]
        best = _best(walls[("plain", mode)])
        errs = _errors(res.q, res.q_ref, res.t)
        dq = float(np.max(np.abs(res.q - last[("project", mode, "dsc")].q)))
        baselines["plain"][mode] = {
            **best,
            "real_time_factor": s.paper_duration / best["wall_s"],
            "ratio_project_run": proj["wall_s"] / best["wall_s"],
            "ratio_python_engine_run": paper[mode]["engines"]["python"]["dsc"]["wall_s"] / best["wall_s"],
            "ratio_project_prepare_and_run": (proj["wall_s"] + prepare_s[mode]) / best["wall_s"],
            **_speedups(paper[mode]["engines"], best["wall_s"], ("plain", mode)),
            "fixed_point_iterations_mean": res.fixed_point_iterations,
            **errs,
        }
        checks.append(agreement("plain", mode, proj, errs, dq, s))
    if mj is not None:
        proj = paper["reference"]["controllers"]["dsc"]
        res = last[("mujoco", "reference")]
        best = _best(walls[("mujoco", "reference")])
        errs = _errors(res.q, res.q_ref, res.t)
        dq = float(np.max(np.abs(res.q - last[("project", "reference", "dsc")].q)))
        baselines["mujoco"]["reference"] = {
            **best,
            "real_time_factor": s.paper_duration / best["wall_s"],
            "ratio_project_run": proj["wall_s"] / best["wall_s"],
            "ratio_python_engine_run": paper["reference"]["engines"]["python"]["dsc"]["wall_s"] / best["wall_s"],
            **_speedups(paper["reference"]["engines"], best["wall_s"], ("mujoco", "reference")),
            "mujoco_version": mujoco_baseline.mujoco.__version__,
            **errs,
        }
        checks.append(agreement("mujoco", "reference", proj, errs, dq, s))
    else:
        baselines["mujoco"] = {"skipped": "the 'mujoco' package is not importable (pip install mujoco)"}
    return {"paper": paper, "baselines": baselines, "agreement": checks}


def _speedups(by_engine: dict[str, Any], baseline_wall: float, peer: tuple[str, str]) -> dict[str, Any]:
    """How many times faster than the baseline the paper's DSC run is, per
    variant (baseline wall / project wall), and whether the default meets its target."""
    out: dict[str, Any] = {
        f"speedup_{engine}": baseline_wall / rows["dsc"]["wall_s"] for engine, rows in by_engine.items()
    }
    target = TARGETS.get(peer)
    if target is not None and "speedup_native" in out:
        out["target_speedup"] = target
        out["target_met"] = out["speedup_native"] >= target
    return out


# ---------------------------------------------------------------------- the cost of one tick
#: The figures of :func:`tick_costs` per plant load mode [us] (besides its ``ticks``).
TICK_KEYS = (
    "compiled_tick_us",
    "compiled_controller_us",
    "compiled_plant_us",
    "compiled_loop_overhead_us",
    "python_loop_tick_us",
    "python_controller_us",
    "python_plant_us",
    "python_loop_overhead_us",
)


def tick_costs(s: Settings, log: Callable[[str], None] = print) -> dict[str, Any]:
    """What one tick of the paper's DSC run costs [us], per plant load mode
    ("actual", "reference"), each the best of ``max(repeats, 5)``:

    * the compiled loop: its wall time per tick (``meta["wall_time_s"]``), and
      of it the time in the controller's law and in the plant, as the loop
      measures them (``meta["loop_timings"]``); the rest is the loop's own;
    * the Python loop on the same native plant (what a user's controller gets,
      and what the built-in ones ran before the compiled loop): its wall time
      per tick; the plant's periods called from Python as it calls them,
      replayed with the run's torques (``NativeStepper.advance``); the Python
      controller's calls of a tick replayed on the run's states
      (``outer_law``, the compiled inverse dynamics, ``advance``,
      ``lyapunov``); the rest is the loop's own overhead.
    """
    try:
        module = load_native()
    except NativeUnavailable as exc:
        return {"skipped": str(exc)}
    out: dict[str, Any] = {}
    for mode in LOAD_MODES:
        log(f"  tick costs, {mode}")
        p = prepare(Scenario(simulation=SimulationSection(plant_load=mode, duration=s.paper_duration)))
        walls: dict[str, list[float]] = {k: [] for k in ("python_loop", "plant", "controller")}
        compiled: list[tuple[float, float, float]] = []
        res = None
        for _ in range(max(s.repeats, 5)):
            gc.collect()
            res = run(p, "dsc", **VARIANTS["native"])
            timings = res.meta["loop_timings"]
            compiled.append((float(res.meta["wall_time_s"]), timings["controller_s"], timings["plant_s"]))
            gc.collect()
            res = run(p, "dsc", **VARIANTS["native_python_loop"])
            walls["python_loop"].append(float(res.meta["wall_time_s"]))
            walls["plant"].append(_replay_plant(p, res, module))
            walls["controller"].append(_replay_controller(p, res, module))
        assert res is not None
        ticks = res.t.size - 1
        us = 1e6 / ticks
        wall, law, plant = min(compiled)  # the least disturbed compiled run, its parts
        per = {k: min(v) * us for k, v in walls.items()}
        row = {
            "ticks": ticks,
            "compiled_tick_us": wall * us,
            "compiled_controller_us": law * us,
            "compiled_plant_us": plant * us,
            "compiled_loop_overhead_us": (wall - law - plant) * us,
            "python_loop_tick_us": per["python_loop"],
            "python_controller_us": per["controller"],
            "python_plant_us": per["plant"],
            "python_loop_overhead_us": per["python_loop"] - per["plant"] - per["controller"],
        }
        assert set(row) == {"ticks", *TICK_KEYS}
        out[mode] = row
    return out


def _replay_plant(p: Prepared, res: Any, module: Any) -> float:
    """Wall time [s] of the run's plant periods alone, stepped from Python with its torques."""
    from dsc_framework.config.build import build_disturbance

    plant = Plant(p.model, p.grasp, build_disturbance(p.scenario, p.model), p.scenario.simulation.plant_load)
    stepper = NativeStepper(plant, module)
    tables = _tables_like(p, res)
    stepper.reset(res.q[0], res.v[0], tables)
    torques = [np.ascontiguousarray(u) for u in res.tau]
    advance = stepper.advance
    t0 = time.perf_counter()
    for k, u in enumerate(torques):
        advance(k, u)
    wall = time.perf_counter() - t0
    stepper.close()
    return wall


def _tables_like(p: Prepared, res: Any) -> RunTables:
    """Plant tables for replaying a run: its grasp flags and forces, and the tick's
    disturbance held over the period's RK4 stages (the cost does not depend on it)."""
    N = res.t.size
    H = np.diff(res.t)
    grasp = p.grasp
    held = np.asarray(res.grasp_active, dtype=float)
    ref = np.zeros((N, 2, 3))
    if p.scenario.simulation.plant_load == "reference":
        ref[held > 0] = grasp.forces_table(p.reference.load_acc[held > 0]).on_tips
    W = np.repeat(res.disturbance[:-1, None, :], 3, axis=1)  # the tick's disturbance at its three stage times
    return RunTables(
        W=np.ascontiguousarray(W), W_last=np.ascontiguousarray(res.disturbance[-1]), H=H, held=held,
        ref_forces=ref, ref_use=np.zeros((N, 2)), tool_frames=[p.model.frame_id(f) for f in grasp.frames],
        substeps=1, hat_forces=np.zeros((N, 2, 3)), hat_held=np.zeros(N),
    )  # fmt: skip


def _replay_controller(p: Prepared, res: Any, module: Any) -> float:
    """Wall time [s] of the Python DSC's calls over the run's states: the outer
    law, the compiled inverse dynamics with the expected load forces, advance, lyapunov."""
    from dsc_framework.simulation.native import NativeInverseDynamics
    from dsc_framework.simulation.stepper import Records

    ctrl = make_controller("dsc", p.model.copy(), 1.0 / p.scenario.simulation.control_rate)
    ctrl.reset()
    grasp = p.grasp
    fids = tuple(ctrl.model.frame_id(f) for f in grasp.frames)
    N = res.t.size
    held = np.asarray(res.grasp_active, dtype=bool)
    hat = np.zeros((N, 2, 3))
    hat[held] = grasp.forces_table(p.reference.load_acc[held]).on_tips
    tables = dataclasses.replace(_tables_like(p, res), hat_forces=hat, hat_held=held.astype(float))
    records = Records.start(res.q[0], res.v[0], tables)
    idyn = NativeInverseDynamics(ctrl.model, fids, module)  # type: ignore[arg-type]
    idyn.bind(tables, records)
    rows = [
        tuple(np.ascontiguousarray(x[k]) for x in (res.q, res.v, res.q_ref, res.v_ref, res.a_ref)) for k in range(N)
    ]
    outer, torque, advance, lyapunov = ctrl.outer_law, idyn.torque, ctrl.advance, ctrl.lyapunov
    t0 = time.perf_counter()
    for k, (q, v, qr, vr, ar) in enumerate(rows):
        torque(k, q, v, outer(q, v, qr, vr, ar))
        advance(q, v, qr, vr, ar)
        lyapunov()
    wall = time.perf_counter() - t0
    idyn.close()
    return wall


# ---------------------------------------------------------------------- micro benchmarks
def _per_call_us(fn: Callable[[], Any], calls: int, repeats: int) -> dict[str, float]:
    """Median (and min) over ``repeats`` loops of the time per call [us]."""
    fn()  # warm up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        times.append((time.perf_counter() - t0) / calls * 1e6)
    return {"median_us": statistics.median(times), "min_us": min(times)}


def micro(s: Settings, prepared: Prepared | None = None) -> dict[str, Any]:
    """One controller tick (``controller.torque`` with the expected wrenches) and
    one plant evaluation (``plant.acceleration`` with the grasp active), at the
    paper scenario's state 2.1 s in (the load held), in [us]."""
    p = prepared or prepare(Scenario(simulation=SimulationSection(duration=2.2, plant_load="actual")))
    ref, grasp, model = p.reference, p.grasp, p.model
    k = min(int(round(2.1 * p.scenario.simulation.control_rate)), ref.t.size - 1)
    t = float(ref.t[k])
    q, v = ref.q[k] + 0.01, ref.v[k] + 0.05  # a little off the reference
    a_load = ref.load_acc[k]
    wrenches = grasp.wrenches(grasp.forces(a_load))
    dt = 1.0 / p.scenario.simulation.control_rate
    n, r = s.micro_calls, s.micro_repeats
    out: dict[str, Any] = {"state_time_s": t, "controller_tick": {}, "plant_evaluation": {}, "baselines": {}}
    items = model.wrench_items(wrenches)
    for name in CONTROLLERS:
        ctrl = make_controller(name, model, dt)
        ctrl.reset()
        # The loop's entry (validated inputs, wrenches as frame-id items) and the checked public call.
        out["controller_tick"][name] = _per_call_us(
            lambda ctrl=ctrl: ctrl.torque_unchecked(q, v, ref.q[k], ref.v[k], ref.a[k], items), n, r
        )
        out["controller_tick"][f"{name} (checked torque())"] = _per_call_us(
            lambda ctrl=ctrl: ctrl.torque(q, v, ref.q[k], ref.v[k], ref.a[k], wrenches), n, r
        )
    tau = make_controller("dsc", model, dt).torque(q, v, ref.q[k], ref.v[k], ref.a[k], wrenches)
    disturbance = make_disturbance("multisine", model.nv)
    w_t = disturbance(t)
    for mode in LOAD_MODES:
        plant = Plant(model, grasp, disturbance, mode)
        # The loop's entry (disturbance tabulated, reference forces once per tick) and the checked call.
        rf = grasp.forces(a_load).on_tips6 if mode == "reference" else None
        out["plant_evaluation"][mode] = _per_call_us(
            lambda plant=plant, rf=rf: plant.acceleration_unchecked(q, v, tau - w_t, True, rf), n, r
        )
        out["plant_evaluation"][f"{mode} (checked acceleration())"] = _per_call_us(
            lambda plant=plant: plant.acceleration(t, q, v, tau, True, a_load), n, r
        )
    free = Plant(model, grasp, disturbance, "actual")
    out["plant_evaluation"]["no_grasp"] = _per_call_us(lambda: free.acceleration(t, q, v, tau, False), n, r)
    out["native_period"] = native_period(p, q, v, tau, k, n, r)

    # The baselines' plant evaluations at the same state.
    plain_eval = {}
    for mode in LOAD_MODES:
        sim = PlainPaperSimulation(mode)

        def evaluate(sim: PlainPaperSimulation = sim) -> Any:
            sim.warm_start = None  # cold start from the reference load acceleration (no warm start)
            return sim.acceleration(t, q, v, tau, True, a_load[:2])

        plain_eval[mode] = _per_call_us(evaluate, n, r)
    sim = PlainPaperSimulation("actual")
    sim.iterations = sim.evaluations = 0
    sim.acceleration(t, q, v, tau, True, a_load[:2])
    plain_eval["actual"]["fixed_point_iterations"] = sim.iterations
    out["baselines"]["plain_plant_evaluation"] = plain_eval
    if mujoco_baseline.available():
        mjb = mujoco_baseline.MujocoPaperSimulation(ref)
        mjm, mjd = mjb.m, mjb.d
        mjd.qpos[:], mjd.qvel[:], mjd.qfrc_applied[:] = q, v, tau
        mod = mujoco_baseline.mujoco
        out["baselines"]["mujoco_forward"] = _per_call_us(lambda: mod.mj_forward(mjm, mjd), n, r)

        def step() -> None:
            mjd.qpos[:], mjd.qvel[:] = q, v
            mod.mj_step(mjm, mjd)

        out["baselines"]["mujoco_rk4_step"] = _per_call_us(step, n, r)
    return out


def native_period(p: Prepared, q: np.ndarray, v: np.ndarray, tau: np.ndarray, k: int, n: int, r: int) -> dict[str, Any]:
    """One call of the compiled plant step — a whole control period: the tool
    frames recorded, four plant evaluations and the RK4 update — at the state
    of :func:`micro`, per load mode and without the load [us]."""
    try:
        module = load_native()
    except NativeUnavailable as exc:
        return {"skipped": str(exc)}
    out: dict[str, Any] = {}
    grasp, model = p.grasp, p.model
    fids = [model.frame_id(f) for f in grasp.frames]
    for label, mode, held in (
        ("actual", "actual", True),
        ("reference", "reference", True),
        ("no_grasp", "actual", False),
    ):
        plant = Plant(model, grasp, None, mode)
        stepper = NativeStepper(plant, module)
        ref = np.zeros((2, 2, 3))
        if mode == "reference":
            ref[:] = grasp.forces(p.reference.load_acc[k]).on_tips
        tables = RunTables(
            W=np.zeros((1, 3, model.nv)), W_last=np.zeros(model.nv), H=np.array([1e-3]),
            held=np.array([float(held), float(held)]), ref_forces=ref, ref_use=np.zeros((2, 2)),
            tool_frames=fids, substeps=1, hat_forces=np.zeros((2, 2, 3)), hat_held=np.zeros(2),
        )  # fmt: skip
        stepper.reset(q, v, tables)
        u = np.ascontiguousarray(tau, dtype=float)
        out[label] = _per_call_us(lambda stepper=stepper, u=u: stepper.advance(0, u), n, r)
        stepper.close()
    return out


# ---------------------------------------------------------------------- scaling with the model size
def scaling_models() -> list[tuple[str, RobotModel, np.ndarray]]:
    """(name, model, centre configuration) of the 4-, 6- and 14-DOF robots."""
    return [
        ("paper 4-DOF (2 x 2 planar)", RobotModel.from_urdf(urdf_path()), planar_center(2)),
        ("6-DOF (2 x 3 planar)", RobotModel.from_urdf(planar_dual_arm_urdf(links=3)), planar_center(3)),
        ("14-DOF (2 x 7 spatial)", RobotModel.from_urdf(spatial_dual_arm_urdf(dof=7)), spatial_center(7)),
    ]


def scaling(s: Settings) -> list[dict[str, Any]]:
    """DSC on a joint-space sinusoidal reference, plant without load or disturbance:
    cost per simulated second [s/s] and per tick [us], best of ``repeats``, per engine."""
    rows = []
    for engine in engines():
        rows += _scaling(s, engine)
    return rows


def _scaling(s: Settings, engine: str) -> list[dict[str, Any]]:
    rows = []
    for name, model, center in scaling_models():
        ref = sinusoidal_reference(center, s.scaling_duration)
        walls, res = [], None
        for _ in range(s.repeats):
            wall, res = _timed(
                lambda model=model, ref=ref: simulate(
                    Plant(model),
                    make_controller("dsc", model, 1e-3),
                    ref,
                    ref.q[0],
                    ref.v[0],
                    tool_frames=["arm1_tip", "arm2_tip"],
                    **VARIANTS[engine],  # type: ignore[arg-type]
                )
            )
            walls.append(wall)
        assert res is not None
        best = min(walls)
        rows.append(
            {
                "model": name,
                "engine": engine,
                "nv": model.nv,
                "duration_s": s.scaling_duration,
                "wall_s": best,
                "walls_s": walls,
                "cost_per_simulated_s": best / s.scaling_duration,
                "tick_us": best / (ref.t.size - 1) * 1e6,
                "max_joint_error_rad": float(np.max(np.abs(res.q - res.q_ref))),
            }
        )
    base = rows[0]["cost_per_simulated_s"]
    for row in rows:
        row["relative_to_4dof"] = row["cost_per_simulated_s"] / base
    return rows


# ---------------------------------------------------------------------- growth with the duration
def _phase(t0: float, t1: float) -> str:
    if t1 <= T_GRASP:
        return "approach"
    if t0 >= T_GRASP:
        return "transport"
    return "mixed"


def durations(s: Settings, spread_limit: float = 1.3) -> dict[str, Any]:
    """The paper scenario (DSC, "actual" load) for each of ``s.durations``: wall time
    and cost per simulated second; the marginal cost between consecutive durations
    by phase. Growth is linear when, within each phase (approach: no load;
    transport: the grasp solved at every evaluation, costlier), the marginal costs
    agree to ``spread_limit`` (max / min)."""
    runs = []
    for T in s.durations:
        p = prepare(Scenario(simulation=SimulationSection(duration=T, plant_load="actual")))
        walls = [_timed(lambda p=p: run(p, "dsc"))[0] for _ in range(s.repeats)]
        best = min(walls)
        runs.append({"duration_s": T, "wall_s": best, "walls_s": walls, "cost_per_simulated_s": best / T})
    marginal = []
    for a, b in zip(runs, runs[1:], strict=False):
        span = b["duration_s"] - a["duration_s"]
        marginal.append(
            {
                "from_s": a["duration_s"],
                "to_s": b["duration_s"],
                "phase": _phase(a["duration_s"], b["duration_s"]),
                "cost_per_simulated_s": (b["wall_s"] - a["wall_s"]) / span,
            }
        )
    spreads = {}
    for phase in ("approach", "transport"):
        costs = [m["cost_per_simulated_s"] for m in marginal if m["phase"] == phase]
        if len(costs) >= 2:
            spreads[phase] = max(costs) / min(costs) if min(costs) > 0 else math.inf
    return {
        "engine": engines()[0],
        "runs": runs,
        "marginal": marginal,
        "spread_by_phase": spreads,
        "spread_limit": spread_limit,
        "linear": all(x <= spread_limit for x in spreads.values()),
    }


def settings_dict(s: Settings) -> dict[str, Any]:
    d = asdict(s)
    d["durations"] = list(s.durations)
    return d
