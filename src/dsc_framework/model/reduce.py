r"""Lock joints at given values: a reduced :class:`~.model.RobotModel` with
only the controlled joints.

* :func:`lock_joints` — Pinocchio's ``buildReducedModel``: the locked joints
  become fixed joints at the given positions (their bodies merged into their
  parents), every other joint keeps its limits and damping.
* :func:`controlled_model` — the same, named the other way round: the joints
  to keep, and values for the rest.
* :func:`lock_joints_in_urdf` — the same lock written into the URDF text
  (each locked joint turned ``fixed`` with its position folded into its
  origin), so a run stores a URDF whose model *is* the reduced one (playback
  needs the run's joints). ``tests/model/test_robots.py`` checks the two agree.

A joint's value is its position: an angle [rad] for revolute and continuous
joints (a continuous joint is stored as (cos, sin) in q), a displacement [m]
for prismatic joints; or its full slice of q (``nq`` numbers of that joint).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import InputError, JointNotFound, ModelError
from .frame_names import build_reduced_model
from .robot import RobotModel

__all__ = ["controlled_model", "default_locked_value", "joint_configuration", "lock_joints", "lock_joints_in_urdf"]


def _joint(robot: RobotModel, name: str) -> tuple[int, Any]:
    jid = robot.joint_id(name)
    return jid, robot.model.joints[jid]


def joint_configuration(robot: RobotModel, name: str, value: object) -> np.ndarray:
    """The q slice of joint ``name`` for ``value``: one number (an angle [rad]
    or a displacement [m] of a one-degree-of-freedom joint) or the joint's
    ``nq`` numbers."""
    jid, j = _joint(robot, name)
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise InputError(f"value of joint {name!r} must be numbers, got {value!r}") from None
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise InputError(f"value of joint {name!r} must be finite numbers, got {value!r}")
    if arr.size == j.nq:
        return arr
    if arr.size == 1 and j.nv == 1:
        dv = np.zeros(robot.nv)
        dv[j.idx_v] = arr[0]
        q = pin.integrate(robot.model, pin.neutral(robot.model), dv)
        return np.array(q[j.idx_q : j.idx_q + j.nq])
    takes = f"1 (its angle or displacement) or its {j.nq} configuration coordinates" if j.nv == 1 else str(j.nq)
    raise InputError(f"value of joint {name!r} has {arr.size} numbers; the joint takes {takes}")


def default_locked_value(robot: RobotModel, name: str) -> np.ndarray:
    """The value a joint is locked at when none is given: its neutral position,
    clipped into its finite position limits."""
    jid, j = _joint(robot, name)
    q = pin.neutral(robot.model)[j.idx_q : j.idx_q + j.nq].copy()
    lo = robot.lower_limits[j.idx_q : j.idx_q + j.nq]
    hi = robot.upper_limits[j.idx_q : j.idx_q + j.nq]
    if j.nq == j.nv:
        ok = np.isfinite(lo) & np.isfinite(hi) & (hi >= lo)
        q[ok] = np.clip(q[ok], lo[ok], hi[ok])
    return np.array(q)


def lock_joints(robot: RobotModel, values: Mapping[str, object], q_ref: np.ndarray | None = None) -> RobotModel:
    """A copy of ``robot`` without the joints of ``values``, fixed at those values.

    Args:
        robot: the full model (not modified).
        values: joint name -> its value (see :func:`joint_configuration`).
        q_ref: configuration that the values are written into (default: neutral);
            only the locked joints' entries matter.

    Raises:
        JointNotFound: a name that is not a joint (the message lists the joints).
        InputError: a value of the wrong size, or every joint locked.
    """
    if not values:
        return robot.copy()
    q = robot.neutral() if q_ref is None else robot.check_q(q_ref).copy()
    ids = []
    for name, value in values.items():
        jid, j = _joint(robot, name)
        q[j.idx_q : j.idx_q + j.nq] = joint_configuration(robot, name, value)
        ids.append(jid)
    if len(set(ids)) == robot.model.njoints - 1:
        raise InputError(f"every joint of robot {robot.name!r} is locked: nothing left to control")
    reduced = build_reduced_model(robot.model, sorted(set(ids)), q, what=f"locking joints of robot {robot.name!r}")
    return RobotModel(reduced, name=robot.name, source=robot.source)


def controlled_model(
    robot: RobotModel, joints: Sequence[str], locked: Mapping[str, object] | None = None
) -> tuple[RobotModel, dict[str, np.ndarray]]:
    """Keep ``joints`` (all when empty), lock every other joint.

    Locked joints take their value from ``locked`` or, when not given,
    :func:`default_locked_value`. Returns the reduced model and the value of
    every locked joint (its q slice).

    Raises:
        JointNotFound: a controlled or locked name that is not a joint.
        InputError: a joint both controlled and locked, or a value of the wrong size.
    """
    locked = dict(locked or {})
    for name in [*joints, *locked]:
        robot.joint_id(name)
    both = sorted(set(joints) & set(locked))
    if both:
        raise InputError(f"joints {both} are both controlled and locked")
    if len(set(joints)) != len(list(joints)):
        raise InputError(
            f"controlled joints listed twice: {sorted(n for n in set(joints) if list(joints).count(n) > 1)}"
        )
    keep = set(joints) if joints else set(robot.joint_names) - set(locked)
    values: dict[str, np.ndarray] = {}
    for name in robot.joint_names:
        if name in keep:
            continue
        values[name] = (
            joint_configuration(robot, name, locked[name]) if name in locked else default_locked_value(robot, name)
        )
    return lock_joints(robot, values), values


# ---------------------------------------------------------------------- URDF level
def _motion(jtype: str, axis: np.ndarray, value: np.ndarray) -> pin.SE3:
    """The joint's motion for a locked value (its q slice)."""
    if jtype in ("revolute", "continuous"):
        angle = float(value[0]) if value.size == 1 else math.atan2(float(value[1]), float(value[0]))
        return pin.SE3(pin.exp3(axis * angle), np.zeros(3))
    if jtype == "prismatic":
        return pin.SE3(np.eye(3), axis * float(value[0]))
    raise ModelError(f"cannot lock a {jtype!r} joint in a URDF (only revolute, continuous, prismatic)")


def lock_joints_in_urdf(text: str, values: Mapping[str, np.ndarray | float]) -> str:
    """URDF text with each joint of ``values`` made ``fixed`` at that value.

    The joint's origin becomes ``origin * motion(value)``; its ``axis``,
    ``limit``, ``dynamics``, ``mimic``, ``safety_controller`` and ``calibration``
    go, and ``mimic`` elements of other joints that name it are removed.
    Values: an angle [rad], a displacement [m], or (cos, sin) of a continuous joint.
    """
    from lxml import etree

    if not values:
        return text
    try:
        root = etree.fromstring(text.encode("utf-8"))
    except etree.XMLSyntaxError as err:
        raise ModelError(f"malformed URDF XML: {err}") from err
    joints = {j.get("name"): j for j in root.findall("joint")}
    for name, value in values.items():
        if name not in joints:
            raise JointNotFound(name, [n for n in joints if n])
        j = joints[name]
        jtype = j.get("type", "")
        axis_el = j.find("axis")
        axis = (
            np.array([float(x) for x in axis_el.get("xyz", "1 0 0").split()])
            if axis_el is not None
            else np.array([1.0, 0.0, 0.0])
        )
        axis = axis / np.linalg.norm(axis)
        origin_el = j.find("origin")
        xyz = [float(x) for x in origin_el.get("xyz", "0 0 0").split()] if origin_el is not None else [0.0] * 3
        rpy = [float(x) for x in origin_el.get("rpy", "0 0 0").split()] if origin_el is not None else [0.0] * 3
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz)) * _motion(
            jtype, axis, np.atleast_1d(np.asarray(value, dtype=float))
        )
        for tag in ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration", "origin"):
            for el in j.findall(tag):
                j.remove(el)
        new_origin = etree.Element("origin")
        new_origin.set("xyz", " ".join(repr(float(x)) for x in placement.translation))
        new_origin.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(placement.rotation)))
        j.insert(0, new_origin)
        j.set("type", "fixed")
    for j in root.findall("joint"):
        for m in j.findall("mimic"):
            if m.get("joint") in values:
                j.remove(m)
    out: bytes = etree.tostring(root, xml_declaration=True, encoding="utf-8")
    return out.decode("utf-8")
