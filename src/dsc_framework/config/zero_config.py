r"""Zero-config runs: a scenario chosen from the robot's model alone
(``dsc-sim run --robot ROBOT``), every choice ours and stated in docs/defaults.md.

:func:`zero_config` builds the scenario:

* **Tool frame** (unless given): on the longest kinematic chain (the most
  moving joints from the root, the end effector's own joints left out), the
  last frame whose name says ``tcp``, ``tool``, ``ee``/``effector``,
  ``gripper`` or ``hand`` (in that order of preference), else the frame on the
  chain's last joint farthest from it. The end effector's joints are those
  whose names say ``finger``, ``gripper``, ``jaw`` or ``hand`` and every joint
  after them (a word every joint's name has does not count).
* **Joints**: the tool frames' chains are controlled; every other joint (the
  end effector's, a head, wheels, another arm) is locked at its neutral value
  clipped into its limits, and so is a joint too fast for the control rate
  (:func:`~dsc_framework.simulation.numerics.fast_joints`: locking it is the
  one way out that invents no physical value).
* **Start configuration**: the candidates of
  :func:`~dsc_framework.references.seeds.ranked_starts` (64 seeded samples
  inside the limits with a 10 % margin, and the neutral one, best conditioned
  first), rounded to 1e-4 rad: the first of the best :data:`CHECKED_STARTS`
  whose path (tabulated at :data:`CHECK_RATE`) follows by IK inside the
  position and velocity limits, its conditioning never below half its start
  value (else the best, and the run warns).
* **Path**: per tool frame, one turn of a circle of radius
  :data:`PATH_RADIUS_FRACTION` (5 %) of its chain's reach, over the whole run
  with a minimum-jerk profile (at rest at both ends), in the plane of the two
  translations the joints make most easily at the start (the eigenvectors of
  the two largest eigenvalues of ``J_p J_p^T``, ``J_p`` the position rows on
  the joint velocities that keep the orientation where it is held), so a
  planar arm's circle lies in its plane; the orientation is held when the
  frame's chain has at least six joints, free otherwise.
* **Simulation**: :data:`ZERO_CONFIG_DURATION` (2 s) at the control rate given
  (1 kHz), no load, the URDF's torque limits when every controlled joint has
  one and some sampled start holds the robot against gravity within half of
  them (else none, and it says why).
* The disturbance's size and every gain are left to :mod:`.defaults`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import IKError, InputError, ModelError
from ..model.reduce import controlled_model
from ..model.robot import RobotModel
from ..references import limit_violations, tabulate_joint_reference, task_reference
from ..references.conditioning import path_conditioning, reach, task_jacobian, task_rank
from ..references.seeds import GRAVITY_SHARE, START_MARGIN, START_SAMPLES, StartChoice, ranked_starts
from ..simulation.numerics import FastJoint, fast_joints
from .build import build_robot
from .sections import (
    ControllersSection,
    DisturbanceSection,
    LoadSection,
    ReferenceSection,
    RobotSection,
    Scenario,
    SimulationSection,
)

__all__ = [
    "END_EFFECTOR_WORDS",
    "PATH_RADIUS_FRACTION",
    "TOOL_WORDS",
    "ZERO_CONFIG_DURATION",
    "ZeroConfig",
    "default_tool_frame",
    "end_effector_joints",
    "zero_config",
]

#: The zero-config run's duration [s] (our choice).
ZERO_CONFIG_DURATION = 2.0
#: The circle's radius as a share of the tool chain's reach (our choice).
PATH_RADIUS_FRACTION = 0.05
#: Words of a tool frame's name, in order of preference (our choice).
TOOL_WORDS = ("tcp", "tool", "ee", "effector", "gripper", "hand")
#: Words of an end effector's leaf joints' names (our choice).
END_EFFECTOR_WORDS = ("finger", "gripper", "jaw", "hand")
#: The best start configurations whose path is checked before the run (our choice).
CHECKED_STARTS = 16
#: The rate [Hz] of that check's tabulation (our choice).
CHECK_RATE = 50.0
#: The DOF from which a tool frame's orientation is held (a full pose needs six).
POSE_DOF = 6


def _words(name: str) -> list[str]:
    """A name's lower-case words (split at non-letters and at camelCase)."""
    import re

    spaced = re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", name)
    return [w for w in re.split(r"[^A-Za-z]+", spaced.lower()) if w]


def _says(name: str, word: str) -> bool:
    """Whether a name says ``word``: one of its words is it or starts with it
    ("tool0", "tools"; "ee" only as a word of its own)."""
    words = _words(name)
    if word == "ee":
        return "ee" in words
    return any(w == word or w.startswith(word) for w in words)


def _children(pm: pin.Model) -> dict[int, list[int]]:
    kids: dict[int, list[int]] = {j: [] for j in range(pm.njoints)}
    for j in range(1, pm.njoints):
        kids[int(pm.parents[j])].append(j)
    return kids


def end_effector_joints(model: RobotModel) -> list[str]:
    """The end effector's joints: each joint whose name says finger, gripper,
    jaw or hand (:data:`END_EFFECTOR_WORDS`), with every joint after it (a
    finger's chain); a word every joint's name has (a robot's own prefix, as a
    finger robot's "finger_...") does not count."""
    pm = model.model
    names = [str(pm.names[j]) for j in range(1, pm.njoints)]
    shared = set.intersection(*(set(_words(n)) for n in names)) if names else set()
    words = [w for w in END_EFFECTOR_WORDS if w not in shared]
    marked: set[int] = set()
    for j in range(1, pm.njoints):  # parents come before their children
        if int(pm.parents[j]) in marked or any(_says(str(pm.names[j]), w) for w in words):
            marked.add(j)
    return [str(pm.names[j]) for j in sorted(marked)]


def default_tool_frame(model: RobotModel, excluded: Sequence[str] = ()) -> tuple[str, str]:
    """(frame, why) by the module docstring's rule, the joints ``excluded`` left out of the chains."""
    pm = model.model
    skip = {model.joint_id(n) for n in excluded}
    depth = {0: 0}
    for j in range(1, pm.njoints):
        depth[j] = depth[int(pm.parents[j])] + 1
    kept = [j for j in range(1, pm.njoints) if j not in skip]
    if not kept:
        raise InputError(f"robot {model.name!r} has no joint left for a tool frame")
    deepest = max(kept, key=lambda j: (depth[j], -j))
    on_joint = [
        i
        for i, f in enumerate(pm.frames)
        if int(f.parentJoint) == deepest and f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
    ]
    for word in TOOL_WORDS:
        named = [i for i in on_joint if _says(pm.frames[i].name, word)]
        if named:
            name = pm.frames[named[-1]].name
            return name, f"the last frame named '{word}' on the longest chain ({depth[deepest]} joints)"
    if not on_joint:
        return str(pm.names[deepest]), f"the last joint of the longest chain ({depth[deepest]} joints)"
    far = max(reversed(on_joint), key=lambda i: float(np.linalg.norm(pm.frames[i].placement.translation)))
    return pm.frames[far].name, (
        f"the frame farthest from the last joint of the longest chain ({depth[deepest]} joints; "
        "none named tool/tcp/ee/gripper/hand)"
    )


def _support(model: RobotModel, frame: str) -> list[str]:
    pm = model.model
    jid = int(pm.frames[model.frame_id(frame)].parentJoint)
    return [str(pm.names[j]) for j in list(pm.supports[jid])[1:]]


def _round(q: np.ndarray, model: RobotModel) -> np.ndarray:
    """q rounded to 1e-4 (a continuous joint's cos and sin renormalised), inside the limits."""
    out = np.round(q, 4)
    pm = model.model
    for j in pm.joints[1:]:
        if j.nq == 2 and j.nv == 1:
            c, s = q[j.idx_q], q[j.idx_q + 1]
            a = round(math.atan2(s, c), 4)
            out[j.idx_q : j.idx_q + 2] = (math.cos(a), math.sin(a))
    return np.clip(out, model.lower_limits, model.upper_limits)


@dataclass(frozen=True)
class ZeroConfig:
    """A zero-config scenario and the choices behind it (:meth:`lines` prints them).

    Attributes:
        scenario: the scenario (its disturbance and gains derived when it is prepared).
        robot: the robot spec.
        tool_frames: the tool frames; ``frame_rule``: why each (or "given").
        controlled: the controlled joints; ``locked``: joint -> why it is locked.
        start: the start configuration chosen.
        radius: the circle's radius per frame [m]; ``reach``: each chain's reach [m];
        axis: each circle's axis; ``oriented``: whether each frame's orientation is held.
        torque_limit: "urdf" or None.
        fast: the joints locked as too fast for the control rate.
    """

    scenario: Scenario
    robot: str
    tool_frames: tuple[str, ...]
    frame_rule: tuple[str, ...]
    controlled: tuple[str, ...]
    locked: dict[str, str]
    start: StartChoice
    radius: tuple[float, ...]
    reach: tuple[float, ...]
    axis: tuple[tuple[float, ...], ...]
    oriented: tuple[bool, ...]
    torque_limit: str | None
    fast: tuple[FastJoint, ...] = field(default=())
    limit_note: str = ""

    def lines(self) -> list[str]:
        """The choices, one short block (docs/defaults.md has the rules)."""
        sim = self.scenario.simulation
        out = [f"zero-config run of {self.robot} (rules: docs/defaults.md):"]
        for f, why in zip(self.tool_frames, self.frame_rule, strict=True):
            out.append(f"  tool frame   {f} ({why})")
        locked = ", ".join(f"{j} ({w})" for j, w in self.locked.items() if not w.startswith("kept")) or "none"
        kept = [j for j, w in self.locked.items() if w.startswith("kept")]
        out.append(f"  joints       {len(self.controlled)} controlled; locked: {locked}")
        for j in kept:
            out.append(f"  kept         {j}: {self.locked[j]}")
        for fj in self.fast:
            out.append(f"  fast joint   {fj.describe()}")
        margin = f", limit margin {100 * self.start.margin:.3g} %" if math.isfinite(self.start.margin) else ""
        out.append(
            f"  start        q_seed = [{', '.join(f'{x:.4g}' for x in self.scenario.reference.q_seed)}]: "
            f"the best of {self.start.candidates} configurations (the neutral one and {START_SAMPLES} seeded "
            f"samples inside the limits with a {100 * START_MARGIN:g} % margin) by the tool Jacobian's smallest "
            f"singular value, {self.start.sigma:.3g} (reach-scaled){margin}"
        )
        for f, r, L, ax, o in zip(self.tool_frames, self.radius, self.reach, self.axis, self.oriented, strict=True):
            out.append(
                f"  path         {f}: one turn of a circle of radius {r:.3g} m ({100 * PATH_RADIUS_FRACTION:g} % of "
                f"the chain's reach {L:.3g} m) about [{', '.join(f'{x:.3g}' for x in ax)}], min-jerk over "
                f"{sim.duration:g} s, orientation {'held' if o else 'free (fewer than six joints)'}"
            )
        out.append(f"  simulation   {sim.duration:g} s at {sim.control_rate:g} Hz, {self.limit_note}")
        return out


def _circle(
    model: RobotModel, q: np.ndarray, frame: str, oriented: bool
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(centre offset [m], axis, radius [m], reach [m]) of a frame's circle at ``q``:
    in the plane of the two translations the joints make most easily (with the
    orientation held where ``oriented``: the joint velocities that leave it
    unchanged), about the third."""
    L = reach(model, frame)
    J = task_jacobian(model, q, [frame], [oriented], [L])
    Jp = J[:3]
    if oriented:  # translations at a constant orientation: J_p on the null space of J_rot
        _, sv, Vt = np.linalg.svd(J[3:])
        rank = int(np.sum(sv > 1e-10 * max(1.0, float(sv.max(initial=0.0)))))
        Jp = Jp @ Vt[rank:].T
    w, V = np.linalg.eigh(Jp @ Jp.T)  # eigenvalues ascending: the last the easiest direction
    axis = V[:, 0] / np.linalg.norm(V[:, 0])
    easy = V[:, -1] / np.linalg.norm(V[:, -1])
    radius = PATH_RADIUS_FRACTION * L
    return radius * easy, axis, radius, L


def _controlled(full: RobotModel, chain: list[str], locked: dict[str, str]) -> tuple[RobotModel, list[str]]:
    """The model with ``chain`` controlled. Where Pinocchio cannot lock the end
    effector's joints (a joint named as a link: two frames of one name), they
    stay controlled, held at their start (``locked`` says so)."""
    try:
        return controlled_model(full, chain)[0], chain
    except ValueError as err:
        kept = [j for j, why in locked.items() if why == "an end effector's joint"]
        if not kept:
            raise ModelError(f"robot {full.name!r}: locking {sorted(locked)} fails in Pinocchio: {err}") from None
        for j in kept:
            locked[j] = "kept controlled, held still: locking it fails (a joint named as a link)"
        chain = [*chain, *kept]
        try:
            return controlled_model(full, chain)[0], chain
        except ValueError as err2:
            raise ModelError(f"robot {full.name!r}: locking {sorted(locked)} fails in Pinocchio: {err2}") from None


def _paths(
    model: RobotModel, q: np.ndarray, frames: Sequence[str], oriented: Sequence[bool], duration: float
) -> tuple[dict[str, Any], list[tuple[float, float, tuple[float, ...]]]]:
    """The frames' task settings (a circle each) at ``q``, and each circle's (radius, reach, axis)."""
    specs: dict[str, Any] = {}
    geometry = []
    for f, o in zip(frames, oriented, strict=True):
        centre, axis, radius, L = _circle(model, q, f, o)
        geometry.append((radius, L, tuple(float(x) for x in axis)))
        segment = {
            "kind": "circle",
            "center": [float(x) for x in centre],
            "axis": [float(x) for x in axis],
            "angle": 2 * math.pi,
            "duration": float(duration),
            "profile": "min-jerk",
        }
        specs[f] = {"origin": "initial", "orientation": "hold" if o else "free", "segments": [segment]}
    return specs, geometry


def _path_ok(
    model: RobotModel,
    q: np.ndarray,
    frames: Sequence[str],
    oriented: Sequence[bool],
    specs: dict[str, Any],
    duration: float,
    sigma: float,
) -> bool:
    """Whether the path from ``q``, tabulated at :data:`CHECK_RATE`, follows by IK,
    stays inside the position and velocity limits and keeps the tool Jacobian's
    smallest singular value above half its start value."""
    t = np.linspace(0.0, duration, max(2, round(duration * CHECK_RATE) + 1))
    task = task_reference({"kind": "task", "frames": specs}, frames).sample(
        t, [model.frame_placement(q, f) for f in frames]
    )
    try:
        joint = tabulate_joint_reference(model, frames, t, task, q)
    except IKError:
        return False
    if limit_violations(model, joint):
        return False
    low, _ = path_conditioning(model, frames, oriented, t, joint.q).worst_sigma()
    return low >= 0.5 * sigma


def zero_config(
    robot: str,
    frames: Sequence[str] = (),
    *,
    duration: float = ZERO_CONFIG_DURATION,
    control_rate: float = 1000.0,
    controllers: Sequence[str] = ("dsc", "smc", "ctc"),
) -> ZeroConfig:
    """The zero-config scenario of ``robot`` (a robot spec; ``frames``: the tool
    frames, default by the rule), the choices of the module docstring.

    Raises:
        ConfigError: a robot that cannot be resolved or built, an unknown frame.
    """
    base = Scenario(
        robot=RobotSection(urdf=robot, tool_frames=()),
        reference=ReferenceSection(kind="joint", q_seed=(), q_initial=()),
    )
    full = build_robot(base).full
    locked: dict[str, str] = {}
    effector = end_effector_joints(full)
    if frames:
        for f in frames:
            full.frame_id(f)  # FrameNotFound lists the frames
        tool_frames = tuple(frames)
        rules = tuple("given" for _ in frames)
    else:
        f, why = default_tool_frame(full, effector)
        tool_frames, rules = (f,), (why,)
    chain: list[str] = []
    for f in tool_frames:
        chain += [j for j in _support(full, f) if j not in chain]
    for j in full.joint_names:
        if j not in chain:
            locked[j] = "an end effector's joint" if j in effector else "not on the tool's chain"
    model, chain = _controlled(full, chain, locked)
    period = 1.0 / control_rate
    rng_configs = [model.neutral(), *(model.random_configuration(np.random.default_rng(i)) for i in range(4))]
    fast = tuple(fast_joints(model, period, rng_configs))
    for fj in fast:
        locked[fj.joint] = "too fast for the control rate"
    chain = [j for j in chain if j not in {fj.joint for fj in fast}]
    if not chain:
        raise InputError(f"robot {robot!r}: no joint of the tool frames' chains is left to control")
    model, chain = _controlled(full, chain, locked)
    oriented = tuple(len(_support(model, f)) >= POSE_DOF for f in tool_frames)
    for f in tool_frames:
        if task_rank(model, [f], [False]) < 2:
            raise InputError(
                f"robot {robot!r}: tool frame {f!r} moves in fewer than two directions (it sits on the axis of "
                "its chain's last joint), so it cannot follow a circle: name another frame with --frame",
                key="frame",
                value=f,
            )
    ranked = ranked_starts(model, tool_frames, oriented)
    eff = model.effort_limits
    limit = "urdf" if np.all(np.isfinite(eff) & (eff > 0)) else None
    limit_note = "the URDF's torque limits" if limit else "no torque limit (the URDF gives none for some joint)"
    if not ranked:  # no sample holds itself against gravity within half its effort limits
        ranked = ranked_starts(model, tool_frames, oriented, gravity=False)
        if limit:
            limit = None
            limit_note = (
                f"no torque limit: no sampled start holds the robot against gravity within "
                f"{100 * GRAVITY_SHARE:g} % of the URDF's effort limits"
            )
    if ranked[0].sigma < 1e-6:
        raise IKError(
            f"robot {robot!r}: the tool frames {list(tool_frames)} are singular at every sampled start "
            f"(the tool Jacobian's smallest singular value is at most {ranked[0].sigma:.2g}): a frame does not "
            "move with every joint of its chain (it sits on a joint's axis); name another with --frame"
        )
    chosen = None
    for cand in ranked[:CHECKED_STARTS]:
        q = _round(cand.q, model)
        frame_specs, geometry = _paths(model, q, tool_frames, oriented, duration)
        if _path_ok(model, q, tool_frames, oriented, frame_specs, duration, cand.sigma):
            chosen = (cand, q, frame_specs, geometry)
            break
    if chosen is None:  # none passed: the best one, whose warnings the run will show
        cand = ranked[0]
        q = _round(cand.q, model)
        frame_specs, geometry = _paths(model, q, tool_frames, oriented, duration)
        chosen = (cand, q, frame_specs, geometry)
    start, q, frame_specs, geometry = chosen
    radii = [g[0] for g in geometry]
    reaches = [g[1] for g in geometry]
    axes = [g[2] for g in geometry]
    scn = Scenario(
        robot=RobotSection(urdf=robot, tool_frames=tool_frames, joints=tuple(chain)),
        reference=ReferenceSection(
            kind="task", q_seed=tuple(float(x) for x in q), q_initial=(), settings={"frames": frame_specs}
        ),
        load=LoadSection(width=None),
        simulation=SimulationSection(duration=float(duration), control_rate=float(control_rate), torque_limit=limit),
        disturbance=DisturbanceSection(),
        controllers=ControllersSection(run=tuple(controllers)),
    )
    return ZeroConfig(
        scenario=scn,
        robot=robot,
        tool_frames=tool_frames,
        frame_rule=rules,
        controlled=tuple(chain),
        locked=locked,
        start=start,
        radius=tuple(radii),
        reach=tuple(reaches),
        axis=tuple(axes),
        oriented=oriented,
        torque_limit=limit,
        fast=fast,
        limit_note=limit_note,
    )
