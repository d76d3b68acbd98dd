r"""Baseline (a): the paper scenario written plainly, the way a user would first write it.

One self-contained Python loop on Pinocchio, no framework: at every control
tick it builds the tip references (eq. 24-26) and their derivatives, solves the
analytic 2-link inverse kinematics, gets the joint reference velocity from the
tip Jacobians, runs the DSC law (eq. 18-23) with its own
``pin.crba`` / ``pin.computeCoriolisMatrix`` terms and J^T F formed from the
frame Jacobians by hand; the plant is RK4 on eq. 8, re-forming M, C and
J^T F and calling ``np.linalg.solve(M, ...)`` at every stage. With the
"actual" load the grasp forces (eq. 6-7) depend on the load's acceleration,
which depends on q'': the plant solves that by fixed-point iteration.

It implements docs/paper.md's reading of the paper (same numbers as the project's
defaults) so that its tracking errors can be checked against the project's:
the race is only fair if both compute the same thing.

Units: SI throughout ([m], [s], [rad], [kg], [N], [N m]).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from dsc_framework import urdf_path

__all__ = [
    "PaperConstants",
    "PlainResult",
    "PlainPaperSimulation",
    "DSCLaw",
    "multisine",
    "paper_reference",
    "two_link_ik",
    "tip_forces",
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class PaperConstants:
    """The paper's numbers (Table 1) and docs/paper.md's choices, in SI units."""

    link_length: float = 1.2  #: L_i [m] (Table 1)
    base_x: float = 0.6  #: |x| of the arm bases, d2 / 2 [m] (Table 1)
    load_mass: float = 1.0  #: m [kg] (Table 1)
    mu: float = 0.35  #: friction coefficient (Table 1)
    g: float = 9.81  #: [m/s^2] (Table 1)
    load_width: float = 0.25  #: d1 [m] (Table 1)
    c1: float = 50.0  #: DSC gain [1/s] (Table 1)
    c2: float = 50.0  #: DSC gain [1/s] (Table 1)
    tau_f: float = 0.005  #: DSC filter time constant [s] (docs/paper.md, C12, our choice)
    t_grasp: float = 2.0  #: end of the approach [s] (eq. 25-26)
    p_i: tuple[tuple[float, float], ...] = ((0.76, 0.6), (-0.76, 0.6))  #: tip start points [m] (eq. 24)
    p_f: tuple[tuple[float, float], ...] = ((-0.275, 1.4), (-0.525, 1.4))  #: tip end points [m] (eq. 24)
    c_i: tuple[float, float] = (-0.4, 1.4)  #: load centre at the grasp [m] ("line", docs/paper.md, C1)
    c_f: tuple[float, float] = (0.4, 1.4)  #: load centre at the end [m] ("line", docs/paper.md, C1)
    #: elbow branches (erratum E5 of docs/paper.md)
    q_seed: tuple[float, ...] = (0.0, 5 * math.pi / 6, math.pi, -5 * math.pi / 6)


# ---------------------------------------------------------------------- the paper's formulas
def multisine(t: float) -> np.ndarray:
    """The disturbance W(t) of docs/paper.md, C16, [N m] (Fig. 3; the paper prints no formula):
    W = (w1, w2, w1, w2), subtracted from the joint torques in eq. 8."""
    s, c = math.sin, math.cos
    w1 = 2 * c(5 * t) - s(8.1 * t) - s(2.5 * t) * c(3.5 * t) - s(10.5 * t + 3)
    w2 = c(8 * t) ** 2 + s(4.5 * t - 2) + 3 * s(7 * t) * c(2 * t) * s(t) - c(6.5 * t)
    return np.array([w1, w2, w1, w2])


def paper_reference(t: float, k: PaperConstants) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Tip references at time t [s]: positions p (2, 2) [m] and velocities pd (2, 2)
    [m/s] of tips 1 and 2 in the plane, the load's reference acceleration (2,)
    [m/s^2] and whether the load is held.

    Approach, t < 2 (eq. 24): p = p_f + (p_i - p_f) e(t), e = exp(-10 t^2).
    Transport, t >= 2 (eq. 25-26): load centre c = c_f + (c_i - c_f) e(t - 2),
    tips c +- (d1/2, 0).
    """
    grasp = t >= k.t_grasp
    tau = t - k.t_grasp if grasp else t
    e = math.exp(-10.0 * tau * tau)
    ed = -20.0 * tau * e  # de/dt
    edd = (400.0 * tau * tau - 20.0) * e  # d2e/dt2
    if not grasp:  # eq. 24
        p_i, p_f = np.array(k.p_i), np.array(k.p_f)
        return p_f + (p_i - p_f) * e, (p_i - p_f) * ed, np.zeros(2), False
    c_i, c_f = np.array(k.c_i), np.array(k.c_f)
    c = c_f + (c_i - c_f) * e  # eq. 25-26
    cd = (c_i - c_f) * ed
    cdd = (c_i - c_f) * edd
    half = np.array([k.load_width / 2.0, 0.0])
    return np.array([c + half, c - half]), np.array([cd, cd]), cdd, True


def two_link_ik(target: np.ndarray, base_x: float, length: float, elbow: int, q_near: np.ndarray) -> np.ndarray:
    """Analytic IK of a planar 2-link arm (base at (base_x, 0), equal links of
    ``length`` [m], joint 2 relative): the joint angles [rad] on the elbow
    branch ``elbow`` (+1: q2 > 0), each shifted by 2 pi to be nearest ``q_near``."""
    x, y = target[0] - base_x, target[1]
    c2 = (x * x + y * y - 2.0 * length * length) / (2.0 * length * length)
    q2 = elbow * math.acos(min(1.0, max(-1.0, c2)))
    q1 = math.atan2(y, x) - math.atan2(length * math.sin(q2), length + length * math.cos(q2))
    q = np.array([q1, q2])
    return q + 2.0 * math.pi * np.round((q_near - q) / (2.0 * math.pi))


def tip_forces(a_load: np.ndarray, k: PaperConstants) -> tuple[np.ndarray, np.ndarray]:
    """Forces [N] the load applies to tip 1 and tip 2 in the plane (x, y), from
    the load acceleration a_load = (x_m'', y_m'') [m/s^2].

    Eq. 6 (x'' >= 0) and eq. 7 (x'' <= 0):
    F_1 = (1/mu) sqrt((m y''/2)^2 + (m g/2)^2) + max(0, -m x''),
    F_2 = (1/mu) sqrt((m y''/2)^2 + (m g/2)^2) + max(0, m x''),
    F_s1y = F_s2y = m y'' / 2. The load pushes tip 1 with (+F_1, -F_s1y) and
    tip 2 with (-F_2, -F_s2y) (docs/paper.md#interaction-forces).
    """
    m = k.load_mass
    squeeze = math.hypot(m * a_load[1] / 2.0, m * k.g / 2.0) / k.mu
    F1 = squeeze + max(0.0, -m * a_load[0])
    F2 = squeeze + max(0.0, m * a_load[0])
    Fs = m * a_load[1] / 2.0
    return np.array([F1, -Fs]), np.array([-F2, -Fs])


@dataclass
class DSCLaw:
    """The dynamic surface controller's outer law (sec. 3.2), with its filter state.

    ``step`` returns ``w = S1 + c2 S2 - x2d'`` so that eq. 23 reads
    ``u = -K - M w``; it advances the filter by forward Euler over ``dt`` [s].
    """

    c1: float
    c2: float
    tau_f: float
    dt: float
    x2d: np.ndarray | None = field(default=None)

    def step(self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray) -> np.ndarray:
        S1 = q - q_ref  # eq. 18
        x_bar2 = v_ref - self.c1 * S1  # eq. 13 (erratum E6 of docs/paper.md: x_1d')
        if self.x2d is None:
            self.x2d = x_bar2.copy()  # eq. 14: x2d(0) = x_bar2(0)
        x2d_dot = (x_bar2 - self.x2d) / self.tau_f  # eq. 14: tau x2d' + x2d = x_bar2
        S2 = v - self.x2d  # eq. 20
        self.x2d = self.x2d + self.dt * x2d_dot  # forward Euler (docs/paper.md, C13)
        return S1 + self.c2 * S2 - x2d_dot  # eq. 23: u = -K - M (S1 + c2 S2 - x2d')


# ---------------------------------------------------------------------- the loop
@dataclass(frozen=True)
class PlainResult:
    """A plain run: tick times t [s] (N,), joint angles q and references q_ref
    [rad] (N, 4), torques tau [N m] (N, 4), wall time [s] of the loop and the
    mean number of fixed-point iterations per grasped plant evaluation."""

    t: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    tau: np.ndarray
    wall: float
    fixed_point_iterations: float

    @property
    def max_joint_error(self) -> float:
        """max over ticks and joints of |q - q_ref| [rad]."""
        return float(np.max(np.abs(self.q - self.q_ref)))


class PlainPaperSimulation:
    """The paper scenario as one plain loop (see the module docstring).

    Args:
        load: "actual" (the load's acceleration is the mean of the tips' actual
            accelerations, solved by fixed-point iteration) or "reference"
            (the tick's reference load acceleration).
        rate: control rate [Hz]; the plant takes one RK4 step per tick.
        constants: the paper's numbers.
        tol: fixed-point tolerance on the load acceleration [m/s^2].
        max_iter: fixed-point iteration limit (a RuntimeError beyond it).
        relaxation: the damped fixed point's step, a <- a + relaxation (F(a) - a).
    """

    def __init__(
        self,
        load: str = "actual",
        rate: float = 1000.0,
        constants: PaperConstants | None = None,
        tol: float = 1e-10,
        max_iter: int = 200,
        relaxation: float = 0.5,
    ) -> None:
        if load not in ("actual", "reference"):
            raise ValueError(f"load must be 'actual' or 'reference', got {load!r}")
        self.load = load
        self.rate = float(rate)
        self.dt = 1.0 / self.rate
        self.k = constants or PaperConstants()
        self.tol = tol
        self.max_iter = max_iter
        self.relaxation = relaxation
        #: The last solved load acceleration [m/s^2], the next iteration's start (None: the reference's).
        self.warm_start: np.ndarray | None = None
        self.model = pin.buildModelFromUrdf(str(urdf_path()))
        self.data = self.model.createData()
        self.b = np.array(self.model.damping)  # viscous friction d = b q' (Pinocchio never applies it)
        self.tips = [self.model.getFrameId("arm1_tip"), self.model.getFrameId("arm2_tip")]
        #: Fixed-point iterations and grasped "actual" evaluations so far (reset by :meth:`run`).
        self.iterations = 0
        self.evaluations = 0

    # ------------------------------------------------------------ model terms
    def dynamics(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M(q) [kg m^2], C(q, q') [kg m^2/s] and G(q) [N m] of eq. 8."""
        M = pin.crba(self.model, self.data, q)
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
        C = pin.computeCoriolisMatrix(self.model, self.data, q, v).copy()
        G = pin.computeGeneralizedGravity(self.model, self.data, q).copy()
        return M, C, G

    def tip_jacobians(self, q: np.ndarray) -> list[np.ndarray]:
        """In-plane (x, y) rows of the world-aligned linear Jacobians of the tips, [m/rad] (2 x 4)."""
        return [pin.computeFrameJacobian(self.model, self.data, q, f, _LWA)[:2].copy() for f in self.tips]

    def joint_torque_of_forces(self, J: list[np.ndarray], forces: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """J^T F [N m]: the joint torques of the load's forces on the tips (eq. 8, appendix)."""
        return J[0].T @ forces[0] + J[1].T @ forces[1]

    # ------------------------------------------------------------ plant (eq. 8)
    def acceleration(
        self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray, grasp: bool, a_load_ref: np.ndarray
    ) -> np.ndarray:
        """Joint acceleration [rad/s^2] from eq. 8 (erratum E4 of docs/paper.md: +J^T F):
        M q'' = u + J^T F - W - C q' - G - b q'."""
        M, C, G = self.dynamics(q, v)
        rhs = u - multisine(t) - C @ v - G - self.b * v
        if not grasp:
            return np.linalg.solve(M, rhs)
        J = self.tip_jacobians(q)
        if self.load == "reference":
            return np.linalg.solve(M, rhs + self.joint_torque_of_forces(J, tip_forces(a_load_ref, self.k)))
        # "actual": a_load = mean of the tips' accelerations J_i q'' + J_i' q', with
        # q'' depending on F(a_load) (eq. 6-7): iterate a_load -> F -> q'' -> a_load,
        # damped (the plain iteration's loop gain exceeds 1 in parts of the
        # workspace), warm-started from the previous evaluation's solution.
        pin.forwardKinematics(self.model, self.data, q, v, np.zeros(self.model.nv))
        drift = sum(pin.getFrameClassicalAcceleration(self.model, self.data, f, _LWA).linear[:2] for f in self.tips)
        a_load = self.warm_start if self.warm_start is not None else a_load_ref.copy()
        for iterations in range(1, self.max_iter + 1):
            qdd = np.linalg.solve(M, rhs + self.joint_torque_of_forces(J, tip_forces(a_load, self.k)))
            residual = 0.5 * (J[0] @ qdd + J[1] @ qdd + drift) - a_load
            if np.max(np.abs(residual)) < self.tol:
                self.iterations += iterations
                break
            a_load = a_load + self.relaxation * residual
        else:
            raise RuntimeError(f"plain baseline: the load acceleration did not converge at t = {t} s")
        self.warm_start = a_load
        self.evaluations += 1
        return qdd

    # ------------------------------------------------------------ controller (eq. 18-23)
    def reference(self, t: float, q_near: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """Joint reference q_ref [rad], v_ref [rad/s], the load's reference
        acceleration [m/s^2] and the grasp flag at time t: IK of eq. 24-26's tips
        on the elbow branches (q2 > 0, q4 < 0), v_ref from J v_ref = p'."""
        p, pd, a_load, grasp = paper_reference(t, self.k)
        L, bx = self.k.link_length, self.k.base_x
        q_ref = np.concatenate([two_link_ik(p[0], +bx, L, +1, q_near[:2]), two_link_ik(p[1], -bx, L, -1, q_near[2:])])
        J = np.vstack(self.tip_jacobians(q_ref))  # 4 x 4: (x1, y1, x2, y2) rows
        v_ref = np.linalg.solve(J, pd.reshape(-1))
        return q_ref, v_ref, a_load, grasp

    def run(self, duration: float = 4.0) -> PlainResult:
        """Simulate ``duration`` [s]; the state starts on the reference (docs/paper.md, C8)."""
        k = self.k
        n = round(duration / self.dt)
        t_ticks = np.arange(n + 1) / self.rate  # the project's tick times, exactly
        law = DSCLaw(k.c1, k.c2, k.tau_f, self.dt)
        q_ref, v_ref, _, _ = self.reference(0.0, np.array(k.q_seed))
        q, v = q_ref.copy(), v_ref.copy()
        Q, QR, TAU = np.zeros((n + 1, 4)), np.zeros((n + 1, 4)), np.zeros((n + 1, 4))
        self.iterations = self.evaluations = 0
        self.warm_start = None
        wall0 = time.perf_counter()
        for i, t in enumerate(t_ticks):
            t = float(t)
            q_ref, v_ref, a_load_ref, grasp = self.reference(t, q_ref)
            # Eq. 23 with K = J^T F_hat - C q' - G - b q' (F_hat from the reference load acceleration).
            M, C, G = self.dynamics(q, v)
            JTF = self.joint_torque_of_forces(self.tip_jacobians(q), tip_forces(a_load_ref, k)) if grasp else 0.0
            K = JTF - C @ v - G - self.b * v
            u = -K - M @ law.step(q, v, q_ref, v_ref)
            Q[i], QR[i], TAU[i] = q, q_ref, u
            if i == n:
                break
            # Classical RK4 over one control period, u held (zero-order hold).
            h = float(t_ticks[i + 1]) - t
            a1 = self.acceleration(t, q, v, u, grasp, a_load_ref)
            q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
            a2 = self.acceleration(t + 0.5 * h, q2, v2, u, grasp, a_load_ref)
            q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
            a3 = self.acceleration(t + 0.5 * h, q3, v3, u, grasp, a_load_ref)
            q4, v4 = q + h * v3, v + h * a3
            a4 = self.acceleration(t + h, q4, v4, u, grasp, a_load_ref)
            q = q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        wall = time.perf_counter() - wall0
        iters = self.iterations / self.evaluations if self.evaluations else 0.0
        return PlainResult(t=t_ticks, q=Q, q_ref=QR, tau=TAU, wall=wall, fixed_point_iterations=iters)
