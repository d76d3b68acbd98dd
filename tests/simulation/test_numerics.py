"""The plant step chosen from the model (simulation.numerics)."""

from __future__ import annotations

import numpy as np
import pytest

from dsc_framework import InputError, RobotModel, urdf_path
from dsc_framework.model.robots import has_example_robot_data, resolve_robot
from dsc_framework.simulation.numerics import STEP_BUDGET, choose_substeps, fastest_rate


def one_joint(inertia: float, damping: float) -> RobotModel:
    """A wheel on a revolute joint: M = inertia about the axis (mass at the axis)."""
    return RobotModel.from_urdf(f"""<?xml version="1.0"?>
<robot name="wheel">
  <link name="base"/>
  <link name="wheel">
    <inertial><origin xyz="0 0 0"/><mass value="1"/>
      <inertia ixx="{inertia}" iyy="{inertia}" izz="{inertia}" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="spin" type="revolute">
    <parent link="base"/><child link="wheel"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/>
    <dynamics damping="{damping}"/>
  </joint>
</robot>""")


def test_the_paper_robot_keeps_one_step_per_period() -> None:
    model = RobotModel.from_urdf(urdf_path("paper_dual_arm"))
    choice = choose_substeps(model, 1e-3, [model.neutral()])
    assert choice.substeps == 1


def test_a_stiff_joint_gets_the_steps_it_needs() -> None:
    model = one_joint(inertia=1e-3, damping=10.0)
    rate, joint = fastest_rate(model, [model.neutral()])
    assert rate == pytest.approx(10.0 / 1e-3)  # b / I
    assert joint == "spin"
    choice = choose_substeps(model, 1e-3, [model.neutral()])
    assert choice.substeps == 10
    assert choice.step * choice.rate <= STEP_BUDGET + 1e-12
    assert "10" in choice.describe() and "spin" in choice.describe()


def test_too_stiff_is_refused_with_the_steps_needed() -> None:
    model = one_joint(inertia=1e-6, damping=10.0)
    with pytest.raises(InputError) as info:
        choose_substeps(model, 1e-3, [model.neutral()], max_substeps=100)
    assert info.value.key == "substeps" and "10000" in str(info.value)


@pytest.mark.skipif(not has_example_robot_data(), reason="example-robot-data is not installed")
def test_xarm7_gets_more_than_one_step() -> None:
    model = RobotModel.from_urdf(resolve_robot("example-robot-data:xarm7").text())
    rng = np.random.default_rng(0)
    qs = [model.random_configuration(rng) for _ in range(5)]
    choice = choose_substeps(model, 1e-3, qs)
    assert choice.substeps > 1


def test_a_fast_joints_ways_out_each_bring_it_to_the_threshold() -> None:
    from dsc_framework.simulation.numerics import FAST_JOINT_RETAINED, FastJoint, retained_share

    fast = FastJoint("wrist", inertia=4e-6, damping=1.0, period=1e-3)
    assert fast.retained == pytest.approx(retained_share(1e-3 / 4e-6)) and fast.retained < 0.01
    # the armature it names makes r = FAST_JOINT_RETAINED at this rate
    armed = FastJoint("wrist", inertia=4e-6 + fast.armature_needed, damping=1.0, period=1e-3)
    assert armed.retained == pytest.approx(FAST_JOINT_RETAINED, rel=1e-9)
    # and so does the control rate it names, without armature
    faster = FastJoint("wrist", inertia=4e-6, damping=1.0, period=1.0 / fast.rate_needed)
    assert faster.retained == pytest.approx(FAST_JOINT_RETAINED, rel=1e-9)
    assert retained_share(0.0) == 1.0 and retained_share(1.0) == pytest.approx(1 - np.exp(-1.0))
    text = fast.describe()
    assert "kg m^2" in text and "N m s/rad" in text and "51000 Hz" in text
