"""Scenarios for any robot: the paper through the generic task-space path,
convergence of every controller on every robot the examples use, joint-space
references, continuous joints, torque limits, limit warnings, and bad input
refused with the file and line."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from urdfs import MASSLESS_LINK_URDF, SPATIAL_3DOF_URDF

from dsc_framework import ConfigError
from dsc_framework.config import (
    DisturbanceSection,
    ReferenceLimitWarning,
    Scenario,
    SimulationSection,
    build_robot,
    load_scenario,
    prepare,
    run,
)
from dsc_framework.errors import SettingError
from dsc_framework.model.robots import has_example_robot_data
from dsc_framework.verify.checks import run_identity_checks

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
needs_erd = pytest.mark.skipif(
    not has_example_robot_data(),
    reason="example-robot-data is not installed (optional: pip install 'dsc_framework[robots]')",
)
UNDISTURBED = {"kind": "none"}


def write(tmp_path: Path, text: str, name: str = "scn.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# ---------------------------------------------------------------------- the paper, generically
def test_the_paper_through_the_generic_path_is_the_built_in_scenario() -> None:
    built_in = prepare(Scenario(simulation=SimulationSection(duration=2.5)))
    generic = prepare(load_scenario(EXAMPLES / "paper_as_task.toml").with_options(simulation={"duration": 2.5}))
    for key in ("t", "q", "v", "a", "tips", "load", "load_acc", "grasp"):
        np.testing.assert_array_equal(getattr(built_in.reference, key), getattr(generic.reference, key), err_msg=key)
    assert generic.grasp is not None and built_in.grasp is not None
    assert generic.grasp.normal.tolist() == [1.0, 0.0, 0.0] and generic.grasp.size == built_in.grasp.size
    for name in ("dsc", "smc", "ctc"):
        a, b = run(built_in, name), run(generic, name)
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.tau, b.tau)
        np.testing.assert_array_equal(a.contact_forces, b.contact_forces)


# ---------------------------------------------------------------------- convergence
# Bounds: twice the errors measured without disturbance (max over the run and
# over the joints [rad] / the tool frames [m]; "final" at the last tick, after
# the reference has come to rest). Measured (max joint, final joint):
#   paper 4 s:       dsc 4.3e-3, 1.8e-15; smc 6.8e-4, 5.0e-4 (sign function); ctc 5.4e-4, 3.1e-15
#   planar 3-link:   dsc 1.3e-3, 4.7e-7;  smc 1.5e-4, 3.9e-6;  ctc 1.2e-3, 3.2e-7    (3.5 s)
#   Panda circle:    dsc 9.8e-4, 3.6e-15; smc 4.2e-6, 2.2e-9;  ctc 2.4e-5, 4.0e-15   (2.5 s)
#   dual UR5 box:    dsc 5.6e-4, 8.1e-15; smc 3.4e-6, 2.4e-8;  ctc 2.9e-5, 2.5e-13   (2.5 s)
BOUNDS = {
    ("paper", "dsc"): (9e-3, 1e-9, 6e-3),
    ("paper", "smc"): (1.5e-3, 1e-3, 2.5e-3),
    ("paper", "ctc"): (1.1e-3, 1e-9, 1.5e-3),
    ("planar_3link", "dsc"): (2.6e-3, 1e-6, 1e-3),
    ("planar_3link", "smc"): (3e-4, 1e-5, 1.1e-4),
    ("planar_3link", "ctc"): (2.4e-3, 1e-6, 7e-4),
    ("panda_circle", "dsc"): (2e-3, 1e-8, 8e-4),
    ("panda_circle", "smc"): (1e-5, 1e-7, 3e-6),
    ("panda_circle", "ctc"): (5e-5, 1e-8, 1.2e-5),
    ("dual_ur5_box", "dsc"): (1.2e-3, 1e-8, 5e-4),
    ("dual_ur5_box", "smc"): (7e-6, 1e-6, 4e-6),
    ("dual_ur5_box", "ctc"): (6e-5, 1e-8, 3e-5),
}
DURATIONS = {"paper": 4.0, "planar_3link": 3.5, "panda_circle": 2.5, "dual_ur5_box": 2.5}
_PREPARED: dict[str, object] = {}


def _prepared(case: str):  # one preparation per case for all controllers
    """The case's scenario undisturbed, on the closed-form load ("actual": the
    load's forces as the grasp plans them), so that the bounds measure the
    controllers; the contact plant has its own tests (tests/physics, tests/simulation)."""
    if case not in _PREPARED:
        scn = Scenario() if case == "paper" else load_scenario(EXAMPLES / f"{case}.toml")
        _PREPARED[case] = prepare(
            scn.with_options(
                simulation={"duration": DURATIONS[case], "plant_load": "actual"},
                disturbance=DisturbanceSection.from_dict(UNDISTURBED),
            )
        )
    return _PREPARED[case]


@pytest.mark.parametrize(
    "case, controller",
    [
        pytest.param(case, ctrl, marks=[needs_erd] if case in ("panda_circle", "dual_ur5_box") else [])
        for case in DURATIONS
        for ctrl in ("dsc", "smc", "ctc")
    ],
)
def test_every_controller_converges_on_every_robot(case: str, controller: str) -> None:
    res = run(_prepared(case), controller)
    e = np.abs(res.q - res.q_ref)
    max_bound, final_bound, tip_bound = BOUNDS[(case, controller)]
    assert e.max() < max_bound
    assert e[-1].max() < final_bound
    assert np.nanmax(res.tip_error) < tip_bound


@pytest.mark.parametrize(
    "case",
    [
        pytest.param(c, marks=[needs_erd] if c != "planar_3link" else [])
        for c in ("planar_3link", "panda_circle", "dual_ur5_box")
    ],
)
def test_the_example_robots_pass_the_model_identities(case: str) -> None:
    built = build_robot(load_scenario(EXAMPLES / f"{case}.toml"))
    for robot in (built.model, built.full):
        assert all(r.passed for r in run_identity_checks(robot, n_states=3, seed=1))


@needs_erd
def test_dual_ur5_carries_the_box_by_friction_against_gravity() -> None:
    res = run(_prepared("dual_ur5_box"), "ctc")
    held = res.grasp_active
    assert held.any() and not held[0]
    f = res.contact_forces[held]  # force of the box on each tool, world axes
    # the tools hold the box up: the box pushes each tool down by half its weight (m = 1 kg), at rest
    assert f[-1, :, 2] == pytest.approx([-9.81 / 2] * 2, rel=1e-3)
    assert res.friction_use[held].max() == pytest.approx(1 / 1.5)  # squeeze safety 1.5
    assert np.nanmax(np.abs(res.load_position[held] - res.load_reference[held])) < 3e-5


# ---------------------------------------------------------------------- examples run as they stand
@pytest.mark.parametrize(
    "name",
    [
        "planar_3link",
        pytest.param("panda_circle", marks=needs_erd),
        pytest.param("dual_ur5_box", marks=needs_erd),
        "paper_as_task",
    ],
)
def test_example_scripts_run_headless(name: str, tmp_path: Path) -> None:
    path = EXAMPLES / f"{name}.py"
    if not path.exists():  # paper_as_task has no script: the CLI runs it
        scn = load_scenario(EXAMPLES / f"{name}.toml")
        assert run(prepare(scn.with_options(simulation={"duration": 0.2})), "dsc").t.size == 201
        return
    # As a user runs it: a script of its own, from another folder.
    proc = subprocess.run(
        [sys.executable, str(path), "--duration", "0.2"], capture_output=True, text=True, cwd=str(tmp_path), check=False
    )
    assert proc.returncode == 0, proc.stderr
    assert all(f"{c}: max joint error" in proc.stdout for c in ("dsc", "smc", "ctc"))


# ---------------------------------------------------------------------- joint-space references, nq != nv
def _spatial(tmp_path: Path) -> Path:
    return write(tmp_path, SPATIAL_3DOF_URDF, "spatial.urdf")


def test_joint_sinusoids_on_a_robot_with_a_continuous_joint(tmp_path: Path) -> None:
    _spatial(tmp_path)
    p = write(
        tmp_path,
        """
[robot]
urdf = "spatial.urdf"
tool_frames = ["flange"]
[reference]
kind = "joint"
q_seed = [1.0, 0.0, 0.3, -0.2]     # yaw is continuous: (cos, sin), then pitch, roll
amplitude = [2.0, 0.4, 0.5]         # [rad]: yaw swings through +-2 rad
frequency = [0.5, 1.0, 0.8]         # [Hz]
[simulation]
duration = 1.0
[disturbance]
kind = "none"
""",
    )
    prepared = prepare(load_scenario(p))
    ref = prepared.reference
    assert prepared.model.nq == 4 and prepared.model.nv == 3
    assert np.hypot(ref.q[:, 0], ref.q[:, 1]) == pytest.approx(np.ones(ref.t.size))
    yaw = np.unwrap(np.arctan2(ref.q[:, 1], ref.q[:, 0]))
    assert yaw == pytest.approx(2.0 * np.sin(2 * math.pi * 0.5 * ref.t), abs=1e-12)
    assert ref.v[:, 0] == pytest.approx(2.0 * math.pi * np.cos(math.pi * ref.t), abs=1e-12)
    assert np.all(np.isfinite(ref.tips))  # the tool's reference is the joint reference's forward kinematics
    assert prepared.model.gravity_torque(ref.q[0])[1] != 0.0  # gravity acts on pitch
    for name in ("dsc", "smc", "ctc"):
        res = run(prepared, name)
        assert np.hypot(res.q[:, 0], res.q[:, 1]) == pytest.approx(np.ones(res.t.size), abs=1e-9)
        err = np.array([prepared.model.difference(qr, q) for q, qr in zip(res.q, res.q_ref, strict=True)])
        assert np.abs(err).max() < 5e-3
        assert np.nanmax(res.tip_error) < 5e-3


def test_task_circle_on_a_robot_with_a_continuous_joint(tmp_path: Path) -> None:
    _spatial(tmp_path)
    p = write(
        tmp_path,
        """
[robot]
urdf = "spatial.urdf"
tool_frames = ["flange"]
[reference]
kind = "task"
q_seed = [1.0, 0.0, 0.6, 0.4]
[[reference.frames.flange.segments]]
kind = "circle"
center = [0.0, 0.0, 0.0]            # about the vertical axis through the base: the continuous yaw turns
angle = 7.0                         # [rad], more than a turn
duration = 1.5
profile = "min-jerk"
[simulation]
duration = 1.5
[disturbance]
kind = "none"
[controllers]
run = ["ctc"]
""",
    )
    prepared = prepare(load_scenario(p))
    ref = prepared.reference
    yaw = np.unwrap(np.arctan2(ref.q[:, 1], ref.q[:, 0]))
    assert yaw[-1] - yaw[0] == pytest.approx(7.0, abs=1e-6)
    res = run(prepared, "ctc")
    assert np.nanmax(res.tip_error) < 1e-4


def test_joint_waypoints(tmp_path: Path) -> None:
    p = write(
        tmp_path,
        """
[robot]
urdf = "paper_dual_arm"
[reference]
kind = "joint"
q_seed = [0.0, 2.0, 3.0, -2.0]
times = [0.5, 1.0]
positions = [[0.2, 2.2, 3.2, -1.8], [0.0, 2.0, 3.0, -2.0]]
[simulation]
duration = 1.5
""",
    )
    prepared = prepare(load_scenario(p))
    ref = prepared.reference
    assert prepared.grasp is None and not ref.grasp.any()
    assert ref.q[0] == pytest.approx([0.0, 2.0, 3.0, -2.0]) and ref.v[0] == pytest.approx(np.zeros(4))
    assert ref.q[500] == pytest.approx([0.2, 2.2, 3.2, -1.8])
    assert ref.q[-1] == pytest.approx([0.0, 2.0, 3.0, -2.0]) and ref.v[-1] == pytest.approx(np.zeros(4))
    k = np.arange(1, 1499)
    k = k[np.abs(k - 1000) > 1]  # the clamped spline's acceleration jumps where it comes to rest
    assert ref.v[k] == pytest.approx((ref.q[k + 1] - ref.q[k - 1]) / 2e-3, abs=1e-5)
    assert ref.a[k] == pytest.approx((ref.v[k + 1] - ref.v[k - 1]) / 2e-3, abs=1e-2)


def test_references_leaving_the_limits_warn(tmp_path: Path) -> None:
    p = write(
        tmp_path,
        """
[robot]
urdf = "paper_dual_arm"
[reference]
kind = "joint"
q_seed = [0.0, 2.0, 3.0, -2.0]
amplitude = [0.0, 1.5, 0.0, 0.0]    # q2 in [0.5, 3.5]: above its upper limit pi
frequency = 4.0                     # [Hz]: 37.7 rad/s on q2, above its 20 rad/s
[simulation]
duration = 0.5
""",
    )
    with pytest.warns(ReferenceLimitWarning) as record:
        prepared = prepare(load_scenario(p))
    messages = [str(w.message) for w in record]
    assert any(
        "joint 'arm1_joint2': the reference reaches 3.5 rad at t = 0.06" in m and "above its upper limit 3.142 rad" in m
        for m in messages
    ), messages
    assert any(
        "joint 'arm1_joint2': the reference speed reaches 37.7 rad/s" in m and "velocity limit 20" in m
        for m in messages
    ), messages
    assert len(prepared.warnings) == 2
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        prepare(Scenario(simulation=SimulationSection(duration=0.5)))  # the paper's reference stays inside


def test_torque_limits_from_the_urdf(tmp_path: Path) -> None:
    scn = Scenario(simulation=SimulationSection(duration=0.5, torque_limit="urdf"))
    prepared = prepare(scn)
    assert prepared.torque_limit == pytest.approx([2000.0] * 4)
    res = run(prepared, "dsc")
    assert res.meta["torque_limit_Nm"] == [2000.0] * 4
    tight = run(prepare(scn.with_options(simulation={"torque_limit": 5.0})), "dsc")
    assert np.abs(tight.q - tight.q_ref).max() > 10 * np.abs(res.q - res.q_ref).max()
    with pytest.raises(ConfigError, match="torque_limit: has 3 entries; the robot has nv = 4"):
        prepare(scn.with_options(simulation={"torque_limit": (1.0, 2.0, 3.0)}))
    with pytest.raises(SettingError, match="simulation.torque_limit: must be 'none', 'urdf', or numbers > 0") as err:
        SimulationSection(torque_limit="max")
    assert err.value.keypath == ("simulation", "torque_limit") and err.value.value == "max"


# ---------------------------------------------------------------------- bad input
PLANAR3 = """
[robot]
urdf = "planar_dual_arm_3link"
tool_frames = ["arm1_tip", "arm2_tip"]
[reference]
kind = "task"
q_seed = [0.3954, 1.9134, 0.8328, 3.0162, -1.4376, -1.5786]
[reference.frames.arm1_tip]
segments = [{ kind = "line", end = [-0.175, 1.2, 0.0], duration = 1.0 }]
[reference.frames.arm2_tip]
segments = [{ kind = "line", end = [-0.425, 1.2, 0.0], duration = 1.0 }]
[simulation]
duration = 1.0
"""


def _fails(tmp_path: Path, text: str, match: str, line: int | None, at: str = "load") -> ConfigError:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError, match=match) as info:
        scn = load_scenario(path)
        if at == "prepare":
            prepare(scn)
    assert str(path) in str(info.value)
    assert info.value.line == line, str(info.value)
    return info.value


def test_a_moving_link_without_inertia_is_refused(tmp_path: Path) -> None:
    write(tmp_path, MASSLESS_LINK_URDF, "massless.urdf")
    text = '[robot]\nurdf = "massless.urdf"\n[reference]\nkind = "joint"\namplitude = 0.1\nfrequency = 1.0\n'
    _fails(
        tmp_path, text, r"mass matrix is not positive definite .*mostly joint 'j2'.*no mass or inertia", 2, "prepare"
    )
    from dsc_framework import RobotModel

    checks = {r.name: r for r in run_identity_checks(RobotModel.from_urdf(MASSLESS_LINK_URDF), n_states=2)}
    assert not checks["mass_matrix_positive_definite"].passed


def test_names_not_in_the_model_list_the_valid_ones(tmp_path: Path) -> None:
    no_arm2 = PLANAR3.replace(
        '[reference.frames.arm2_tip]\nsegments = [{ kind = "line", end = [-0.425, 1.2, 0.0], duration = 1.0 }]\n', ""
    )
    assert no_arm2 != PLANAR3
    _fails(
        tmp_path,
        no_arm2.replace('"arm2_tip"]', '"arm3_tip"]'),
        "unknown frame 'arm3_tip'; valid frames: 'universe', 'world', .*'arm2_tip'",
        4,
        "prepare",
    )
    _fails(
        tmp_path,
        PLANAR3.replace("[robot]\n", '[robot]\njoints = ["arm1_joint1", "arm1_joint4"]\n'),
        "joints: unknown joint 'arm1_joint4'; valid joints: 'arm1_joint1', 'arm1_joint2'",
        3,
    )
    _fails(
        tmp_path,
        PLANAR3.replace("[robot]\n", "[robot]\nlocked = { elbow = 0.3 }\n"),
        "locked: unknown joint 'elbow'; valid joints: 'arm1_joint1'",
        3,
    )
    _fails(
        tmp_path,
        PLANAR3 + "[reference.frames.tool]\nsegments = []\n",
        r"reference.frames.tool: 'tool' is not a tool frame; tool frames: \['arm1_tip', 'arm2_tip'\]",
        14,
    )


def test_a_reference_outside_the_workspace_says_when_where_and_why(tmp_path: Path) -> None:
    err = _fails(
        tmp_path,
        PLANAR3.replace("end = [-0.175, 1.2, 0.0]", "end = [-0.175, 3.2, 0.0]"),
        r"inverse kinematics failed at t = 0\.\d+ s: .*frame 'arm1_tip', target \[-0.\d+, 2\.\d+, 0\.0\] m "
        r"is out of reach: 2\.\d+ m from the chain's first joint 'arm1_joint1' at \[0\.6, 0\.0, 0\.0\], "
        r"which reaches at most 2\.4 m",
        8,  # [reference.frames.arm1_tip]: the IK's error names the frame
        "prepare",
    )
    assert "reference:" in str(err)
    # the paper's analytic chains say it too
    bad = Scenario(simulation=SimulationSection(duration=0.1)).with_options(reference={"q_seed": (0.0, 2.6, 3.1, -2.6)})
    prepare(bad)
    scn = load_scenario(
        write(
            tmp_path,
            """
[robot]
urdf = "paper_dual_arm"
tool_frames = ["arm1_tip", "arm2_tip"]
[reference]
kind = "task"
q_seed = [0.0, 2.6, 3.1, -2.6]
[reference.frames.arm1_tip]
segments = [{ kind = "line", end = [3.5, 0.0, 0.0], duration = 0.1 }]
[simulation]
duration = 0.1
""",
            "paper_far.toml",
        )
    )
    with pytest.raises(
        ConfigError,
        match=r"failed at t = 0\.\d+ s: target .* is out of reach of the chain ending at "
        r"'arm1_tip': distance 2\.\d+ m from the base, reach \[0, 2\.4\] m",
    ):
        prepare(scn)


@pytest.mark.parametrize(
    "change, match, line",
    [
        (
            ("q_seed = [0.3954, 1.9134, 0.8328, 3.0162, -1.4376, -1.5786]", "q_seed = [0.1, 0.2]"),
            r"q_seed has 2 entries; the robot has nq = 6 \(joints \['arm1_joint1'",
            7,
        ),
        (
            ("end = [-0.425, 1.2, 0.0]", "end = [-0.425, 1.2]"),
            r"reference.frames.arm2_tip.segments\[0\].end: must be 3 finite numbers \[m\], got \[-0.425, 1.2\]",
            11,
        ),
        (
            ('kind = "task"', 'kind = "trajectory"'),
            "reference.kind: unknown reference kind 'trajectory'; valid: \\['paper', 'task', 'joint'\\]",
            6,
        ),
        (
            (
                "duration = 1.0 }]\n[reference.frames.arm2_tip]",
                "duration = 1.0, speed = 2 }]\n[reference.frames.arm2_tip]",
            ),
            "unknown key 'speed' in a 'line' segment",
            9,
        ),
    ],
)
def test_settings_of_the_wrong_size_or_kind(tmp_path: Path, change: tuple[str, str], match: str, line: int) -> None:
    assert change[0] in PLANAR3
    _fails(tmp_path, PLANAR3.replace(*change), match, line, "prepare")


def test_joint_reference_of_the_wrong_size(tmp_path: Path) -> None:
    text = (
        '[robot]\nurdf = "paper_dual_arm"\n[reference]\nkind = "joint"\n\namplitude = [0.1, 0.2, 0.3]\n'
        "frequency = 1.0\n"
    )
    _fails(tmp_path, text, r"reference.amplitude: has 3 entries; the robot has 4 controlled joints", 6, "prepare")
    text = (
        '[robot]\nurdf = "paper_dual_arm"\n[reference]\nkind = "joint"\ntimes = [1.0, 2.0]\n'
        "positions = [[0, 1, 2, -1], [0, 1, 2]]\n"
    )
    _fails(tmp_path, text, r"reference.positions\[1\]: has 3 entries; positions\[0\] has 4", 6)


def test_a_load_that_does_not_fit_between_the_tips(tmp_path: Path) -> None:
    text = PLANAR3 + '[reference.load]\nsegments = [{ kind = "point", t0 = 1.0 }]\n[load]\nwidth = 0.3\n'
    _fails(
        tmp_path,
        text,
        r"at the grasp start t = 1 s the references of 'arm1_tip' and 'arm2_tip' are .*0\.25 m "
        r"apart\), but a load 0\.3 m wide",
        17,
        "prepare",
    )
    text = PLANAR3.replace(
        "duration = 1.0 }]\n[reference.frames.arm2_tip]",
        'duration = 1.0 }, { kind = "point", t0 = 1.5 }]\n[reference.frames.arm2_tip]',
    )
    text += '[reference.load]\nsegments = [{ kind = "point", t0 = 1.0 }]\n'
    _fails(
        tmp_path,
        text,
        r"reference.frames.arm1_tip.segments\[1\].t0: starts at 1\.5 s, at or after the grasp "
        r"start 1 s: from the grasp on contact 1 follows the load",
        9,
    )


def test_composed_robot_settings(tmp_path: Path) -> None:
    write(tmp_path, SPATIAL_3DOF_URDF, "spatial.urdf")
    text = """
[robot]
tool_frames = ["a_flange", "b_flange"]
[[robot.arms]]
urdf = "spatial.urdf"
prefix = "a_"
xyz = [0.0, 0.6, 0.0]
[[robot.arms]]
urdf = "spatial.urdf"
prefix = "b_"
xyz = [0.0, -0.6]
[reference]
kind = "joint"
"""
    err = _fails(tmp_path, text, r"robot.arms\[1\].xyz: must be a list of 3 numbers", 11)
    assert err.key == "robot.arms[1].xyz" and err.value == [0.0, -0.6] and err.valid == "a list of 3 numbers"
    scn = load_scenario(write(tmp_path, text.replace("xyz = [0.0, -0.6]", "xyz = [0.0, -0.6, 0.0]"), "ok.toml"))
    built = build_robot(scn)
    assert scn.robot.robot_name == "dual_arm" and built.model.nv == 6
    assert build_robot(scn).model.frame_position(
        np.array([1.0, 0, 0, 0, 1.0, 0, 0, 0]), "b_base_joint"
    ) == pytest.approx([0.0, -0.6, 0.0])


def test_docs_describe_every_key() -> None:
    import re

    from dsc_framework.config.sections import REFERENCE_SETTINGS, SECTIONS
    from dsc_framework.control import CONTROLLERS
    from dsc_framework.physics.disturbance import DISTURBANCES
    from dsc_framework.references.paths import PROFILES
    from dsc_framework.references.paths import SEGMENT_KEYS as _SEGMENT_KEYS

    doc = (Path(__file__).resolve().parents[2] / "docs" / "scenarios.md").read_text(encoding="utf-8")
    keys = {f.name for cls in SECTIONS.values() for f in dataclasses.fields(cls)} | set(SECTIONS)
    keys = (keys - {"settings", "options"}) | set(REFERENCE_SETTINGS) | {"class", "run"}
    keys |= {k for ks in _SEGMENT_KEYS.values() for k in ks} | set(_SEGMENT_KEYS) | set(PROFILES)
    keys |= set(CONTROLLERS) | set(DISTURBANCES) | {"prefix", "xyz", "rpy", "origin", "orientation", "segments"}
    for cls in CONTROLLERS.values():
        keys |= set(cls.defaults)
    missing = sorted(k for k in keys if not re.search(rf"`[^`\n]*\b{re.escape(k)}\b[^`\n]*`", doc))
    assert not missing, missing


# ---------------------------------------------------------------------- five example-robot-data arms, default numerics
# Short runs (0.4 s, the files' disturbances, substeps "auto") of every controller
# each file runs. Bounds: about 2.5 x the largest error measured over the five
# robots at 0.4 s (max joint [rad], max tip [m], max orientation [rad]):
#   dsc 1.0e-2, 9.1e-4, 7.5e-3; smc 1.2e-3, 1.8e-4, 1.1e-3; ctc 9.9e-3, 8.7e-4, 7.2e-3;
#   adaptive 1.5e-2, 5.9e-3, 1.6e-2; rbf_dsc 1.0e-2, 8.3e-4, 6.3e-3
ROBOT_EXAMPLES = {  # file: (the substeps "auto" chooses, tool frames with an orientation reference)
    "xarm7_reach": (15, 1),
    "baxter_box": (1, 2),
    "ur10_circle": (1, 1),
    "kinova_line": (1, 1),
    "z1_reach": (2, 0),
}
ROBOT_BOUNDS = {
    "dsc": (2.5e-2, 2.5e-3, 2e-2),
    "smc": (3e-3, 5e-4, 3e-3),
    "ctc": (2.5e-2, 2.5e-3, 2e-2),
    "adaptive": (4e-2, 1.5e-2, 4e-2),
    "rbf_dsc": (2.5e-2, 2.5e-3, 2e-2),
}


@needs_erd
@pytest.mark.parametrize("name", list(ROBOT_EXAMPLES))
def test_the_robot_examples_track_with_every_controller_at_default_numerics(name: str) -> None:
    from dsc_framework.results.metrics import summary_record as summary

    scn = load_scenario(EXAMPLES / f"{name}.toml")
    assert scn.simulation.substeps == "auto"
    assert set(scn.controllers.run) == set(ROBOT_BOUNDS)
    substeps, oriented = ROBOT_EXAMPLES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the substeps "auto" note
        prepared = prepare(scn.with_options(simulation={"duration": 0.4}))
    for ctrl in scn.controllers.run:
        res = run(prepared, ctrl)
        assert res.meta["success"] and res.meta["substeps"] == substeps, (ctrl, res.meta["message"])
        m = summary(res)
        joint, tip, orient = ROBOT_BOUNDS[ctrl]
        assert max(m["max_joint_error_rad"]) < joint, ctrl
        assert m["max_tip_error_m"] < tip, ctrl
        if oriented:
            assert len(m["max_orientation_error_rad"]) == oriented
            assert all(e is not None and e < orient for e in m["max_orientation_error_rad"]), ctrl
        else:
            assert "max_orientation_error_rad" not in m


@needs_erd
def test_the_xarm7_needs_the_substeps_auto_chooses() -> None:
    from dsc_framework.errors import RunFailedWarning, SimulationDiverged

    scn = load_scenario(EXAMPLES / "xarm7_reach.toml").with_options(simulation={"duration": 0.05, "substeps": 1})
    prepared = prepare(scn)
    with pytest.raises(SimulationDiverged):
        run(prepared, "ctc", on_failure="raise")
    with pytest.warns(RunFailedWarning, match="diverged .* with 1 RK4 step per control period"):
        r = run(prepared, "ctc")
    assert r.success is False and r.meta["failure"]["kind"] == "diverged"


@needs_erd
def test_baxter_saturates_its_shoulder_and_says_so(tmp_path: Path) -> None:
    import json

    proc = subprocess.run(
        [sys.executable, "-m", "dsc_framework.cli", "run", str(EXAMPLES / "baxter_box.toml"), "--controller", "ctc"]
        + ["--out", str(tmp_path / "out"), "--no-html", "--no-figures"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "ctc: the torque limits were hit: 'left_s1' saturated" in proc.stderr, proc.stderr
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())["controllers"]["ctc"]
    s1 = m["saturation_fraction"][1]  # left_s1, in the model's joint order
    assert 0.02 < s1 < 0.1 and s1 == max(m["saturation_fraction"])
    assert 0.0 < m["max_saturation_Nm"] < 5.0
    assert max(m["peak_torque_Nm"]) == pytest.approx(50.0)  # the applied torque stops at the URDF's 50 N m
    assert max(m["max_joint_error_rad"]) < 1e-2


def test_a_scenario_file_sizes_the_disturbance_by_the_effort_limits(tmp_path: Path) -> None:
    from dsc_framework.config.build import build_disturbance

    text = '[robot]\nurdf = "paper_dual_arm"\n[simulation]\nduration = 0.1\n[disturbance]\nkind = "step"\n'
    scn = load_scenario(write(tmp_path, text + 'relative_to = "effort_limit"\namplitude = [0.01, 0.02, 0.0, 0.1]\n'))
    prepared = prepare(scn)
    assert build_disturbance(scn, prepared.model)(0.05) == pytest.approx([20.0, 40.0, 0.0, 200.0])  # of 2000 N m
    assert run(prepared, "ctc").meta["success"]
