"""Robot specs (shipped, example-robot-data, paths), mesh paths, the planar
dual-arm generator, locked joints, and the model identities of every robot
the examples use."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from urdfs import SPATIAL_3DOF_URDF

from dsc_framework import InputError, JointNotFound, NameNotFound, RobotModel, URDFNotFound
from dsc_framework.model.description import (
    PaperRobotParameters,
    PlanarDualArmParameters,
    paper_robot_urdf,
    planar_dual_arm_urdf,
    shipped_urdfs,
    urdf_path,
)
from dsc_framework.model.reduce import controlled_model, lock_joints, lock_joints_in_urdf
from dsc_framework.model.robots import (
    ERD_ENV,
    ExampleRobotDataMissing,
    absolute_mesh_paths,
    example_robot_data_robots,
    has_example_robot_data,
    resolve_robot,
    robot_specs,
)
from dsc_framework.verify.checks import run_identity_checks

REPO = Path(__file__).resolve().parents[2]
needs_erd = pytest.mark.skipif(
    not has_example_robot_data(),
    reason="example-robot-data is not installed (optional: pip install 'dsc_framework[robots]')",
)


def _assert_identities(robot: RobotModel) -> None:
    results = run_identity_checks(robot, n_states=3, seed=1)
    failed = [(r.name, r.detail) for r in results if not r.passed]
    assert not failed, failed


# ---------------------------------------------------------------------- the generator
def test_shipped_3link_file_equals_the_generator() -> None:
    text = planar_dual_arm_urdf()
    assert (REPO / "urdf" / "planar_dual_arm_3link.urdf").read_text(encoding="utf-8") == text
    assert urdf_path("planar_dual_arm_3link").read_text(encoding="utf-8") == text


def test_the_paper_robot_is_the_two_link_case() -> None:
    from dataclasses import asdict

    params = PlanarDualArmParameters(links_per_arm=2, name="paper_dual_arm", **asdict(PaperRobotParameters()))
    assert planar_dual_arm_urdf(params) == paper_robot_urdf()


def test_3link_robot_geometry() -> None:
    robot = RobotModel.from_urdf(urdf_path("planar_dual_arm_3link"))
    assert robot.nv == 6 and robot.joint_names[:3] == ["arm1_joint1", "arm1_joint2", "arm1_joint3"]
    q = np.zeros(6)
    q[3] = math.pi
    assert robot.frame_position(q, "arm1_tip") == pytest.approx([0.6 + 3 * 0.8, 0, 0])
    assert robot.frame_position(q, "arm2_tip") == pytest.approx([-0.6 - 3 * 0.8, 0, 0])
    assert robot.gravity_torque(np.full(6, 0.4)) == pytest.approx(np.zeros(6), abs=1e-12)
    assert sum(robot.link_masses().values()) == pytest.approx(6.0)


def test_generator_refuses_bad_parameters() -> None:
    with pytest.raises(InputError, match="links_per_arm must be an integer >= 1"):
        PlanarDualArmParameters(links_per_arm=0)
    with pytest.raises(InputError, match="joint_limits needs 6"):
        PlanarDualArmParameters(joint_limits=((0, 1),) * 4)


@pytest.mark.parametrize("name", sorted(shipped_urdfs()))
def test_every_shipped_robot_passes_the_identities(name: str) -> None:
    src = resolve_robot(name)
    assert src.kind == "shipped" and src.path.is_file()
    _assert_identities(RobotModel.from_urdf(src.text()))


# ---------------------------------------------------------------------- specs
def test_path_specs_resolve_relative_to_a_folder(tmp_path: Path) -> None:
    (tmp_path / "r.urdf").write_text(urdf_path().read_text())
    src = resolve_robot("r.urdf", tmp_path)
    assert src.kind == "file" and src.path == (tmp_path / "r.urdf").resolve()


def test_unknown_spec_names_the_choices() -> None:
    with pytest.raises(URDFNotFound, match=r"'nope\.urdf' \(neither a shipped robot \(paper_dual_arm"):
        resolve_robot("nope.urdf")
    specs = robot_specs()
    assert "paper_dual_arm" in specs
    if has_example_robot_data():  # the optional package's robots are listed only when it is installed
        assert "example-robot-data:panda" in specs
    else:
        assert not [s for s in specs if s.startswith("example-robot-data:")]


def test_missing_example_robot_data_says_how_to_install(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv(ERD_ENV, str(tmp_path))  # a folder without robots/: as if not installed
    assert not has_example_robot_data()
    with pytest.raises(ExampleRobotDataMissing, match=r"pip install 'dsc_framework\[robots\]'"):
        resolve_robot("example-robot-data:panda")


def test_absolute_mesh_paths(tmp_path: Path) -> None:
    (tmp_path / "pkg" / "meshes").mkdir(parents=True)
    (tmp_path / "pkg" / "meshes" / "a.stl").write_text("solid a")
    (tmp_path / "b.obj").write_text("")
    text = (
        '<robot name="r"><link name="l"><visual><geometry><mesh filename="package://pkg/meshes/a.stl"/></geometry>'
        '</visual><visual><geometry><mesh filename="b.obj" scale="1 1 1"/></geometry></visual>'
        '<visual><geometry><mesh filename="package://other/c.stl"/></geometry></visual></link></robot>'
    )
    out = absolute_mesh_paths(text, tmp_path, [tmp_path])
    names = re.findall(r'filename="([^"]*)"', out)
    assert names == [str(tmp_path / "pkg/meshes/a.stl"), str(tmp_path / "b.obj"), "package://other/c.stl"]
    assert 'scale="1 1 1"' in out


@needs_erd
@pytest.mark.parametrize("spec, nv", [("example-robot-data:panda", 9), ("example-robot-data:ur5", 6)])
def test_example_robot_data_robots(spec: str, nv: int) -> None:
    src = resolve_robot(spec)
    assert src.kind == "example-robot-data"
    text = src.text()
    meshes = re.findall(r'<mesh[^>]*filename="([^"]*)"', text)
    assert meshes and all(Path(m).is_absolute() and Path(m).is_file() for m in meshes)
    robot = RobotModel.from_urdf(text)
    assert robot.nv == nv
    _assert_identities(robot)


@needs_erd
def test_unknown_example_robot_data_name_lists_the_known_ones() -> None:
    with pytest.raises(NameNotFound, match="unknown example-robot-data robot 'pandas'; valid .*'panda'") as info:
        resolve_robot("example-robot-data:pandas")
    text = str(info.value)
    # every short name (not the first 40), then the path form
    assert "'z1'" in text and "'tiago_no_hand'" in text and "more)" not in text
    assert "example-robot-data:PACKAGE/.../FILE.urdf" in text
    assert set(info.value.valid) == set(example_robot_data_robots())


def _fake_erd(root: Path) -> None:
    """An example-robot-data folder of a few files: every rule of the short names."""
    link = '<robot name="{0}"><link name="base"/></robot>'
    files = {
        "arm_description/urdf/arm.urdf": link.format("arm"),
        "arm_description/urdf/arm_robot.urdf": link.format("arm_robot"),
        "ur_description/urdf/ur9_robot.urdf": link.format("ur9"),
        "ur_description/urdf/ur9_joint_limited_robot.urdf": link.format("ur9_limited"),
        "ur_description/urdf/empty.urdf": "<robot/>",
        "dog_a_description/robots/dog.urdf": link.format("dog_a"),
        "dog_b_description/urdf/dog.urdf": link.format("dog_b"),
        "kit_data/robots/leg.urdf": link.format("leg_kit"),
        "kit_data/robots/hand.urdf": link.format("hand"),
        "other_description/robots/leg.urdf": link.format("leg_other"),
        "notes/readme.txt": "not a robot",
    }
    for rel, text in files.items():
        (root / "robots" / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / "robots" / rel).write_text(text, encoding="utf-8")


def test_example_robot_data_short_names_come_from_the_files(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    _fake_erd(tmp_path)
    monkeypatch.setenv(ERD_ENV, str(tmp_path))
    assert example_robot_data_robots() == {
        "arm": "arm_description/urdf/arm.urdf",
        "arm_robot": "arm_description/urdf/arm_robot.urdf",  # "arm" is the other file's
        "ur9": "ur_description/urdf/ur9_robot.urdf",
        "ur9_robot": "ur_description/urdf/ur9_robot.urdf",
        "ur9_joint_limited": "ur_description/urdf/ur9_joint_limited_robot.urdf",
        "ur9_joint_limited_robot": "ur_description/urdf/ur9_joint_limited_robot.urdf",
        "dog_a": "dog_a_description/robots/dog.urdf",  # two packages ship dog.urdf
        "dog_b": "dog_b_description/urdf/dog.urdf",
        "kit_leg": "kit_data/robots/leg.urdf",
        "other_leg": "other_description/robots/leg.urdf",
        "hand": "kit_data/robots/hand.urdf",
    }
    assert resolve_robot("example-robot-data:dog_b").path == (tmp_path / "robots/dog_b_description/urdf/dog.urdf")
    assert resolve_robot("example-robot-data:ur9").path.name == "ur9_robot.urdf"
    assert robot_specs()[-11:] == [f"example-robot-data:{n}" for n in sorted(example_robot_data_robots())]
    # the path form, for any file inside robots/
    assert resolve_robot("example-robot-data:kit_data/robots/hand.urdf").path.name == "hand.urdf"
    with pytest.raises(NameNotFound, match=r"dog\.urdf is the file of several robots: dog_a, dog_b; or the path"):
        resolve_robot("example-robot-data:dog")
    for bad in ("empty", "ur_description/urdf/nothing.urdf", "notes/readme.txt", "../robots/arm_description/x.urdf"):
        with pytest.raises(NameNotFound, match=f"unknown example-robot-data robot {re.escape(repr(bad))}.*'hand'"):
            resolve_robot(f"example-robot-data:{bad}")
    outside = tmp_path / "outside.urdf"
    outside.write_text('<robot name="o"><link name="base"/></robot>', encoding="utf-8")
    with pytest.raises(NameNotFound, match="PACKAGE/.../FILE.urdf"):
        resolve_robot("example-robot-data:../outside.urdf")  # only files inside robots/


@needs_erd
@pytest.mark.parametrize("name", ["tiago_no_hand", "so100", "z1", "anymal_c_simple", "ur5"])
def test_every_installed_robot_has_a_short_name(name: str) -> None:
    robots = example_robot_data_robots()
    assert name in robots
    root = resolve_robot("example-robot-data:ur5").path.parents[2]  # the robots/ folder
    with_links = {p.relative_to(root).as_posix() for p in root.rglob("*.urdf") if "<link" in p.read_text()}
    assert set(robots.values()) == with_links
    robot = RobotModel.from_urdf(resolve_robot(f"example-robot-data:{name}").text())
    assert robot.nv >= 6


# ---------------------------------------------------------------------- locked joints
def test_locking_a_continuous_joint_equals_the_urdf_lock() -> None:
    full = RobotModel.from_urdf(SPATIAL_3DOF_URDF)
    assert full.nq == 4 and full.nv == 3  # "yaw" is continuous: (cos, sin)
    reduced = lock_joints(full, {"yaw": 0.7})
    urdf = RobotModel.from_urdf(lock_joints_in_urdf(SPATIAL_3DOF_URDF, {"yaw": np.array([0.7])}))
    assert reduced.joint_names == urdf.joint_names == ["pitch", "roll"]
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, v = rng.uniform(-1.5, 1.5, 2), rng.normal(size=2)
        assert reduced.mass_matrix(q) == pytest.approx(urdf.mass_matrix(q), abs=1e-12)
        assert reduced.nle(q, v) == pytest.approx(urdf.nle(q, v), abs=1e-12)
        assert reduced.frame_placement(q, "flange").homogeneous == pytest.approx(
            urdf.frame_placement(q, "flange").homogeneous, abs=1e-12
        )
        # ... and both equal the full model with yaw at 0.7
        qf = np.array([math.cos(0.7), math.sin(0.7), *q])
        assert reduced.frame_position(q, "flange") == pytest.approx(full.frame_position(qf, "flange"), abs=1e-12)
    assert reduced.damping == pytest.approx([0.1, 0.0])


def test_controlled_model_locks_the_rest_and_checks_names() -> None:
    full = RobotModel.from_urdf(SPATIAL_3DOF_URDF)
    reduced, locked = controlled_model(full, ["pitch", "roll"])
    assert reduced.joint_names == ["pitch", "roll"]
    assert locked["yaw"] == pytest.approx([1.0, 0.0])  # neutral (cos 0, sin 0)
    with pytest.raises(JointNotFound, match="unknown joint 'elbow'; valid joints: 'yaw', 'pitch', 'roll'"):
        controlled_model(full, ["pitch", "elbow"])
    with pytest.raises(InputError, match=r"joints \['pitch'\] are both controlled and locked"):
        controlled_model(full, ["pitch"], {"pitch": 0.1})
    with pytest.raises(InputError, match="value of joint 'pitch' has 3 numbers; the joint takes 1"):
        lock_joints(full, {"pitch": [0.1, 0.2, 0.3]})
    with pytest.raises(InputError, match="every joint of robot 'spatial_3dof' is locked"):
        lock_joints(full, {"yaw": 0.0, "pitch": 0.0, "roll": 0.0})


@needs_erd
def test_panda_with_locked_fingers() -> None:
    src = resolve_robot("example-robot-data:panda")
    full = RobotModel.from_urdf(src.text())
    arm = [f"panda_joint{i}" for i in range(1, 8)]
    reduced, locked = controlled_model(full, arm, {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
    assert reduced.joint_names == arm and reduced.nv == 7
    assert reduced.effort_limits == pytest.approx([87, 87, 87, 87, 12, 12, 12])
    urdf = RobotModel.from_urdf(lock_joints_in_urdf(src.text(), locked))
    q = reduced.random_configuration(np.random.default_rng(0))
    assert reduced.mass_matrix(q) == pytest.approx(urdf.mass_matrix(q), abs=1e-12)
    assert reduced.frame_position(q, "panda_leftfinger") == pytest.approx(urdf.frame_position(q, "panda_leftfinger"))
    _assert_identities(reduced)
