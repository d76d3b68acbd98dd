r"""Inverse kinematics for any model: damped least squares on several frames'
positions and orientations, and the reach of a frame's chain (to explain a failure)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ...errors import IKError, InputError
from ...model.robot import RobotModel

__all__ = ["DampedLeastSquaresIK", "chain_reach"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def chain_reach(model: RobotModel, frame: str) -> tuple[str, np.ndarray, float]:
    """(first moving joint, its world position [m], the farthest distance [m]
    the frame can get from it) for the chain that carries ``frame``: the sum of
    the distances between consecutive joint origins and to the frame, plus the
    upper limits of prismatic joints. Used to explain an IK failure."""
    pm = model.model
    fr = pm.frames[model.frame_id(frame)]
    support = [int(j) for j in pm.supports[fr.parentJoint]][1:]
    if not support:
        return "universe", np.array(fr.placement.translation), 0.0
    data = pm.createData()
    pin.forwardKinematics(pm, data, pin.neutral(pm))
    reach = float(np.linalg.norm(fr.placement.translation))
    for jid in support[1:]:
        reach += float(np.linalg.norm(pm.jointPlacements[jid].translation))
    for jid in support:
        j = pm.joints[jid]
        if "Prismatic" in j.shortname():
            hi = pm.upperPositionLimit[j.idx_q]
            lo = pm.lowerPositionLimit[j.idx_q]
            reach += float(max(abs(hi), abs(lo))) if np.isfinite(hi) and np.isfinite(lo) else math.inf
    return str(pm.names[support[0]]), np.array(data.oMi[support[0]].translation), reach


def _why_unreached(model: RobotModel, frames: Sequence[str], targets: np.ndarray) -> tuple[str, str] | None:
    """(frame, why) for the first target obviously out of reach, or None."""
    for f, target in zip(frames, targets, strict=True):
        base_joint, base, reach = chain_reach(model, f)
        dist = float(np.linalg.norm(target - base))
        if dist > reach + 1e-9:
            return f, (
                f"frame {f!r}, target {np.round(target, 6).tolist()} m is out of reach: {dist:.4g} m from the "
                f"chain's first joint {base_joint!r} at {np.round(base, 4).tolist()}, "
                f"which reaches at most {reach:.4g} m"
            )
    return None


#: An error [m or rad] below which a solve that stalls short of ``tol`` is accepted
#: (our choice: floating-point rounding of the forward kinematics can keep a
#: well-conditioned solve a few 1e-12 above it; 1e-10 m is far below any physical meaning).
STALLED_TOL = 1e-10


class DampedLeastSquaresIK:
    r"""Inverse kinematics for any model: damped least squares on the stacked
    errors of several frames (positions, and orientations where asked),
    ``dv = J^T (J J^T + lambda^2 I)^{-1} e``, ``q <- q (+) dv``. The
    orientation error is ``log3(R_target R^T)`` (world axes, the angular rows
    of the world-aligned Jacobian).

    Args:
        model: the robot.
        frames: tool frames whose positions are targeted.
        damping: lambda [m] (our choice: 1e-6 near the solution makes it Gauss-Newton).
        tol: position [m] and orientation [rad] tolerance (a solve that stalls
            below :data:`STALLED_TOL` is accepted too).
        max_iter: iteration limit.
        orientations: per frame, whether its orientation is targeted too (default: none).
    """

    def __init__(
        self,
        model: RobotModel,
        frames: Sequence[str],
        damping: float = 1e-6,
        tol: float = 1e-12,
        max_iter: int = 100,
        orientations: Sequence[bool] | None = None,
    ) -> None:
        self.model = model
        self.frames = list(frames)
        self.fids = [model.frame_id(f) for f in self.frames]
        self.damping = damping
        self.tol = tol
        self.max_iter = max_iter
        self.orientations = (
            tuple(bool(o) for o in orientations) if orientations is not None else (False,) * len(self.frames)
        )
        if len(self.orientations) != len(self.frames):
            raise InputError(f"orientations has {len(self.orientations)} entries for {len(self.frames)} frames")
        self.data = model.model.createData()

    def _error(self, targets: np.ndarray, rotations: np.ndarray | None) -> np.ndarray:
        data = self.data
        parts = []
        for i, f in enumerate(self.fids):
            parts.append(targets[i] - data.oMf[f].translation)
            if self.orientations[i]:
                assert rotations is not None
                parts.append(pin.log3(rotations[i] @ data.oMf[f].rotation.T))
        return np.concatenate(parts)

    def jacobian(self) -> np.ndarray:
        """The stacked task Jacobian at the last computed configuration."""
        pm, data = self.model.model, self.data
        rows = []
        for i, f in enumerate(self.fids):
            J = pin.getFrameJacobian(pm, data, f, _LWA)
            rows.append(J if self.orientations[i] else J[:3])
        return np.vstack(rows)

    def solve(self, targets: np.ndarray, q0: np.ndarray, rotations: np.ndarray | None = None) -> np.ndarray:
        """A configuration with the frames at ``targets`` (F, 3) [m] (and at the
        world orientations ``rotations`` (F, 3, 3) where targeted), started from ``q0``."""
        pm, data = self.model.model, self.data
        q = self.model.check_q(q0).copy()
        targets = np.asarray(targets, dtype=float).reshape(len(self.fids), 3)
        if any(self.orientations) and rotations is None:
            raise InputError("orientation targets are needed for the frames whose orientation is tracked")
        lam2 = self.damping**2
        err_norm = math.inf
        best = (math.inf, q)
        for _ in range(self.max_iter):
            pin.computeJointJacobians(pm, data, q)
            pin.updateFramePlacements(pm, data)
            e = self._error(targets, rotations)
            err_norm = float(np.max(np.abs(e)))
            if err_norm < self.tol:
                return q
            if err_norm < best[0]:
                best = (err_norm, q)
            J = self.jacobian()
            dv = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(J.shape[0]), e)
            step = float(np.max(np.abs(dv)))
            if step > 0.5:  # our choice: limit each step for robustness far from the solution
                dv *= 0.5 / step
            q = pin.integrate(pm, q, dv)
        if best[0] < STALLED_TOL:  # rounding, not the robot, kept it from tol
            return best[1]
        unreached = _why_unreached(self.model, self.frames, targets)
        why = (
            unreached[1]
            if unreached
            else "the target is at the edge of the workspace, at a singularity, beyond a reachable "
            "orientation, or on another branch: try another q_seed"
        )
        reason = (
            f"did not converge for frames {self.frames} to targets {np.round(targets, 6).tolist()}: "
            f"error {err_norm:.3g} after {self.max_iter} iterations ({why})"
        )
        frame = unreached[0] if unreached else (self.frames[0] if len(self.frames) == 1 else None)
        raise IKError(
            f"inverse kinematics {reason}",
            frame=frame,
            target=targets[self.frames.index(frame)] if frame is not None else targets,
            residual=err_norm,
            reason=reason,
        )
