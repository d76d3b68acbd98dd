r"""How well a configuration serves a task: the tool Jacobian's smallest
singular value and the joints' distance to their limits.

The task Jacobian of tool frames (positions, and orientations where tracked)
mixes metres and radians; our choice is to scale each frame's position rows by
its chain's reach L (:func:`~.ik.dls.chain_reach`), ``J_s = [J_pos / L; J_rot]``,
so that its smallest singular value ``sigma`` is a pure number: a joint speed
of 1 rad/s moves the tool by at least ``sigma L`` m/s (or turns it by
``sigma`` rad/s) in every task direction. sigma = 0 is a singularity; an arm
stretched out or folded onto itself has sigma near 0, a well-bent one about
0.1-0.5. "Smallest" counts the task's directions away from singularities
(:func:`task_rank`): a planar arm's out-of-plane rows are left out.

The limit margin of a configuration is, over the joints with finite position
limits, the smallest distance to a limit as a share of the joint's range
(0: at a limit, 0.5: mid-range).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..model.robot import RobotModel
from .ik.dls import chain_reach

__all__ = [
    "PathConditioning",
    "limit_margins",
    "path_conditioning",
    "reach",
    "task_conditioning",
    "task_jacobian",
    "task_rank",
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Position ranges wider than this [rad or m] are unbounded (URDFs write 1e16 and the like).
UNBOUNDED = 1e6


def reach(model: RobotModel, frame: str) -> float:
    """The frame's chain reach L [m] (1 m when it is zero or unbounded)."""
    L = chain_reach(model, frame)[2]
    return L if math.isfinite(L) and L > 1e-9 else 1.0


def task_jacobian(
    model: RobotModel,
    q: np.ndarray,
    frames: Sequence[str],
    oriented: Sequence[bool],
    reaches: Sequence[float] | None = None,
    data: pin.Data | None = None,
) -> np.ndarray:
    """The stacked, reach-scaled task Jacobian ``[J_pos / L; J_rot]`` of ``frames``
    at ``q`` (three rows per frame, six where ``oriented``)."""
    pm = model.model
    data = data if data is not None else pm.createData()
    reaches = list(reaches) if reaches is not None else [reach(model, f) for f in frames]
    pin.computeJointJacobians(pm, data, q)
    pin.updateFramePlacements(pm, data)
    rows = []
    for f, o, L in zip(frames, oriented, reaches, strict=True):
        J = pin.getFrameJacobian(pm, data, model.frame_id(f), _LWA)
        rows.append(J[:3] / L)
        if o:
            rows.append(J[3:])
    return np.vstack(rows)


def task_rank(model: RobotModel, frames: Sequence[str], oriented: Sequence[bool], samples: int = 8) -> int:
    """The task Jacobian's rank away from singularities: the largest numerical
    rank over ``samples`` seeded random configurations (a planar arm's
    out-of-plane rows never count)."""
    rng = np.random.default_rng(0)
    data = model.model.createData()
    reaches = [reach(model, f) for f in frames]
    best = 0
    for _ in range(samples):
        J = task_jacobian(model, model.random_configuration(rng), frames, oriented, reaches, data)
        sv = np.linalg.svd(J, compute_uv=False)
        best = max(best, int(np.sum(sv > 1e-9 * max(1.0, float(sv[0]) if sv.size else 1.0))))
    return best


def task_conditioning(J: np.ndarray, rank: int | None = None) -> float:
    """The ``rank``-th largest singular value of a (scaled) task Jacobian (its
    smallest when ``rank`` is None): with the task's rank away from
    singularities (:func:`task_rank`), 0 where the task loses a direction."""
    sv = np.linalg.svd(J, compute_uv=False)
    k = min(J.shape) if rank is None else rank
    if k <= 0:
        return 0.0
    return float(sv[k - 1]) if k <= sv.size else 0.0


def limit_margins(model: RobotModel, q: np.ndarray) -> dict[str, float]:
    """Per joint with a finite position range, the distance of ``q`` to its
    nearest limit as a share of the range (negative: beyond it)."""
    pm = model.model
    out = {}
    for jid in range(1, pm.njoints):
        j = pm.joints[jid]
        if j.nq != 1 or j.nv != 1:
            continue
        lo, hi = float(pm.lowerPositionLimit[j.idx_q]), float(pm.upperPositionLimit[j.idx_q])
        if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo or hi - lo >= UNBOUNDED:
            continue
        x = float(q[j.idx_q])
        out[str(pm.names[jid])] = min(x - lo, hi - x) / (hi - lo)
    return out


@dataclass(frozen=True)
class PathConditioning:
    """The conditioning and limit margins along a joint reference.

    Attributes:
        t: the sampled times [s].
        sigma: the scaled task Jacobian's smallest singular value at each time.
        margin: the smallest limit margin at each time (inf without bounded joints).
        margin_joint: the joint of that margin at each time ("" without bounded joints).
    """

    t: np.ndarray
    sigma: np.ndarray
    margin: np.ndarray
    margin_joint: tuple[str, ...]

    def worst_sigma(self) -> tuple[float, float]:
        """(smallest sigma, its time [s])."""
        k = int(np.argmin(self.sigma))
        return float(self.sigma[k]), float(self.t[k])

    def worst_margin(self) -> tuple[float, float, str]:
        """(smallest limit margin, its time [s], its joint)."""
        k = int(np.argmin(self.margin))
        return float(self.margin[k]), float(self.t[k]), self.margin_joint[k]

    def summary(self) -> str:
        """One line: the smallest sigma and margin, where and when."""
        s, ts = self.worst_sigma()
        text = (
            f"the task Jacobian's smallest singular value (reach-scaled) is {self.sigma[0]:.3g} at the start, "
            f"{s:.3g} at its lowest (t = {ts:.4g} s)"
        )
        m, tm, joint = self.worst_margin()
        if math.isfinite(m):
            text += f"; the smallest joint-limit margin is {100 * m:.3g} % of the range ({joint!r}, t = {tm:.4g} s)"
        return text


def path_conditioning(
    model: RobotModel,
    frames: Sequence[str],
    oriented: Sequence[bool],
    t: np.ndarray,
    Q: np.ndarray,
    count: int | None = None,
) -> PathConditioning:
    """:class:`PathConditioning` of configurations ``Q`` (N, nq) at times ``t``
    (every one, or ``count`` of them evenly spread over the path, the first and last included)."""
    n = len(Q)
    idx = list(range(n)) if count is None or n <= count else sorted({round(x) for x in np.linspace(0, n - 1, count)})
    data = model.model.createData()
    reaches = [reach(model, f) for f in frames]
    rank = task_rank(model, frames, oriented)
    sig, marg, mj = [], [], []
    for k in idx:
        sig.append(task_conditioning(task_jacobian(model, Q[k], frames, oriented, reaches, data), rank))
        margins = limit_margins(model, Q[k])
        if margins:
            joint = min(margins, key=margins.__getitem__)
            marg.append(margins[joint])
            mj.append(joint)
        else:
            marg.append(math.inf)
            mj.append("")
    return PathConditioning(np.asarray(t)[idx], np.array(sig), np.array(marg), tuple(mj))
