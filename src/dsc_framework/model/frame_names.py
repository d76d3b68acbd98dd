r"""Frames that share a name: which one a name means, and Pinocchio's model
operations on models that have them.

A URDF may name a joint and a link alike (example-robot-data's SO-100 has a
link ``gripper`` and the jaw's joint ``gripper``; its Z1 a fixed joint and a
link ``gripperStator``). Pinocchio then holds two frames of that name (a
``JOINT`` or ``FIXED_JOINT`` frame and a ``BODY`` frame), and its operations
that look frames up by name alone (``appendModel``, ``buildReducedModel``)
refuse the model ("Several frames match the filter").

* :func:`preferred_frames` — the frame each name means here: a ``BODY``
  frame (a link) first, then an ``OP_FRAME``, a ``SENSOR``, a ``FIXED_JOINT``
  and last a ``JOINT`` frame (our choice: a name in a scenario, a tool frame
  or a path's frame, names a point on the robot, which is a link's or an
  operational frame; a joint is named through the joint lists instead).
* :func:`frame_index` — that frame's index, or :class:`FrameNotFound`.
* :func:`append_model` and :func:`build_reduced_model` — Pinocchio's
  operations with every shared name made distinct for the call and put back
  in the result, so the result names its frames as the input did; a
  failure is a :class:`ModelError`, never Pinocchio's own exception.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..errors import FrameNotFound, ModelError

__all__ = [
    "FRAME_PREFERENCE",
    "append_model",
    "build_reduced_model",
    "frame_index",
    "preferred_frames",
    "shared_frame_names",
]

#: The frame a name means when several frames share it, best first (see the module docstring).
FRAME_PREFERENCE = (
    pin.FrameType.BODY,
    pin.FrameType.OP_FRAME,
    pin.FrameType.SENSOR,
    pin.FrameType.FIXED_JOINT,
    pin.FrameType.JOINT,
)
_RANK = {t: k for k, t in enumerate(FRAME_PREFERENCE)}
#: Marks a frame's name while it is made distinct (no URDF name holds it).
_MARK = "\x1fdsc-frame-"


def preferred_frames(model: pin.Model) -> dict[str, int]:
    """Every frame name of ``model`` -> the index of the frame it means (the
    best-ranked of :data:`FRAME_PREFERENCE`; the first of equal rank)."""
    best: dict[str, int] = {}
    for i, f in enumerate(model.frames):
        j = best.get(f.name)
        if j is None or _RANK.get(f.type, len(_RANK)) < _RANK.get(model.frames[j].type, len(_RANK)):
            best[f.name] = i
    return best


def frame_index(model: pin.Model, name: str) -> int:
    """The index of the frame ``name`` means (:func:`preferred_frames`);
    :class:`FrameNotFound` lists the valid names."""
    for_name = [i for i, f in enumerate(model.frames) if f.name == name]
    if not for_name:
        raise FrameNotFound(name, list(dict.fromkeys(f.name for f in model.frames)))
    return min(for_name, key=lambda i: (_RANK.get(model.frames[i].type, len(_RANK)), i))


def shared_frame_names(model: pin.Model) -> list[str]:
    """The names that several frames of ``model`` hold."""
    counts = Counter(f.name for f in model.frames)
    return [n for n, c in counts.items() if c > 1]


def _distinct(model: pin.Model, tag: str) -> tuple[pin.Model, dict[str, str]]:
    """A copy of ``model`` where each shared name is kept by one frame (a
    ``JOINT`` frame if one holds it, else a ``FIXED_JOINT`` frame, else the
    first: Pinocchio finds a joint's frame by the joint's name) and the others
    hold a marked name; and the marked names -> their names."""
    out = pin.Model(model)
    shared = set(shared_frame_names(model))
    if not shared:
        return out, {}
    keeper: dict[str, int] = {}
    keep_rank = {pin.FrameType.JOINT: 0, pin.FrameType.FIXED_JOINT: 1}
    for i, f in enumerate(model.frames):
        if f.name in shared:
            j = keeper.get(f.name)
            if j is None or keep_rank.get(f.type, 2) < keep_rank.get(model.frames[j].type, 2):
                keeper[f.name] = i
    renamed: dict[str, str] = {}
    for i, f in enumerate(model.frames):
        if f.name in shared and keeper[f.name] != i:
            marked = f"{f.name}{_MARK}{tag}{i}"
            out.frames[i].name = marked
            renamed[marked] = f.name
    return out, renamed


def _restore(model: pin.Model, renamed: dict[str, str]) -> None:
    """Give the frames of ``model`` that hold a marked name their own back (in place)."""
    if not renamed:
        return
    for i, f in enumerate(model.frames):
        if f.name in renamed:
            model.frames[i].name = renamed[f.name]


def _model_error(what: str, err: Exception) -> ModelError:
    return ModelError(f"{what}: {err}".replace(_MARK, "#"))


def append_model(
    a: pin.Model, b: pin.Model, frame: int = 0, placement: pin.SE3 | None = None, *, what: str = "appending models"
) -> pin.Model:
    """``pin.appendModel(a, b, frame, placement)``: ``b`` attached to frame
    ``frame`` of ``a``, with names that several frames share within ``a`` or
    within ``b`` allowed. A name that ``a`` and ``b`` both hold (two robots in
    one model) is a :class:`ModelError` naming it."""
    placement = pin.SE3.Identity() if placement is None else placement
    common = sorted({f.name for f in a.frames} & {f.name for f in b.frames} - {"universe"})
    joints = sorted(set(list(a.names)[1:]) & set(list(b.names)[1:]))
    if common or joints:
        raise ModelError(f"{what}: both models name the frames {[*joints, *common]}; rename one model's")
    a2, ra = _distinct(a, "a")
    b2, rb = _distinct(b, "b")
    gravity = pin.Motion(a.gravity)
    try:
        out = pin.appendModel(a2, b2, int(frame), placement)
    except Exception as err:  # Pinocchio raises ValueError/RuntimeError/...
        raise _model_error(what, err) from err
    _restore(out, {**ra, **rb})
    out.gravity = gravity  # appendModel does not keep the first model's gravity
    return out


def build_reduced_model(
    model: pin.Model, joint_ids: Sequence[int], q: np.ndarray, *, what: str = "locking joints"
) -> pin.Model:
    """``pin.buildReducedModel(model, joint_ids, q)``: the joints of
    ``joint_ids`` fixed at their values in ``q``, with names that several
    frames share allowed; the model's gravity kept."""
    m2, renamed = _distinct(model, "r")
    try:
        out = pin.buildReducedModel(m2, [int(j) for j in joint_ids], np.asarray(q, dtype=float))
    except Exception as err:  # Pinocchio raises ValueError/RuntimeError/...
        raise _model_error(what, err) from err
    _restore(out, renamed)
    out.gravity = model.gravity
    return out
