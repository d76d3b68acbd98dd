"""The contact plant's conventions and records: the contacts' states, the
sliding test, the record of a control period, the constants the native engine
reads, the box's body axes, and the rules that say when a run's load slipped
and when it was dropped. Used by :mod:`dsc_framework.physics.contact` (which
exports them too), by the native engine's twin of it, and by the warnings
(:mod:`dsc_framework.simulation.contact_stepper`) and the metrics
(:mod:`dsc_framework.results.metrics`), which so tell the same story."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = [
    "CONE_EDGE",
    "DROP_TICKS",
    "SLIP_DISTANCE",
    "Slip",
    "STATES",
    "STICK_SPEED",
    "SUPPORT_MU",
    "ContactParameters",
    "ContactRecord",
    "drop_tick",
    "load_axes",
    "quaternion_matrices",
    "slips",
    "support_points",
    "tips_on_load",
]

#: A contact's states: stick, slip, open (no normal force), lost (the tip left its face).
STATES = ("stick", "slip", "open", "lost")
#: A contact point slides when it moves faster than STICK_SPEED [m/s] along the face
#: with its friction at least CONE_EDGE times mu times its normal force (our choice:
#: the solver's tolerance leaves sticking points creeping at up to a few um/s).
STICK_SPEED = 1e-6
CONE_EDGE = 0.99
#: The load counts as dropped from the first of this many consecutive ticks with
#: both contacts open or lost once the support has let it go (our choice: 10 ms at 1 kHz).
DROP_TICKS = 10
#: A slip is a run of consecutive ticks with a contact in state "slip" (from the
#: support's release to the drop) during which a tip moves on the load by more
#: than SLIP_DISTANCE [m] (our choice, 1 um: the DSC holding the paper's load
#: with 1.5 times the squeeze moves its tips 0.35 um over 2 s, with a single
#: tick of 55 nm in the solver's slip state; every slide of the contact tables
#: moves them 30 um or more). The warning "the load slips" and the metrics'
#: slip count (:func:`dsc_framework.results.metrics.slip_ticks`) both count
#: only such slips.
SLIP_DISTANCE = 1e-6
#: The support's friction coefficient (our choice: practically frictionless, so
#: that the support carries the box's weight and nothing else: it resists a push
#: along its surface with at most SUPPORT_MU times the weight, 0.01 N for the
#: paper's 1 kg box against a 14 N squeeze. Exactly 0 is not used: Pinocchio
#: 4.1's PGS solver then stops after its first sweep and reports convergence
#: with the box sinking into the support at 0.5 mm/s, measured).
SUPPORT_MU = 1e-3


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
        support_force: the support's force on the box in the period's last step [N] (its
            normal force, summed over its points; 0 once it has let go).
        iterations: the solver's largest iteration count over the period's steps.
        residual: the solver's largest residual (feasibility, complementarity) over the period.
        unconverged: the steps of the period whose solve did not converge.
        supported: whether the support still held the box at the period's end.
        steps: the plant steps the period took (fewer than ``period / step``
            where stick steps were taken; a stick step retaken at the step
            counts once, beside its retake).
        retaken: the period's stick steps retaken at the step (a contact
            stopped sticking within them).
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
    support_force: float
    iterations: int
    residual: float
    unconverged: int
    supported: bool
    steps: int
    retaken: int


@dataclass(frozen=True)
class ContactParameters:
    """A :class:`ContactPlant`'s constants as the native engine reads them (by
    name, once): the joint and frame ids in the plant's model, the faces'
    rotations (2, 3, 3) and the patch's offsets (points, 2), the support's
    points on the box (4, 3) and the weight its tips must carry across the
    normal [N], the settings, and the solver order (indices into :data:`SOLVERS`)."""

    nq_robot: int
    nv_robot: int
    box_joint: int
    tip_joints: tuple[int, ...]
    tip_frames: tuple[int, ...]
    face_rotations: np.ndarray
    offsets: np.ndarray
    support_points: np.ndarray
    support_mu: float
    carried_weight: float
    size: np.ndarray
    mu: float
    baumgarte: float
    correction_speed: float
    step: float
    stick_steps: int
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


def support_points(size: tuple[float, float, float]) -> np.ndarray:
    """The support's points on the box, body frame (4, 3): the corners of its
    bottom face (the -e3 face), in the order (+e1 +e2), (+e1 -e2), (-e1 +e2), (-e1 -e2)."""
    x, y, z = (0.5 * float(s) for s in size)
    return np.array([[sx * x, sy * y, -z] for sx in (1.0, -1.0) for sy in (1.0, -1.0)])


class Slip(NamedTuple):
    """A slip of the load: its first and last tick (rows of the run) and the
    largest distance [m] a tip moved on the load during it."""

    first: int
    last: int
    distance: float


def quaternion_matrices(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of quaternions (N, 4) stored (x, y, z, w)."""
    quat = np.asarray(quat, dtype=float)
    x, y, z, w = (quat[:, i] for i in range(4))
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=1,
    )


def tips_on_load(tips: np.ndarray, position: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
    """Each tip's position in the load's frame, ``R^T (tip - centre)`` per tick [m],
    shape (N, 2, 3), from the tips (N, 2, 3) and the load's pose (N, 3), (N, 4)."""
    R = quaternion_matrices(quaternion)
    rel = np.asarray(tips, dtype=float) - np.asarray(position, dtype=float)[:, None, :]
    return np.einsum("nji,nkj->nki", R, rel)


def drop_tick(states: np.ndarray, supported: np.ndarray, ticks: int = DROP_TICKS) -> int | None:
    """The first tick of the first ``ticks`` consecutive ticks with both contacts
    open or lost after the support let the load go (None: never dropped)."""
    free = np.all(np.asarray(states) >= STATES.index("open"), axis=1) & ~np.asarray(supported, dtype=bool)
    if free.size < ticks:
        return None
    run = np.convolve(free.astype(int), np.ones(ticks, dtype=int), mode="valid")
    full = np.flatnonzero(run == ticks)
    return int(full[0]) if full.size else None


def slips(
    states: np.ndarray,
    supported: np.ndarray,
    tips: np.ndarray,
    position: np.ndarray,
    quaternion: np.ndarray,
    distance: float = SLIP_DISTANCE,
) -> list[Slip]:
    """The load's slips (the rule of :data:`SLIP_DISTANCE`): the runs of
    consecutive ticks with a contact in state "slip", from the support's release
    up to the drop (:func:`drop_tick`), during which a tip moved on the load by
    more than ``distance`` [m] from where it was at the tick before the run.

    Args: the run's ``contact_state`` (N, 2) and ``load_supported`` (N,)
    signals, the two tips' positions (N, 2, 3), the load's position (N, 3) and
    quaternion (N, 4) (x, y, z, w)."""
    states = np.asarray(states)
    slipping = np.any(states == STATES.index("slip"), axis=1) & ~np.asarray(supported, dtype=bool)
    dropped = drop_tick(states, supported)
    if dropped is not None:
        slipping[dropped:] = False
    if not slipping.any():
        return []
    on_load = tips_on_load(tips, position, quaternion)
    edges = np.diff(np.concatenate([[0], slipping.astype(int), [0]]))
    out = []
    for first, end in zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True):
        before = on_load[max(first - 1, 0)]
        moved = float(np.max(np.linalg.norm(on_load[first:end] - before, axis=-1)))
        if moved > distance:
            out.append(Slip(first, end - 1, moved))
    return out
