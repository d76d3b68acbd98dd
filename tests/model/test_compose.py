"""A dual arm composed from two URDFs has the dynamics of the two arms apart:
M is block diagonal with each arm's own M, nle is each arm's (gravity seen
from its base), and each tip's Jacobian is the arm's own, rotated by its base
placement."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from urdfs import PLANAR_2LINK_URDF, SPATIAL_3DOF_URDF

from dsc_framework import InputError, ModelError, RobotModel
from dsc_framework.model.compose import ArmPlacement, base_placement, compose_arms
from dsc_framework.model.description import urdf_origin
from dsc_framework.model.robots import has_example_robot_data, resolve_mesh

needs_erd = pytest.mark.skipif(
    not has_example_robot_data(),
    reason="example-robot-data is not installed (optional: pip install 'dsc_framework[robots]')",
)


def _slices(composed: RobotModel, arm: RobotModel, prefix: str) -> tuple[list[int], list[int]]:
    """Indices of the arm's q and v inside the composed robot's, in the arm's joint order."""
    iq, iv = [], []
    for name in arm.joint_names:
        j = composed.model.joints[composed.joint_id(prefix + name)]
        iq += list(range(j.idx_q, j.idx_q + j.nq))
        iv += list(range(j.idx_v, j.idx_v + j.nv))
    return iq, iv


def _check_blocks(arms: list[tuple[str, str, tuple, tuple, str]], seed: int = 0) -> None:
    """arms: (urdf text or spec, prefix, xyz, rpy, tool frame)."""
    text = compose_arms([ArmPlacement(u, p, xyz, rpy) for u, p, xyz, rpy, _ in arms])
    composed = RobotModel.from_urdf(text)
    rng = np.random.default_rng(seed)
    g = composed.gravity
    singles = []
    for u, p, xyz, rpy, tool in arms:
        T = base_placement(xyz, rpy)
        R, t = T[:3, :3], T[:3, 3]
        from dsc_framework.model.robots import resolve_robot

        arm_text = u if "<robot" in u else resolve_robot(u).text()
        singles.append((RobotModel.from_urdf(arm_text, gravity=R.T @ g), p, R, t, tool))
    assert composed.nv == sum(s[0].nv for s in singles)
    for _ in range(4):
        q = composed.random_configuration(rng)
        v = rng.normal(size=composed.nv)
        M = composed.mass_matrix(q)
        nle = composed.nle(q, v)
        blocks = []
        for arm, prefix, R, t, tool in singles:
            iq, iv = _slices(composed, arm, prefix)
            blocks.append(iv)
            qa, va = q[iq], v[iv]
            assert M[np.ix_(iv, iv)] == pytest.approx(arm.mass_matrix(qa), abs=1e-12)
            assert nle[iv] == pytest.approx(arm.nle(qa, va), abs=1e-10)
            J = composed.frame_jacobian(q, prefix + tool)
            Ja = arm.frame_jacobian(qa, tool)
            assert J[:3, iv] == pytest.approx(R @ Ja[:3], abs=1e-12)
            assert J[3:, iv] == pytest.approx(R @ Ja[3:], abs=1e-12)
            others = [i for i in range(composed.nv) if i not in iv]
            assert np.all(J[:, others] == 0.0)
            assert composed.frame_position(q, prefix + tool) == pytest.approx(R @ arm.frame_position(qa, tool) + t)
        assert M[np.ix_(blocks[0], blocks[1])] == pytest.approx(np.zeros((len(blocks[0]), len(blocks[1]))), abs=1e-14)
        assert composed.damping[blocks[0]] == pytest.approx(singles[0][0].damping)


def test_two_different_arms_compose_into_independent_blocks() -> None:
    # a spatial arm with a continuous joint (nq != nv) and a planar arm, bases rotated
    _check_blocks(
        [
            (SPATIAL_3DOF_URDF, "a_", (0.3, -0.5, 0.1), (0.0, 0.0, math.pi / 2), "flange"),
            (PLANAR_2LINK_URDF, "b_", (-0.2, 0.6, 0.0), (0.3, -0.2, 0.7), "tool"),
        ]
    )


@needs_erd
def test_two_ur5_arms_compose_into_independent_blocks() -> None:
    _check_blocks(
        [
            ("example-robot-data:ur5", "left_", (0.0, 0.5, 0.0), (0.0, 0.0, 0.0), "tool0"),
            ("example-robot-data:ur5", "right_", (0.0, -0.5, 0.0), (0.0, 0.0, math.pi), "tool0"),
        ]
    )


@needs_erd
def test_composed_meshes_are_absolute_and_draw() -> None:
    import re
    from pathlib import Path

    text = compose_arms([ArmPlacement("example-robot-data:ur5", "l_"), ArmPlacement("example-robot-data:ur5", "r_")])
    names = re.findall(r'<mesh[^>]*filename="([^"]*)"', text)
    assert names and all(Path(n).is_absolute() and Path(n).is_file() for n in names)
    model = pin.buildModelFromXML(text)
    geom = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL, package_dirs=[])
    assert geom.ngeoms == 14


def test_prefixes_and_names() -> None:
    text = compose_arms([ArmPlacement(PLANAR_2LINK_URDF, "r_"), ArmPlacement(PLANAR_2LINK_URDF, "l_")], name="pair")
    robot = RobotModel.from_urdf(text)
    assert robot.name == "pair"
    assert sorted(robot.joint_names) == ["l_elbow", "l_shoulder", "r_elbow", "r_shoulder"]
    assert "r_tool" in robot.frame_names and "l_base_joint" in robot.frame_names
    with pytest.raises(InputError, match=r"every arm needs its own prefix, got \['a_', 'a_'\]"):
        compose_arms([ArmPlacement(PLANAR_2LINK_URDF, "a_"), ArmPlacement(PLANAR_2LINK_URDF, "a_")])
    with pytest.raises(InputError, match="arm prefix must be a non-empty string"):
        ArmPlacement(PLANAR_2LINK_URDF, "")
    with pytest.raises(InputError, match="xyz must be 3 finite numbers"):
        ArmPlacement(PLANAR_2LINK_URDF, "a_", xyz=(0.0, 1.0))
    # a prefix that makes two names equal is refused with the name
    with pytest.raises(ModelError, match="two links named 'world'|two joints"):
        compose_arms([ArmPlacement('<robot name="w"><link name="orld"/></robot>', "w")])


def test_urdf_origin_is_pinocchios_rpy() -> None:
    rng = np.random.default_rng(2)
    for _ in range(10):
        xyz, rpy = tuple(rng.normal(size=3)), tuple(rng.uniform(-3, 3, 3))
        T = urdf_origin(xyz, rpy)
        assert T[:3, :3] == pytest.approx(pin.rpy.rpyToMatrix(*rpy), abs=1e-12)
        assert T[:3, 3] == pytest.approx(xyz) and T[3] == pytest.approx([0, 0, 0, 1])


def test_resolve_mesh(tmp_path) -> None:
    mesh = tmp_path / "pkg" / "meshes" / "link.stl"
    mesh.parent.mkdir(parents=True)
    mesh.write_text("solid x\nendsolid x\n")
    found = str(mesh.resolve())
    assert resolve_mesh("package://pkg/meshes/link.stl", None, [tmp_path]) == found
    assert resolve_mesh("meshes/link.stl", tmp_path / "pkg", []) == found
    assert resolve_mesh("file:///abs/link.stl", None, []) == "/abs/link.stl"
    assert resolve_mesh("package://other/link.stl", None, [tmp_path]) == "package://other/link.stl"  # not found
