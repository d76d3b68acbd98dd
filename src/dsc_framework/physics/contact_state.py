"""The contact plant's conventions and records: the contacts' states, the
sliding test, the record of a control period, the constants the native engine
reads, and the box's body axes. Used by :mod:`dsc_framework.physics.contact`
(which exports them too) and by the native engine's twin of it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CONE_EDGE", "STATES", "STICK_SPEED", "ContactParameters", "ContactRecord", "load_axes"]

#: A contact's states: stick, slip, open (no normal force), lost (the tip left its face).
STATES = ("stick", "slip", "open", "lost")
#: A contact point slides when it moves faster than STICK_SPEED [m/s] along the face
#: with its friction at least CONE_EDGE times mu times its normal force (our choice:
#: the solver's tolerance leaves sticking points creeping at up to a few um/s).
STICK_SPEED = 1e-6
CONE_EDGE = 0.99


@dataclass(frozen=True)
class ContactRecord:
    """The plant's state at the end of a control period.

    Attributes:
        time: the time [s] at the period's end.
        position: the box's centre [m], world frame.
        quaternion: the box's orientation (x, y, z, w), world frame.
        twist: the box's linear [m/s] and angular [rad/s] velocity, world axes, shape (6,).
        normal: each contact's normal force [N] (on the box, along its face's inward normal), shape (2,).
        tangential: each contact's friction force on the box [N], world axes, shape (2, 3).
        tangential_norm: the friction forces' magnitudes [N], shape (2,).
        friction_use: |f_t| / (mu f_n) per contact (0 when open or lost).
        slip_speed: each contact's largest tangential slip speed over its patch [m/s].
        states: each contact's state, one of :data:`STATES`.
        violation: the deepest penetration of a tip into its face [m] (0 when none).
        iterations: the solver's largest iteration count over the period's steps.
        residual: the solver's largest residual (feasibility, complementarity) over the period.
        unconverged: the steps of the period whose solve did not converge.
        supported: whether the support still held the box at the period's end.
    """

    time: float
    position: np.ndarray
    quaternion: np.ndarray
    twist: np.ndarray
    normal: np.ndarray
    tangential: np.ndarray
    tangential_norm: np.ndarray
    friction_use: np.ndarray
    slip_speed: np.ndarray
    states: tuple[str, str]
    violation: float
    iterations: int
    residual: float
    unconverged: int
    supported: bool


@dataclass(frozen=True)
class ContactParameters:
    """A :class:`ContactPlant`'s constants as the native engine reads them (by
    name, once): the joint and frame ids in the plant's model, the faces'
    rotations (2, 3, 3) and the patch's offsets (points, 2), the settings, and
    the solver order (indices into :data:`SOLVERS`)."""

    nq_robot: int
    nv_robot: int
    box_joint: int
    tip_joints: tuple[int, ...]
    tip_frames: tuple[int, ...]
    face_rotations: np.ndarray
    offsets: np.ndarray
    size: np.ndarray
    mu: float
    baumgarte: float
    correction_speed: float
    step: float
    damping: np.ndarray
    solvers: tuple[int, ...]
    tolerance: float
    max_iterations: int
    max_unconverged: int
    grasp_start: float
    release_window: float
    initial_twist: np.ndarray | None
    stick_speed: float
    cone_edge: float


def load_axes(normal: np.ndarray, gravity: np.ndarray) -> np.ndarray:
    """The box's body axes (e1, e2, e3) as the columns of a rotation matrix: e1
    the grasp normal, e3 "up" (``-gravity`` made orthogonal to e1), e2 = e3 x e1."""
    e1 = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    up = -np.asarray(gravity, dtype=float)
    up = up - (up @ e1) * e1
    if np.linalg.norm(up) < 1e-9:  # gravity along the normal (or none): any axis across e1
        trial = np.eye(3)[int(np.argmin(np.abs(e1)))]
        up = trial - (trial @ e1) * e1
    e3 = up / np.linalg.norm(up)
    return np.column_stack([e1, np.cross(e3, e1), e3])
