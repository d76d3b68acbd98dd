"""What a model is made of, as text: :func:`model_summary` (sizes, joints,
frames, masses; printed by ``dsc-sim check-model``) and :func:`frame_table`
(every frame's world placement at a configuration; ``dsc-sim frames``).
Nothing here prints."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..model.frame_names import shared_frame_names
from ..model.robot import RobotModel

__all__ = ["FRAME_TYPES", "frame_table", "model_summary", "position_limits_text", "shared_names_note", "tool_frames"]

#: Limits at or beyond this size [rad or m] mean "unbounded" (URDFs write 1e16 and the like).
UNBOUNDED = 1e6

#: Short names of Pinocchio's frame types, as :func:`frame_table` prints them.
FRAME_TYPES = {
    pin.FrameType.BODY: "body",
    pin.FrameType.JOINT: "joint",
    pin.FrameType.FIXED_JOINT: "fixed",
    pin.FrameType.OP_FRAME: "op",
    pin.FrameType.SENSOR: "sensor",
}


def tool_frames(robot: RobotModel) -> list[str]:
    """Names of the tool-like frames: leaf frames (no other frame hangs off
    them) of type BODY or OP_FRAME that move (their parent joint is not the
    universe)."""
    model = robot.model
    parents = {int(f.parentFrame) for i, f in enumerate(model.frames) if int(f.parentFrame) != i}
    return [
        f.name
        for i, f in enumerate(model.frames)
        if i not in parents and f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME) and f.parentJoint != 0
    ]


def _fmt(values: np.ndarray) -> str:
    """Compact text for a few numbers (inf printed as inf)."""
    return "[" + ", ".join(f"{x:.4g}" for x in np.asarray(values, dtype=float)) + "]"


def position_limits_text(robot: RobotModel, jid: int) -> str:
    """A joint's position range as text: ``[lo]..[hi]`` for bounded joints,
    ``continuous`` for a revolute joint stored as (cos, sin) (nq = 2, nv = 1;
    Pinocchio's +-1.01 bounds on cos and sin are not limits), ``unbounded``
    when the URDF gives none (or |limit| >= 1e6), and for joints with nq > nv
    otherwise (free flyer, spherical) ``nq != nv`` and the translation range."""
    j = robot.model.joints[jid]
    lo = robot.lower_limits[j.idx_q : j.idx_q + j.nq]
    hi = robot.upper_limits[j.idx_q : j.idx_q + j.nq]
    if j.nq == 2 and j.nv == 1:
        return "continuous"
    if j.nq == j.nv:
        if np.all(np.abs(lo) >= UNBOUNDED) and np.all(np.abs(hi) >= UNBOUNDED):
            return "unbounded"
        return f"{_fmt(lo)}..{_fmt(hi)}"
    if j.nq == 7 and j.nv == 6:  # free flyer: translation, then a unit quaternion
        trans = "unbounded" if np.all(np.abs(lo[:3]) >= UNBOUNDED) else f"{_fmt(lo[:3])}..{_fmt(hi[:3])}"
        return f"free (translation {trans}, rotation unit quaternion)"
    return "unbounded (nq != nv)"


def model_summary(robot: RobotModel) -> str:
    """A human-readable description of the model: sizes, joints (type, share
    of q and v, position range (see :func:`position_limits_text`) [rad or m],
    velocity limits [rad/s or m/s], effort limits [N m or N], damping
    [N m s/rad], armature [kg m^2] where set), frames, link masses [kg], total mass (moving bodies, and
    those welded to the world) and gravity [m/s^2]."""
    model = robot.model
    lines = [f"robot {robot.name!r} (source: {robot.source})"]
    relation = "nq == nv" if robot.nq == robot.nv else "nq != nv: use integrate/difference, not q + v dt"
    lines.append(f"  nq = {robot.nq}, nv = {robot.nv} ({relation})")
    lines.append(f"  gravity [m/s^2]: {_fmt(robot.gravity)}")
    lines.append(f"  joints ({model.njoints - 1}):")
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        iq, nq, iv, nv = j.idx_q, j.nq, j.idx_v, j.nv
        kind = j.shortname().replace("JointModel", "")
        lines.append(
            f"    {model.names[jid]}: {kind}, q[{iq}:{iq + nq}] (nq {nq}), v[{iv}:{iv + nv}] (nv {nv}), "
            f"position {position_limits_text(robot, jid)}, "
            f"velocity limit {_fmt(robot.velocity_limits[iv : iv + nv])}, "
            f"effort limit {_fmt(robot.effort_limits[iv : iv + nv])}, "
            f"damping {_fmt(robot.damping[iv : iv + nv])}"
            + (f", armature {_fmt(robot.armature[iv : iv + nv])}" if np.any(robot.armature[iv : iv + nv]) else "")
        )
    names = robot.frame_names
    lines.append(f"  frames ({len(names)}): {', '.join(names)}")
    tools = tool_frames(robot)
    lines.append(f"  tool-like leaf frames: {', '.join(tools) if tools else '(none)'}")
    masses = robot.link_masses()
    lines.append("  body masses per joint [kg]: " + ", ".join(f"{k} {m:.4g}" for k, m in masses.items()))
    massless = [k for k, m in masses.items() if m <= 0.0]
    if massless:
        lines.append(f"  WARNING: massless moving bodies: {', '.join(massless)}")
    fixed = float(model.inertias[0].mass)  # bodies welded to the world (Pinocchio's joint 0)
    lines.append(
        f"  total mass [kg]: {pin.computeTotalMass(model):.6g} moving"
        + (f", plus {fixed:.6g} fixed to the world" if fixed > 0.0 else "")
    )
    return "\n".join(lines)


def frame_table(robot: RobotModel, q: np.ndarray) -> str:
    """Every frame's world placement at configuration ``q``, one line per frame.

    Columns: frame index, name, type (body, joint, fixed, op, sensor), parent
    joint, position x y z [m] and orientation as roll pitch yaw [rad] (the URDF
    convention: R = Rz(yaw) Ry(pitch) Rx(roll), Pinocchio's ``rpy.matrixToRpy``),
    all in the world frame. The first line names the columns; a line after
    the table for each name that several frames hold (:func:`shared_names_note`).
    """
    q = robot.check_q(q)
    model, data = robot.model, robot.data
    pin.framesForwardKinematics(model, data, q)
    rows = []
    for i, f in enumerate(model.frames):
        M = data.oMf[i]
        rpy = pin.rpy.matrixToRpy(M.rotation)
        rows.append(
            (
                str(i),
                f.name,
                FRAME_TYPES.get(f.type, str(f.type)),
                model.names[f.parentJoint],
                *(f"{round(float(x), 6) + 0.0:+.6f}" for x in M.translation),  # + 0.0: no "-0.000000"
                *(f"{round(float(x), 6) + 0.0:+.6f}" for x in rpy),
            )
        )
    head = ("#", "frame", "type", "parent joint", "x [m]", "y [m]", "z [m]", "roll [rad]", "pitch [rad]", "yaw [rad]")
    widths = [max(len(r[c]) for r in [head, *rows]) for c in range(len(head))]
    left = {1, 2, 3}  # text columns left-aligned, numbers right-aligned

    def line(r: tuple[str, ...]) -> str:
        cells = (c.ljust(w) if k in left else c.rjust(w) for k, (c, w) in enumerate(zip(r, widths, strict=True)))
        return "  ".join(cells).rstrip()

    notes = shared_names_note(robot)
    return "\n".join([*(line(r) for r in [head, *rows]), *([notes] if notes else [])])


def shared_names_note(robot: RobotModel) -> str:
    """One line per name that several frames hold (a joint and a link alike):
    which frames, and the one the name means in a scenario (the link's,
    :func:`~dsc_framework.model.frame_names.preferred_frames`); "" when every
    name is its frame's own."""
    model = robot.model
    lines = []
    for name in shared_frame_names(model):
        held = [f"{i} ({FRAME_TYPES.get(f.type, str(f.type))})" for i, f in enumerate(model.frames) if f.name == name]
        lines.append(
            f"{name!r} names frames {', '.join(held)}; as a tool or path frame it means {robot.frame_id(name)}"
        )
    return "\n".join(lines)
