"""Analytic inverse kinematics of a planar 2-link chain (the paper's arms)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ...errors import IKError, InputError
from ...model.robot import RobotModel

__all__ = ["TwoLinkIK"]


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
            raise IKError(f"{joints[1]!r} is not the child of {joints[0]!r}: not a 2-link chain", frame=frame)
        self.v_idx: list[int] = []
        self.q_idx: list[int] = []
        for jid, jn in zip(ids, joints, strict=True):
            j = pm.joints[jid]
            if j.nv != 1 or j.nq != 1:
                raise IKError(f"joint {jn!r} is not a revolute joint with one coordinate (TwoLinkIK)", frame=frame)
            self.v_idx.append(j.idx_v)
            self.q_idx.append(j.idx_q)
        q0 = model.neutral()
        data = pm.createData()
        pin.forwardKinematics(pm, data, q0)
        pin.updateFramePlacements(pm, data)
        J = pin.computeJointJacobians(pm, data, q0)
        axes = [J[3:, self.v_idx[0]], J[3:, self.v_idx[1]]]
        if np.linalg.norm(axes[0]) < 0.5 or np.linalg.norm(np.cross(axes[0], axes[1])) > 1e-9:
            raise IKError(f"joints {list(joints)!r} are not revolute joints with parallel axes", frame=frame)
        self.axis = axes[0] / np.linalg.norm(axes[0])
        self.base = np.array(data.oMi[ids[0]].translation)
        elbow_p = np.array(data.oMi[ids[1]].translation)
        tip = np.array(data.oMf[self.fid].translation)
        for name, p in (("elbow", elbow_p), ("tool frame", tip)):
            if abs(self.axis @ (p - self.base)) > 1e-9:
                raise IKError(f"the {name} is not in the chain's plane: TwoLinkIK does not apply", frame=frame)
        self.L1 = float(np.linalg.norm(elbow_p - self.base))
        self.L2 = float(np.linalg.norm(tip - elbow_p))
        # In-plane axes: e1 along the first link at q = 0, e2 = axis x e1.
        self.e1 = (elbow_p - self.base) / self.L1
        self.e2 = np.cross(self.axis, self.e1)
        d = tip - elbow_p
        self.offset2 = math.atan2(float(self.e2 @ d), float(self.e1 @ d))

    def solve(self, target: np.ndarray, q_near: Sequence[float] | np.ndarray | None = None) -> np.ndarray:
        """Joint angles (shoulder, elbow) [rad] putting the tool frame at ``target`` [m].

        ``q_near`` picks the 2 pi multiple of each angle nearest to it.
        """
        target = np.asarray(target, dtype=float)
        d = target - self.base
        x, y = float(self.e1 @ d), float(self.e2 @ d)
        off = float(self.axis @ d)
        if abs(off) > 1e-6:
            raise IKError(
                f"target {np.round(target, 6)} is {off:.3g} m off the chain's plane",
                frame=self.frame,
                target=target,
                residual=abs(off),
            )
        r2 = x * x + y * y
        c2 = (r2 - self.L1**2 - self.L2**2) / (2.0 * self.L1 * self.L2)
        if c2 > 1.0 + 1e-12 or c2 < -1.0 - 1e-12:
            r = math.sqrt(r2)
            lo, hi = abs(self.L1 - self.L2), self.L1 + self.L2
            raise IKError(
                f"target {np.round(target, 6)} is out of reach of the chain ending at {self.frame!r}: "
                f"distance {r:.4g} m from the base, reach [{round(lo, 9):.4g}, {hi:.4g}] m",
                frame=self.frame,
                target=target,
                residual=r - hi if r > hi else lo - r,
            )
        c2 = min(1.0, max(-1.0, c2))
        q2 = self.elbow * math.acos(c2)
        q1 = math.atan2(y, x) - math.atan2(self.L2 * math.sin(q2), self.L1 + self.L2 * math.cos(q2))
        q = np.array([q1, q2 - self.offset2])
        if q_near is not None:
            near = np.asarray(q_near, dtype=float)
            q = q + 2.0 * math.pi * np.round((near - q) / (2.0 * math.pi))
        return q
