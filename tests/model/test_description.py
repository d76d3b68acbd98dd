"""The shipped URDF is what the generator writes, and is found through the API."""

import math
from pathlib import Path

import numpy as np
import pytest

from dsc_framework import NameNotFound, RobotModel, urdf_path
from dsc_framework.model.description import PaperRobotParameters, paper_robot_urdf, shipped_urdfs, write_paper_robot

REPO_URDF = Path(__file__).resolve().parents[2] / "urdf" / "paper_dual_arm.urdf"


def test_shipped_file_equals_the_generator() -> None:
    text = paper_robot_urdf()
    assert REPO_URDF.read_text(encoding="utf-8") == text
    assert urdf_path().read_text(encoding="utf-8") == text  # the installed copy too


def test_lookup_by_name() -> None:
    assert "paper_dual_arm" in shipped_urdfs()
    with pytest.raises(NameNotFound, match="unknown name 'nope'; valid names: .*'paper_dual_arm'"):
        urdf_path("nope")


def test_generator_parameters_reach_the_model(tmp_path: Path) -> None:
    params = PaperRobotParameters(link_mass=2.0, link_length=1.0, com_distance=0.4, damping=7.0, base_distance=2.0)
    robot = RobotModel.from_urdf(write_paper_robot(tmp_path / "r.urdf", params))
    assert robot.damping == pytest.approx([7.0] * 4)
    assert robot.frame_position(np.zeros(4), "arm1_tip") == pytest.approx([1.0 + 2.0, 0, 0])
    assert robot.frame_position(np.array([0, 0, math.pi, 0]), "arm2_tip") == pytest.approx([-1.0 - 2.0, 0, 0])
    assert sum(robot.link_masses().values()) == pytest.approx(8.0)
    inertia = robot.model.inertias[1]
    assert inertia.lever == pytest.approx([0.4, 0, 0])
    assert inertia.inertia[2, 2] == pytest.approx(0.18)  # about the centre of mass


def test_paper_robot_table_1() -> None:
    robot = RobotModel.from_urdf(urdf_path())
    assert robot.joint_names == ["arm1_joint1", "arm1_joint2", "arm2_joint1", "arm2_joint2"]
    assert robot.frame_position(np.zeros(4), "arm1_link1") == pytest.approx([0.6, 0, 0])
    assert robot.frame_position(np.zeros(4), "arm2_link1") == pytest.approx([-0.6, 0, 0])
    assert robot.gravity_torque(np.array([0.3, 1.0, 2.0, -1.0])) == pytest.approx(np.zeros(4), abs=1e-12)
