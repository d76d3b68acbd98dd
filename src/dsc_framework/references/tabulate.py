r"""Joint references tabulated at the control ticks before a run, and where
they leave the URDF's limits.

* :func:`tabulate_joint_reference` turns task-space references into joint
  references q, v, a at the ticks: q from IK, v from ``J v = x'`` (minimum
  norm) and a its exact time derivative, ``J a = x'' - J' v`` plus, for a
  redundant robot, the null-space part of d/dt (J^+ x') (so that a is the
  derivative of v, not only a solution of the task equation).
* :func:`joint_space_tabulate` — the same for a joint-space reference.
* :func:`limit_violations` — where a joint reference leaves the URDF's
  position or velocity limits (the scenario warns).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import IKError, InputError
from ..model.robot import RobotModel
from .conditioning import path_conditioning
from .ik import DampedLeastSquaresIK, TwoLinkIK
from .joint import JointSpaceReference
from .task import TaskSample

__all__ = ["JointReference", "joint_space_tabulate", "limit_violations", "tabulate_joint_reference"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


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
    (positions, and orientations where ``task.oriented``), warm-started from
    the previous tick's q (+) (v dt + a dt^2 / 2). Velocities and
    accelerations from the stacked world-aligned Jacobians: ``v = J^+ x'`` and
    ``a = J^+ (x'' - J' v) + (I - J^+ J) J'^T (J^+)^T v``, the exact derivative
    of the minimum-norm velocity (the second term vanishes unless the robot is
    redundant for the task).

    Raises:
        IKError: a target cannot be reached or followed; it carries the time,
            the frame (when one is to blame), the target, the residual and the reason.
    """
    if chains:
        return _tabulate_chains(model, frames, t, task, q_seed, chains)
    pm = model.model
    data = pm.createData()
    fids = [model.frame_id(f) for f in frames]
    oriented = tuple(task.oriented) if task.oriented else (False,) * len(frames)
    N = t.size
    q_seed = model.check_q(q_seed)
    Q = np.zeros((N, model.nq))
    V = np.zeros((N, model.nv))
    A = np.zeros((N, model.nv))
    dls = DampedLeastSquaresIK(model, frames, orientations=oriented)
    eye = np.eye(model.nv)
    q = q_seed.copy()
    for k in range(N):
        rot = task.R[k] if task.R is not None else None
        if k > 0:
            dt = float(t[k] - t[k - 1])
            q = pin.integrate(pm, Q[k - 1], V[k - 1] * dt + 0.5 * A[k - 1] * dt * dt)
        try:
            q = dls.solve(task.p[k], q, rot)
        except IKError as err:
            raise _with_conditioning(err.at_time(float(t[k])), model, frames, oriented, t[:k], Q[:k]) from None
        xd = (
            np.concatenate(
                [np.concatenate([task.pd[k, i], task.w[k, i]]) if o else task.pd[k, i] for i, o in enumerate(oriented)]
            )
            if task.w is not None
            else task.pd[k].reshape(-1)
        )
        xdd = (
            np.concatenate(
                [
                    np.concatenate([task.pdd[k, i], task.wd[k, i]]) if o else task.pdd[k, i]
                    for i, o in enumerate(oriented)
                ]
            )
            if task.wd is not None
            else task.pdd[k].reshape(-1)
        )
        pin.computeJointJacobians(pm, data, q)
        pin.updateFramePlacements(pm, data)
        J = np.vstack(
            [pin.getFrameJacobian(pm, data, f, _LWA)[: 6 if o else 3] for f, o in zip(fids, oriented, strict=True)]
        )
        Jp = np.linalg.pinv(J, rcond=1e-10)
        v = Jp @ xd
        resid = float(np.max(np.abs(J @ v - xd))) if xd.size else 0.0
        if resid > 1e-6 * (1.0 + float(np.max(np.abs(xd)))):
            failure = IKError(
                f"the reference velocity of frames {list(frames)} cannot be followed (residual {resid:.3g}): "
                f"the robot is at a singularity of the task "
                f"(Jacobian rank {np.linalg.matrix_rank(J, 1e-8)} < {J.shape[0]} task rows)",
                target=task.p[k],
                residual=resid,
            ).at_time(float(t[k]))
            raise _with_conditioning(failure, model, frames, oriented, t[: k + 1], np.vstack([Q[:k], q[None]]))
        pin.computeJointJacobiansTimeVariation(pm, data, q, v)
        Jd = np.vstack(
            [
                pin.getFrameJacobianTimeVariation(pm, data, f, _LWA)[: 6 if o else 3]
                for f, o in zip(fids, oriented, strict=True)
            ]
        )
        a = Jp @ (xdd - Jd @ v) + (eye - Jp @ J) @ (Jd.T @ (Jp.T @ v))
        Q[k], V[k], A[k] = q, v, a
    return JointReference(t=np.array(t, dtype=float), q=Q, v=V, a=A)


def _with_conditioning(
    err: IKError, model: RobotModel, frames: Sequence[str], oriented: Sequence[bool], t: np.ndarray, Q: np.ndarray
) -> IKError:
    """The failure with how singular the path was up to it (:mod:`.conditioning`)."""
    if len(Q) == 0:
        return err
    return err.with_detail("up to there " + path_conditioning(model, frames, oriented, t, Q, count=200).summary())


def _tabulate_chains(
    model: RobotModel,
    frames: Sequence[str],
    t: np.ndarray,
    task: TaskSample,
    q_seed: np.ndarray,
    chains: Sequence[TwoLinkIK],
) -> JointReference:
    """:func:`tabulate_joint_reference` with analytic 2-link chains (positions only)."""
    pm = model.model
    data = pm.createData()
    fids = [model.frame_id(f) for f in frames]
    N = t.size
    q_seed = model.check_q(q_seed)
    Q = np.zeros((N, model.nq))
    V = np.zeros((N, model.nv))
    A = np.zeros((N, model.nv))
    q = q_seed.copy()
    zero = np.zeros(model.nv)
    for k in range(N):
        for chain in chains:
            for i, ch_frame in enumerate(frames):
                if ch_frame == chain.frame:
                    idx = chain.q_idx
                    try:
                        q[idx] = chain.solve(task.p[k, i], q_near=q[idx])
                    except IKError as err:
                        raise err.at_time(float(t[k])) from None
                    break
            else:
                raise InputError(f"chain frame {chain.frame!r} is not among the reference frames {list(frames)}")
        pin.computeJointJacobians(pm, data, q)
        pin.updateFramePlacements(pm, data)
        J = np.vstack([pin.getFrameJacobian(pm, data, f, _LWA)[:3] for f in fids])
        reached = np.concatenate([data.oMf[f].translation for f in fids])
        miss = float(np.max(np.abs(reached - task.p[k].reshape(-1))))
        if miss > 1e-8:
            raise IKError(
                f"inverse kinematics missed the reference at t = {t[k]:.6g} s by {miss:.3g} m",
                target=task.p[k],
                residual=miss,
                time=float(t[k]),
            )
        v = np.linalg.lstsq(J, task.pd[k].reshape(-1), rcond=1e-10)[0]
        pin.forwardKinematics(pm, data, q, v, zero)
        drift = np.concatenate([pin.getFrameClassicalAcceleration(pm, data, f, _LWA).linear for f in fids])
        a = np.linalg.lstsq(J, task.pdd[k].reshape(-1) - drift, rcond=1e-10)[0]
        Q[k], V[k], A[k] = q, v, a
    return JointReference(t=np.array(t, dtype=float), q=Q, v=V, a=A)


def joint_space_tabulate(
    model: RobotModel, ref: JointSpaceReference, t: np.ndarray, q_start: np.ndarray
) -> JointReference:
    """Joint references q = neutral (+) theta(t), v = theta', a = theta'' at times ``t``.

    Raises:
        InputError: a joint with more than one degree of freedom (theta is one
            coordinate per joint).
    """
    pm = model.model
    multi = [pm.names[j] for j in range(1, pm.njoints) if pm.joints[j].nv != 1]
    if multi:
        raise InputError(f"joint-space references need one-degree-of-freedom joints; {multi} have more")
    neutral = model.neutral()
    theta0 = model.difference(neutral, q_start)
    th, thd, thdd = ref.sample(t, theta0)
    Q = np.array([pin.integrate(pm, neutral, x) for x in th])
    return JointReference(t=np.array(t, dtype=float), q=Q, v=np.array(thd), a=np.array(thdd))


def limit_violations(model: RobotModel, ref: JointReference, joints: Sequence[str] | None = None) -> list[str]:
    """Where a joint reference leaves the model's position limits (one-coordinate
    joints with finite limits) or velocity limits (finite and > 0): one message
    per joint and kind, with the extreme value and its time."""
    pm = model.model
    out = []
    for jid in range(1, pm.njoints):
        j = pm.joints[jid]
        name = str(pm.names[jid])
        if joints is not None and name not in joints:
            continue
        unit, vunit = ("m", "m/s") if "Prismatic" in j.shortname() else ("rad", "rad/s")
        if j.nq == 1 and j.nv == 1:
            lo, hi = float(pm.lowerPositionLimit[j.idx_q]), float(pm.upperPositionLimit[j.idx_q])
            q = ref.q[:, j.idx_q]
            if np.isfinite(lo) and np.isfinite(hi) and hi > lo:
                k = int(np.argmin(q))
                if q[k] < lo - 1e-9:
                    out.append(
                        f"joint {name!r}: the reference reaches {q[k]:.4g} {unit} at t = {ref.t[k]:.4g} s, "
                        f"below its lower limit {lo:.4g} {unit} (by {lo - q[k]:.3g})"
                    )
                k = int(np.argmax(q))
                if q[k] > hi + 1e-9:
                    out.append(
                        f"joint {name!r}: the reference reaches {q[k]:.4g} {unit} at t = {ref.t[k]:.4g} s, "
                        f"above its upper limit {hi:.4g} {unit} (by {q[k] - hi:.3g})"
                    )
        for i in range(j.nv):
            vl = float(pm.velocityLimit[j.idx_v + i])
            if np.isfinite(vl) and vl > 0:
                v = np.abs(ref.v[:, j.idx_v + i])
                k = int(np.argmax(v))
                if v[k] > vl + 1e-9:
                    out.append(
                        f"joint {name!r}: the reference speed reaches {v[k]:.4g} {vunit} at t = "
                        f"{ref.t[k]:.4g} s, above its velocity limit {vl:.4g} {vunit}"
                    )
    return out
