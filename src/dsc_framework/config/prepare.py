"""Preparing a scenario: the robot, the grasp, the references tabulated at the
ticks and the initial state, shared by every controller's run (:func:`prepare`)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import DSCError, FrameNotFound, IKError, InputError, SettingError, TorqueLimitWarning
from ..model.reduce import default_locked_value
from ..model.robot import RobotModel
from ..physics.grasp import FrictionGrasp
from ..references import (
    JointReference,
    PaperReference,
    TaskReference,
    TaskSample,
    TwoLinkIK,
    joint_space_reference,
    joint_space_tabulate,
    limit_violations,
    tabulate_joint_reference,
    task_reference,
)
from ..references.seeds import seed_candidates
from ..simulation.loop import RunReference, tick_times
from ..simulation.numerics import FastJointWarning, SubstepsChosen, choose_substeps, velocity_joint_names
from .budget import check_budget
from .build import build_robot, scenario_error
from .checks import KeyPath
from .contact import UnusedContactWarning
from .defaults import DerivedDefaults, complete, derive
from .sections import Scenario
from .tomlpos import config_error, line_of

__all__ = ["Prepared", "ReferenceLimitWarning", "SeedReplacedWarning", "prepare"]

#: The paper's load width d1 [m] (Table 1), when a paper scenario leaves it unset.
PAPER_WIDTH = 0.25
#: How far ``[load] size[0]`` may differ from the load's width [m] (our choice:
#: the tolerance to which the task reference's tips must end on the faces).
SIZE_TOLERANCE = 1e-6


class ReferenceLimitWarning(UserWarning):
    """A joint reference leaves the URDF's position or velocity limits."""


@dataclass(frozen=True)
class Prepared:
    """What every controller's run of a scenario shares: models, grasp, references, initial state.

    ``scenario`` states every value the runs use: the scenario as given, with
    what it leaves out derived from the model (``derived``, :mod:`.defaults`).
    ``grasp`` is None when the scenario carries no load; ``torque_limit`` the
    plant's saturation [N m] (None: off); ``warnings`` the reference's limit
    warnings (also issued with :func:`warnings.warn`)."""

    scenario: Scenario
    model: RobotModel
    grasp: FrictionGrasp | None
    reference: RunReference
    q0: np.ndarray
    v0: np.ndarray
    urdf_text: str
    torque_limit: np.ndarray | None = None
    locked: dict[str, np.ndarray] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    substeps: int = 1
    derived: DerivedDefaults = field(default_factory=DerivedDefaults)


def _two_link_chains(model: RobotModel, frames: tuple[str, ...], q_seed: np.ndarray) -> list[TwoLinkIK] | None:
    """Analytic IK chains when every tool frame ends a planar 2-link chain that
    starts at the root and together they hold every joint, else None."""
    pm = model.model
    chains = []
    covered: set[int] = set()
    for frame in frames:
        jid = pm.frames[model.frame_id(frame)].parentJoint
        parent = pm.parents[jid]
        if jid == 0 or parent == 0 or pm.parents[parent] != 0:
            return None
        names = [pm.names[parent], pm.names[jid]]
        elbow = 1 if q_seed[pm.joints[jid].idx_q] >= 0 else -1
        try:
            chains.append(TwoLinkIK(model, names, frame, elbow))
        except IKError:
            return None
        covered |= {int(parent), int(jid)}
    if covered != set(range(1, pm.njoints)):
        return None
    return chains


#: The rate [Hz] at which a candidate seed's path is screened before its full tabulation (our choice).
SCREEN_RATE = 100.0


class SeedReplacedWarning(UserWarning):
    """``q_seed`` failed the inverse kinematics along the path, and another
    configuration with the same tool placements was used (the message gives it)."""


def _tabulate_with_seeds(
    model: RobotModel,
    frames: list[str],
    t: np.ndarray,
    task: TaskSample,
    seed: np.ndarray,
    task_ref: TaskReference,
    seed_given: bool,
) -> tuple[JointReference, np.ndarray, TaskSample]:
    """The joint reference from ``seed``; if its IK fails, from the first of
    :func:`~dsc_framework.references.seeds.seed_candidates` that succeeds
    (warned): each is screened on a coarse grid (:data:`SCREEN_RATE`) first.
    Returns the reference, the seed used and the task sample it follows.

    Raises:
        IKError: every seed failed: the first failure, with how many others were tried.
    """
    try:
        return tabulate_joint_reference(model, frames, t, task, seed), seed, task
    except IKError as first:
        failure = first
    oriented = tuple(task.oriented) if task.oriented else (False,) * len(frames)
    # nearby seeds move the tools' start: not with a load, whose grasp is fixed by it
    candidates = seed_candidates(
        model, frames, oriented, seed, same_placement_only=task_ref.load is not None, seed_given=seed_given
    )
    step = max(1, round(1.0 / (SCREEN_RATE * float(t[1] - t[0])))) if t.size > 1 else 1
    coarse = t[::step]
    if coarse[-1] != t[-1]:
        coarse = np.append(coarse, t[-1])
    for alt, what in candidates:
        sample = task
        if not what.startswith("with the same"):  # the tools start elsewhere: the task's paths from there
            try:
                sample = task_ref.sample(t, [model.frame_placement(alt, f) for f in frames])
                screen = task_ref.sample(coarse, [model.frame_placement(alt, f) for f in frames])
            except InputError:
                continue
        else:
            screen = task_ref.sample(coarse, [model.frame_placement(seed, f) for f in frames])
        try:
            tabulate_joint_reference(model, frames, coarse, screen, alt)
            joint = tabulate_joint_reference(model, frames, t, sample, alt)
        except IKError:
            continue
        moved = max(float(np.linalg.norm(model.frame_position(alt, f) - model.frame_position(seed, f))) for f in frames)
        where = f", the tools' start moved by {moved:.3g} m" if moved > 1e-9 else ""
        warnings.warn(
            SeedReplacedWarning(
                f"q_seed failed the inverse kinematics ({failure.reason}"
                f"{'' if failure.time is None else f', t = {failure.time:.4g} s'}); another "
                f"configuration, {what}{where}, succeeded and is used: q_seed = "
                f"[{', '.join(f'{x:.6g}' for x in alt)}] (docs/defaults.md, start configurations)"
            ),
            stacklevel=3,
        )
        return joint, alt, sample
    kinds: dict[str, int] = {}
    for _, what in candidates:
        kinds[what] = kinds.get(what, 0) + 1
    tried = ", ".join(f"{n} {w}" for w, n in kinds.items()) or "no other configuration"
    raise failure.with_detail(
        f"tried {len(candidates)} other configurations ({tried}; docs/defaults.md), every one failed too: "
        "give another q_seed or a path away from the singularity (dsc-sim check-reference shows the "
        "conditioning along a path)"
    ) from None


def _default_seed(model: RobotModel) -> np.ndarray:
    q = model.neutral()
    for name in model.joint_names:
        j = model.model.joints[model.joint_id(name)]
        q[j.idx_q : j.idx_q + j.nq] = default_locked_value(model, name)
    return q


def _sized(scn: Scenario, values: tuple[float, ...], key: str, model: RobotModel) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.shape != (model.nq,):
        raise scenario_error(
            scn,
            ("reference", key),
            f"{key} has {arr.size} entries; the robot has nq = {model.nq} (joints {model.joint_names})",
            value=list(values),
            valid=f"{model.nq} numbers",
        )
    return arr


def _torque_limit(scn: Scenario, model: RobotModel) -> np.ndarray | None:
    lim = scn.simulation.torque_limit
    at: KeyPath = ("simulation", "torque_limit")
    if lim is None or lim == "none":
        return None
    if lim == "urdf":
        eff = model.effort_limits
        bad = [n for n in model.joint_names if not np.all(eff[model.joint_velocity_slice(n)] > 0)]
        if bad:
            raise scenario_error(scn, at, f"torque_limit: the URDF gives no effort limit (> 0) for joints {bad}")
        return eff
    arr = np.asarray(lim, dtype=float).reshape(-1)
    if arr.size == 1:
        return np.full(model.nv, float(arr[0]))
    if arr.size != model.nv:
        raise scenario_error(
            scn,
            at,
            f"torque_limit: has {arr.size} entries; the robot has nv = {model.nv} (joints {model.joint_names})",
            value=list(lim),
            valid=f"one number or {model.nv} numbers",
        )
    return arr


def _check_mass_matrix(scn: Scenario, model: RobotModel) -> None:
    """ConfigError unless M(q) is positive definite at a few configurations
    (a moving body without inertia makes it singular and the dynamics meaningless)."""
    rng = np.random.default_rng(0)
    for q in [model.neutral(), *(model.random_configuration(rng) for _ in range(3))]:
        w, V = np.linalg.eigh(model.mass_matrix(q))
        if not (w[0] > 1e-12 * max(1.0, float(w[-1]))):
            k = int(np.argmax(np.abs(V[:, 0])))
            joint = next(n for n in model.joint_names if k in range(*model.joint_velocity_slice(n).indices(model.nv)))
            raise scenario_error(
                scn,
                ("robot", "arms") if scn.robot.arms else ("robot", "urdf"),
                f"robot {model.name!r}: the mass matrix is not positive definite (smallest eigenvalue {w[0]:.3g}, "
                f"mostly joint {joint!r}): a moving link has no mass or inertia; give it an <inertial>, or lock "
                "the joint (dsc-sim check-model URDF shows the identities)",
            )


def _forward_tips(model: RobotModel, frames: list[str], joint: JointReference) -> np.ndarray:
    """World positions (N, F, 3) of the frames along a joint reference."""
    pm = model.model
    data = pm.createData()
    fids = [model.frame_id(f) for f in frames]
    out = np.zeros((joint.t.size, len(frames), 3))
    for k, q in enumerate(joint.q):
        pin.forwardKinematics(pm, data, q)
        for i, f in enumerate(fids):
            out[k, i] = pin.updateFramePlacement(pm, data, f).translation
    return out


def _check_contact_used(scn: Scenario) -> None:
    """Warn (:class:`UnusedContactWarning`) when ``[contact]`` sets something but the plant load is not "contact"."""
    plant_load = scn.simulation.plant_load
    if plant_load == "contact" or scn.contact.is_default():
        return
    line = line_of(scn.source, ("contact",))
    where = f"{scn.source}, line {line}: " if line is not None else ""
    warnings.warn(
        UnusedContactWarning(
            f"{where}[contact] is used only with plant_load = 'contact' (this run's is {plant_load!r}): "
            "its settings are ignored"
        ),
        stacklevel=3,
    )


def _check_finite(scn: Scenario, model: RobotModel, t: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
    """:class:`ConfigError` naming the first tick and joint where the tabulated
    reference's q, v or a is not finite (e.g. an exponential profile whose
    rate overflows): a run on it would be all NaN."""
    for what, arr, by_q in (("q", q, True), ("v", v, False), ("a", a, False)):
        bad = ~np.isfinite(np.asarray(arr, dtype=float))
        if not bad.any():
            continue
        k, i = (int(x) for x in np.argwhere(bad)[0])
        joint = str(i)
        for name in model.joint_names:
            j = model.model.joints[model.joint_id(name)]
            first, size = (j.idx_q, j.nq) if by_q else (j.idx_v, j.nv)
            if first <= i < first + size:
                joint = name
        raise scenario_error(
            scn,
            ("reference",),
            f"the reference's {what} is not finite ({float(arr[k, i])!r}) at tick {k} (t = {t[k]:.6g} s), "
            f"joint {joint!r}: check the reference's settings (a rate or size that overflows)",
            value=float(arr[k, i]),
            valid="a reference with finite q, v and a",
        )


def _load_size(scn: Scenario, width: float) -> tuple[float, float, float]:
    """The box's size along (normal, second, third axis) [m]: ``[load] size``, or
    (width, 0.1, 0.1) when it is empty. The width is the one source of the
    distance between the faces the tips touch (the contact plant puts them
    ``size[0]`` apart): a ``size[0]`` more than :data:`SIZE_TOLERANCE` from it
    is refused (a box wider than the tips' distance would start inside them)."""
    load = scn.load
    if not load.size:
        return (width, 0.1, 0.1)
    if abs(load.size[0] - width) > SIZE_TOLERANCE:
        if load.width is not None:
            source = "[load] width"
        elif scn.reference.kind == "paper":
            source = "the paper's d1"
        else:
            source = "the tips' distance at the grasp start"
        raise scenario_error(
            scn,
            ("load", "size"),
            f"[load] size[0] = {load.size[0]:g} m must be the load's width {width:g} m ({source}): the tips touch "
            f"faces size[0] apart; set size[0] = {width:g} or leave size empty",
            value=list(load.size),
            valid=f"size[0] = {width:g} m",
        )
    return (width, float(load.size[1]), float(load.size[2]))


def _reference_error(scn: Scenario, e: DSCError, keypath: KeyPath) -> DSCError:
    if isinstance(e, SettingError):
        return config_error(scn.source, e)
    return scenario_error(scn, keypath, f"reference: {e}")


def prepare(scn: Scenario) -> Prepared:
    """Load the robot, build the grasp and tabulate the references at the ticks.

    Refuses a run whose arrays would not fit in memory, and warns when it would
    take long (:mod:`.budget`); warns (:class:`ReferenceLimitWarning`) where the
    joint reference leaves the URDF's position or velocity limits.

    Raises:
        ConfigError: a name not in the model (the message lists the valid
            ones), settings of the wrong size, a reference the robot cannot
            follow (IK: where, when and why), a model whose mass matrix is not
            positive definite, a run too large for the memory.
    """
    built = build_robot(scn)
    model = built.model
    _check_contact_used(scn)
    ref, load, sim = scn.reference, scn.load, scn.simulation
    frames = list(scn.robot.tool_frames)
    for f in frames:
        try:
            model.frame_id(f)
        except FrameNotFound as e:
            raise scenario_error(scn, ("robot", "tool_frames"), f"tool_frames: {e}", value=f, valid=e.valid) from None
    _check_mass_matrix(scn, model)
    seed = _sized(scn, ref.q_seed, "q_seed", model) if ref.q_seed else _default_seed(model)
    check_budget(scn, model, len(frames))
    t = tick_times(sim.duration, sim.control_rate)
    grasp_normal = np.array([1.0, 0.0, 0.0])
    width = load.width
    task_ref: TaskReference | None = None
    # An overflow in the tabulation is reported by _check_finite (its tick and joint), not as numpy's warning.
    with np.errstate(over="ignore", invalid="ignore"):
        try:
            if ref.kind == "paper":
                width = load.width if load.width is not None else PAPER_WIDTH
                task = PaperReference(path=ref.path, width=width).sample(t)
                chains = _two_link_chains(model, scn.robot.tool_frames, seed)
                joint = tabulate_joint_reference(model, frames, t, task, seed, chains)
                tips, load_p, load_acc, held = task.p, task.load, task.load_dd, task.grasp
            elif ref.kind == "task":
                task_ref = task_reference(
                    ref.spec(), scn.robot.tool_frames, load_width=load.width, load_normal=load.normal or None
                )
                initial = [model.frame_placement(seed, f) for f in frames]
                if task_ref.load is not None:
                    try:
                        _, width, grasp_normal = task_ref.grasp_geometry(initial)
                    except InputError as e:
                        at: KeyPath = ("load", "width") if load.width else ("reference", "load")
                        raise _reference_error(scn, e, at) from None
                task = task_ref.sample(t, initial)
                chains = _two_link_chains(model, scn.robot.tool_frames, seed) if not any(task.oriented) else None
                if chains:
                    joint = tabulate_joint_reference(model, frames, t, task, seed, chains)
                else:
                    joint, used, task = _tabulate_with_seeds(
                        model, frames, t, task, seed, task_ref, seed_given=bool(ref.q_seed)
                    )
                    if used is not seed:
                        seed = used
                        scn = scn.with_options(reference={"q_seed": tuple(float(x) for x in used)})
                tips, load_p, load_acc, held = task.p, task.load, task.load_dd, task.grasp
            else:
                jref = joint_space_reference(ref.spec(), model.nv)
                joint = joint_space_tabulate(model, jref, t, seed)
                tips = _forward_tips(model, frames, joint)
                load_p, load_acc = np.full((t.size, 3), np.nan), np.zeros((t.size, 3))
                held = np.zeros(t.size, dtype=bool)
        except SettingError as e:
            raise _reference_error(scn, e, ("reference",)) from None
        except (IKError, InputError) as e:
            where: KeyPath = ("reference", "path") if ref.kind == "paper" else ("reference", "kind")
            frame = getattr(e, "frame", None) or getattr(e, "key", None)
            if ref.kind == "task" and frame in ref.settings.get("frames", {}):
                where = ("reference", "frames", str(frame))
            raise _reference_error(scn, e, where) from None
    _check_finite(scn, model, t, joint.q, joint.v, joint.a)
    found = limit_violations(model, joint)
    for msg in found:
        warnings.warn(f"reference leaves the joint limits: {msg}", ReferenceLimitWarning, stacklevel=2)
    grasp = None
    if scn.has_load:
        assert width is not None
        size = _load_size(scn, width)
        grasp = FrictionGrasp(
            frames=(frames[0], frames[1]),
            mass=load.mass,
            mu=load.mu,
            normal=grasp_normal,
            gravity=model.gravity,
            safety=load.safety,
            size=size,  # type: ignore[arg-type]
        )
    rotations = None
    if ref.kind == "task" and any(task.oriented) and task.R is not None:  # the tracked frames' orientations
        rotations = np.where(np.array(task.oriented)[None, :, None, None], task.R, np.nan)
    reference = RunReference(
        t=t,
        q=joint.q,
        v=joint.v,
        a=joint.a,
        tips=tips,
        load=load_p,
        load_acc=load_acc,
        grasp=held,
        tip_rotations=rotations,
    )
    derived = derive(scn, model, _samples(reference), t)
    for fast in derived.fast_joints:
        warnings.warn(FastJointWarning(fast.describe()), stacklevel=2)
    scn = complete(scn, derived)
    substeps = resolve_substeps(scn, model, reference)
    if substeps != 1:
        check_budget(scn, model, len(frames), substeps=substeps)
    limit = _torque_limit(scn, model)
    if limit is not None:
        check_gravity_holds(model, reference, limit)
    if ref.initial == "on-reference":
        q0, v0 = joint.q[0].copy(), joint.v[0].copy()
    else:
        q0 = _sized(scn, ref.q_initial, "q_initial", model) if ref.q_initial else seed.copy()
        v0 = np.zeros(model.nv)
    return Prepared(
        scn, model, grasp, reference, q0, v0, built.urdf_text, limit, built.locked, tuple(found), substeps, derived
    )


def _samples(reference: RunReference, count: int = 20) -> list[np.ndarray]:
    """About ``count`` configurations spread over the reference."""
    step = max(1, reference.q.shape[0] // count)
    return [reference.q[k] for k in range(0, reference.q.shape[0], step)]


def resolve_substeps(scn: Scenario, model: RobotModel, reference: RunReference) -> int:
    """The scenario's ``substeps``, or for "auto" the fewest RK4 steps per control
    period that keep ``model``'s fastest mode stable and accurate along the
    reference (:func:`~dsc_framework.simulation.numerics.choose_substeps`); a
    choice above 1 is told once (:class:`~dsc_framework.simulation.numerics.SubstepsChosen`)."""
    sim = scn.simulation
    if sim.substeps != "auto":
        return int(sim.substeps)
    try:
        choice = choose_substeps(model, 1.0 / sim.control_rate, _samples(reference))
    except InputError as e:
        raise scenario_error(scn, ("simulation", "substeps"), e.message, value="auto", valid=e.valid) from None
    if choice.substeps > 1:
        warnings.warn(SubstepsChosen(choice.describe()), stacklevel=3)
    return choice.substeps


def check_gravity_holds(model: RobotModel, reference: RunReference, limit: np.ndarray) -> None:
    """Warn (:class:`TorqueLimitWarning`, one line naming the joint, the torque
    needed and the limit) when holding the robot against gravity somewhere along
    the reference needs more than a joint's torque limit (the run will saturate)."""
    worst: tuple[float, int, float] | None = None
    for q in _samples(reference, 40):
        g = np.abs(model.gravity_torque(q))
        ratio = g / limit
        j = int(np.argmax(ratio))
        if ratio[j] > 1.0 and (worst is None or ratio[j] > worst[0]):
            worst = (float(ratio[j]), j, float(g[j]))
    if worst is not None:
        _, j, need = worst
        name = velocity_joint_names(model)[j]
        warnings.warn(
            TorqueLimitWarning(
                f"holding the robot against gravity along the reference needs {need:.4g} N m at joint {name!r}, "
                f"above its torque limit {limit[j]:.4g} N m: the run will saturate"
            ),
            stacklevel=3,
        )
