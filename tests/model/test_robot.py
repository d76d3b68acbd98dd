"""Tests of ``dsc_framework.model.RobotModel``: rigid-body identities on the
paper robot and on small inline URDFs (conftest.py), the paper robot's own
facts, and the errors raised for bad input."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from dsc_framework import FrameNotFound, InputError, ModelError, RobotModel, URDFNotFound, urdf_path

N_STATES = 25

#: A tool frame and a link frame of each fixture robot, for wrenches.
WRENCH_FRAMES = {
    "paper_dual_arm": ("arm1_tip", "arm2_link1"),
    "planar_2link": ("tool", "link1"),
    "spatial_3dof": ("flange", "upper"),
}


def _states(robot: RobotModel, rng: np.random.Generator, n: int = N_STATES):
    for _ in range(n):
        q = robot.random_configuration(rng)
        yield q, rng.uniform(-2.0, 2.0, robot.nv), rng.uniform(-3.0, 3.0, robot.nv)


def _wrenches(robot: RobotModel, rng: np.random.Generator) -> dict[str, np.ndarray]:
    tool, link = WRENCH_FRAMES[robot.name]
    return {tool: rng.uniform(-20.0, 20.0, 3), link: rng.uniform(-5.0, 5.0, 6)}


def _mass_from_rnea(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """M column by column from RNEA (independent of CRBA's symmetrisation)."""
    zero = np.zeros(robot.nv)
    bias = robot.inverse_dynamics(q, zero, zero)
    return np.column_stack([robot.inverse_dynamics(q, zero, e) - bias for e in np.eye(robot.nv)])


# ---------------------------------------------------------------- identities
def test_mass_matrix_symmetric_positive_definite(any_robot: RobotModel, rng: np.random.Generator) -> None:
    for q, _, _ in _states(any_robot, rng):
        M = any_robot.mass_matrix(q)
        M_rnea = _mass_from_rnea(any_robot, q)
        scale = np.abs(M).max()
        assert np.abs(M_rnea - M_rnea.T).max() < 1e-12 * scale
        assert np.abs(M - M_rnea).max() < 1e-12 * scale
        eig = np.linalg.eigvalsh(M)
        assert eig[0] > 1e-6 * eig[-1], eig
        np.testing.assert_allclose(any_robot.minverse(q) @ M, np.eye(any_robot.nv), atol=1e-9)


def test_rnea_equals_mass_matrix_times_a_plus_nle(any_robot: RobotModel, rng: np.random.Generator) -> None:
    for q, v, a in _states(any_robot, rng):
        tau = any_robot.inverse_dynamics(q, v, a)
        expected = any_robot.mass_matrix(q) @ a + any_robot.nle(q, v) + any_robot.damping * v
        np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-10 * (1 + np.abs(expected).max()))
        C = any_robot.coriolis_matrix(q, v)
        np.testing.assert_allclose(C @ v + any_robot.gravity_torque(q), any_robot.nle(q, v), atol=1e-10)


def test_friction_counted_once(any_robot: RobotModel, rng: np.random.Generator) -> None:
    # erratum E3 of docs/paper.md: inverse dynamics adds B v exactly once
    q, v, a = next(_states(any_robot, rng))
    expected = any_robot.friction_torque(v)
    np.testing.assert_allclose(expected, any_robot.damping * v)
    raw = np.array(pin.rnea(any_robot.model, any_robot.model.createData(), q, v, a))
    np.testing.assert_allclose(any_robot.inverse_dynamics(q, v, a) - raw, expected, atol=1e-12)


def test_forward_dynamics_inverts_inverse_dynamics_with_wrenches(
    any_robot: RobotModel, rng: np.random.Generator
) -> None:
    for q, v, a in _states(any_robot, rng):
        w = _wrenches(any_robot, rng)
        tau = any_robot.inverse_dynamics(q, v, a, w)
        np.testing.assert_allclose(any_robot.forward_dynamics(q, v, tau, w), a, atol=1e-9)
        # the wrenches matter: without them the same torque gives another acceleration
        assert np.linalg.norm(any_robot.forward_dynamics(q, v, tau) - a) > 1e-3


def test_wrench_torque_equals_jacobian_transpose(any_robot: RobotModel, rng: np.random.Generator) -> None:
    for q, _, _ in _states(any_robot, rng):
        w = _wrenches(any_robot, rng)
        expected = np.zeros(any_robot.nv)
        for name, wi in w.items():
            expected += any_robot.frame_jacobian(q, name).T @ np.concatenate([wi, np.zeros(6 - wi.size)])
        np.testing.assert_allclose(any_robot.wrench_torque(q, w), expected, atol=1e-10)
        # and it is the difference of two inverse dynamics
        zero = np.zeros(any_robot.nv)
        diff = any_robot.inverse_dynamics(q, zero, zero) - any_robot.inverse_dynamics(q, zero, zero, w)
        np.testing.assert_allclose(diff, expected, atol=1e-10)


def test_mdot_minus_2c_is_skew_symmetric(any_robot: RobotModel, rng: np.random.Generator) -> None:
    eps = 1e-6
    for q, v, _ in _states(any_robot, rng):
        Md = (
            any_robot.mass_matrix(any_robot.integrate(q, eps * v))
            - any_robot.mass_matrix(any_robot.integrate(q, -eps * v))
        ) / (2 * eps)
        N = Md - 2.0 * any_robot.coriolis_matrix(q, v)
        assert np.abs(N + N.T).max() < 1e-7 * (1.0 + np.abs(Md).max())
        # the power form: v^T (Mdot/2 - C) v = 0
        assert abs(v @ (0.5 * Md - any_robot.coriolis_matrix(q, v)) @ v) < 1e-7 * (1.0 + np.abs(Md).max())


def test_jacobian_matches_finite_differences(any_robot: RobotModel, rng: np.random.Generator) -> None:
    eps = 1e-6
    for q, dv, _ in _states(any_robot, rng, 10):
        qp, qm = any_robot.integrate(q, eps * dv), any_robot.integrate(q, -eps * dv)
        for name in any_robot.frame_names:
            J = any_robot.frame_jacobian(q, name)
            Pp, Pm = any_robot.frame_placement(qp, name), any_robot.frame_placement(qm, name)
            lin = (Pp.translation - Pm.translation) / (2 * eps)
            ang = pin.log3(Pp.rotation @ Pm.rotation.T) / (2 * eps)
            np.testing.assert_allclose(J @ dv, np.concatenate([lin, ang]), atol=1e-7, err_msg=name)
            np.testing.assert_allclose(any_robot.frame_velocity(q, dv, name), J @ dv, atol=1e-12)


def test_frame_acceleration_is_derivative_of_frame_velocity(any_robot: RobotModel, rng: np.random.Generator) -> None:
    eps = 1e-6
    for q, v, a in _states(any_robot, rng, 10):
        qp, qm = any_robot.integrate(q, eps * v), any_robot.integrate(q, -eps * v)
        for name in WRENCH_FRAMES[any_robot.name]:
            fd = (any_robot.frame_velocity(qp, v + eps * a, name) - any_robot.frame_velocity(qm, v - eps * a, name)) / (
                2 * eps
            )
            acc = any_robot.frame_acceleration(q, v, a, name)
            # the linear part is the classical acceleration of the origin: d/dt of its world velocity
            np.testing.assert_allclose(acc[:3], fd[:3], atol=1e-6)
            np.testing.assert_allclose(acc[3:], fd[3:], atol=1e-6)
            J = any_robot.frame_jacobian(q, name)
            np.testing.assert_allclose(acc, J @ a + any_robot.frame_drift(q, v, name), atol=1e-10)


def _rk4_zero_net_torque(robot: RobotModel, q: np.ndarray, v: np.ndarray, h: float, steps: int):
    """RK4 on the manifold (Munthe-Kaas: each step writes q = q0 (+) xi and
    integrates xi' = dIntegrate(q0, xi)^-1 v, so it stays fourth order for a
    free flyer), with the torque B v that cancels the joint damping: zero net
    torque."""

    def acc(qs: np.ndarray, vs: np.ndarray) -> np.ndarray:
        return robot.forward_dynamics(qs, vs, robot.damping * vs)

    for _ in range(steps):

        def xi_dot(xi: np.ndarray, vs: np.ndarray, q0: np.ndarray = q) -> np.ndarray:
            return np.linalg.solve(pin.dIntegrate(robot.model, q0, xi, pin.ArgumentPosition.ARG1), vs)

        k1q, k1v = v, acc(q, v)
        v2 = v + 0.5 * h * k1v
        k2q, k2v = xi_dot(0.5 * h * k1q, v2), acc(robot.integrate(q, 0.5 * h * k1q), v2)
        v3 = v + 0.5 * h * k2v
        k3q, k3v = xi_dot(0.5 * h * k2q, v3), acc(robot.integrate(q, 0.5 * h * k2q), v3)
        v4 = v + h * k3v
        k4q, k4v = xi_dot(h * k3q, v4), acc(robot.integrate(q, h * k3q), v4)
        q = robot.integrate(q, h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q))
        v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q, v


def test_energy_conserved_without_damping_and_torque(any_robot: RobotModel, rng: np.random.Generator) -> None:
    for q0, v0, _ in _states(any_robot, rng, 3):
        e0 = any_robot.kinetic_energy(q0, v0) + any_robot.potential_energy(q0)
        q, v = _rk4_zero_net_torque(any_robot, q0, v0, 1e-3, 200)
        ke, pe = any_robot.kinetic_energy(q, v), any_robot.potential_energy(q)
        assert abs(ke + pe - e0) < 1e-7 * (any_robot.kinetic_energy(q0, v0) + abs(pe - any_robot.potential_energy(q0)))
        # it really moved (and, with gravity in the plane, exchanged energy)
        assert np.linalg.norm(any_robot.difference(q0, q)) > 0.05
        assert ke == pytest.approx(0.5 * v @ any_robot.mass_matrix(q) @ v, rel=1e-12)


def test_energy_decays_with_damping(planar_arm: RobotModel, rng: np.random.Generator) -> None:
    q, v = planar_arm.random_configuration(rng), np.array([1.0, -1.0])
    e0 = planar_arm.kinetic_energy(q, v) + planar_arm.potential_energy(q)
    power = -v @ planar_arm.friction_torque(v)  # dE/dt at zero torque [W]
    h = 1e-4
    a = planar_arm.forward_dynamics(q, v, np.zeros(2))
    q1, v1 = planar_arm.integrate(q, h * v + 0.5 * h * h * a), v + h * a
    e1 = planar_arm.kinetic_energy(q1, v1) + planar_arm.potential_energy(q1)
    assert (e1 - e0) / h == pytest.approx(power, rel=1e-2)


def test_gravity_torque_is_gradient_of_potential_energy(any_robot: RobotModel, rng: np.random.Generator) -> None:
    eps = 1e-6
    for q, dv, _ in _states(any_robot, rng, 10):
        dpe = (
            any_robot.potential_energy(any_robot.integrate(q, eps * dv))
            - any_robot.potential_energy(any_robot.integrate(q, -eps * dv))
        ) / (2 * eps)
        assert any_robot.gravity_torque(q) @ dv == pytest.approx(dpe, abs=1e-7)


def test_planar_arm_feels_gravity(planar_arm: RobotModel) -> None:
    # horizontal arm (q = 0): g(q) = moment of the weights about the joint axes.
    # Joint axis +y, links along +x: gravity (-z) turns them about +y (x cross -z = +y),
    # so the holding torque is negative: g = -9.81 * sum(m * lever) [N m].
    g = planar_arm.gravity_torque(np.zeros(2))
    np.testing.assert_allclose(g, [-9.81 * (2.0 * 0.25 + 1.2 * 0.7), -9.81 * 1.2 * 0.2], rtol=1e-12)


@pytest.mark.parametrize("fixture", ["spatial_arm", "floating_robot", "paper_robot"])
def test_integrate_difference_round_trip(fixture: str, request: pytest.FixtureRequest, rng) -> None:
    robot: RobotModel = request.getfixturevalue(fixture)
    if fixture != "paper_robot":
        assert robot.nq > robot.nv  # continuous joint (cos, sin), quaternion
    for q, dv, _ in _states(robot, rng):
        dv = 0.5 * dv / np.abs(dv).max()
        q1 = robot.integrate(q, dv)
        assert q1.shape == (robot.nq,)
        np.testing.assert_allclose(robot.difference(q, q1), dv, atol=1e-12)
        np.testing.assert_allclose(robot.difference(q1, robot.integrate(q1, -dv)), -dv, atol=1e-12)
        np.testing.assert_allclose(robot.difference(q, robot.integrate(q1, -dv)), 0.0, atol=1e-12)


def test_continuous_joint_is_unit_circle(spatial_arm: RobotModel, rng: np.random.Generator) -> None:
    assert (spatial_arm.nq, spatial_arm.nv) == (4, 3)
    sl = spatial_arm.joint_velocity_slice("yaw")
    assert sl == slice(0, 1)
    q = spatial_arm.random_configuration(rng)
    assert math.hypot(q[0], q[1]) == pytest.approx(1.0, abs=1e-12)
    q1 = spatial_arm.integrate(q, np.array([0.3, 0.0, 0.0]))
    turned = math.atan2(q1[1], q1[0]) - math.atan2(q[1], q[0])
    assert math.remainder(turned - 0.3, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert math.hypot(q1[0], q1[1]) == pytest.approx(1.0, abs=1e-12)


def test_floating_base_sizes_and_gravity(floating_robot: RobotModel) -> None:
    assert (floating_robot.nq, floating_robot.nv) == (11, 9)
    q = floating_robot.neutral()
    # free fall: zero torque, the whole robot accelerates at -9.81 m/s^2 (base linear acceleration)
    a = floating_robot.forward_dynamics(q, np.zeros(9), np.zeros(9))
    np.testing.assert_allclose(a[:3], [0.0, 0.0, -9.81], atol=1e-9)
    np.testing.assert_allclose(a[3:], 0.0, atol=1e-9)


def test_random_configuration_respects_limits_and_seed(any_robot: RobotModel) -> None:
    q1 = any_robot.random_configuration(np.random.default_rng(5))
    q2 = any_robot.random_configuration(np.random.default_rng(5))
    np.testing.assert_array_equal(q1, q2)
    assert np.all(q1 >= any_robot.lower_limits - 1e-12) and np.all(q1 <= any_robot.upper_limits + 1e-12)


def test_copy_is_independent_and_caller_model_untouched(paper_robot: RobotModel) -> None:
    original = pin.Model(paper_robot.model)
    other = RobotModel(original)
    other.model.damping[:] = 0.0
    assert np.all(original.damping == 110.0)
    clone = paper_robot.copy()
    assert clone.data is not paper_robot.data
    q = np.array([0.1, 0.2, 0.3, -0.4])
    np.testing.assert_allclose(clone.mass_matrix(q), paper_robot.mass_matrix(q))


def test_gravity_option(paper_robot: RobotModel) -> None:
    robot = RobotModel.from_urdf(urdf_path(), gravity=(0.0, -9.81, 0.0))
    np.testing.assert_allclose(robot.gravity, [0.0, -9.81, 0.0])
    assert np.abs(robot.gravity_torque(np.array([0.0, 0.5, 1.0, -0.5]))).max() > 1.0
    with pytest.raises(InputError, match="gravity must be 3 finite numbers"):
        RobotModel.from_urdf(urdf_path(), gravity=(0.0, 1.0))


# ---------------------------------------------------------------- the paper robot
def test_paper_robot_joints_and_frames(paper_robot: RobotModel) -> None:
    assert paper_robot.joint_names == ["arm1_joint1", "arm1_joint2", "arm2_joint1", "arm2_joint2"]
    assert (paper_robot.nq, paper_robot.nv) == (4, 4)
    for name in ("arm1_tip", "arm2_tip"):
        paper_robot.frame_id(name)
    masses = paper_robot.link_masses()
    assert list(masses.values()) == [1.5] * 4


def test_paper_robot_has_no_gravity_torque(paper_robot: RobotModel, rng: np.random.Generator) -> None:
    for q, v, _ in _states(paper_robot, rng, 50):
        np.testing.assert_allclose(paper_robot.gravity_torque(q), 0.0, atol=1e-12)
        np.testing.assert_allclose(paper_robot.nle(q, v), paper_robot.coriolis_matrix(q, v) @ v, atol=1e-12)
    np.testing.assert_allclose(paper_robot.gravity, [0.0, 0.0, -9.81])


def test_paper_robot_damping_is_110(paper_robot: RobotModel) -> None:
    np.testing.assert_array_equal(paper_robot.damping, [110.0] * 4)
    np.testing.assert_allclose(paper_robot.friction_torque(np.array([1.0, -2.0, 0.5, 0.0])), [110, -220, 55, 0])


def test_paper_robot_tips_at_full_reach(paper_robot: RobotModel) -> None:
    q = np.zeros(4)
    reach = 1.2 + 1.2
    np.testing.assert_allclose(paper_robot.frame_position(q, "arm1_tip"), [0.6 + reach, 0.0, 0.0], atol=1e-14)
    np.testing.assert_allclose(paper_robot.frame_position(q, "arm2_tip"), [-0.6 + reach, 0.0, 0.0], atol=1e-14)
    # at theta(0) = (0, 5pi/6, pi, -5pi/6) the tips start at (+-0.76, 0.6) (erratum E5 of docs/paper.md), to 1 cm
    q0 = np.array([0.0, 5 * math.pi / 6, math.pi, -5 * math.pi / 6])
    np.testing.assert_allclose(paper_robot.frame_position(q0, "arm1_tip")[:2], [0.76, 0.6], atol=0.01)
    np.testing.assert_allclose(paper_robot.frame_position(q0, "arm2_tip")[:2], [-0.76, 0.6], atol=0.01)


# ---------------------------------------------------------------- bad input
def test_missing_file(tmp_path) -> None:
    missing = tmp_path / "nowhere" / "robot.urdf"
    with pytest.raises(URDFNotFound, match="nowhere/robot.urdf"):
        RobotModel.from_urdf(missing)
    with pytest.raises(FileNotFoundError):  # the builtin, too
        RobotModel.from_urdf(str(missing))


def test_malformed_xml(tmp_path) -> None:
    with pytest.raises(ModelError, match="malformed"):
        RobotModel.from_urdf('<robot name="x"><link name="a"></robot>')
    path = tmp_path / "bad.urdf"
    path.write_text('<robot name="x"><link name="a">', encoding="utf-8")
    with pytest.raises(ModelError, match="malformed.*bad.urdf"):
        RobotModel.from_urdf(path)


def test_not_a_urdf(tmp_path) -> None:
    path = tmp_path / "other.xml"
    path.write_text("<sdf><model/></sdf>", encoding="utf-8")
    with pytest.raises(ModelError, match="expected <robot>"):
        RobotModel.from_urdf(path)


def test_urdf_pinocchio_rejects() -> None:
    bad = """<robot name="b"><link name="a"/><link name="c"/>
      <joint name="j" type="spinning"><parent link="a"/><child link="c"/></joint></robot>"""
    # The exception says who rejected which URDF, and why.
    with pytest.raises(ModelError, match=r"Pinocchio rejected the URDF <string>.*no known type \[spinning\]"):
        RobotModel.from_urdf(bad)


def test_empty_urdf_argument_file_and_folder(tmp_path) -> None:
    with pytest.raises(ModelError, match=r"no URDF given \(got ''\)"):
        RobotModel.from_urdf("")
    empty = tmp_path / "empty.urdf"
    empty.write_text("  \n", encoding="utf-8")
    with pytest.raises(ModelError, match="empty.urdf' is empty"):
        RobotModel.from_urdf(empty)
    with pytest.raises(ModelError, match="is a folder, not a URDF file"):
        RobotModel.from_urdf(tmp_path)


@pytest.mark.parametrize("mass", ["-1", "nan", "inf", "heavy"])
def test_bad_link_mass_is_named(mass: str) -> None:
    urdf = f"""<robot name="m"><link name="a"/>
      <link name="b"><inertial><mass value="{mass}"/>
        <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    with pytest.raises(ModelError, match=f"link 'b' in <string> has mass value='{mass}'; a mass must be a finite"):
        RobotModel.from_urdf(urdf)


def test_robot_without_moving_joint() -> None:
    with pytest.raises(ModelError, match="no moving joint"):
        RobotModel.from_urdf('<robot name="static"><link name="a"/></robot>')


def test_unknown_frame_lists_valid_frames(paper_robot: RobotModel) -> None:
    q = np.zeros(4)
    with pytest.raises(FrameNotFound, match="unknown frame 'arm3_tip'.*'arm1_tip'.*'arm2_tip'"):
        paper_robot.frame_position(q, "arm3_tip")
    with pytest.raises(LookupError, match="arm1_tip"):
        paper_robot.wrench_torque(q, {"arm3_tip": [1.0, 0.0, 0.0]})
    with pytest.raises(FrameNotFound) as info:
        paper_robot.frame_jacobian(q, "nope")
    assert "arm1_tip" in info.value.valid and info.value.name == "nope"


def test_wrong_size_or_non_finite_q_and_v(paper_robot: RobotModel) -> None:
    good = np.zeros(4)
    with pytest.raises(InputError, match=r"q has shape \(3,\), expected \(4,\)"):
        paper_robot.mass_matrix(np.zeros(3))
    with pytest.raises(InputError, match=r"q has non-finite entries at indices \[2\]"):
        paper_robot.mass_matrix(np.array([0.0, 0.0, np.nan, 0.0]))
    with pytest.raises(InputError, match=r"v has shape \(5,\)"):
        paper_robot.nle(good, np.zeros(5))
    with pytest.raises(InputError, match="v has non-finite"):
        paper_robot.forward_dynamics(good, np.array([np.inf, 0, 0, 0]), good)
    with pytest.raises(InputError, match="tau has shape"):
        paper_robot.forward_dynamics(good, good, np.zeros((2, 2)))
    with pytest.raises(InputError, match="a has non-finite"):
        paper_robot.inverse_dynamics(good, good, np.array([0, 0, 0, np.nan]))
    with pytest.raises(InputError, match="must be a vector of 4 numbers"):
        paper_robot.check_q("not numbers")
    with pytest.raises(ValueError):  # InputError is a ValueError
        paper_robot.integrate(good, np.zeros(2))


def test_wrench_of_wrong_length(paper_robot: RobotModel) -> None:
    q = np.zeros(4)
    with pytest.raises(InputError, match=r"wrench at frame 'arm1_tip' has shape \(4,\); expected \(3,\)"):
        paper_robot.wrench_torque(q, {"arm1_tip": [1.0, 2.0, 3.0, 4.0]})
    with pytest.raises(InputError, match="wrench at frame 'arm2_tip' is not finite"):
        paper_robot.inverse_dynamics(q, q, q, {"arm2_tip": [np.nan, 0.0, 0.0]})
    with pytest.raises(InputError, match="must be 3 or 6 numbers"):
        paper_robot.forward_dynamics(q, q, q, {"arm2_tip": "xyz"})


def test_wrench_of_wrong_shape(paper_robot: RobotModel) -> None:
    # Two forces in one (2, 3) array are not taken as one (force, torque) 6-vector.
    with pytest.raises(InputError, match=r"wrench at frame 'arm1_tip' has shape \(2, 3\)"):
        paper_robot.wrench_torque(np.zeros(4), {"arm1_tip": np.ones((2, 3))})


def test_rejected_urdf_message_names_the_missing_link() -> None:
    bad = """<robot name="b"><link name="c"/>
      <joint name="j" type="revolute"><parent link="missing_parent"/><child link="c"/>
      <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    with pytest.raises(ModelError, match="joint 'j' in <string> names parent link 'missing_parent', which does not"):
        RobotModel.from_urdf(bad)


def test_unchecked_fast_paths_match_checked(any_robot: RobotModel, rng: np.random.Generator) -> None:
    for q, v, a in _states(any_robot, rng, 5):
        w = _wrenches(any_robot, rng)
        items = any_robot.wrench_items(w)
        tau = any_robot.inverse_dynamics(q, v, a, w)
        np.testing.assert_allclose(any_robot.inverse_dynamics_unchecked(q, v, a, items), tau, atol=1e-12)
        np.testing.assert_allclose(any_robot.forward_dynamics_unchecked(q, v, tau, items), a, atol=1e-9)
        # no wrenches: the reused fext buffer is cleared
        np.testing.assert_allclose(
            any_robot.forward_dynamics_unchecked(q, v, tau), any_robot.forward_dynamics(q, v, tau), atol=1e-12
        )


ONE_LINK = """<robot name="r"><link name="base"/>
  <link name="l1"><inertial><origin xyz="{xyz}"/><mass value="1"/>
    <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="{upper}" effort="10" velocity="1"/></joint></robot>"""


@pytest.mark.parametrize(
    "values, match",
    [
        ({"ixx": "nan"}, r"link 'l1' in <string>: <inertia ixx='nan'> is not a finite number"),
        ({"ixx": "inf"}, r"<inertia ixx='inf'> is not a finite number; the URDF parser would take it as 0"),
        ({"ixx": "abc"}, r"<inertia ixx='abc'> is not a finite number"),
        ({"xyz": "0 0"}, r"link 'l1' in <string>: <origin xyz='0 0'> is not 3 finite numbers"),
        ({"xyz": "0 nan 0"}, r"<origin xyz='0 nan 0'> is not 3 finite numbers"),
        ({"upper": "one"}, r"joint 'j1' in <string>: <limit upper='one'> is not a finite number"),
    ],
)
def test_numbers_the_urdf_parser_cannot_read_are_refused(values: dict[str, str], match: str) -> None:
    text = ONE_LINK.format(**{"xyz": "0 0 0.1", "ixx": "0.01", "upper": "1", **values})
    with pytest.raises(ModelError, match=match):
        RobotModel.from_urdf(text)


def test_a_sound_one_link_urdf_loads() -> None:
    robot = RobotModel.from_urdf(ONE_LINK.format(xyz="0 0 0.1", ixx="0.02", upper="1"))
    assert robot.model.inertias[1].inertia[0, 0] == pytest.approx(0.02)


def test_too_many_joints_are_refused() -> None:
    from dsc_framework.model.robot import MAX_JOINTS

    links = "".join(f'<link name="l{i}"/>' for i in range(MAX_JOINTS + 2))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        for i in range(MAX_JOINTS + 1)
    )
    with pytest.raises(ModelError, match=rf"has {MAX_JOINTS + 1} moving joints .* at most {MAX_JOINTS} moving joints"):
        RobotModel.from_urdf(f'<robot name="big">{links}{joints}</robot>')


def test_text_that_is_not_a_urdf_is_not_taken_for_a_path() -> None:
    with pytest.raises(ModelError, match=r"the text given as a URDF \(24 characters\) is not a URDF") as info:
        RobotModel.from_urdf("line one\nsecret line two")
    assert "secret" not in str(info.value)
