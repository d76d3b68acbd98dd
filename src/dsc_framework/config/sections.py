"""A scenario's settings: one frozen dataclass per TOML table, nested as the file is.

:class:`Scenario` holds the sections; ``Scenario()`` is the paper's scenario
(docs/paper.md). Every section checks its own values when constructed
(:class:`SettingError` with the TOML key path, the value and what is valid);
nothing here touches the filesystem: the robot's URDF is resolved when it is
built (:mod:`.build`). ``docs/scenarios.md`` documents every key.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from ..control import BUILTIN, CONTROLLERS
from ..errors import SettingError
from ..model.description import PAPER_ROBOT
from ..physics.disturbance import DISTURBANCES
from ..physics.perturb import FACTOR_FIELDS, Perturbation
from ..references import REFERENCE_KINDS, joint_space_reference, task_reference
from ..results.metrics import LOST_JOINT_ERROR, LOST_TIP_ERROR
from ..simulation.loop import PLANT_LOAD_MODES
from . import checks
from .contact import ContactSection

__all__ = [
    "PAPER_CONTROLLER_GAINS",
    "PAPER_DISTURBANCE",
    "PAPER_LOST_TIP_ERROR",
    "INITIAL_MODES",
    "PATHS",
    "TORQUE_LIMIT_MODES",
    "ARM_KEYS",
    "REFERENCE_SETTINGS",
    "PLANT_FACTORS",
    "RobotSection",
    "ReferenceSection",
    "LoadSection",
    "SimulationSection",
    "DisturbanceSection",
    "ControllersSection",
    "PlantSection",
    "MetricsSection",
    "SECTIONS",
    "Scenario",
    "paper_controllers",
    "plain",
]

#: Initial states: on the reference (default), or at rest at ``q_initial``
#: ("paper-literal": Table 1's theta(0) for the paper robot, erratum E5 of docs/paper.md; "at-rest"
#: is the same for any robot, ``q_initial`` defaulting to ``q_seed``).
INITIAL_MODES = ("on-reference", "paper-literal", "at-rest")
#: The paper reference's transport paths: "line" (our reading of eq. 25-26, docs/paper.md, C1), "arc" (our choice).
PATHS = ("line", "arc")
#: Table 1's theta(0), which does not put the tips at the start points (erratum E5 of docs/paper.md).
PAPER_LITERAL_Q0 = (0.0, math.pi / 2, math.pi, -math.pi / 2)
#: The start configuration on the reference's elbow branches (erratum E5 of docs/paper.md).
PAPER_SEED_Q0 = (0.0, 5 * math.pi / 6, math.pi, -5 * math.pi / 6)
#: Valid values of a string ``torque_limit``.
TORQUE_LIMIT_MODES = ("none", "urdf")
#: Keys of a ``[[robot.arms]]`` table.
ARM_KEYS = ("urdf", "prefix", "xyz", "rpy", "package_dirs")
#: [reference] keys of the task and joint references (validated by their kind).
REFERENCE_SETTINGS = ("frames", "load", "center", "amplitude", "frequency", "phase", "times", "positions")
#: [plant] keys of the link and joint factors: the fields of :class:`Perturbation`.
PLANT_FACTORS = tuple(FACTOR_FIELDS.values())

#: The paper's scenario's gains, stated explicitly so that its numbers never
#: depend on a default (every other scenario's missing gains are derived from
#: the model, :mod:`dsc_framework.config.defaults`). dsc: Table 1's c1 = c2 = 50 and
#: our tau_f; smc: Table 1's lambda and sigma (a sign function), k of docs/paper.md,
#: C14; ctc: ours (the DSC's error dynamics without its filter); adaptive and
#: rbf_dsc: ours, measured on the paper's scenario (docs/controllers.md).
PAPER_CONTROLLER_GAINS: dict[str, dict[str, Any]] = {
    "dsc": {"c1": 50.0, "c2": 50.0, "tau_f": 0.005, "discretization": "euler"},
    "smc": {"lam": 10.0, "k": 20.0, "phi": 1e-10},
    "ctc": {"kp": 2500.0, "kd": 100.0},
    "adaptive": {"lam": 20.0, "kd": 100.0, "gamma": 5.0},
    "rbf_dsc": {
        "gamma": 500.0,
        "sigma": 0.01,
        "nodes": 9,
        "span": 2.0,
        "width": 4.0,
        "c1": 50.0,
        "c2": 50.0,
        "tau_f": 0.005,
        "discretization": "euler",
    },
}
#: The paper's disturbance: the multi-sine of Fig. 3 at scale 1 [N m] (docs/paper.md, C16).
PAPER_DISTURBANCE: dict[str, Any] = {"kind": "multisine", "scale": 1.0}


def plain(x: Any) -> Any:
    """Tuples to lists, numpy to Python, recursively (JSON-ready)."""
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


@dataclass(frozen=True)
class RobotSection:
    """``[robot]``: which robot, which joints move, which frames are tools.

    Attributes:
        urdf: a shipped URDF name, ``example-robot-data:NAME`` or a path.
        name: the composed robot's name (with ``arms``; default "dual_arm" for two arms, else "composed").
        tool_frames: the tool frames (recorded, targeted by task references); with a
            load, the first two are contacts 1 and 2 (the normal points from 2 to 1).
        joints: the controlled joints (empty: every joint not in ``locked``).
        locked: joint -> value [rad or m] (or its configuration coordinates) of the joints not controlled.
        gravity: gravity vector [m/s^2] (None: Pinocchio's (0, 0, -9.81)).
        arms: compose the robot from these arms, each a table of :data:`ARM_KEYS`.
        package_dirs: extra folders for ``package://`` mesh URIs.
        armature: joint -> the motor's reflected inertia [kg m^2] (Pinocchio's
            ``model.armature``, on the controller's model and the plant's alike).
    """

    urdf: str = PAPER_ROBOT
    name: str = ""
    tool_frames: tuple[str, ...] = ("arm1_tip", "arm2_tip")
    joints: tuple[str, ...] = ()
    locked: dict[str, Any] = field(default_factory=dict)
    gravity: tuple[float, ...] | None = None
    arms: tuple[dict[str, Any], ...] = ()
    package_dirs: tuple[str, ...] = ()
    armature: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        k = ("robot",)
        checks.string(self.urdf, (*k, "urdf"), nonempty=True)
        checks.string(self.name, (*k, "name"))
        object.__setattr__(self, "tool_frames", checks.strings(self.tool_frames, (*k, "tool_frames"), "frame names"))
        object.__setattr__(self, "joints", checks.strings(self.joints, (*k, "joints"), "joint names"))
        object.__setattr__(self, "package_dirs", checks.strings(self.package_dirs, (*k, "package_dirs"), "folders"))
        for joint, value in checks.table(self.locked, (*k, "locked")).items():
            if not checks.is_number(value):
                checks.numbers(value, (*k, "locked", joint))
                if not value:
                    raise SettingError(
                        (*k, "locked", joint), "needs a number [rad or m]", value=value, valid="a number"
                    )
        for joint, value in checks.table(self.armature, (*k, "armature")).items():
            if checks.is_number(value):
                checks.number(value, (*k, "armature", joint), low=0.0)
            else:
                checks.numbers(value, (*k, "armature", joint), low=0.0)
        if self.gravity is not None:
            object.__setattr__(self, "gravity", checks.numbers(self.gravity, (*k, "gravity"), size=3))
        if not isinstance(self.arms, (list, tuple)):
            raise SettingError((*k, "arms"), f"must be a list of tables, got {self.arms!r}", value=self.arms)
        for i, arm in enumerate(self.arms):
            where = (*k, "arms", i)
            checks.known_keys(checks.table(arm, where), where, ARM_KEYS)
            for key in ("urdf", "prefix"):
                if key not in arm:
                    raise SettingError((*where, key), "is missing", valid="a non-empty string")
                checks.string(arm[key], (*where, key), nonempty=True)
            for key in ("xyz", "rpy"):
                if key in arm:
                    checks.numbers(arm[key], (*where, key), size=3)
            checks.strings(arm.get("package_dirs", ()), (*where, "package_dirs"), "folders")
        prefixes = [a["prefix"] for a in self.arms]
        if len(set(prefixes)) != len(prefixes):
            raise SettingError((*k, "arms"), f"every arm needs its own prefix, got {prefixes}", value=prefixes)
        object.__setattr__(self, "arms", tuple(self.arms))

    @property
    def robot_name(self) -> str:
        """The composed robot's name (see ``name``), or the URDF spec."""
        if not self.arms:
            return self.urdf
        return self.name or ("dual_arm" if len(self.arms) == 2 else "composed")


@dataclass(frozen=True)
class ReferenceSection:
    """``[reference]``: what the joints track.

    Attributes:
        kind: "paper" (eq. 24-26), "task" or "joint" (``docs/scenarios.md``).
        path: the paper reference's transport path, "line" (docs/paper.md) or "arc" (our choice).
        initial: one of :data:`INITIAL_MODES`.
        q_seed: configuration that picks the IK's branches and starts task paths
            (empty: the neutral configuration clipped into the limits).
        q_initial: initial configuration for "paper-literal"/"at-rest" (default
            Table 1's theta(0); empty: ``q_seed``).
        settings: the task or joint reference's own keys (:data:`REFERENCE_SETTINGS`).
    """

    kind: str = "paper"
    path: str = "line"
    initial: str = "on-reference"
    q_seed: tuple[float, ...] = PAPER_SEED_Q0
    q_initial: tuple[float, ...] = PAPER_LITERAL_Q0
    settings: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        k = ("reference",)
        checks.choice(self.kind, (*k, "kind"), REFERENCE_KINDS, "reference kind")
        checks.choice(self.path, (*k, "path"), PATHS, "path")
        checks.choice(self.initial, (*k, "initial"), INITIAL_MODES, "initial state")
        object.__setattr__(self, "q_seed", checks.numbers(self.q_seed, (*k, "q_seed")))
        object.__setattr__(self, "q_initial", checks.numbers(self.q_initial, (*k, "q_initial")))
        checks.known_keys(checks.table(self.settings, k), k, REFERENCE_SETTINGS)
        if self.kind == "paper" and self.settings:
            key = sorted(self.settings)[0]
            raise SettingError(
                (*k, key),
                f"unknown key {key!r} for the paper's reference (its keys: path, initial, q_seed, q_initial)",
                value=key,
                valid=["path", "initial", "q_seed", "q_initial"],
            )

    def spec(self) -> dict[str, Any]:
        """The task or joint reference's settings with their kind."""
        return {"kind": self.kind, **self.settings}


@dataclass(frozen=True)
class LoadSection:
    """``[load]``: the grasped box (Table 1; ``safety`` is ours).

    Attributes:
        mass: m [kg]. mu: friction coefficient. width: d1 [m] (None: the tips'
        distance at the grasp start). safety: squeeze safety factor (> 0; 1 = the paper; below 1 it warns).
        size: the box (along the normal, second, third axis) [m]; empty: (width, 0.1, 0.1).
        normal: the grasp normal (from contact 2 to contact 1); empty: from the tips' references.
    """

    mass: float = 1.0
    mu: float = 0.35
    width: float | None = 0.25
    safety: float = 1.0
    size: tuple[float, ...] = ()
    normal: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        k = ("load",)
        checks.number(self.mass, (*k, "mass"), low=0.0, strict=True)
        checks.number(self.mu, (*k, "mu"), low=0.0, strict=True)
        checks.number(self.safety, (*k, "safety"), low=0.0, strict=True)
        if self.width is not None:
            checks.number(self.width, (*k, "width"), low=0.0, strict=True)
        for key in ("size", "normal"):
            value = getattr(self, key)
            if not (isinstance(value, (list, tuple)) and not value):  # empty: derived from the reference
                value = checks.numbers(value, (*k, key), size=3, low=0.0 if key == "size" else None, strict=True)
            object.__setattr__(self, key, tuple(value))
        if self.normal and float(np.linalg.norm(self.normal)) < 1e-12:
            raise SettingError((*k, "normal"), "must be a non-zero vector", value=list(self.normal))


@dataclass(frozen=True)
class SimulationSection:
    """``[simulation]``: the run's time grid and plant.

    Attributes:
        duration: [s] (our choice: 4). control_rate: [Hz] (default 1000).
        substeps: RK4 steps per control period, or "auto" (the default: the
            fewest that keep the plant's fastest mode stable and accurate,
            :mod:`dsc_framework.simulation.numerics`; 1 for the paper's robot).
        plant_load: "contact" (the default, our choice: the load a body held by
            frictional contacts, :mod:`dsc_framework.physics.contact`),
            "reference" or "actual" (the paper's model, eq. 3-7: the load's
            forces from the reference's or the tips' mean acceleration,
            docs/paper.md, C5). Without a load it is not used.
        contact_step: the contact plant's time step [s], a divisor of the control
            period; None (the default): the largest divisor of at most 0.2 ms,
            and small enough for the joint damping (our choice,
            :func:`dsc_framework.simulation.contact_stepper.auto_contact_step`;
            docs/contact.md has the accuracy). Used with ``plant_load = "contact"`` only.
        contact_stick_step: the contact plant's step [s] while both contacts
            stick (the support gone), a whole multiple of the contact step of at
            most the control period; a stick step after which a contact does not
            stick is retaken at the contact step. None (the default): the contact
            step (no longer steps; our choice: the stick step is opt-in, as on
            the paper's held run it lets the tips creep 9 um on the box, docs/contact.md);
            "auto": the longest multiple that divides the control period, of at
            most 1 ms and small enough for the held system's joint damping
            (:func:`dsc_framework.simulation.contact_stepper.auto_stick_step`).
            Without a ``contact_step``, a number is rounded down to a whole
            number of the chosen contact step. Used with ``plant_load = "contact"`` only.
        torque_limit: None or "none" (off), "urdf" (the URDF's effort limits), or a
            number or one number per joint [N m].
    """

    duration: float = 4.0
    control_rate: float = 1000.0
    substeps: int | str = "auto"
    plant_load: str = "contact"
    torque_limit: Any = None
    contact_step: float | None = None
    contact_stick_step: float | str | None = None

    def __post_init__(self) -> None:
        k = ("simulation",)
        duration = checks.number(self.duration, (*k, "duration"), low=0.0, strict=True)
        rate = checks.number(self.control_rate, (*k, "control_rate"), low=0.0, strict=True)
        if self.substeps != "auto":
            if isinstance(self.substeps, str):
                raise SettingError(
                    (*k, "substeps"),
                    f"must be 'auto' or an integer >= 1, got {self.substeps!r}",
                    value=self.substeps,
                    valid="'auto' or an integer >= 1",
                )
            checks.integer(self.substeps, (*k, "substeps"), low=1)
        checks.choice(self.plant_load, (*k, "plant_load"), PLANT_LOAD_MODES, "plant load mode")
        if self.contact_step is not None:
            step = checks.number(self.contact_step, (*k, "contact_step"), low=0.0, strict=True)
            per_period = 1.0 / (rate * step)
            if round(per_period) < 1 or abs(per_period - round(per_period)) > 1e-6 * per_period:
                raise SettingError(
                    (*k, "contact_step"),
                    f"the contact step {step:g} s does not divide the control period {1.0 / rate:g} s",
                    value=step,
                    valid=f"the period divided by a whole number, e.g. {1.0 / rate / max(1, round(per_period)):g} s",
                )
        if self.contact_stick_step is not None and self.contact_stick_step != "auto":
            key = (*k, "contact_stick_step")
            if isinstance(self.contact_stick_step, str):
                raise SettingError(
                    key,
                    f"must be a step [s] or 'auto', got {self.contact_stick_step!r}",
                    value=self.contact_stick_step,
                    valid="a step > 0 [s] (a whole multiple of the contact step) or 'auto'",
                )
            stick = checks.number(self.contact_stick_step, key, low=0.0, strict=True)
            period = 1.0 / rate
            if stick > period * (1 + 1e-9):
                raise SettingError(
                    key,
                    f"the stick step {stick:g} s is longer than the control period {period:g} s "
                    "(it would never be taken)",
                    value=stick,
                    valid=f"a step of at most the control period {period:g} s",
                )
            if self.contact_step is not None:
                h = float(self.contact_step)
                ratio = stick / h
                if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6 * ratio:
                    raise SettingError(
                        key,
                        f"the stick step {stick:g} s is not a whole multiple of the contact step {h:g} s",
                        value=stick,
                        valid=f"a whole multiple of the contact step {h:g} s, e.g. {h * max(1, round(ratio)):g} s",
                    )
        steps = duration * rate
        if round(steps) < 1 or abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
            raise SettingError(
                (*k, "duration"),
                f"the control period 1/{rate:g} s does not divide the duration {duration:g} s "
                f"({steps:.6g} periods); choose a duration that is a multiple of the period",
                value=duration,
                valid="a multiple of the control period",
            )
        lim = self.torque_limit
        if lim is None or lim in TORQUE_LIMIT_MODES:
            return
        valid = "'none', 'urdf', or numbers > 0 [N m] (one, or one per joint)"
        values = lim if isinstance(lim, (list, tuple)) else [lim]
        if not values or not all(checks.is_number(x) and x > 0 for x in values):
            raise SettingError((*k, "torque_limit"), f"must be {valid}, got {lim!r}", value=lim, valid=valid)
        if isinstance(lim, list):
            object.__setattr__(self, "torque_limit", tuple(lim))


@dataclass(frozen=True)
class DisturbanceSection:
    """``[disturbance]``: ``kind`` (a name of :data:`DISTURBANCES`) and its
    options (checked against the robot when it is built). A kind's size option
    left out (multisine ``scale``, step and pulse ``amplitude``, noise ``rms``)
    is derived from the model per joint when the scenario is prepared
    (:mod:`dsc_framework.config.defaults`); the paper's scenario states its own
    (:data:`PAPER_DISTURBANCE`)."""

    kind: str = "multisine"
    options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        checks.choice(self.kind, ("disturbance", "kind"), list(DISTURBANCES), "disturbance kind")
        checks.table(self.options, ("disturbance",))

    def as_dict(self) -> dict[str, Any]:
        """``{"kind": ..., **options}`` (as a disturbance's settings are recorded)."""
        return {"kind": self.kind, **self.options}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> DisturbanceSection:
        """From ``{"kind": ..., **options}`` (kind default: "multisine")."""
        checks.table(d, ("disturbance",))
        return cls(d.get("kind", "multisine"), {k: v for k, v in d.items() if k != "kind"})


@dataclass(frozen=True)
class ControllersSection:
    """``[controllers]``: ``run`` lists the controllers to run; ``settings`` holds
    the ``[controllers.NAME]`` tables: ``class`` (a registry name or
    "module:Class"; default: NAME itself, a registry name) and the gains.

    A name in ``run`` is a registry name or a ``[controllers.NAME]`` table, so
    ``[controllers.dsc_fast] class = "dsc"`` is a second configuration of the DSC.
    The gains a built-in controller's table leaves out are derived from the model
    when the scenario is prepared (:mod:`dsc_framework.config.defaults`); the
    paper's scenario states its own (:data:`PAPER_CONTROLLER_GAINS`)."""

    run: tuple[str, ...] = ("dsc", "smc", "ctc")
    settings: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        k = ("controllers",)
        run = checks.strings(self.run, (*k, "run"), "controller names")
        if not run:
            raise SettingError((*k, "run"), "needs at least one controller", value=[], valid="controller names")
        for i, name in enumerate(run):  # each becomes NAME.npz and NAME.csv in the output folder
            checks.name(name, (*k, "run", i))
        object.__setattr__(self, "run", run)
        for name, tbl in checks.table(self.settings, k).items():
            checks.name(name, (*k, name), "controller table name")
            checks.table(tbl, (*k, name))
            spec = tbl.get("class", name)
            checks.string(spec, (*k, name, "class"), nonempty=True)
            if ":" not in spec and spec not in CONTROLLERS:
                key = (*k, name, "class") if "class" in tbl else (*k, name)
                valid = [*CONTROLLERS, "module:Class"]
                msg = f"unknown controller {spec!r}; valid controllers: {valid}"
                raise SettingError(key, msg, value=spec, valid=valid)
            # Built-ins only: an entry point's module is imported when the controller is built, not here.
            defaults = BUILTIN[spec].defaults if spec in BUILTIN else {}
            for gain, value in tbl.items():  # a gain whose default is a number takes numbers only
                if checks.is_number(defaults.get(gain)) and not checks.is_number(value):
                    if isinstance(value, (list, tuple)):
                        checks.numbers(value, (*k, name, gain))
                    else:
                        checks.number(value, (*k, name, gain))
        for name in run:
            if name not in CONTROLLERS and name not in self.settings:
                valid = sorted({*CONTROLLERS, *self.settings})
                raise SettingError(
                    (*k, "run"),
                    f"unknown controller {name!r}; valid controllers: {valid} (or a [controllers.{name}] table)",
                    value=name,
                    valid=valid,
                )

    def spec(self, name: str) -> tuple[str, dict[str, Any]]:
        """(class spec, gains) of a controller name."""
        tbl = dict(self.settings.get(name, {}))
        return str(tbl.pop("class", name)), tbl


def paper_controllers(run: tuple[str, ...] = ("dsc", "smc", "ctc")) -> ControllersSection:
    """The paper scenario's ``[controllers]``: ``run`` with every built-in
    controller's table of :data:`PAPER_CONTROLLER_GAINS`."""
    return ControllersSection(run=run, settings={k: dict(v) for k, v in PAPER_CONTROLLER_GAINS.items()})


def _factor_table(value: Any, keypath: checks.KeyPath) -> dict[str, float]:
    """A factor (every link or joint) or a table name -> factor (``"*"``: every one)."""
    if not isinstance(value, dict):
        return {"*": checks.number(value, keypath, low=0.0, strict=True)}
    return {n: checks.number(f, (*keypath, n), low=0.0, strict=True) for n, f in checks.table(value, keypath).items()}


@dataclass(frozen=True)
class PlantSection:
    """``[plant]``: the plant's model mismatch (the controller keeps the nominal
    model and load). Every value is a factor (> 0; 1 = nominal).

    Attributes:
        link_mass_factor, link_com_factor, link_inertia_factor: on every link's mass,
            centre-of-mass position, inertia (a number), or per link (a table
            link -> factor, ``"*"``: every link); :mod:`dsc_framework.physics.perturb`.
        joint_damping_factor: on the joints' viscous friction, likewise per joint.
        load_mass_factor, load_mu_factor: on the load's mass and friction coefficient.
        inertia_follows_mass: a mass factor also scales the inertia (our choice, default true).
    """

    link_mass_factor: float | dict[str, float] = 1.0
    link_com_factor: float | dict[str, float] = 1.0
    link_inertia_factor: float | dict[str, float] = 1.0
    joint_damping_factor: float | dict[str, float] = 1.0
    load_mass_factor: float = 1.0
    load_mu_factor: float = 1.0
    inertia_follows_mass: bool = True

    def __post_init__(self) -> None:
        for key in PLANT_FACTORS:
            _factor_table(getattr(self, key), ("plant", key))
        for key in ("load_mass_factor", "load_mu_factor"):
            checks.number(getattr(self, key), ("plant", key), low=0.0, strict=True)
        if not isinstance(self.inertia_follows_mass, bool):
            raise SettingError(
                ("plant", "inertia_follows_mass"),
                f"must be true or false, got {self.inertia_follows_mass!r}",
                value=self.inertia_follows_mass,
                valid="true or false",
            )

    def perturbation(self) -> Perturbation:
        """The link and joint factors as a :class:`Perturbation` (names checked when applied)."""
        tables = {key: _factor_table(getattr(self, key), ("plant", key)) for key in PLANT_FACTORS}
        return Perturbation(**tables, inertia_follows_mass=self.inertia_follows_mass)  # type: ignore[arg-type]

    @classmethod
    def from_perturbation(
        cls, pert: Perturbation, load_mass_factor: float = 1.0, load_mu_factor: float = 1.0
    ) -> PlantSection:
        """The section of a :class:`Perturbation` (its per-name tables) and load factors."""
        tables = {key: dict(getattr(pert, key)) for key in PLANT_FACTORS}
        return cls(
            **tables,
            load_mass_factor=load_mass_factor,
            load_mu_factor=load_mu_factor,
            inertia_follows_mass=pert.inertia_follows_mass,
        )


@dataclass(frozen=True)
class MetricsSection:
    """``[metrics]``: ``transient`` [s], the initial window left out of the
    "after_transient" figures (our choice: 0.2); ``lost_joint_error`` [rad] and
    ``lost_tip_error`` [m], how far a joint's or a tool frame's error may grow
    beyond its first-tick value before the run counts as having lost its track
    (:func:`dsc_framework.results.metrics.tracking_lost`; our choice: 0.2 rad,
    and for the tip None: derived from the model, :data:`~.defaults.LOST_TIP_REACH`
    of the longest tool frame's reach; the paper's scenario states its 0.24 m)."""

    transient: float = 0.2
    lost_joint_error: float = LOST_JOINT_ERROR
    lost_tip_error: float | None = None

    def __post_init__(self) -> None:
        checks.number(self.transient, ("metrics", "transient"), low=0.0)
        checks.number(self.lost_joint_error, ("metrics", "lost_joint_error"), low=0.0, strict=True)
        if self.lost_tip_error is not None:
            checks.number(self.lost_tip_error, ("metrics", "lost_tip_error"), low=0.0, strict=True)

    def tracking_bounds(self) -> dict[str, float]:
        """The bounds as a run's ``meta["tracking_bounds"]`` holds them (a tip
        bound not yet derived: :data:`~dsc_framework.results.metrics.LOST_TIP_ERROR`)."""
        tip = LOST_TIP_ERROR if self.lost_tip_error is None else self.lost_tip_error
        return {"joint_error_rad": float(self.lost_joint_error), "tip_error_m": float(tip)}


#: The paper's lost-tracking bound for the tips [m]: the rule of
#: :mod:`~dsc_framework.config.defaults` (10 % of an arm's reach, Table 1's 2 x 1.2 m) stated.
PAPER_LOST_TIP_ERROR = 0.24


#: The sections of a scenario file, by table name.
SECTIONS: dict[str, type] = {
    "robot": RobotSection,
    "reference": ReferenceSection,
    "load": LoadSection,
    "simulation": SimulationSection,
    "disturbance": DisturbanceSection,
    "controllers": ControllersSection,
    "plant": PlantSection,
    "metrics": MetricsSection,
    "contact": ContactSection,
}


@dataclass(frozen=True)
class Scenario:
    """One run's settings, a section per TOML table. Defaults: the paper's
    scenario (docs/paper.md), its disturbance and gains stated explicitly
    (:data:`PAPER_DISTURBANCE`, :data:`PAPER_CONTROLLER_GAINS`); pass
    ``DisturbanceSection()`` and ``ControllersSection()`` to have them derived
    from the model instead. ``source`` is the TOML file it came from, if any.

    Constructing it checks every setting that needs no robot model and no file
    (:class:`SettingError`); :func:`dsc_framework.config.build_robot` and
    :func:`dsc_framework.config.prepare` check the rest."""

    robot: RobotSection = field(default_factory=RobotSection)
    reference: ReferenceSection = field(default_factory=ReferenceSection)
    load: LoadSection = field(default_factory=LoadSection)
    simulation: SimulationSection = field(default_factory=SimulationSection)
    disturbance: DisturbanceSection = field(default_factory=lambda: DisturbanceSection.from_dict(PAPER_DISTURBANCE))
    controllers: ControllersSection = field(default_factory=lambda: paper_controllers())
    plant: PlantSection = field(default_factory=PlantSection)
    metrics: MetricsSection = field(default_factory=lambda: MetricsSection(lost_tip_error=PAPER_LOST_TIP_ERROR))
    contact: ContactSection = field(default_factory=ContactSection)
    source: str | None = None

    def __post_init__(self) -> None:
        for name, cls in SECTIONS.items():
            if not isinstance(getattr(self, name), cls):
                raise SettingError((name,), f"must be a {cls.__name__}, got {getattr(self, name)!r}")
        frames = self.robot.tool_frames
        kind = self.reference.kind
        if kind == "paper" and len(frames) != 2:
            raise SettingError(
                ("robot", "tool_frames"),
                f"the paper's reference needs two tool frames, got {list(frames)!r}",
                value=list(frames),
                valid="two frame names",
            )
        if kind == "task":
            if not frames:
                raise SettingError(("robot", "tool_frames"), "a task reference needs tool frames", valid="frame names")
            task_reference(self.reference.spec(), frames)
        elif kind == "joint":
            joint_space_reference(self.reference.spec())

    @property
    def has_load(self) -> bool:
        """Whether the arms carry the load: the paper's reference, or a task reference with a load path."""
        kind = self.reference.kind
        return kind == "paper" or (kind == "task" and "load" in self.reference.settings)

    def with_options(self, **changes: Any) -> Scenario:
        """A copy with sections replaced: each keyword is a section name and
        its value a section or a dict of that section's field changes, e.g.
        ``with_options(simulation={"duration": 2.0})`` (checked)."""
        new: dict[str, Any] = {}
        for name, value in changes.items():
            if name == "source":
                new[name] = value
            elif name not in SECTIONS:
                raise SettingError((name,), "is not a scenario section", value=name, valid=[*SECTIONS, "source"])
            elif isinstance(value, dict):
                current = getattr(self, name)
                valid = [f.name for f in fields(current)]
                checks.known_keys(value, (name,), valid)
                new[name] = replace(current, **value)
            else:
                new[name] = value
        return replace(self, **new)

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain data, nested as the TOML file (for metrics.json)."""
        return plain(asdict(self))
