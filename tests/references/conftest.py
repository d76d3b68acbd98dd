"""Fixtures of the reference tests: the paper robot and its two analytic 2-link chains."""

from __future__ import annotations

import pytest

from dsc_framework import RobotModel, urdf_path
from dsc_framework.references.ik import TwoLinkIK


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(urdf_path())


@pytest.fixture(scope="module")
def chains(robot: RobotModel) -> list[TwoLinkIK]:
    return [
        TwoLinkIK(robot, ["arm1_joint1", "arm1_joint2"], "arm1_tip", elbow=1),
        TwoLinkIK(robot, ["arm2_joint1", "arm2_joint2"], "arm2_tip", elbow=-1),
    ]
