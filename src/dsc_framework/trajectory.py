r"""References: task-space paths with exact derivatives, inverse kinematics, and
joint references tabulated at the control rate before a run.

* :class:`PaperReference` — the paper's tip and load references: the approach
  (eq. 24) and the transport (eq. 25-26) on a "line" (SCENARIO.md's reading) or
  an "arc" (our choice).
* :class:`TwoLinkIK` (analytic, planar 2-link chains) and
  :class:`DampedLeastSquaresIK` (any model) — inverse kinematics on Pinocchio.
* :func:`tabulate_joint_reference` turns task-space references into joint
  references q, v, a at the ticks: q from IK, v from ``J v = p'`` and a from
  ``J a = p'' - J' v`` (least squares, minimum norm).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import IKError, InputError
from .model import RobotModel

__all__ = [
    "exp_profile",
    "PaperReference",
    "TaskSample",
    "JointReference",
    "TwoLinkIK",
    "DampedLeastSquaresIK",
    "tabulate_joint_reference",
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def exp_profile(tau: np.ndarray | float, rate: float = 10.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""``e(tau) = exp(-rate tau^2)`` and its first two derivatives (eq. 24-26 use rate 10).

    e' = -2 rate tau e, e'' = (4 rate^2 tau^2 - 2 rate) e.
    """
    tau = np.asarray(tau, dtype=float)
    e = np.exp(-rate * tau * tau)
    return e, -2.0 * rate * tau * e, (4.0 * rate * rate * tau * tau - 2.0 * rate) * e


@dataclass(frozen=True)
class TaskSample:
    """Task-space reference at given times: tool-frame positions (N, F, 3) with
    velocities and accelerations, the load centre (N, 3) with derivatives, and
    whether the load is held (N,)."""

    p: np.ndarray
    pd: np.ndarray
    pdd: np.ndarray
    load: np.ndarray
    load_d: np.ndarray
    load_dd: np.ndarray
    grasp: np.ndarray


@dataclass(frozen=True)
class PaperReference:
    r"""The paper's references (sec. 4; numbers of Table 1 and SCENARIO.md).

    Approach, ``t < t_grasp`` (eq. 24), each tip:
    ``p(t) = p_f + (p_i - p_f) exp(-10 t^2)``.
    Transport, ``t >= t_grasp`` (eq. 25-26), the load centre:
    ``c(t) = c_f + (c_i - c_f) exp(-10 (t - t_grasp)^2)`` with
    ``c_i = (x0 - r_m, y0)``, ``c_f = (x0 + r_m, y0)`` ("line", SCENARIO.md's
    reading), or along the upper half circle of radius r_m about (x0, y0),
    ``phi = pi exp(-10 (t - t_grasp)^2)`` ("arc", our choice). Tips during
    transport: ``c +- (d1/2, 0)``. Before the grasp the load rests at c_i.
    """

    path: str = "line"
    p_i: tuple[tuple[float, float], tuple[float, float]] = ((0.76, 0.6), (-0.76, 0.6))
    p_f: tuple[tuple[float, float], tuple[float, float]] = ((-0.275, 1.4), (-0.525, 1.4))
    center: tuple[float, float] = (0.0, 1.4)  #: (x0, y0) [m]
    radius: float = 0.4  #: r_m [m]
    width: float = 0.25  #: d1 [m], the load's width
    t_grasp: float = 2.0  #: end of the approach [s]
    rate: float = 10.0  #: the exponent's rate [1/s^2] of eq. 24-26

    def __post_init__(self) -> None:
        if self.path not in ("line", "arc"):
            raise InputError(f"unknown path {self.path!r}; valid paths: 'line', 'arc'")
        for name in ("radius", "width", "t_grasp", "rate"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"reference {name} must be a finite number > 0, got {value!r}")

    def sample(self, t: np.ndarray) -> TaskSample:
        """The references at times ``t`` [s] (a 1-D array)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        N = t.size
        p = np.zeros((N, 2, 3))
        pd = np.zeros_like(p)
        pdd = np.zeros_like(p)
        load = np.zeros((N, 3))
        load_d = np.zeros_like(load)
        load_dd = np.zeros_like(load)
        grasp = t >= self.t_grasp
        x0, y0 = self.center
        c_i = np.array([x0 - self.radius, y0, 0.0])
        c_f = np.array([x0 + self.radius, y0, 0.0])
        # Approach (eq. 24).
        e, ed, edd = exp_profile(t, self.rate)
        for k in range(2):
            pi_ = np.array([*self.p_i[k], 0.0])
            pf_ = np.array([*self.p_f[k], 0.0])
            p[:, k] = pf_ + np.outer(e, pi_ - pf_)
            pd[:, k] = np.outer(ed, pi_ - pf_)
            pdd[:, k] = np.outer(edd, pi_ - pf_)
        load[:] = c_i
        # Transport (eq. 25-26).
        tau = np.where(grasp, t - self.t_grasp, 0.0)
        e, ed, edd = exp_profile(tau, self.rate)
        if self.path == "line":
            c = c_f + np.outer(e, c_i - c_f)
            cd = np.outer(ed, c_i - c_f)
            cdd = np.outer(edd, c_i - c_f)
        else:
            phi, phid, phidd = math.pi * e, math.pi * ed, math.pi * edd
            r = self.radius
            cos, sin = np.cos(phi), np.sin(phi)
            c = np.column_stack([x0 + r * cos, y0 + r * sin, np.zeros(N)])
            cd = np.column_stack([-r * sin * phid, r * cos * phid, np.zeros(N)])
            cdd = np.column_stack(
                [-r * cos * phid**2 - r * sin * phidd, -r * sin * phid**2 + r * cos * phidd, np.zeros(N)]
            )
        half = np.array([self.width / 2.0, 0.0, 0.0])
        g = grasp
        load[g], load_d[g], load_dd[g] = c[g], cd[g], cdd[g]
        p[g, 0], p[g, 1] = c[g] + half, c[g] - half
        pd[g, 0] = pd[g, 1] = cd[g]
        pdd[g, 0] = pdd[g, 1] = cdd[g]
        return TaskSample(p, pd, pdd, load, load_d, load_dd, grasp)


# ---------------------------------------------------------------------- IK
class TwoLinkIK:
    """Analytic inverse kinematics of a planar 2-link chain (revolute joints with
    parallel axes, tool frame in the plane normal to them).

    The geometry (base, link lengths, axis) is read from the model at its
    neutral configuration; :class:`IKError` if the chain is not of that form.

    Args:
        model: the robot.
        joints: the chain's (shoulder, elbow) joint names.
        frame: the tool frame at the chain's end.
        elbow: +1 for a positive elbow angle, -1 for a negative one.
    """

    def __init__(self, model: RobotModel, joints: Sequence[str], frame: str, elbow: int = 1) -> None:
        if elbow not in (1, -1):
            raise InputError(f"elbow must be +1 or -1, got {elbow!r}")
        if len(joints) != 2:
            raise InputError(f"TwoLinkIK needs 2 joints, got {list(joints)!r}")
        self.model = model
        self.frame = frame
        self.elbow = elbow
        self.fid = model.frame_id(frame)
        ids = [model.joint_id(j) for j in joints]
        pm = model.model
        if pm.parents[ids[1]] != ids[0]:
            raise IKError(f"{joints[1]!r} is not the child of {joints[0]!r}: not a 2-link chain")
        self.v_idx: list[int] = []
        self.q_idx: list[int] = []
        for jid, jn in zip(ids, joints, strict=True):
            j = pm.joints[jid]
            if j.nv != 1 or j.nq != 1:
                raise IKError(f"joint {jn!r} is not a revolute joint with one coordinate (TwoLinkIK)")
            self.v_idx.append(j.idx_v)
            self.q_idx.append(j.idx_q)
        q0 = model.neutral()
        data = pm.createData()
        pin.forwardKinematics(pm, data, q0)
        pin.updateFramePlacements(pm, data)
        J = pin.computeJointJacobians(pm, data, q0)
        axes = [J[3:, self.v_idx[0]], J[3:, self.v_idx[1]]]
        if np.linalg.norm(axes[0]) < 0.5 or np.linalg.norm(np.cross(axes[0], axes[1])) > 1e-9:
            raise IKError(f"joints {list(joints)!r} are not revolute joints with parallel axes")
        self.axis = axes[0] / np.linalg.norm(axes[0])
        self.base = np.array(data.oMi[ids[0]].translation)
        elbow_p = np.array(data.oMi[ids[1]].translation)
        tip = np.array(data.oMf[self.fid].translation)
        for name, p in (("elbow", elbow_p), ("tool frame", tip)):
            if abs(self.axis @ (p - self.base)) > 1e-9:
                raise IKError(f"the {name} is not in the chain's plane: TwoLinkIK does not apply")
        self.L1 = float(np.linalg.norm(elbow_p - self.base))
        self.L2 = float(np.linalg.norm(tip - elbow_p))
        # In-plane axes: e1 along the first link at q = 0, e2 = axis x e1.
        self.e1 = (elbow_p - self.base) / self.L1
        self.e2 = np.cross(self.axis, self.e1)
        d = tip - elbow_p
        self.offset2 = math.atan2(float(self.e2 @ d), float(self.e1 @ d))

    def solve(self, target: np.ndarray, q_near: Sequence[float] | None = None) -> np.ndarray:
        """Joint angles (shoulder, elbow) [rad] putting the tool frame at ``target`` [m].

        ``q_near`` picks the 2 pi multiple of each angle nearest to it.
        """
        d = np.asarray(target, dtype=float) - self.base
        x, y = float(self.e1 @ d), float(self.e2 @ d)
        if abs(float(self.axis @ d)) > 1e-6:
            raise IKError(f"target {np.round(target, 6)} is {float(self.axis @ d):.3g} m off the chain's plane")
        r2 = x * x + y * y
        c2 = (r2 - self.L1**2 - self.L2**2) / (2.0 * self.L1 * self.L2)
        if c2 > 1.0 + 1e-12 or c2 < -1.0 - 1e-12:
            r = math.sqrt(r2)
            raise IKError(
                f"target {np.round(target, 6)} is out of reach of the chain ending at {self.frame!r}: "
                f"distance {r:.4g} m from the base, reach [{round(abs(self.L1 - self.L2), 9):.4g}, {self.L1 + self.L2:.4g}] m"
            )
        c2 = min(1.0, max(-1.0, c2))
        q2 = self.elbow * math.acos(c2)
        q1 = math.atan2(y, x) - math.atan2(self.L2 * math.sin(q2), self.L1 + self.L2 * math.cos(q2))
        q = np.array([q1, q2 - self.offset2])
        if q_near is not None:
            near = np.asarray(q_near, dtype=float)
            q = q + 2.0 * math.pi * np.round((near - q) / (2.0 * math.pi))
        return q


class DampedLeastSquaresIK:
    r"""Inverse kinematics for any model: damped least squares on the stacked
    position errors of several frames,
    ``dv = J^T (J J^T + lambda^2 I)^{-1} e``, ``q <- q (+) dv``.

    Args:
        model: the robot.
        frames: tool frames whose positions are targeted.
        damping: lambda [m] (our choice: 1e-6 near the solution makes it Gauss-Newton).
        tol: position tolerance [m].
        max_iter: iteration limit.
    """

    def __init__(
        self, model: RobotModel, frames: Sequence[str], damping: float = 1e-6, tol: float = 1e-12, max_iter: int = 100
    ) -> None:
        self.model = model
        self.frames = list(frames)
        self.fids = [model.frame_id(f) for f in self.frames]
        self.damping = damping
        self.tol = tol
        self.max_iter = max_iter
        self.data = model.model.createData()

    def solve(self, targets: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """A configuration with the frames at ``targets`` (F, 3), started from ``q0``."""
        pm, data = self.model.model, self.data
        q = self.model.check_q(q0).copy()
        targets = np.asarray(targets, dtype=float).reshape(len(self.fids), 3)
        lam2 = self.damping**2
        err_norm = math.inf
        for _ in range(self.max_iter):
            pin.computeJointJacobians(pm, data, q)
            pin.updateFramePlacements(pm, data)
            e = np.concatenate([targets[i] - data.oMf[f].translation for i, f in enumerate(self.fids)])
            err_norm = float(np.max(np.abs(e)))
            if err_norm < self.tol:
                return q
            J = np.vstack([pin.getFrameJacobian(pm, data, f, _LWA)[:3] for f in self.fids])
            dv = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(J.shape[0]), e)
            step = float(np.max(np.abs(dv)))
            if step > 0.5:  # our choice: limit each step for robustness far from the solution
                dv *= 0.5 / step
            q = pin.integrate(pm, q, dv)
        raise IKError(
            f"inverse kinematics did not converge for frames {self.frames} to targets "
            f"{np.round(targets, 6).tolist()}: error {err_norm:.3g} m after {self.max_iter} iterations "
            "(target out of reach or at a singularity)"
        )


@dataclass(frozen=True)
class JointReference:
    """Joint references tabulated at the control ticks: q (N, nq), v and a (N, nv)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray


def tabulate_joint_reference(
    model: RobotModel,
    frames: Sequence[str],
    t: np.ndarray,
    task: TaskSample,
    q_seed: np.ndarray,
    chains: Sequence[TwoLinkIK] | None = None,
) -> JointReference:
    """Joint references for task-space references of ``frames`` at times ``t``.

    Positions by the analytic ``chains`` when given (each solves its own
    joints; the others keep ``q_seed``), otherwise by damped least squares
    warm-started from the previous tick. Velocities and accelerations from the
    stacked linear Jacobians: ``J v = p'``, ``J a = p'' - J' v`` (least squares).
    """
    pm = model.model
    data = pm.createData()
    fids = [model.frame_id(f) for f in frames]
    N = t.size
    q_seed = model.check_q(q_seed)
    Q = np.zeros((N, model.nq))
    V = np.zeros((N, model.nv))
    A = np.zeros((N, model.nv))
    dls = None if chains else DampedLeastSquaresIK(model, frames)
    q = q_seed.copy()
    zero = np.zeros(model.nv)
    for k in range(N):
        if chains:
            for chain in chains:
                for i, ch_frame in enumerate(frames):
                    if ch_frame == chain.frame:
                        idx = chain.q_idx
                        q[idx] = chain.solve(task.p[k, i], q_near=q[idx])
                        break
                else:
                    raise InputError(f"chain frame {chain.frame!r} is not among the reference frames {list(frames)}")
        else:
            assert dls is not None
            q = dls.solve(task.p[k], q)
        pin.computeJointJacobians(pm, data, q)
        pin.updateFramePlacements(pm, data)
        J = np.vstack([pin.getFrameJacobian(pm, data, f, _LWA)[:3] for f in fids])
        reached = np.concatenate([data.oMf[f].translation for f in fids])
        if np.max(np.abs(reached - task.p[k].reshape(-1))) > 1e-8:
            raise IKError(f"inverse kinematics missed the reference at t = {t[k]:.6g} s by "
                          f"{np.max(np.abs(reached - task.p[k].reshape(-1))):.3g} m")
        v = np.linalg.lstsq(J, task.pd[k].reshape(-1), rcond=1e-10)[0]
        pin.forwardKinematics(pm, data, q, v, zero)
        drift = np.concatenate(
            [pin.getFrameClassicalAcceleration(pm, data, f, _LWA).linear for f in fids]
        )
        a = np.linalg.lstsq(J, task.pdd[k].reshape(-1) - drift, rcond=1e-10)[0]
        Q[k], V[k], A[k] = q, v, a
    return JointReference(t=np.array(t, dtype=float), q=Q, v=V, a=A)
