r"""Start configurations chosen from the model (our choices, docs/defaults.md).

* :func:`start_configuration` — for a zero-config run: the best of
  :data:`START_SAMPLES` seeded samples (and the neutral configuration), drawn
  uniformly inside the joint limits less a :data:`START_MARGIN` share of each
  range at both ends (angles of unbounded and continuous joints in [-pi, pi]),
  ranked by the smallest singular value of the reach-scaled tool Jacobian
  (:mod:`.conditioning`); where the URDF gives effort limits, a sample whose
  gravity torque needs more than half of one is left out.
* :func:`alternative_seeds` — when a ``q_seed`` fails the inverse kinematics
  along a path: configurations that put the tool frames at the seed's
  placements (the path is unchanged), solved from :data:`ALTERNATIVE_SEEDS`
  seeded samples inside the limits, the best conditioned first.
* :func:`nearby_seeds` — then :data:`ALTERNATIVE_SEEDS` configurations near the
  seed for each spread of :data:`NEARBY_SPREADS` (each joint moved by up to
  0.5, then 1 rad, kept inside the limits less the margin), the best
  conditioned first: the tools start a little elsewhere, so a path given as
  offsets from the start keeps its shape.
* :func:`seed_candidates` — the order :func:`dsc_framework.config.prepare`
  tries them in (and, when the scenario gave no ``q_seed``, the best
  :data:`START_CANDIDATES` of :func:`ranked_starts` last).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import IKError
from ..model.robot import RobotModel
from .conditioning import UNBOUNDED, limit_margins, reach, task_conditioning, task_jacobian, task_rank
from .ik import DampedLeastSquaresIK

__all__ = [
    "ALTERNATIVE_SEEDS",
    "START_MARGIN",
    "START_SAMPLES",
    "StartChoice",
    "NEARBY_SPREADS",
    "START_CANDIDATES",
    "alternative_seeds",
    "nearby_seeds",
    "ranked_starts",
    "seed_candidates",
    "sample_configurations",
    "start_configuration",
]

#: Seeded samples a zero-config start configuration is chosen from (our choice).
START_SAMPLES = 64
#: The share of each joint's range left out at both ends when sampling (our choice).
START_MARGIN = 0.1
#: Alternative seeds tried when a q_seed fails the inverse kinematics (our choice).
ALTERNATIVE_SEEDS = 12
#: How far [rad or m] a nearby seed moves each joint at most: one ring of seeds per spread (our choice).
NEARBY_SPREADS = (0.5, 1.0)
#: Start configurations of :func:`ranked_starts` tried when no q_seed was given (our choice).
START_CANDIDATES = 8
#: The largest share of an effort limit that holding a start configuration against gravity may take.
GRAVITY_SHARE = 0.5


def sample_configurations(model: RobotModel, n: int, margin: float, seed: int = 0) -> list[np.ndarray]:
    """``n`` configurations uniform inside the limits less ``margin`` of each
    range at both ends (unbounded or continuous joints: angles in [-pi, pi];
    multi-DOF joints: Pinocchio's random configuration), seeded."""
    pm = model.model
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = model.neutral()
        for j in pm.joints[1:]:
            iq = j.idx_q
            if j.nv == 1 and j.nq in (1, 2):
                lo, hi = float(pm.lowerPositionLimit[iq]), float(pm.upperPositionLimit[iq])
                bounded = j.nq == 1 and math.isfinite(lo) and math.isfinite(hi) and 0 < hi - lo < UNBOUNDED
                if bounded:
                    x = rng.uniform(lo + margin * (hi - lo), hi - margin * (hi - lo))
                else:
                    x = rng.uniform(-math.pi, math.pi)
                if j.nq == 1:
                    q[iq] = x
                else:
                    q[iq : iq + 2] = (math.cos(x), math.sin(x))
            else:
                sub = np.array(pin.randomConfiguration(pm))
                q[iq : iq + j.nq] = sub[iq : iq + j.nq]
        out.append(q)
    return out


def _clipped_neutral(model: RobotModel, margin: float) -> np.ndarray:
    q = model.neutral()
    lo, hi = model.lower_limits, model.upper_limits
    for j in model.model.joints[1:]:
        if j.nq == 1 and j.nv == 1:
            a, b = float(lo[j.idx_q]), float(hi[j.idx_q])
            if math.isfinite(a) and math.isfinite(b) and 0 < b - a < UNBOUNDED:
                q[j.idx_q] = min(max(q[j.idx_q], a + margin * (b - a)), b - margin * (b - a))
    return q


@dataclass(frozen=True)
class StartChoice:
    """A chosen start configuration.

    Attributes:
        q: the configuration.
        sigma: its reach-scaled tool Jacobian's smallest singular value.
        margin: its smallest joint-limit margin (share of the range; inf without bounded joints).
        candidates: how many configurations were compared.
        rank: its place among them by sigma (0: the best).
    """

    q: np.ndarray
    sigma: float
    margin: float
    candidates: int
    rank: int = 0


def _gravity_ok(model: RobotModel, q: np.ndarray) -> bool:
    eff = model.effort_limits
    ok = np.isfinite(eff) & (eff > 0)
    if not ok.any():
        return True
    g = np.abs(model.gravity_torque(q))
    return bool(np.all(g[ok] <= GRAVITY_SHARE * eff[ok]))


def ranked_starts(
    model: RobotModel,
    frames: Sequence[str],
    oriented: Sequence[bool],
    samples: int = START_SAMPLES,
    margin: float = START_MARGIN,
    seed: int = 0,
    gravity: bool = True,
) -> list[StartChoice]:
    """The candidates of :func:`start_configuration`, best first (ties keep the
    sampling order); ``gravity=False``: without leaving out those that need
    more than half an effort limit against gravity."""
    cands = [_clipped_neutral(model, margin), *sample_configurations(model, samples, margin, seed)]
    data = model.model.createData()
    reaches = [reach(model, f) for f in frames]
    rank = task_rank(model, frames, oriented)
    scored = []
    for i, q in enumerate(cands):
        if gravity and not _gravity_ok(model, q):
            continue
        sigma = task_conditioning(task_jacobian(model, q, frames, oriented, reaches, data), rank)
        margins = limit_margins(model, q)
        scored.append((-sigma, i, q, min(margins.values()) if margins else math.inf))
    scored.sort(key=lambda s: (s[0], s[1]))
    return [StartChoice(q, -s, m, len(cands), rank) for rank, (s, _, q, m) in enumerate(scored)]


def start_configuration(
    model: RobotModel,
    frames: Sequence[str],
    oriented: Sequence[bool],
    samples: int = START_SAMPLES,
    margin: float = START_MARGIN,
    seed: int = 0,
) -> StartChoice:
    """The best conditioned of the neutral configuration (clipped into the
    margin) and ``samples`` seeded samples (module docstring).

    Raises:
        IKError: no candidate can hold itself against gravity within half of its effort limits.
    """
    ranked = ranked_starts(model, frames, oriented, samples, margin, seed)
    if not ranked:
        raise IKError(
            f"no start configuration among {samples + 1} samples holds the robot against gravity within "
            f"{100 * GRAVITY_SHARE:g} % of its effort limits: give q_seed"
        )
    return ranked[0]


def alternative_seeds(
    model: RobotModel,
    frames: Sequence[str],
    oriented: Sequence[bool],
    q_seed: np.ndarray,
    count: int = ALTERNATIVE_SEEDS,
    seed: int = 0,
) -> list[np.ndarray]:
    """Configurations other than ``q_seed`` that put ``frames`` at their
    placements in ``q_seed`` (orientations too where ``oriented``), each solved
    by damped least squares from one of ``count`` seeded samples inside the
    limits (:data:`START_MARGIN`), distinct, the best conditioned first."""
    pm = model.model
    data = pm.createData()
    pin.framesForwardKinematics(pm, data, q_seed)
    fids = [model.frame_id(f) for f in frames]
    targets = np.array([data.oMf[f].translation for f in fids])
    rotations = np.array([data.oMf[f].rotation for f in fids])
    dls = DampedLeastSquaresIK(model, frames, tol=1e-10, max_iter=200, orientations=oriented)
    reaches = [reach(model, f) for f in frames]
    rank = task_rank(model, frames, oriented)
    found: list[tuple[float, np.ndarray]] = []
    for q0 in sample_configurations(model, count, START_MARGIN, seed):
        try:
            q = dls.solve(targets, q0, rotations)
        except IKError:
            continue
        if np.max(np.abs(model.difference(q, q_seed))) < 1e-3:
            continue
        if any(m < 0 for m in limit_margins(model, q).values()):  # DLS knows no limits
            continue
        if any(np.max(np.abs(model.difference(q, other))) < 1e-3 for _, other in found):
            continue
        sigma = task_conditioning(task_jacobian(model, q, frames, oriented, reaches, data), rank)
        found.append((sigma, q))
    found.sort(key=lambda s: -s[0])
    return [q for _, q in found]


def _clip_inside(model: RobotModel, q: np.ndarray, margin: float) -> np.ndarray:
    """q with every bounded one-coordinate joint clipped inside its range less ``margin`` of it."""
    q = q.copy()
    pm = model.model
    for j in pm.joints[1:]:
        if j.nq == 1 and j.nv == 1:
            lo, hi = float(pm.lowerPositionLimit[j.idx_q]), float(pm.upperPositionLimit[j.idx_q])
            if math.isfinite(lo) and math.isfinite(hi) and 0 < hi - lo < UNBOUNDED:
                q[j.idx_q] = min(max(q[j.idx_q], lo + margin * (hi - lo)), hi - margin * (hi - lo))
    return q


def nearby_seeds(
    model: RobotModel,
    frames: Sequence[str],
    oriented: Sequence[bool],
    q_seed: np.ndarray,
    count: int = ALTERNATIVE_SEEDS,
    spread: float = NEARBY_SPREADS[0],
    seed: int = 0,
) -> list[np.ndarray]:
    """``count`` configurations ``q_seed (+) dv``, each ``dv_j`` uniform in
    +-``spread`` [rad or m] (seeded), clipped inside the limits less
    :data:`START_MARGIN`, the best conditioned first."""
    rng = np.random.default_rng(seed)
    data = model.model.createData()
    reaches = [reach(model, f) for f in frames]
    rank = task_rank(model, frames, oriented)
    found = []
    for _ in range(count):
        dv = rng.uniform(-spread, spread, model.nv)
        q = _clip_inside(model, model.integrate(q_seed, dv), START_MARGIN)
        found.append((task_conditioning(task_jacobian(model, q, frames, oriented, reaches, data), rank), q))
    found.sort(key=lambda s: -s[0])
    return [q for _, q in found]


def seed_candidates(
    model: RobotModel,
    frames: Sequence[str],
    oriented: Sequence[bool],
    q_seed: np.ndarray,
    *,
    same_placement_only: bool = False,
    seed_given: bool = True,
) -> list[tuple[np.ndarray, str]]:
    """The configurations to try after ``q_seed`` failed, in order, each with
    what it is: those with the same tool placements; unless
    ``same_placement_only`` (a carried load), those near ``q_seed`` (one ring
    per spread of :data:`NEARBY_SPREADS`) and, when no seed was given
    (``seed_given`` False), the best start configurations of :func:`ranked_starts`."""
    out = [(q, "with the same tool placement") for q in alternative_seeds(model, frames, oriented, q_seed)]
    if same_placement_only:
        return out
    for i, spread in enumerate(NEARBY_SPREADS):
        near = nearby_seeds(model, frames, oriented, q_seed, spread=spread, seed=i)
        out += [(q, f"near it (each joint moved by up to {spread:g})") for q in near]
    if not seed_given:
        starts = ranked_starts(model, frames, oriented)[:START_CANDIDATES]
        out += [(c.q, "a start configuration chosen from the model") for c in starts]
    return out
