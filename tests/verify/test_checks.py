"""Tests of ``dsc_framework.verify.checks``: the identity checks pass on sound models,
fail (without raising) on broken ones, and the summary describes the model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dsc_framework import InputError, RobotModel
from dsc_framework.cli import main
from dsc_framework.model.robots import has_example_robot_data, resolve_robot
from dsc_framework.verify.checks import (
    CHECK_NAMES,
    CheckResult,
    conditioning_line,
    format_report,
    model_summary,
    run_identity_checks,
    tool_frames,
)


def _by_name(results: list[CheckResult]) -> dict[str, CheckResult]:
    return {r.name: r for r in results}


def test_all_checks_pass_on_sound_models(any_robot: RobotModel) -> None:
    results = run_identity_checks(any_robot, n_states=8, seed=1)
    assert [r.name for r in results] == list(CHECK_NAMES)
    failed = [r for r in results if not r.passed]
    assert not failed, format_report(failed)
    for r in results:
        assert math.isfinite(r.worst_error) and math.isfinite(r.tolerance)
        if r.bound == "max":
            assert 0.0 <= r.worst_error <= r.tolerance
    # the ones that are exact up to rounding are far inside their tolerance
    exact = _by_name(results)
    for name in ("rnea_equals_M_a_plus_nle", "wrench_torque_equals_JT_w", "integrate_difference_round_trip"):
        assert exact[name].worst_error < 1e-12, exact[name]


def test_energy_check_sees_gravity_exchange(planar_arm: RobotModel) -> None:
    # with gravity in the arm's plane the potential energy changes: the check is not trivial
    r = _by_name(run_identity_checks(planar_arm, n_states=3))["energy_conservation"]
    # RK4 is fourth order: halving the step divides the energy error by about 16
    assert r.passed and 1.0 / 32.0 < r.worst_error < 1.0 / 8.0
    assert "RK4" in r.detail and "fourth-order" in r.detail


def test_checks_are_reproducible(paper_robot: RobotModel) -> None:
    a = run_identity_checks(paper_robot, n_states=4, seed=3)
    b = run_identity_checks(paper_robot, n_states=4, seed=3)
    assert [r.worst_error for r in a] == [r.worst_error for r in b]


def test_massless_link_fails_positive_definiteness_without_raising(massless_link_urdf: str) -> None:
    robot = RobotModel.from_urdf(massless_link_urdf)
    results = _by_name(run_identity_checks(robot, n_states=5))
    pd = results["mass_matrix_positive_definite"]
    assert pd.passed is False
    assert pd.bound == "min" and pd.worst_error <= pd.tolerance
    assert "massless bodies: j2" in pd.detail
    for name in ("forward_inverts_inverse", "energy_conservation"):
        assert results[name].passed is False and "not run" in results[name].detail
    # the identities that do not need M^-1 still hold
    assert results["rnea_equals_M_a_plus_nle"].passed
    assert results["wrench_torque_equals_JT_w"].passed
    report = format_report(list(results.values()))
    assert "FAIL  mass_matrix_positive_definite" in report and "3 FAILED" in report


class _WrongCoriolis(RobotModel):
    """C(q, v) 10 % too large: C v + g != nle and Mdot - 2C is not skew."""

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return 1.1 * super().coriolis_matrix(q, v)


class _WrongWrench(RobotModel):
    """Wrench torques with the wrong sign."""

    def wrench_torque(self, q, wrenches):  # type: ignore[no-untyped-def]
        return -super().wrench_torque(q, wrenches)


class _BrokenJacobian(RobotModel):
    """Raises from frame_jacobian."""

    def frame_jacobian(self, q: np.ndarray, frame: str) -> np.ndarray:
        raise RuntimeError("no Jacobian today")


class _LeakyDynamics(RobotModel):
    """Forward dynamics 1 % too fast: not the inverse of RNEA, energy not conserved."""

    def forward_dynamics(self, q, v, tau, wrenches=None):  # type: ignore[no-untyped-def]
        return 1.01 * super().forward_dynamics(q, v, tau, wrenches)


def test_wrong_terms_are_detected(spatial_arm: RobotModel) -> None:
    results = _by_name(run_identity_checks(_WrongCoriolis(spatial_arm.model), n_states=5))
    assert not results["coriolis_matrix_consistent"].passed
    assert results["coriolis_matrix_consistent"].worst_error > 1e-3
    assert not results["mdot_minus_2c_skew"].passed
    assert results["rnea_equals_M_a_plus_nle"].passed

    results = _by_name(run_identity_checks(_WrongWrench(spatial_arm.model), n_states=5))
    assert not results["wrench_torque_equals_JT_w"].passed
    assert results["wrench_torque_equals_JT_w"].worst_error > 0.1

    results = _by_name(run_identity_checks(_LeakyDynamics(spatial_arm.model), n_states=5))
    assert not results["forward_inverts_inverse"].passed
    assert not results["energy_conservation"].passed
    assert results["energy_conservation"].worst_error > 1e-4


def test_a_check_that_raises_is_reported(paper_robot: RobotModel) -> None:
    results = _by_name(run_identity_checks(_BrokenJacobian(paper_robot.model), n_states=2))
    for name in ("wrench_torque_equals_JT_w", "jacobian_finite_difference"):
        r = results[name]
        assert r.passed is False and math.isnan(r.worst_error)
        assert r.detail == "raised RuntimeError: no Jacobian today"
    assert results["mass_matrix_positive_definite"].passed


def test_bad_arguments(paper_robot: RobotModel) -> None:
    with pytest.raises(InputError, match="n_states must be >= 1"):
        run_identity_checks(paper_robot, n_states=0)


def test_check_result_is_frozen() -> None:
    r = CheckResult("x", True, 0.0, 1.0, "d")
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.passed = False  # type: ignore[misc]
    assert "PASS  x" in format_report([r]) and "1 of 1 checks passed" in format_report([r])


def test_summary_of_paper_robot(paper_robot: RobotModel) -> None:
    text = model_summary(paper_robot)
    assert "robot 'paper_dual_arm'" in text
    assert "nq = 4, nv = 4 (nq == nv)" in text
    assert text.count(": RZ,") == 4
    assert text.count("damping [110]") == 4
    assert "arm1_joint2: RZ, q[1:2] (nq 1), v[1:2] (nv 1), position [0]..[3.142]" in text
    assert "tool-like leaf frames: arm1_tip, arm2_tip" in text
    assert "total mass [kg]: 6 moving" in text and "fixed to the world" not in text
    assert "gravity [m/s^2]: [0, 0, -9.81]" in text
    assert tool_frames(paper_robot) == ["arm1_tip", "arm2_tip"]


def test_summary_of_other_models(spatial_arm: RobotModel, floating_robot: RobotModel, massless_link_urdf: str) -> None:
    text = model_summary(spatial_arm)
    assert "nq = 4, nv = 3 (nq != nv" in text
    assert "yaw: RUBZ, q[0:2] (nq 2), v[0:1] (nv 1)" in text
    assert "tool-like leaf frames: flange" in text
    assert f"total mass [kg]: {1.5 + 1.0 + 0.6:.6g} moving, plus 3 fixed to the world" in text
    text = model_summary(floating_robot)
    assert "root_joint: FreeFlyer, q[0:7] (nq 7), v[0:6] (nv 6)" in text
    assert "nq = 11, nv = 9" in text
    assert "total mass [kg]: 6.1 moving\n" in text + "\n"  # the base link floats with the root joint
    text = model_summary(RobotModel.from_urdf(massless_link_urdf))
    assert "WARNING: massless moving bodies: j2" in text


def test_default_run_on_paper_robot(paper_robot: RobotModel) -> None:
    results = run_identity_checks(paper_robot)
    assert all(r.passed for r in results), format_report(results)
    assert "20 states" in _by_name(results)["rnea_equals_M_a_plus_nle"].detail
    assert f"\n{len(CHECK_NAMES)} of {len(CHECK_NAMES)} checks passed\nslowest check: " in format_report(results)


# ---------------------------------------------------------------- any robot: one joint, many, bad inertias
needs_erd = pytest.mark.skipif(
    not has_example_robot_data(), reason="needs the optional example-robot-data: pip install 'dsc_framework[robots]'"
)

ONE_JOINT_URDF = """<robot name="one_joint"><link name="base"/>
  <joint name="hinge" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="5" velocity="3"/><dynamics damping="0.1"/></joint>
  <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>
    <inertia ixx="0.001" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="tip_joint" type="fixed"><parent link="arm"/><child link="tip"/><origin xyz="0.4 0 0"/></joint>
  <link name="tip"/></robot>"""

BAD_INERTIA_URDF = """<robot name="bad"><link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="good_link"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <link name="good_link"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
  </inertial></link>
  <joint name="j2" type="revolute"><parent link="good_link"/><child link="bad_link"/><origin xyz="0.3 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <link name="bad_link"><inertial><origin xyz="0.1 0 0"/><mass value="{mass}"/>
    <inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial></link></robot>"""


def test_every_check_runs_on_a_one_joint_robot() -> None:
    robot = RobotModel.from_urdf(ONE_JOINT_URDF)
    results = run_identity_checks(robot, n_states=4)
    assert all(r.passed for r in results), format_report(results)
    jac = _by_name(results)["jacobian_finite_difference"]
    assert jac.worst_error < 1e-8 and "frames x 4 states" in jac.detail


def test_empty_position_ranges_are_sampled(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # lower = upper = 0 means "no limits" in many URDFs: the states must still move the joint,
    # else dM/dt and C vanish together and the skew check compares rounding noise
    text = ONE_JOINT_URDF.replace('lower="-2" upper="2"', 'lower="0" upper="0"')
    results = run_identity_checks(RobotModel.from_urdf(text), n_states=4)
    assert all(r.passed for r in results), format_report(results)


@pytest.mark.parametrize(
    ("mass", "moments", "why"),
    [
        (1.0, (0.001, 0.001, 0.01), "triangle inequality"),
        (1.0, (-0.01, 0.02, 0.02), "not positive (semi-)definite"),
        (0.0, (0.01, 0.01, 0.01), "mass 0 kg"),
    ],
)
def test_impossible_inertia_fails_naming_the_link(mass: float, moments: tuple[float, ...], why: str) -> None:
    text = BAD_INERTIA_URDF.format(mass=mass, ixx=moments[0], iyy=moments[1], izz=moments[2])
    results = _by_name(run_identity_checks(RobotModel.from_urdf(text), n_states=2))
    r = results["inertias_physical"]
    assert not r.passed and r.worst_error == 1.0
    assert "body of joint j2 (links bad_link)" in r.detail and why in r.detail
    assert "good_link" not in r.detail


def test_a_negative_mass_is_refused_when_loading_naming_the_link() -> None:
    from dsc_framework.errors import ModelError

    text = BAD_INERTIA_URDF.format(mass=-1.0, ixx=0.01, iyy=0.01, izz=0.01)
    with pytest.raises(ModelError, match="link 'bad_link' .* has mass value='-1.0'"):
        RobotModel.from_urdf(text)


def test_sound_and_point_mass_inertias_pass() -> None:
    # a rod's moments sit on the triangle inequality (0 + I = I); a point mass has none
    for moments in ((0.0, 0.01, 0.01), (0.0, 0.0, 0.0), (0.003, 0.004, 0.005)):
        text = BAD_INERTIA_URDF.format(mass=0.5, ixx=moments[0], iyy=moments[1], izz=moments[2])
        r = _by_name(run_identity_checks(RobotModel.from_urdf(text), n_states=1))["inertias_physical"]
        assert r.passed, r.detail


def test_continuous_joints_print_as_continuous(spatial_arm: RobotModel) -> None:
    text = model_summary(spatial_arm)
    assert "yaw: RUBZ, q[0:2] (nq 2), v[0:1] (nv 1), position continuous," in text
    assert "1.01" not in text


def test_tolerances_say_what_they_scale_with(spatial_arm: RobotModel) -> None:
    results = _by_name(run_identity_checks(spatial_arm, n_states=3))
    fi = results["forward_inverts_inverse"]
    assert "10 nv eps cond(M)" in fi.detail and fi.tolerance > 1e-9
    assert "cond(M)" in results["energy_conservation"].detail
    line = conditioning_line(spatial_arm, n_states=3)
    assert line.startswith("conditioning over 3 states: cond(M) up to ") and "scale with cond(M)" in line
    assert all(r.seconds >= 0.0 for r in results.values())
    assert "slowest check: " in format_report(list(results.values()))


def _erd(name: str) -> RobotModel:
    return RobotModel.from_urdf(resolve_robot(f"example-robot-data:{name}").text())


@needs_erd
@pytest.mark.parametrize("name", ["kinova", "so100", "double_pendulum", "double_pendulum_continuous"])
def test_representative_robots_pass(name: str) -> None:
    # the four that gave false alarms with a fixed RK4 step and fixed tolerances
    robot = _erd(name)
    for seed in (0, 1):
        results = run_identity_checks(robot, n_states=5, seed=seed)
        assert all(r.passed for r in results), format_report(results)


@needs_erd
def test_a_real_robot_with_impossible_inertias_fails() -> None:
    robot = _erd("romeo_description/urdf/romeo_small.urdf")
    r = _by_name(run_identity_checks(robot, n_states=2))["inertias_physical"]
    assert not r.passed and r.worst_error == 2.0
    assert "RShoulderYawLink" in r.detail and "RElbowYawLink" in r.detail and "triangle" in r.detail


NEARLY_SINGULAR_URDF = """<robot name="needle"><link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="disc"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="disc"><inertial><mass value="1"/><inertia ixx="0.5" iyy="0.5" izz="1" ixy="0" ixz="0" iyz="0"/>
  </inertial></link>
  <joint name="j2" type="revolute"><parent link="disc"/><child link="needle"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="needle"><inertial><mass value="0.1"/><inertia ixx="0.01" iyy="0.01" izz="1e-11" ixy="0" ixz="0" iyz="0"/>
  </inertial></link></robot>"""


def test_energy_check_fails_when_rounding_hides_everything() -> None:
    # a needle spinning about its own axis: cond(M) ~ 1e11, rounding alone exceeds 1e-4 of the energy
    results = _by_name(run_identity_checks(RobotModel.from_urdf(NEARLY_SINGULAR_URDF), n_states=2))
    assert results["mass_matrix_positive_definite"].passed and results["inertias_physical"].passed
    r = results["energy_conservation"]
    assert not r.passed and math.isnan(r.worst_error)
    assert "too ill-conditioned" in r.detail and "nearly singular" in r.detail


def test_cli_check_model_on_a_one_joint_file(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "one.urdf"
    path.write_text(ONE_JOINT_URDF.replace('type="revolute"', 'type="continuous"'))
    assert main(["check-model", str(path), "--states", "3"]) == 0
    out = capsys.readouterr().out
    assert "hinge: RUBY, q[0:2] (nq 2), v[0:1] (nv 1), position continuous," in out
    assert "conditioning over 3 states: cond(M) up to 1," in out
    assert "all model identities hold" in out and "slowest check: " in out


@needs_erd
def test_cli_floating_body_needs_free_flyer(capsys) -> None:  # type: ignore[no-untyped-def]
    spec = "example-robot-data:hector_description/robots/quadrotor_base.urdf"
    assert main(["check-model", spec]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no moving joint on a fixed base (nv = 0): add --free-flyer" in err
    assert main(["check-model", spec, "--free-flyer", "--states", "3"]) == 0
    assert "root_joint: FreeFlyer" in capsys.readouterr().out


def test_limits_lower_than_upper_and_negative_damping_fail(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    text = """<robot name="r"><link name="base"/>
      <link name="l1"><inertial><mass value="1"/><origin xyz="0.1 0 0"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
      <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
        <limit lower="{lower}" upper="-1" effort="10" velocity="1"/><dynamics damping="{damping}"/></joint></robot>"""
    bad = RobotModel.from_urdf(text.format(lower="1", damping="-0.5"))
    r = _by_name(run_identity_checks(bad, n_states=2))["joint_parameters"]
    assert not r.passed and r.worst_error == 2.0
    assert r.detail == "joint 'j1': lower 1 > upper -1; joint 'j1': damping -0.5 < 0"
    good = RobotModel.from_urdf(text.format(lower="-2", damping="0.5"))
    assert _by_name(run_identity_checks(good, n_states=2))["joint_parameters"].passed
    path = tmp_path / "bad.urdf"
    path.write_text(text.format(lower="1", damping="-0.5"))
    assert main(["check-model", str(path), "--states", "2"]) == 1
    out = capsys.readouterr().out
    assert "FAIL  joint_parameters" in out and "SOME MODEL IDENTITIES FAIL" in out
