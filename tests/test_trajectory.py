"""References: exact derivatives, continuity at the grasp, IK round trips and
joint references consistent with the task-space ones."""

import math

import numpy as np
import pytest

from dsc_framework import IKError, InputError, RobotModel, urdf_path
from dsc_framework.references.trajectory import (
    DampedLeastSquaresIK,
    PaperReference,
    TwoLinkIK,
    exp_profile,
    tabulate_joint_reference,
)

SEED = np.array([0.0, 5 * math.pi / 6, math.pi, -5 * math.pi / 6])
FRAMES = ["arm1_tip", "arm2_tip"]


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(urdf_path())


@pytest.fixture(scope="module")
def chains(robot: RobotModel) -> list[TwoLinkIK]:
    return [
        TwoLinkIK(robot, ["arm1_joint1", "arm1_joint2"], "arm1_tip", elbow=1),
        TwoLinkIK(robot, ["arm2_joint1", "arm2_joint2"], "arm2_tip", elbow=-1),
    ]


def test_exp_profile_derivatives() -> None:
    t = np.linspace(-1, 1, 41)
    h = 1e-6
    e, ed, edd = exp_profile(t)
    assert ed == pytest.approx((exp_profile(t + h)[0] - exp_profile(t - h)[0]) / (2 * h), abs=1e-7)
    assert edd == pytest.approx((exp_profile(t + h)[1] - exp_profile(t - h)[1]) / (2 * h), abs=1e-6)


@pytest.mark.parametrize("path", ["line", "arc"])
def test_reference_derivatives_match_finite_differences(path: str) -> None:
    ref = PaperReference(path=path)
    t = np.concatenate([np.linspace(0.01, 1.99, 50), np.linspace(2.01, 3.9, 50)])
    h = 1e-6
    s, sp, sm = ref.sample(t), ref.sample(t + h), ref.sample(t - h)
    assert s.pd == pytest.approx((sp.p - sm.p) / (2 * h), abs=1e-6)
    assert s.pdd == pytest.approx((sp.pd - sm.pd) / (2 * h), abs=1e-5)
    assert s.load_d == pytest.approx((sp.load - sm.load) / (2 * h), abs=1e-6)
    assert s.load_dd == pytest.approx((sp.load_d - sm.load_d) / (2 * h), abs=1e-5)


@pytest.mark.parametrize("path", ["line", "arc"])
def test_approach_ends_where_transport_begins(path: str) -> None:
    ref = PaperReference(path=path)
    before, at = ref.sample(np.array([2.0 - 1e-9])), ref.sample(np.array([2.0]))
    assert not before.grasp[0] and at.grasp[0]
    assert at.p == pytest.approx(before.p, abs=1e-8)
    assert at.pd == pytest.approx(before.pd, abs=1e-6)
    # Tips at (-0.275, 1.4) and (-0.525, 1.4): the load centre (x0 - r_m, y0) +- d1/2.
    assert at.p[0, :, :2] == pytest.approx(np.array([[-0.275, 1.4], [-0.525, 1.4]]), abs=1e-12)
    # The acceleration jumps by 20 |c_i - c_f| in x on the line (SCENARIO.md).
    if path == "line":
        assert at.pdd[0, 0, 0] - before.pdd[0, 0, 0] == pytest.approx(20 * 0.8, rel=1e-6)
    t = np.linspace(2, 4, 201)
    s = ref.sample(t)
    assert np.linalg.norm(s.p[:, 0] - s.p[:, 1], axis=1) == pytest.approx(np.full(201, 0.25))
    assert s.load[-1, :2] == pytest.approx([0.4, 1.4], abs=1e-6)


def test_arc_stays_on_the_circle() -> None:
    s = PaperReference(path="arc").sample(np.linspace(2, 4, 101))
    r = np.linalg.norm(s.load[:, :2] - [0.0, 1.4], axis=1)
    assert r == pytest.approx(np.full(101, 0.4))
    assert np.all(s.load[:, 1] >= 1.4 - 1e-12)


def test_two_link_ik_round_trip(robot: RobotModel, chains: list[TwoLinkIK]) -> None:
    rng = np.random.default_rng(0)
    for _ in range(100):
        q = np.array([rng.uniform(-3, 3), rng.uniform(0.2, 2.9), rng.uniform(-3, 3), rng.uniform(-2.9, -0.2)])
        for chain, sl in zip(chains, (slice(0, 2), slice(2, 4)), strict=True):
            target = robot.frame_position(q, chain.frame)
            sol = chain.solve(target, q_near=q[sl])
            assert sol == pytest.approx(q[sl], abs=1e-9)


def test_initial_reference_configuration_is_5pi_over_6(robot: RobotModel, chains: list[TwoLinkIK]) -> None:
    # SCENARIO.md errata 5: the start points correspond to (0, 5 pi/6, pi, -5 pi/6).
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


@pytest.mark.parametrize("path", ["line", "arc"])
def test_joint_reference_is_consistent(robot: RobotModel, chains: list[TwoLinkIK], path: str) -> None:
    t = np.arange(0, 4.0 + 1e-9, 1e-3)
    task = PaperReference(path=path).sample(t)
    jr = tabulate_joint_reference(robot, FRAMES, t, task, SEED, chains)
    # On the stated elbow branches (q2 > 0, q4 < 0) and within the URDF's limits.
    assert np.all(jr.q[:, 1] > 0) and np.all(jr.q[:, 3] < 0)
    assert np.all(jr.q >= robot.lower_limits) and np.all(jr.q <= robot.upper_limits)
    # v and a are the derivatives of q and v (central differences, away from the jump at 2 s).
    inner = np.flatnonzero((np.abs(t - 2.0) > 2.5e-3) & (t > 0) & (t < 4))
    dq = (jr.q[inner + 1] - jr.q[inner - 1]) / 2e-3
    dv = (jr.v[inner + 1] - jr.v[inner - 1]) / 2e-3
    assert jr.v[inner] == pytest.approx(dq, abs=2e-4)
    assert jr.a[inner] == pytest.approx(dv, abs=2e-2)
    # The generic damped least squares path gives the same references.
    jr2 = tabulate_joint_reference(robot, FRAMES, t[::50], PaperReference(path=path).sample(t[::50]), SEED)
    assert jr2.q == pytest.approx(jr.q[::50], abs=1e-9)
    assert jr2.a == pytest.approx(jr.a[::50], abs=1e-7)


def test_bad_reference_settings() -> None:
    with pytest.raises(InputError, match="unknown path 'circle'; valid paths: 'line', 'arc'"):
        PaperReference(path="circle")
    with pytest.raises(InputError, match="radius must be"):
        PaperReference(radius=-1)
