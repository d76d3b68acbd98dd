"""Tests of ``dsc_framework.verify.checks``: the identity checks pass on sound models,
fail (without raising) on broken ones, and the summary describes the model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dsc_framework import InputError, RobotModel
from dsc_framework.verify.checks import (
    CHECK_NAMES,
    CheckResult,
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
    assert format_report(results).endswith(f"{len(CHECK_NAMES)} of {len(CHECK_NAMES)} checks passed")
