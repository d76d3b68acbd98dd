"""References: the paper's (eq. 24-26) with exact derivatives, joint-space
sinusoids and waypoints, and joint references tabulated consistently with the
task-space ones."""

import math

import numpy as np
import pytest

from dsc_framework import IKError, InputError, RobotModel
from dsc_framework.errors import SettingError
from dsc_framework.references.ik import TwoLinkIK
from dsc_framework.references.joint import JointSpaceReference, joint_space_reference
from dsc_framework.references.paper import PaperReference
from dsc_framework.references.paths import exp_profile
from dsc_framework.references.tabulate import joint_space_tabulate, limit_violations, tabulate_joint_reference

SEED = np.array([0.0, 5 * math.pi / 6, math.pi, -5 * math.pi / 6])
FRAMES = ["arm1_tip", "arm2_tip"]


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
    # The acceleration jumps by 20 |c_i - c_f| in x on the line (docs/paper.md#reference).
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


def test_tabulation_failure_says_when_and_which_frame(robot: RobotModel, chains: list[TwoLinkIK]) -> None:
    t = np.arange(0.0, 0.05, 0.01)
    task = PaperReference(p_i=((3.0, 0.6), (-0.76, 0.6))).sample(t)  # tip 1 starts 3.0 m out: beyond its 2.4 m
    for with_chains in (chains, None):
        with pytest.raises(IKError, match=r"^inverse kinematics failed at t = 0 s: .*'arm1_tip'") as info:
            tabulate_joint_reference(robot, FRAMES, t, task, SEED, with_chains)
        err = info.value
        assert err.time == 0.0 and err.frame == "arm1_tip"
        assert err.target == pytest.approx([3.0, 0.6, 0.0])
        assert err.residual is not None and err.residual > 0


def test_joint_sine_takes_numbers_or_one_per_joint() -> None:
    t = np.linspace(0.0, 2.0, 201)
    theta0 = np.array([0.1, 0.2, 0.3, 0.4])
    scalar = joint_space_reference({"kind": "joint", "amplitude": 0.2, "frequency": 0.5}, 4)
    listed = joint_space_reference({"kind": "joint", "amplitude": [0.2] * 4, "frequency": [0.5] * 4}, 4)
    unsized = joint_space_reference({"kind": "joint", "amplitude": 0.2, "frequency": 0.5})
    expect = listed.sample(t, theta0)
    for ref in (scalar, unsized):
        got = ref.sample(t, theta0)
        for a, b in zip(got, expect, strict=True):
            assert a.shape == (t.size, 4)
            assert a == pytest.approx(b, abs=1e-15)
    th, thd, thdd = expect
    assert th[:, 2] == pytest.approx(0.3 + 0.2 * np.sin(math.pi * t))
    assert thd[:, 2] == pytest.approx(0.2 * math.pi * np.cos(math.pi * t))
    assert thdd[:, 2] == pytest.approx(-0.2 * math.pi**2 * np.sin(math.pi * t))


def test_joint_sine_sizes_are_checked() -> None:
    with pytest.raises(SettingError, match=r"^reference\.amplitude: has 3 entries; the robot has 4 controlled joints$"):
        joint_space_reference({"kind": "joint", "amplitude": [0.1, 0.2, 0.3]}, 4)
    ref = JointSpaceReference("sine", amplitude=np.ones(3))
    with pytest.raises(
        InputError, match=r"^joint reference amplitude has 3 entries; the robot has 4 joint coordinates$"
    ):
        ref.sample(np.zeros(2), np.zeros(4))


def test_scalar_joint_sine_tabulates_on_the_paper_robot(robot: RobotModel) -> None:
    t = np.arange(0.0, 1.0 + 1e-9, 1e-3)
    ref = joint_space_reference({"kind": "joint", "amplitude": 0.2, "frequency": 0.5}, robot.nv)
    jr = joint_space_tabulate(robot, ref, t, np.zeros(4))  # arm 2's elbow at its upper limit 0
    assert jr.q.shape == (t.size, robot.nq) and jr.v.shape == jr.a.shape == (t.size, robot.nv)
    assert jr.v[1:-1] == pytest.approx((jr.q[2:] - jr.q[:-2]) / 2e-3, abs=1e-5)
    found = limit_violations(robot, jr)
    assert found and all("the reference" in msg for msg in found)
    assert any("'arm2_joint2'" in msg and "above its upper limit" in msg for msg in found)
