"""Inverse kinematics: analytic 2-link and damped least squares round trips,
and failures that carry their frame, target, residual and reason."""

import math

import numpy as np
import pytest

from dsc_framework import IKError, RobotModel
from dsc_framework.references.ik import DampedLeastSquaresIK, TwoLinkIK, chain_reach
from dsc_framework.references.paper import PaperReference

SEED = np.array([0.0, 5 * math.pi / 6, math.pi, -5 * math.pi / 6])
FRAMES = ["arm1_tip", "arm2_tip"]


def test_two_link_ik_round_trip(robot: RobotModel, chains: list[TwoLinkIK]) -> None:
    rng = np.random.default_rng(0)
    for _ in range(100):
        q = np.array([rng.uniform(-3, 3), rng.uniform(0.2, 2.9), rng.uniform(-3, 3), rng.uniform(-2.9, -0.2)])
        for chain, sl in zip(chains, (slice(0, 2), slice(2, 4)), strict=True):
            target = robot.frame_position(q, chain.frame)
            sol = chain.solve(target, q_near=q[sl])
            assert sol == pytest.approx(q[sl], abs=1e-9)


def test_initial_reference_configuration_is_5pi_over_6(robot: RobotModel, chains: list[TwoLinkIK]) -> None:
    # erratum E5 of docs/paper.md: the start points correspond to (0, 5 pi/6, pi, -5 pi/6).
    s = PaperReference().sample(np.array([0.0]))
    q1 = chains[0].solve(s.p[0, 0])
    q2 = chains[1].solve(s.p[0, 1], q_near=[math.pi, 0])
    assert q1 == pytest.approx([0.0, 5 * math.pi / 6], abs=2e-3)
    assert q2 == pytest.approx([math.pi, -5 * math.pi / 6], abs=2e-3)


def test_dls_ik_round_trip(robot: RobotModel) -> None:
    ik = DampedLeastSquaresIK(robot, FRAMES)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = SEED + rng.normal(size=4) * 0.3
        targets = np.array([robot.frame_position(q, f) for f in FRAMES])
        sol = ik.solve(targets, SEED)
        reached = np.array([robot.frame_position(sol, f) for f in FRAMES])
        assert reached == pytest.approx(targets, abs=1e-10)


def test_ik_out_of_reach_says_where_and_why(robot: RobotModel, chains: list[TwoLinkIK]) -> None:
    with pytest.raises(IKError, match=r"out of reach.*arm1_tip.*reach \[0, 2\.4\] m"):
        chains[0].solve([3.5, 1.0, 0.0])
    ik = DampedLeastSquaresIK(robot, FRAMES, max_iter=30)
    with pytest.raises(IKError, match="did not converge"):
        ik.solve(np.array([[3.5, 1.0, 0.0], [-0.5, 1.0, 0.0]]), SEED)


def test_two_link_ik_refuses_a_non_planar_chain() -> None:
    urdf = """<robot name="bent"><link name="base"/>
    <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
      <limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
    <link name="l1"><inertial><mass value="1"/>
      <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
    <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="1 0 0"/><axis xyz="0 1 0"/>
      <limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
    <link name="l2"><inertial><mass value="1"/>
      <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
    <joint name="tip_joint" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="1 0 0"/></joint>
    <link name="tip"/></robot>"""
    robot = RobotModel.from_urdf(urdf)
    with pytest.raises(IKError, match="parallel axes"):
        TwoLinkIK(robot, ["j1", "j2"], "tip")


def test_ik_errors_carry_their_data(robot: RobotModel, chains: list[TwoLinkIK]) -> None:
    with pytest.raises(IKError) as info:
        chains[0].solve([3.5, 1.0, 0.0])
    err = info.value
    base_dist = float(np.linalg.norm(np.array([3.5, 1.0, 0.0]) - chains[0].base))
    assert err.frame == "arm1_tip" and err.time is None
    assert err.target == pytest.approx([3.5, 1.0, 0.0])
    assert err.residual == pytest.approx(base_dist - 2.4)
    assert err.reason == str(err)
    ik = DampedLeastSquaresIK(robot, FRAMES, max_iter=30)
    with pytest.raises(IKError) as info:
        ik.solve(np.array([[-0.5, 1.0, 0.0], [3.5, 1.0, 0.0]]), SEED)
    err = info.value
    assert err.frame == "arm2_tip"  # the second target is the one out of reach
    assert err.target == pytest.approx([3.5, 1.0, 0.0])
    assert err.residual is not None and err.residual > 0.1
    assert str(err) == "inverse kinematics " + err.reason


def test_ik_error_from_a_message_and_at_a_time() -> None:
    err = IKError("no solution")
    assert (err.message, err.reason, err.frame, err.target, err.residual, err.time) == (
        "no solution",
        "no solution",
        None,
        None,
        None,
        None,
    )
    late = IKError("no solution", frame="tcp", residual=0.5).at_time(1.25)
    assert str(late) == "inverse kinematics failed at t = 1.25 s: no solution"
    assert (late.frame, late.residual, late.reason, late.time) == ("tcp", 0.5, "no solution", 1.25)


def test_chain_reach(robot: RobotModel, chains: list[TwoLinkIK]) -> None:
    joint, base, reach = chain_reach(robot, "arm2_tip")
    assert joint == "arm2_joint1"
    assert base == pytest.approx(chains[1].base)
    assert reach == pytest.approx(2.4)
    rng = np.random.default_rng(5)
    dists = [np.linalg.norm(robot.frame_position(rng.uniform(-3, 3, 4), "arm2_tip") - base) for _ in range(50)]
    assert max(dists) <= reach + 1e-12
    straight = np.array([0.0, 0.0, 0.3, 0.0])  # arm 2's elbow straight: the tip at full reach
    assert np.linalg.norm(robot.frame_position(straight, "arm2_tip") - base) == pytest.approx(reach)
