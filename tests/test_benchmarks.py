"""The benchmark suite's code (benchmarks/): the baselines compute what the
project computes (so the speed race is fair), the generated models are sound,
and the script runs in --quick mode. Speed itself is never asserted."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
if str(BENCH) not in sys.path:  # benchmarks/ is not an installed package
    sys.path.insert(0, str(BENCH))

import mujoco_baseline  # noqa: E402
import plain  # noqa: E402
import suite  # noqa: E402
from models import (  # noqa: E402
    planar_center,
    planar_dual_arm_urdf,
    sinusoidal_reference,
    spatial_center,
    spatial_dual_arm_urdf,
)

from dsc_framework import RobotModel, urdf_path  # noqa: E402
from dsc_framework.config import Scenario, SimulationSection, prepare, run  # noqa: E402
from dsc_framework.physics.grasp import FrictionGrasp  # noqa: E402

needs_mujoco = pytest.mark.skipif(
    not mujoco_baseline.available(), reason="the 'mujoco' package is not importable (pip install mujoco)"
)


def _max_errors(q: np.ndarray, q_ref: np.ndarray, t: np.ndarray) -> tuple[float, float | None]:
    e = np.abs(q - q_ref)
    held = t >= 2.0
    return float(e.max()), (float(e[held].max()) if held.any() else None)


def _assert_agree(project, baseline_q, baseline_q_ref, baseline_t) -> None:
    """Same tracking errors (within the suite's tolerance) and the same trajectory."""
    ep, ep_held = _max_errors(project.q, project.q_ref, project.t)
    eb, eb_held = _max_errors(baseline_q, baseline_q_ref, baseline_t)
    s = suite.FULL
    assert abs(eb - ep) <= max(s.rel_tol * ep, s.abs_tol)
    if ep_held is not None:
        assert eb_held is not None and abs(eb_held - ep_held) <= max(s.rel_tol * ep_held, s.abs_tol)
    # Both solve the same equations: the trajectories coincide to round-off
    # (measured: below 1e-10 rad at 2.5 s).
    assert np.max(np.abs(baseline_q - project.q)) < 1e-8


# ---------------------------------------------------------------------- the plain baseline
@pytest.mark.parametrize("duration", [0.5, 2.5])
@pytest.mark.parametrize("mode", ["actual", "reference"])
def test_plain_baseline_agrees_with_project(duration: float, mode: str) -> None:
    project = run(prepare(Scenario(simulation=SimulationSection(plant_load=mode, duration=duration))), "dsc")
    base = plain.PlainPaperSimulation(mode).run(duration)
    np.testing.assert_array_equal(base.t, project.t)
    np.testing.assert_allclose(base.q_ref, project.q_ref, atol=1e-12)  # per-tick IK = the tabulated reference
    _assert_agree(project, base.q, base.q_ref, base.t)
    if mode == "actual" and duration > 2.0:
        assert base.fixed_point_iterations > 1  # the grasp was solved by iteration


@pytest.mark.parametrize("a_load", [(3.0, 0.5), (-2.0, -1.5), (0.0, 0.0), (0.7, 4.0)])
def test_plain_tip_forces_are_eq_6_7_as_the_project_reads_them(a_load: tuple[float, float]) -> None:
    k = plain.PaperConstants()
    f1, f2 = plain.tip_forces(np.array(a_load), k)
    grasp = FrictionGrasp(frames=("arm1_tip", "arm2_tip"), mass=k.load_mass, mu=k.mu)
    forces = grasp.forces(np.array([*a_load, 0.0]))
    np.testing.assert_allclose(f1, forces.on_tips[0][:2], atol=1e-12)
    np.testing.assert_allclose(f2, forces.on_tips[1][:2], atol=1e-12)
    # Eq. 6-7: both normal forces positive, F2 - F1 = m x''.
    assert f1[0] > 0 and -f2[0] > 0
    assert -f2[0] - f1[0] == pytest.approx(k.load_mass * a_load[0])


def test_plain_reference_is_on_the_paper_paths() -> None:
    k = plain.PaperConstants()
    p, pd, a_load, grasp = plain.paper_reference(0.0, k)
    np.testing.assert_allclose(p, np.array(k.p_i))  # eq. 24 at t = 0
    np.testing.assert_allclose(pd, 0.0)
    assert not grasp
    p, _, a_load, grasp = plain.paper_reference(2.0, k)
    assert grasp
    np.testing.assert_allclose(p.mean(axis=0), k.c_i)  # eq. 25-26 at the grasp
    assert a_load[0] == pytest.approx(20.0 * (k.c_f[0] - k.c_i[0]))  # the acceleration jump of docs/paper.md#reference


def test_plain_rejects_unknown_load_mode() -> None:
    with pytest.raises(ValueError, match="load must be 'actual' or 'reference'"):
        plain.PlainPaperSimulation("exact")


# ---------------------------------------------------------------------- the MuJoCo baseline
@needs_mujoco
def test_mujoco_model_matches_the_project_robot(rng: np.random.Generator) -> None:
    import mujoco

    m = mujoco.MjModel.from_xml_string(mujoco_baseline.paper_mjcf())
    d = mujoco.MjData(m)
    robot = RobotModel.from_urdf(urdf_path())
    np.testing.assert_allclose(m.dof_damping, robot.damping)
    M = np.zeros((m.nv, m.nv))
    for _ in range(5):
        q, v = rng.uniform(-3, 3, 4), rng.uniform(-2, 2, 4)
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        np.testing.assert_allclose(M, robot.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(d.qfrc_bias, robot.nle(q, v), atol=1e-10)
        tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "arm1_tip")
        np.testing.assert_allclose(d.xipos[tip], robot.frame_position(q, "arm1_tip"), atol=1e-12)


@needs_mujoco
@pytest.mark.parametrize("duration", [0.5, 2.5])
def test_mujoco_baseline_agrees_with_project(duration: float) -> None:
    prepared = prepare(Scenario(simulation=SimulationSection(plant_load="reference", duration=duration)))
    project = run(prepared, "dsc")
    base = mujoco_baseline.MujocoPaperSimulation(prepared.reference).run()
    _assert_agree(project, base.q, base.q_ref, base.t)


def test_mujoco_baseline_explains_a_missing_package(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(mujoco_baseline, "mujoco", None)
    assert not mujoco_baseline.available()
    with pytest.raises(ImportError, match="pip install mujoco"):
        mujoco_baseline.MujocoPaperSimulation(prepare(Scenario(simulation=SimulationSection(duration=0.01))).reference)


# ---------------------------------------------------------------------- generated models
@pytest.mark.parametrize(
    ("urdf", "center", "nv"),
    [(planar_dual_arm_urdf(links=3), planar_center(3), 6), (spatial_dual_arm_urdf(dof=7), spatial_center(7), 14)],
)
def test_scaling_models_are_sound(urdf: str, center: np.ndarray, nv: int) -> None:
    robot = RobotModel.from_urdf(urdf)
    assert robot.nv == nv and center.shape == (nv,)
    M = robot.mass_matrix(center)
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    assert np.linalg.eigvalsh(M).min() > 0
    assert np.all(robot.damping > 0)
    for frame in ("arm1_tip", "arm2_tip"):
        J = robot.frame_jacobian(center, frame)[:3]
        assert np.linalg.matrix_rank(J) >= 2  # away from a singularity


def test_planar_model_follows_table_1_style() -> None:
    robot = RobotModel.from_urdf(planar_dual_arm_urdf(links=3, length=0.8))
    assert robot.frame_position(np.zeros(6), "arm1_tip") == pytest.approx([0.6 + 2.4, 0, 0])
    assert robot.frame_position(np.zeros(6), "arm2_tip") == pytest.approx([-0.6 + 2.4, 0, 0])
    np.testing.assert_allclose(robot.gravity_torque(planar_center(3)), 0.0, atol=1e-12)  # axes z: G = 0
    assert set(robot.link_masses().values()) == {1.5}


def test_sinusoidal_reference_has_exact_derivatives() -> None:
    ref = sinusoidal_reference(np.array([0.1, -0.2, 0.3]), 1.0, rate=1000.0)
    h = 1e-3
    np.testing.assert_allclose(np.gradient(ref.q, h, axis=0)[1:-1], ref.v[1:-1], atol=1e-5)
    np.testing.assert_allclose(np.gradient(ref.v, h, axis=0)[1:-1], ref.a[1:-1], atol=1e-4)
    assert ref.t[-1] == 1.0 and not ref.grasp.any()
    assert np.isnan(ref.tips).all() and np.isnan(ref.load).all()


# ---------------------------------------------------------------------- the suite and the script
def test_agreement_flags_a_baseline_that_tracks_differently() -> None:
    project = {"max_joint_error_rad": 0.01, "max_joint_error_grasp_rad": 0.005}
    close = {"max_joint_error_rad": 0.0115, "max_joint_error_grasp_rad": 0.0055}
    far = {"max_joint_error_rad": 0.02, "max_joint_error_grasp_rad": 0.005}
    assert suite.agreement("x", "actual", project, close, 0.0, suite.FULL)["ok"]
    bad = suite.agreement("x", "actual", project, far, 0.0, suite.FULL)
    assert not bad["ok"] and not bad["checks"]["max_joint_error_rad"]["ok"]


@pytest.mark.slow
def test_quick_run_writes_a_complete_report(tmp_path: Path, capsys: pytest.CaptureFixture[str], native_build) -> None:
    import run as bench

    out = tmp_path / "bench.json"
    assert bench.main(["--quick", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["ok"] and data["meta"]["quick"]
    for mode in ("actual", "reference"):
        for ctrl in ("dsc", "smc", "ctc"):
            row = data["paper"][mode]["controllers"][ctrl]
            assert row["wall_s"] > 0 and math.isclose(row["real_time_factor"], 2.1 / row["wall_s"])
        assert data["baselines"]["plain"][mode]["ratio_project_run"] > 0
    engines = suite.engines()
    has_native = native_build[0] is not None  # the compiled step builds where a C++ compiler is installed
    assert engines == (["native", "native_python_loop", "python"] if has_native else ["python"])
    for mode in ("actual", "reference"):
        assert list(data["paper"][mode]["engines"]) == engines
        assert data["paper"][mode]["engine"] == engines[0]
        if has_native:  # the engines coincide to round-off on every controller, and so do the two loops
            assert max(data["paper"][mode]["engine_difference_rad"].values()) < 1e-9
            assert max(data["paper"][mode]["loop_difference_rad"].values()) < 1e-12
            assert data["paper"][mode]["engines"]["native"]["dsc"]["loop"] == "compiled"
            assert data["paper"][mode]["engines"]["native_python_loop"]["dsc"]["loop"] == "python"
            ticks = data["ticks"][mode]
            assert ticks["compiled_plant_us"] > 0 and ticks["compiled_controller_us"] > 0
            assert ticks["compiled_plant_us"] + ticks["compiled_controller_us"] < ticks["compiled_tick_us"]
            assert ticks["python_plant_us"] > 0 and ticks["python_controller_us"] > 0
            assert data["baselines"]["plain"][mode]["speedup_native"] > 0
    for engine in engines:
        assert [r["nv"] for r in data["scaling"] if r["engine"] == engine] == [4, 6, 14]
    native_period = data["micro"]["native_period"]
    if has_native:
        assert {"actual", "reference", "no_grasp"} == set(native_period)
    else:
        assert native_period["skipped"] == native_build[1]  # the reason the build gave
    assert [r["duration_s"] for r in data["durations"]["runs"]] == list(suite.QUICK.durations)
    assert {"dsc", "smc", "ctc"} <= set(data["micro"]["controller_tick"])
    assert {"actual", "reference", "no_grasp"} <= set(data["micro"]["plant_evaluation"])
    assert {c["baseline"] for c in data["agreement"]} >= {"plain"}
    text = capsys.readouterr().out
    assert "Paper scenario" in text and "Agreement" in text


# ---------------------------------------------------------------------- the published record (docs/measure.py)
def _measure():
    """docs/measure.py, which records this suite as the topic "speed" and renders its blocks."""
    import importlib.util

    path = BENCH.parent / "docs" / "measure.py"
    spec = importlib.util.spec_from_file_location("docs_measure", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _fake_suite(speedup: float) -> dict:
    """The suite's sections that the speed blocks read, with made-up numbers."""
    row = {"wall_s": 0.04, "real_time_factor": 100.0, "tick_us": 9.5}
    engines = {v: {c: dict(row) for c in ("dsc", "smc")} for v in suite.VARIANTS}
    paper = {mode: {"engines": engines, "engine_difference_rad": {"dsc": 1e-15}} for mode in ("actual", "reference")}
    plain_actual = {"wall_s": 0.04 * speedup, "ratio_project_run": 1 / speedup, "speedup_native": speedup}
    plain_actual.update({"speedup_native_python_loop": speedup / 3, "target_speedup": 250.0})
    plain_actual["target_met"] = speedup >= 250.0
    ticks = {"actual": {k: 1.0 for k in suite.TICK_KEYS}, "reference": {k: 2.0 for k in suite.TICK_KEYS}}
    return {
        "paper": paper,
        "baselines": {"plain": {"actual": plain_actual}, "mujoco": {}},
        "agreement": [{"max_trajectory_difference_rad": 1e-14}],
        "scaling": [],
        "ticks": ticks,
    }


@pytest.mark.parametrize("speedup", [300.0, 120.0])
def test_speed_record_renders_the_loops_and_ticks(speedup: float) -> None:
    measure = _measure()
    blocks = measure.render_speed(measure.with_derived_speed(_fake_suite(speedup)))
    assert set(blocks) == {"paper_table", "baseline_table", "loops", "ticks"}
    assert '| plant load "actual" | 40 ms (100x real time) | 40 ms (100x real time) |' in blocks["loops"]
    met = "met" if speedup >= 250 else "not met"
    assert f"| {speedup:.1f}x faster | {speedup / 3:.1f}x faster | 250x: {met} |" in blocks["loops"]
    assert set(measure.TICK_ROWS) == set(suite.TICK_KEYS)
    assert blocks["ticks"].count("| 1.00 | 2.00 |") == len(suite.TICK_KEYS)


def test_speed_record_without_the_loops_renders_readme_tables_only() -> None:
    """A record of the suite before the compiled loop (two engines, no tick costs): README's blocks alone."""
    measure = _measure()
    rec = json.loads((BENCH.parent / "docs" / "records" / "speed.json").read_text())
    data = _fake_suite(300.0)
    for sec in data["paper"].values():
        sec["engines"] = {v: sec["engines"][v] for v in ("native", "python")}
    del data["ticks"]
    assert set(measure.render_speed(measure.with_derived_speed(data))) == {"paper_table", "baseline_table"}
    assert {"paper_table", "baseline_table"} <= set(measure.render(rec))
