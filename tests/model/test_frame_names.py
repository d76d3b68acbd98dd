"""Frames that share a name (a joint and a link alike): which frame a name
means, locked joints, composed arms, the contact plant and ``dsc-sim frames``
on such robots, inline and with example-robot-data's SO-100 and Z1."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from urdfs import SHARED_NAMES_URDF

from dsc_framework import FrameNotFound, RobotModel
from dsc_framework.errors import ModelError
from dsc_framework.model.compose import ArmPlacement, compose_arms
from dsc_framework.model.frame_names import (
    append_model,
    build_reduced_model,
    frame_index,
    preferred_frames,
    shared_frame_names,
)
from dsc_framework.model.reduce import lock_joints
from dsc_framework.model.robots import has_example_robot_data, resolve_robot
from dsc_framework.physics.contact import ContactPlant
from dsc_framework.physics.grasp import FrictionGrasp
from dsc_framework.results.result import SimulationResult
from dsc_framework.verify.describe import frame_table

needs_erd = pytest.mark.skipif(
    not has_example_robot_data(),
    reason="example-robot-data is not installed (optional: pip install 'dsc_framework[robots]')",
)


@pytest.fixture
def arm() -> RobotModel:
    return RobotModel.from_urdf(SHARED_NAMES_URDF)


def _types(model: pin.Model, name: str) -> list[pin.FrameType]:
    return [f.type for f in model.frames if f.name == name]


def _facing_pair(urdf: str = SHARED_NAMES_URDF) -> RobotModel:
    """Two copies of the arm 0.9 m apart along x, facing each other."""
    text = compose_arms(
        [
            ArmPlacement(urdf, prefix="left_"),
            ArmPlacement(urdf, prefix="right_", xyz=(0.9, 0.0, 0.0), rpy=(0.0, 0.0, np.pi)),
        ]
    )
    return RobotModel.from_urdf(text)


# ---------------------------------------------------------------------- which frame a name means
def test_the_inline_arm_has_shared_names(arm: RobotModel) -> None:
    assert sorted(shared_frame_names(arm.model)) == ["gripper", "stator"]
    assert sorted(map(str, _types(arm.model, "gripper"))) == ["BODY", "JOINT"]
    assert sorted(map(str, _types(arm.model, "stator"))) == ["BODY", "FIXED_JOINT"]


def test_a_shared_name_means_the_link(arm: RobotModel) -> None:
    for name in ("gripper", "stator"):
        fid = arm.frame_id(name)
        assert arm.model.frames[fid].type == pin.FrameType.BODY
        assert frame_index(arm.model, name) == fid == preferred_frames(arm.model)[name]
    # the link "gripper" hangs from the joint "wrist", not from the joint "gripper"
    assert arm.model.names[arm.model.frames[arm.frame_id("gripper")].parentJoint] == "wrist"
    q = np.array([0.4, -0.3, 0.9])
    M = arm.frame_placement(q, "gripper")
    # the joint "gripper" is 8 cm ahead of the link "gripper", along the link's x
    jaw = arm.frame_placement(q, "jaw")
    np.testing.assert_allclose(M.rotation.T @ (jaw.translation - M.translation), [0.08, 0.0, 0.0], atol=1e-12)
    with pytest.raises(FrameNotFound, match="unknown frame 'grip'.*'gripper'"):
        arm.frame_id("grip")
    with pytest.raises(FrameNotFound, match="unknown frame 'grip'"):
        frame_index(arm.model, "grip")


# ---------------------------------------------------------------------- locked joints
def test_locking_the_joint_that_shares_a_link_name(arm: RobotModel) -> None:
    reduced = lock_joints(arm, {"gripper": 0.5})
    assert reduced.joint_names == ["shoulder", "wrist"]
    # both frames of the name stay, under their own names; the joint's is now a fixed joint's
    assert sorted(map(str, _types(reduced.model, "gripper"))) == ["BODY", "FIXED_JOINT"]
    assert not any("dsc-frame" in f.name for f in reduced.model.frames)
    assert reduced.model.frames[reduced.frame_id("gripper")].type == pin.FrameType.BODY
    q = np.array([0.2, -0.7])
    full_q = np.array([0.2, -0.7, 0.5])
    for name in ("gripper", "jaw", "stator"):
        np.testing.assert_allclose(reduced.frame_position(q, name), arm.frame_position(full_q, name), atol=1e-12)
    np.testing.assert_allclose(reduced.model.gravity.linear, arm.model.gravity.linear)


def test_a_pinocchio_refusal_is_a_model_error(arm: RobotModel) -> None:
    with pytest.raises(ModelError, match="locking joints"):
        build_reduced_model(arm.model, [1], np.zeros(2))  # q of the wrong size


# ---------------------------------------------------------------------- composition and appending
def test_two_arms_with_shared_names_compose_and_lock() -> None:
    pair = _facing_pair()
    assert sorted(shared_frame_names(pair.model)) == ["left_gripper", "left_stator", "right_gripper", "right_stator"]
    reduced = lock_joints(pair, {"left_gripper": 0.0, "right_gripper": 0.1})
    assert reduced.joint_names == ["left_shoulder", "left_wrist", "right_shoulder", "right_wrist"]
    q = np.zeros(4)
    np.testing.assert_allclose(reduced.frame_position(q, "left_stator"), [0.35, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(reduced.frame_position(q, "right_stator"), [0.55, 0.0, 0.3], atol=1e-12)


def test_append_model_keeps_every_name(arm: RobotModel) -> None:
    box = pin.Model()
    j = box.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "box_joint")
    box.addBodyFrame("box", j, pin.SE3.Identity(), 0)
    arm.model.gravity.linear = np.array([0.0, 0.0, -3.0])
    both = append_model(arm.model, box)
    names = [f.name for f in both.frames]
    assert names.count("gripper") == 2 and names.count("stator") == 2 and "box" in names
    assert sorted(names) == sorted([f.name for f in arm.model.frames] + [f.name for f in box.frames][1:])
    np.testing.assert_allclose(both.gravity.linear, [0.0, 0.0, -3.0])
    clash = pin.Model()
    clash.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "wrist")
    with pytest.raises(ModelError, match="both models name the frames \\['wrist'\\]"):
        append_model(arm.model, clash)


# ---------------------------------------------------------------------- the contact plant
def _contact_plant(robot: RobotModel, tips: tuple[str, str], q: np.ndarray) -> ContactPlant:
    p1, p2 = (robot.frame_position(q, f) for f in tips)
    normal = (p1 - p2) / np.linalg.norm(p1 - p2)
    grasp = FrictionGrasp(
        frames=tips, mass=0.05, mu=0.8, normal=normal, size=(float(np.linalg.norm(p1 - p2)), 0.03, 0.03)
    )
    plant = ContactPlant(robot, grasp, step=1e-4, grasp_start=0.0, grasp_q=q)
    plant.reset(q, np.zeros(robot.nv))
    return plant


def _assert_plant_tips(plant: ContactPlant, robot: RobotModel, tips: tuple[str, str], ticks: int = 5) -> None:
    for i, name in enumerate(tips):
        f = plant.model.frames[plant.tip_frames[i]]
        assert f.name == name and f.type == robot.model.frames[robot.frame_id(name)].type
    for k in range(ticks):
        rec = plant.advance(k * 1e-3, 1e-3, np.zeros(robot.nv))
        assert np.all(np.isfinite(plant.q))
    pin.framesForwardKinematics(plant.model, plant.data, plant.q)
    for i, name in enumerate(tips):
        np.testing.assert_allclose(
            plant.data.oMf[plant.tip_frames[i]].translation,
            robot.frame_position(plant.q_robot, name),
            atol=1e-12,
        )
    assert "lost" not in rec.states  # each tip is on its face of the box


def test_the_contact_plant_on_arms_with_shared_names() -> None:
    robot = lock_joints(_facing_pair(), {"left_gripper": 0.0})
    tips = ("left_gripper", "right_gripper")
    plant = _contact_plant(robot, tips, robot.neutral())
    # the box is put between the two links "gripper", not the joints "gripper" 8 cm further in
    np.testing.assert_allclose(plant.q[robot.nq : robot.nq + 3], [0.45, 0.0, 0.3], atol=1e-12)
    _assert_plant_tips(plant, robot, tips)


def test_the_contact_plant_names_its_box_apart_from_the_robot() -> None:
    robot = RobotModel.from_urdf(SHARED_NAMES_URDF.replace('"jaw"', '"load"'))  # a link named like the box
    plant = _contact_plant(robot, ("gripper", "stator"), np.array([0.3, 0.4, 0.0]))
    names = [f.name for f in plant.model.frames]
    assert names.count("load") == 1 and "load_2" in names and "load_2_joint" in list(plant.model.names)
    assert plant.model.frames[plant.model.getFrameId("load", pin.FrameType.BODY)].parentJoint == robot.joint_id(
        "gripper"
    )


# ---------------------------------------------------------------------- dsc-sim frames
def test_the_frame_table_says_which_frame_a_shared_name_means(arm: RobotModel) -> None:
    text = frame_table(arm, arm.neutral())
    gripper = arm.frame_id("gripper")
    joint = next(i for i, f in enumerate(arm.model.frames) if f.name == "gripper" and i != gripper)
    assert f"'gripper' names frames {min(gripper, joint)} (" in text
    assert f"as a tool or path frame it means {gripper}" in text
    plain = RobotModel.from_urdf(
        SHARED_NAMES_URDF.replace('joint name="gripper"', 'joint name="jaw_joint"').replace(
            'joint name="stator"', 'joint name="stator_joint"'
        )
    )
    assert "names frames" not in frame_table(plain, plain.neutral())


# ---------------------------------------------------------------------- example-robot-data's SO-100 and Z1
@needs_erd
@pytest.mark.parametrize(
    ("name", "shared", "lock", "tip"),
    [("so100", "gripper", "gripper", "gripper"), ("z1", "gripperStator", "jointGripper", "gripperStator")],
)
def test_two_stock_arms_compose_lock_and_hold_a_box(name: str, shared: str, lock: str, tip: str) -> None:
    spec = f"example-robot-data:{name}"
    single = RobotModel.from_urdf(resolve_robot(spec).text())
    assert shared in shared_frame_names(single.model)
    pair = RobotModel.from_urdf(
        compose_arms(
            [
                ArmPlacement(spec, prefix="left_", xyz=(0.0, 0.35, 0.0), rpy=(0.0, 0.0, -np.pi / 2)),
                ArmPlacement(spec, prefix="right_", xyz=(0.0, -0.35, 0.0), rpy=(0.0, 0.0, np.pi / 2)),
            ]
        )
    )
    robot = lock_joints(pair, {f"left_{lock}": 0.0, f"right_{lock}": 0.0})
    assert robot.nv == pair.nv - 2
    tips = (f"left_{tip}", f"right_{tip}")
    plant = _contact_plant(robot, tips, robot.neutral())
    _assert_plant_tips(plant, robot, tips)


DUAL_Z1 = """
[robot]
name = "dual_z1"
tool_frames = ["left_gripperStator", "right_gripperStator"]
locked = { left_jointGripper = 0.0, right_jointGripper = 0.0 }

[[robot.arms]]
urdf = "example-robot-data:z1"
prefix = "left_"
xyz = [0.0, 0.35, 0.0]
rpy = [0.0, 0.0, -1.5708]

[[robot.arms]]
urdf = "example-robot-data:z1"
prefix = "right_"
xyz = [0.0, -0.35, 0.0]
rpy = [0.0, 0.0, 1.5708]

[reference]
kind = "task"
q_seed = [0.0, 1.0, -1.2, 0.2, 0.0, 0.0, 0.0, 1.0, -1.2, 0.2, 0.0, 0.0]

[reference.frames.left_gripperStator]
orientation = "hold"
segments = [{ kind = "line", end = [0.0, 0.1, 0.5], duration = 0.2 }]

[reference.frames.right_gripperStator]
orientation = "hold"
segments = [{ kind = "line", end = [0.0, -0.1, 0.5], duration = 0.2 }]

[reference.load]
origin = "grasp"
segments = [{ kind = "spline", t0 = 0.25, times = [0.35], points = [[0.0, 0.0, 0.02]] }]

[load]
mass = 0.2
mu = 0.6
size = [0.2, 0.05, 0.05]

[simulation]
duration = 0.3
plant_load = "contact"

[controllers]
run = ["ctc"]
"""


@needs_erd
@pytest.mark.slow
def test_a_dual_z1_scenario_runs_on_the_contact_plant(tmp_path: Path) -> None:
    from dsc_framework.config import load_scenario, prepare, run

    path = tmp_path / "dual_z1.toml"
    path.write_text(DUAL_Z1, encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prepared = prepare(load_scenario(path))
        res = run(prepared, "ctc", engine="python")
    assert prepared.model.joint_names[6] == "right_joint1" and prepared.model.nv == 12
    assert res.success, res.message
    # the box waits centred between the two links "gripperStator" where the reference brings them, (0, +-0.1, 0.5)
    np.testing.assert_allclose(np.asarray(res.load_position)[0], [0.0, 0.0, 0.5], atol=2e-3)


# ---------------------------------------------------------------------- the playback
def _still_run(robot: RobotModel, text: str, tips: list[str]) -> SimulationResult:
    """A run of ``robot`` standing still at neutral for 5 ticks (what the playback reads)."""
    n, q = 5, np.tile(robot.neutral(), (5, 1))

    def zeros(*shape: int) -> np.ndarray:
        return np.zeros((n, *shape))

    return SimulationResult(
        t=np.arange(n) * 0.01,
        q=q,
        v=zeros(robot.nv),
        q_ref=q.copy(),
        v_ref=zeros(robot.nv),
        a_ref=zeros(robot.nv),
        tau=zeros(robot.nv),
        disturbance=zeros(robot.nv),
        tip_positions=np.stack([[robot.frame_position(q[0], f) for f in tips]] * n),
        tip_references=np.stack([[robot.frame_position(q[0], f) for f in tips]] * n),
        load_position=np.full((n, 3), np.nan),
        load_reference=np.full((n, 3), np.nan),
        contact_forces=zeros(2, 3),
        friction_use=zeros(2),
        grasp_active=np.zeros(n, bool),
        lyapunov=np.full(n, np.nan),
        meta={
            "controller": "ctc",
            "tool_frames": tips,
            "robot": {"urdf": text, "joint_names": robot.joint_names, "nq": robot.nq},
        },
    )


@needs_erd
@pytest.mark.slow
def test_the_playback_draws_two_stock_arms_with_shared_names(tmp_path: Path) -> None:
    from dsc_framework.model.reduce import lock_joints_in_urdf
    from dsc_framework.visualization import export_html
    from dsc_framework.visualization.scene import Playback

    text = compose_arms(
        [
            ArmPlacement("example-robot-data:so100", prefix="left_", xyz=(0.0, 0.2, 0.0)),
            ArmPlacement("example-robot-data:so100", prefix="right_", xyz=(0.0, -0.2, 0.0)),
        ]
    )
    text = lock_joints_in_urdf(text, {"left_gripper": np.array([0.0])})
    robot = RobotModel.from_urdf(text)
    assert "left_gripper" not in robot.joint_names and "right_gripper" in robot.joint_names
    run = _still_run(robot, text, ["left_gripper", "right_gripper"])
    scene = Playback(run).runs[0].robot
    drawn = {robot.model.names[j] for j in scene.shapes_by_joint}
    # the jaw of each arm is drawn: on the locked arm with the wrist, on the other with its own joint
    assert {"left_wrist_roll", "right_wrist_roll", "right_gripper"} <= drawn
    assert sum(len(s) for s in scene.shapes_by_joint.values()) >= 12  # six links per arm
    assert export_html(run, tmp_path / "so100.html").stat().st_size > 100_000
