"""Physically possible body inertias: mass > 0, rotational inertia about the
centre of mass positive semi-definite (definite unless a point mass), principal moments obeying the triangle
inequality I1 + I2 >= I3 (and its permutations; with I1 <= I2 <= I3 the one
that can fail). Used by ``inertias_physical`` in :mod:`.checks`."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..model.robot import RobotModel

__all__ = ["inertia_fault", "inertia_faults"]


def inertia_fault(inertia: pin.Inertia) -> str | None:
    """Why a body inertia is physically impossible, or None.

    A massless frame (mass 0, no rotational inertia) and a point mass (mass > 0,
    no rotational inertia) are possible (our choice: URDFs use such links for
    frames and point masses; a moving body left without inertia fails
    ``mass_matrix_positive_definite``). Moments within rounding (1e-9 of the
    largest, or of m (1 mm)^2) of the bounds count as on them.
    """
    mass, rot = float(inertia.mass), np.array(inertia.inertia)
    if not (math.isfinite(mass) and np.all(np.isfinite(rot))):
        return "non-finite mass or inertia"
    moments = np.linalg.eigvalsh(0.5 * (rot + rot.T))
    text = ", ".join(f"{x:.4g}" for x in moments)
    if mass < 0.0 or (mass == 0.0 and np.abs(moments).max() > 0.0):
        return f"mass {mass:.4g} kg with principal moments [{text}] kg m^2 (mass must be > 0)"
    if mass == 0.0:
        return None
    # rounding allowance: 1e-9 of the largest moment, or of m (1 mm)^2 for a point mass (our choice)
    tol = 1e-9 * max(float(moments[2]), mass * 1e-6)
    if moments[0] < -tol:
        return f"rotational inertia not positive (semi-)definite: principal moments [{text}] kg m^2"
    if moments[0] + moments[1] < moments[2] - tol:
        return f"principal moments [{text}] kg m^2 break the triangle inequality I1 + I2 >= I3"
    return None


def inertia_faults(robot: RobotModel) -> tuple[list[str], list[str]]:
    """(faults, notes): the moving bodies the dynamics use (links merged by
    fixed joints, one per joint) whose inertia is impossible, naming the joint
    and its links; and the single links that are impossible alone but merged
    into a possible body (or welded to the world)."""
    model = robot.model
    faults, bad_joints = [], set()
    for jid in range(1, model.njoints):
        why = inertia_fault(model.inertias[jid])
        if why is not None:
            bad_joints.add(jid)
            links = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == jid]
            faults.append(f"body of joint {model.names[jid]} (links {', '.join(links) or '?'}): {why}")
    notes = []
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint not in bad_joints:
            why = inertia_fault(f.inertia)
            if why is not None:
                notes.append(f"link {f.name}: {why}")
    return faults, notes
