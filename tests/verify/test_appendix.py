"""Tests of ``dsc_framework.verify.appendix`` (the paper's closed form) against
Pinocchio on the shipped URDF, and of the paper's errata (docs/paper.md#errata)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dsc_framework import InputError, RobotModel
from dsc_framework.model.description import PaperRobotParameters, paper_robot_urdf
from dsc_framework.verify import appendix as ap

N_STATES = 300


@pytest.fixture
def states() -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(q [rad], v [rad/s], F [N]) at random: any angles (the closed form
    holds everywhere), speeds up to 3 rad/s, forces up to 40 N."""
    rng = np.random.default_rng(7)
    return [
        (rng.uniform(-math.pi, math.pi, 4), rng.uniform(-3.0, 3.0, 4), rng.uniform(-40.0, 40.0, 4))
        for _ in range(N_STATES)
    ]


def _tip_wrenches(F: np.ndarray) -> dict[str, list[float]]:
    """The forces F = (F1, Fs1y, F2, Fs2y) as world forces on the tips:
    (+F1, -Fs1y) on arm 1's, (-F2, -Fs2y) on arm 2's (docs/paper.md)."""
    F1, Fs1y, F2, Fs2y = F
    return {"arm1_tip": [F1, -Fs1y, 0.0], "arm2_tip": [-F2, -Fs2y, 0.0]}


def _power_balance(q: np.ndarray, v: np.ndarray, printed: bool) -> float:
    """q'^T (M' q' / 2 - C q') [W], zero for a correct Coriolis vector."""
    Md = ap.mass_matrix_derivative(q, v)
    return float(v @ (0.5 * Md @ v - ap.coriolis_vector(q, v, printed=printed)))


# ---------------------------------------------------------------- against Pinocchio
def test_mass_matrix_matches_pinocchio(paper_robot: RobotModel, states) -> None:
    worst = max(np.abs(ap.mass_matrix(q) - paper_robot.mass_matrix(q)).max() for q, _, _ in states)
    assert worst < 1e-10


def test_coriolis_matches_pinocchio(paper_robot: RobotModel, states) -> None:
    worst = 0.0
    worst_printed = 0.0
    for q, v, _ in states:
        pin_cv = paper_robot.nle(q, v)  # G = 0: nle = C q'
        np.testing.assert_allclose(paper_robot.coriolis_matrix(q, v) @ v, pin_cv, atol=1e-10)
        worst = max(worst, np.abs(ap.coriolis_vector(q, v) - pin_cv).max())
        worst_printed = max(worst_printed, np.abs(ap.coriolis_vector(q, v, printed=True) - pin_cv).max())
    assert worst < 1e-10
    # erratum E1 of docs/paper.md: the printed c11/c31 are not what the URDF's physics gives
    assert worst_printed > 1.0, worst_printed


def test_interaction_torque_matches_pinocchio_wrenches(paper_robot: RobotModel, states) -> None:
    worst = 0.0
    for q, _, F in states:
        worst = max(worst, np.abs(ap.interaction_torque(q, F) - paper_robot.wrench_torque(q, _tip_wrenches(F))).max())
    assert worst < 1e-10


def test_forward_dynamics_matches_pinocchio(paper_robot: RobotModel, states) -> None:
    rng = np.random.default_rng(3)
    for q, v, F in states[:50]:
        u, W = rng.uniform(-300, 300, 4), rng.uniform(-6, 6, 4)
        expected = paper_robot.forward_dynamics(q, v, u - W, _tip_wrenches(F))
        np.testing.assert_allclose(ap.forward_dynamics(q, v, u, F, W), expected, atol=1e-9)
        # eq. 8 solved for u is Pinocchio's inverse dynamics
        a = ap.forward_dynamics(q, v, u, F, W)
        np.testing.assert_allclose(paper_robot.inverse_dynamics(q, v, a, _tip_wrenches(F)), u - W, atol=1e-9)


def test_tip_kinematics_match_pinocchio(paper_robot: RobotModel, states) -> None:
    for q, _, _ in states[:50]:
        tips = ap.tip_positions(q)
        J = ap.tip_jacobians(q)
        for i, name in enumerate(("arm1_tip", "arm2_tip")):
            np.testing.assert_allclose(tips[i], paper_robot.frame_position(q, name)[:2], atol=1e-12)
            sl = slice(2 * i, 2 * i + 2)
            np.testing.assert_allclose(J[i], paper_robot.frame_jacobian(q, name)[:2, sl], atol=1e-12)


def test_parameters_from_generated_urdf() -> None:
    # not Table 1: the agreement above is not a coincidence of the default numbers
    params = PaperRobotParameters(
        link_mass=2.3, link_inertia=0.31, link_length=0.9, com_distance=0.35, damping=7.0, base_distance=0.8
    )
    robot = RobotModel.from_urdf(paper_robot_urdf(params))
    p = ap.AppendixParameters.from_paper_robot(params)
    assert p.m_link == (2.3,) * 4 and p.d2 == 0.8 and p.mu == 0.35
    rng = np.random.default_rng(11)
    for _ in range(50):
        q, v, F = rng.uniform(-3, 3, 4), rng.uniform(-3, 3, 4), rng.uniform(-10, 10, 4)
        np.testing.assert_allclose(ap.mass_matrix(q, p), robot.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(ap.coriolis_vector(q, v, p), robot.nle(q, v), atol=1e-11)
        np.testing.assert_allclose(ap.friction_vector(v, p), robot.friction_torque(v), atol=1e-12)
        np.testing.assert_allclose(ap.interaction_torque(q, F, p), robot.wrench_torque(q, _tip_wrenches(F)), atol=1e-11)
        np.testing.assert_allclose(ap.tip_positions(q, p)[0], robot.frame_position(q, "arm1_tip")[:2], atol=1e-12)


# ---------------------------------------------------------------- the Jacobian's sign folding
def test_jacobian_transpose_is_tip_jacobians_with_force_directions(states) -> None:
    fold1, fold2 = np.diag([1.0, -1.0]), np.diag([-1.0, -1.0])
    for q, _, _ in states[:50]:
        JT = ap.jacobian_transpose(q)
        J = ap.tip_jacobians(q)
        np.testing.assert_allclose(JT[0:2, 0:2], J[0].T @ fold1, atol=1e-15)
        np.testing.assert_allclose(JT[2:4, 2:4], J[1].T @ fold2, atol=1e-15)
        assert not JT[0:2, 2:4].any() and not JT[2:4, 0:2].any()


def test_jacobian_transpose_printed_entries_at_one_state() -> None:
    q = np.array([0.3, 1.1, 2.4, -0.9])
    L = 1.2
    JT = ap.jacobian_transpose(q)
    s1, c1, s12, c12 = math.sin(0.3), math.cos(0.3), math.sin(1.4), math.cos(1.4)
    s3, c3, s34, c34 = math.sin(2.4), math.cos(2.4), math.sin(1.5), math.cos(1.5)
    expected = np.array(
        [
            [-L * s1 - L * s12, -L * c1 - L * c12, 0, 0],  # J11 J12 J13 J14
            [-L * s12, -L * c12, 0, 0],  # J21 J22 J23 J24
            [0, 0, L * s3 + L * s34, -L * c3 - L * c34],  # J31 J32 J33 J34
            [0, 0, L * s34, -L * c34],  # J41 J42 J43 J44
        ]
    )
    np.testing.assert_allclose(JT, expected, atol=1e-15)
    # read with the other index convention (J_ij as J, row = force) the torque is wrong
    F = np.array([3.0, 1.0, 2.0, -1.0])
    assert np.abs(JT.T @ F - JT @ F).max() > 0.5


# ---------------------------------------------------------------- errata
def test_printed_c11_breaks_power_balance(states) -> None:
    corrected = max(abs(_power_balance(q, v, printed=False)) for q, v, _ in states)
    printed = max(abs(_power_balance(q, v, printed=True)) for q, v, _ in states)
    assert corrected < 1e-12, f"corrected c11: max |q'^T (M' q'/2 - C q')| = {corrected:.3e} W"
    assert printed > 10.0, f"printed c11: max |q'^T (M' q'/2 - C q')| = {printed:.3e} W"
    # the printed residual is exactly the missing half of the cross terms
    q, v = np.array([0.3, 1.0, 2.5, -1.2]), np.array([1.0, -0.5, 0.8, 1.3])
    A3, A6 = ap.inertia_constants()[2], ap.inertia_constants()[5]
    missing = -(A3 * math.sin(q[1]) * v[0] ** 2 * v[1] + A6 * math.sin(q[3]) * v[2] ** 2 * v[3])
    assert _power_balance(q, v, printed=True) == pytest.approx(missing, rel=1e-12)
    assert abs(_power_balance(q, v, printed=False)) < 1e-14
    assert abs(missing) > 0.05


def test_mass_matrix_derivative_matches_finite_differences(paper_robot: RobotModel, states) -> None:
    eps = 1e-6
    for q, v, _ in states[:30]:
        fd = (paper_robot.mass_matrix(q + eps * v) - paper_robot.mass_matrix(q - eps * v)) / (2 * eps)
        np.testing.assert_allclose(ap.mass_matrix_derivative(q, v), fd, atol=1e-8)


def test_printed_friction_uses_b2_in_row_4() -> None:
    p = ap.AppendixParameters(b=(1.0, 2.0, 3.0, 4.0))
    v = np.array([1.0, 1.0, 1.0, 1.0])
    np.testing.assert_array_equal(ap.friction_vector(v, p), [1.0, 2.0, 3.0, 4.0])
    # erratum E2 of docs/paper.md
    np.testing.assert_array_equal(ap.friction_vector(v, p, printed=True), [1.0, 2.0, 3.0, 2.0])
    # no effect with Table 1 (every b_i = 110)
    np.testing.assert_array_equal(ap.friction_vector(v), ap.friction_vector(v, printed=True))


def test_damping_vector_contains_friction_once(states) -> None:
    for q, v, _ in states[:20]:
        np.testing.assert_allclose(ap.damping_vector(q, v), ap.coriolis_vector(q, v) + 110.0 * v, atol=1e-12)
        printed = ap.damping_vector(q, v, printed=True)
        np.testing.assert_allclose(printed, ap.coriolis_vector(q, v, printed=True) + 110.0 * v, atol=1e-12)


def test_printed_eq8_counts_friction_twice() -> None:
    # erratum E3 of docs/paper.md: the printed model subtracts b q' inside C and again as d (and keeps erratum E1's c11)
    q, v, u = np.array([0.2, 1.0, 2.0, -1.0]), np.array([1.0, -0.5, 0.7, 0.3]), np.zeros(4)
    M = ap.mass_matrix(q)
    a_corrected = ap.forward_dynamics(q, v, u)
    a_printed = ap.forward_dynamics(q, v, u, printed=True)
    np.testing.assert_allclose(M @ a_corrected, -ap.coriolis_vector(q, v) - 110.0 * v, atol=1e-12)
    np.testing.assert_allclose(M @ a_printed, -ap.coriolis_vector(q, v, printed=True) - 220.0 * v, atol=1e-12)
    assert np.abs(a_printed - a_corrected).max() > 10.0  # [rad/s^2]


def test_forward_dynamics_sign_of_interaction_and_disturbance() -> None:
    # erratum E4 of docs/paper.md: + J^T F (eq. 8), and - W
    q, v, u = np.array([0.4, 1.2, 2.6, -1.1]), np.zeros(4), np.zeros(4)
    F, W = np.array([10.0, 2.0, 12.0, 2.0]), np.array([1.0, -2.0, 0.5, 3.0])
    M = ap.mass_matrix(q)
    np.testing.assert_allclose(M @ ap.forward_dynamics(q, v, u, F), ap.jacobian_transpose(q) @ F, atol=1e-12)
    np.testing.assert_allclose(M @ ap.forward_dynamics(q, v, u, None, W), -W, atol=1e-12)


# ---------------------------------------------------------------- eq. 6-7
@pytest.mark.parametrize(
    "a_load", [(0.0, 0.0), (2.5, 0.0), (-2.5, 0.0), (1.0, -3.0), (-4.0, 7.0), (0.0, 12.0), (1e-12, 1.0)]
)
def test_interaction_forces_eq_3_to_7(a_load: tuple[float, float]) -> None:
    p = ap.TABLE1
    ax, ay = a_load
    F1, Fs1y, F2, Fs2y = ap.interaction_forces(a_load)
    m, g, mu = p.m_load, p.g, p.mu
    assert F2 - F1 == pytest.approx(m * ax, abs=1e-12)  # eq. 3, x
    assert Fs1y == Fs2y == pytest.approx(m * ay / 2)  # eq. 3, y
    assert min(F1, F2) > 0 and max(F1, F2) > 0  # both push towards the load
    # the less loaded contact sits exactly on the friction cone (eq. 4-5 at equality)
    weaker = min(F1, F2)
    assert Fs1y**2 + (m * g / 2) ** 2 == pytest.approx((mu * weaker) ** 2, rel=1e-12)
    # eq. 6 for x'' >= 0 keeps F1 at the cone, eq. 7 for x'' <= 0 keeps F2 there
    if ax > 0:
        assert F1 == pytest.approx(weaker) and F2 > F1
    elif ax < 0:
        assert F2 == pytest.approx(weaker) and F1 > F2


def test_interaction_forces_at_rest_and_continuity() -> None:
    rest = ap.interaction_forces((0.0, 0.0))
    np.testing.assert_allclose(rest, [9.81 / 2 / 0.35, 0.0, 9.81 / 2 / 0.35, 0.0], rtol=1e-12)
    assert rest[0] == pytest.approx(14.0142857142857, rel=1e-12)
    left, right = ap.interaction_forces((-1e-9, 2.0)), ap.interaction_forces((1e-9, 2.0))
    np.testing.assert_allclose(left, right, atol=1e-8)  # eq. 6 and 7 agree at x'' = 0


def test_load_centre_from_eq_1_2() -> None:
    # theta(0) = (0, 5pi/6, pi, -5pi/6): tips at (+-0.76, 0.6) approximately (erratum E5 of docs/paper.md)
    q = np.array([0.0, 5 * math.pi / 6, math.pi, -5 * math.pi / 6])
    tips = ap.tip_positions(q)
    np.testing.assert_allclose(
        tips, [[0.6 + 1.2 - 1.2 * math.sqrt(3) / 2, 0.6], [-0.6 - 1.2 + 1.2 * math.sqrt(3) / 2, 0.6]]
    )
    # Table 1's literal theta(0) = (0, pi/2, pi, -pi/2) puts them at (+-1.8, 1.2)
    tips = ap.tip_positions([0.0, math.pi / 2, math.pi, -math.pi / 2])
    np.testing.assert_allclose(tips, [[1.8, 1.2], [-1.8, 1.2]], atol=1e-12)


# ---------------------------------------------------------------- bad input
def test_bad_parameters() -> None:
    with pytest.raises(InputError, match="m_link must be one number or 4 numbers"):
        ap.AppendixParameters(m_link=(1.0, 2.0))
    with pytest.raises(InputError, match="mu must be > 0"):
        ap.AppendixParameters(mu=0.0)
    with pytest.raises(InputError, match="b must be >= 0"):
        ap.AppendixParameters(b=-1.0)
    with pytest.raises(InputError, match="L must be finite"):
        ap.AppendixParameters(L=(1.0, float("nan"), 1.0, 1.0))
    assert ap.AppendixParameters(L=2.0).L == (2.0, 2.0, 2.0, 2.0)
    with pytest.raises(AttributeError):
        ap.TABLE1.mu = 1.0  # type: ignore[misc]


def test_bad_vectors() -> None:
    with pytest.raises(InputError, match=r"q has shape \(3,\), expected \(4,\)"):
        ap.mass_matrix(np.zeros(3))
    with pytest.raises(InputError, match="v has non-finite entries"):
        ap.coriolis_vector(np.zeros(4), [0.0, np.nan, 0.0, 0.0])
    with pytest.raises(InputError, match=r"a_load has shape \(3,\)"):
        ap.interaction_forces([0.0, 0.0, 0.0])
    with pytest.raises(InputError, match=r"F has shape \(2,\)"):
        ap.interaction_torque(np.zeros(4), [1.0, 2.0])
    with pytest.raises(InputError, match="W has non-finite"):
        ap.forward_dynamics(np.zeros(4), np.zeros(4), np.zeros(4), None, [np.inf, 0, 0, 0])


def test_crosscheck_example_passes() -> None:
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "examples" / "appendix_crosscheck.py"
    proc = subprocess.run([sys.executable, str(script), "--states", "40"], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "printed c11/c31" in proc.stdout
