"""The paper's errata that ``tests/verify/test_appendix.py`` does not already show
(docs/paper.md lists every erratum with its check): each test shows the
printed form failing where the corrected one holds."""

from __future__ import annotations

import math

import numpy as np

from dsc_framework import RobotModel
from dsc_framework.control.dynamic_surface import DynamicSurface
from dsc_framework.verify import appendix as ap


def _tip_wrenches(F: np.ndarray) -> dict[str, list[float]]:
    """F = (F1, Fs1y, F2, Fs2y) as the world forces the load applies to the
    tips: (+F1, -Fs1y) on arm 1's, (-F2, -Fs2y) on arm 2's (docs/paper.md)."""
    F1, Fs1y, F2, Fs2y = F
    return {"arm1_tip": [F1, -Fs1y, 0.0], "arm2_tip": [-F2, -Fs2y, 0.0]}


def test_e4_eq17_sign_of_interaction_contradicts_pinocchio(paper_robot: RobotModel) -> None:
    """E4: eq. 17 is eq. 8 rewritten, x2' = M^-1 (u + K). With K printed as
    -J^T F - C - b q' - W the acceleration is not the one Pinocchio gives for
    the load's push on the tips; with eq. 8's +J^T F it is."""
    rng = np.random.default_rng(11)
    worst_eq8, best_eq17 = 0.0, math.inf
    for _ in range(50):
        q, v = rng.uniform(-math.pi, math.pi, 4), rng.uniform(-3.0, 3.0, 4)
        u, W = rng.uniform(-300.0, 300.0, 4), rng.uniform(-6.0, 6.0, 4)
        F = ap.interaction_forces(tuple(rng.uniform(-5.0, 5.0, 2)))  # eq. 6-7: a load the arms can hold
        truth = paper_robot.forward_dynamics(q, v, u - W, _tip_wrenches(np.asarray(F)))
        M, JtF = paper_robot.mass_matrix(q), ap.jacobian_transpose(q) @ np.asarray(F)
        rest = -paper_robot.nle(q, v) - 110.0 * v - W  # - C q' - G - b q' - W (Table 1: b = 110)
        worst_eq8 = max(worst_eq8, np.abs(np.linalg.solve(M, u + JtF + rest) - truth).max())
        best_eq17 = min(best_eq17, np.abs(np.linalg.solve(M, u - JtF + rest) - truth).max())
    assert worst_eq8 < 1e-9, worst_eq8
    assert best_eq17 > 1.0, best_eq17  # [rad/s^2], at every one of the 50 states


class _PrintedEq13(DynamicSurface):
    """The dynamic surface controller with eq. 13 as printed: x_bar2 = x_1d - c1 S1
    (the reference position where its derivative belongs; f = 0 here)."""

    def outer_law(self, q, v, q_ref, v_ref, a_ref):  # type: ignore[no-untyped-def]
        return super().outer_law(q, v, q_ref, q_ref, a_ref)


def _track(robot: RobotModel, ctrl: DynamicSurface, dt: float, ticks: int) -> float:
    """Largest joint error [rad] over ``ticks`` control periods of the paper robot
    (no load, no disturbance) tracking q_ref = q0 + 0.2 sin(3 t), started on it.
    The plant: Pinocchio's forward dynamics, semi-implicit Euler on 10 substeps."""
    q0 = np.array([0.0, 5 * math.pi / 6, math.pi, -5 * math.pi / 6])

    def ref(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return q0 + 0.2 * math.sin(3 * t), np.full(4, 0.6 * math.cos(3 * t)), np.full(4, -1.8 * math.sin(3 * t))

    q, v = ref(0.0)[0], ref(0.0)[1]
    worst, h = 0.0, dt / 10
    for k in range(ticks):
        q_ref, v_ref, a_ref = ref(k * dt)
        worst = max(worst, np.abs(q - q_ref).max())
        u = ctrl.torque(q, v, q_ref, v_ref, a_ref)
        for _ in range(10):
            v = v + h * robot.forward_dynamics(q, v, u)
            q = q + h * v
    return worst


def test_e6_eq13_needs_the_reference_derivative(paper_robot: RobotModel) -> None:
    """E6: with x_1d in eq. 13 the controller does not track a moving reference
    even when started on it; with x_1d' (sec. 3.2's S1' = x2 - x_1d') it does."""
    dt = 1e-3
    corrected = _track(paper_robot, DynamicSurface(paper_robot, dt), dt, 500)
    printed = _track(paper_robot, _PrintedEq13(paper_robot, dt), dt, 500)
    assert corrected < 2e-3, corrected
    assert printed > 2e-2, printed
