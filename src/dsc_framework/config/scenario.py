"""Scenarios: frozen, validated descriptions of a run, loadable from TOML.

The paper's scenario (SCENARIO.md) is the default :class:`Scenario`; a TOML
file overrides any of its settings (``docs/scenarios.md`` documents every
section and key; ``examples/*.toml``). :func:`prepare` builds the models and
tabulates the references once; :func:`run` simulates one controller on it.

Any URDF works: a shipped name, ``example-robot-data:NAME`` or a path, or
arms composed from several URDFs (:mod:`.compose`); joints that are not
controlled are locked (:mod:`.reduce`); references are the paper's, task-space
paths of the tool frames (with a load carried between two of them), or
joint-space sinusoids and waypoints (:mod:`.trajectory`, :mod:`.paths`).
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import tomllib

from ..control import CONTROLLERS, make_controller
from ..errors import ConfigError, DSCError, FrameNotFound, IKError, InputError, JointNotFound, ModelError, SettingError
from ..model.compose import ArmPlacement, compose_arms
from ..model.description import PAPER_ROBOT, shipped_urdfs
from ..model.reduce import controlled_model, default_locked_value, lock_joints_in_urdf
from ..model.robot import RobotModel
from ..model.robots import ERD_PREFIX, ExampleRobotDataMissing, resolve_robot
from ..physics.disturbance import DISTURBANCES, make_disturbance
from ..physics.grasp import FrictionGrasp
from ..references import REFERENCE_KINDS
from ..references.ik import TwoLinkIK
from ..references.joint import joint_space_reference
from ..references.paper import PaperReference
from ..references.tabulate import JointReference, joint_space_tabulate, limit_violations, tabulate_joint_reference
from ..references.task import TaskReference, task_reference
from ..results.result import SimulationResult
from ..simulation.loop import PLANT_LOAD_MODES, Plant, RunReference, simulate, tick_times
from .tomlpos import locate

__all__ = [
    "Scenario",
    "Prepared",
    "RobotBuild",
    "ReferenceLimitWarning",
    "build_robot",
    "load_scenario",
    "prepare",
    "run",
    "INITIAL_MODES",
]

#: Initial states: on the reference (default), or at rest at ``q_initial``
#: ("paper-literal": Table 1's theta(0) for the paper robot, errata 5; "at-rest"
#: is the same for any robot, ``q_initial`` defaulting to ``q_seed``).
INITIAL_MODES = ("on-reference", "paper-literal", "at-rest")
#: Table 1's theta(0), which does not put the tips at the start points (errata 5).
PAPER_LITERAL_Q0 = (0.0, math.pi / 2, math.pi, -math.pi / 2)
#: The start configuration on the reference's elbow branches (errata 5).
PAPER_SEED_Q0 = (0.0, 5 * math.pi / 6, math.pi, -5 * math.pi / 6)
#: Valid values of a string ``torque_limit``.
TORQUE_LIMIT_MODES = ("none", "urdf")


class ReferenceLimitWarning(UserWarning):
    """A joint reference leaves the URDF's position or velocity limits."""


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


@dataclass(frozen=True)
class Scenario:
    """One run's settings. Defaults: the paper's scenario (SCENARIO.md).

    Attributes:
        robot: a shipped URDF name (e.g. "paper_dual_arm"), ``example-robot-data:NAME``
            or a path; with ``arms``, the composed robot's name.
        tool_frames: the tool frames (recorded, and targeted by task references);
            with a load, the first two are contacts 1 and 2 (the normal points
            from 2 to 1). Paper: the right and left arm's tips.
        path: the paper reference's transport path, "line" (SCENARIO.md's
            reading) or "arc" (our choice).
        initial: "on-reference", "paper-literal" or "at-rest" (:data:`INITIAL_MODES`).
        q_seed: configuration that picks the IK's branches and is the start of
            task paths (empty: the neutral configuration clipped into the limits).
        q_initial: explicit initial configuration for "paper-literal"/"at-rest"
            (default Table 1; empty: ``q_seed``).
        duration: [s] (our choice: 4).
        control_rate: [Hz] (default 1000).
        substeps: RK4 steps per control period (default 1).
        plant_load: "actual" or "reference".
        load_mass, load_mu, load_width, load_safety: the grasp (Table 1; safety
            is ours); ``load_width`` None: the tips' distance at the grasp start.
        disturbance: kind and options, e.g. {"kind": "multisine", "scale": 1.0}.
        controllers: names to run (registry names).
        gains: per controller name, its gain keywords.
        transient: metrics' initial window [s] excluded in the "steady" figures (our choice: 0.2).
        source: the TOML file it came from, if any.
        reference: the reference's settings beyond the paper's: ``{}`` or
            ``{"kind": "paper"}`` is the paper's reference; ``{"kind": "task", ...}``
            and ``{"kind": "joint", ...}`` as in ``docs/scenarios.md``.
        joints: the controlled joints (empty: every joint not in ``locked``).
        locked: joint -> value [rad or m] of the joints that are not controlled
            (default value: neutral clipped into the limits).
        gravity: gravity vector [m/s^2] (None: Pinocchio's (0, 0, -9.81)).
        arms: compose the robot from these arms, each a table with ``urdf``,
            ``prefix``, ``xyz`` [m], ``rpy`` [rad] and optional ``package_dirs``.
        package_dirs: extra folders for ``package://`` mesh URIs.
        torque_limit: actuator saturation: None or "none" (off), "urdf" (the
            URDF's effort limits), or a number or one number per joint [N m].
        load_size: the load box (along the normal, second, third axis) [m];
            empty: (width, 0.1, 0.1).
        load_normal: the grasp normal (from contact 2 to contact 1); empty: from
            the tips' references at the grasp start (the paper: +x).
    """

    robot: str = PAPER_ROBOT
    tool_frames: tuple[str, ...] = ("arm1_tip", "arm2_tip")
    path: str = "line"
    initial: str = "on-reference"
    q_seed: tuple[float, ...] = PAPER_SEED_Q0
    q_initial: tuple[float, ...] = PAPER_LITERAL_Q0
    duration: float = 4.0
    control_rate: float = 1000.0
    substeps: int = 1
    plant_load: str = "actual"
    load_mass: float = 1.0
    load_mu: float = 0.35
    load_width: float | None = 0.25
    load_safety: float = 1.0
    disturbance: dict[str, Any] = field(default_factory=lambda: {"kind": "multisine", "scale": 1.0})
    controllers: tuple[str, ...] = ("dsc", "smc", "ctc")
    gains: dict[str, dict[str, Any]] = field(default_factory=dict)
    transient: float = 0.2
    source: str | None = None
    reference: dict[str, Any] = field(default_factory=dict)
    joints: tuple[str, ...] = ()
    locked: dict[str, Any] = field(default_factory=dict)
    gravity: tuple[float, ...] | None = None
    arms: tuple[dict[str, Any], ...] = ()
    package_dirs: tuple[str, ...] = ()
    torque_limit: Any = None
    load_size: tuple[float, ...] = ()
    load_normal: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        self.validate()

    # ------------------------------------------------------------ helpers
    @property
    def reference_kind(self) -> str:
        """ "paper", "task" or "joint"."""
        return str(self.reference.get("kind", "paper"))

    @property
    def has_load(self) -> bool:
        """Whether the arms carry the load: the paper's reference, or a task
        reference with a load path."""
        return self.reference_kind == "paper" or (self.reference_kind == "task" and "load" in self.reference)

    def _err(self, key: str | tuple[str | int, ...], msg: str) -> ConfigError:
        keypath = key if isinstance(key, tuple) else _toml_keypath(key)
        return ConfigError(msg, self.source, _line(self.source, keypath))

    # ------------------------------------------------------------ validation
    def validate(self) -> None:
        """Check every setting that needs no model before anything runs;
        :class:`ConfigError` names the bad one (file and line for TOML input)."""
        err = self._err
        for key in ("duration", "control_rate", "load_mass", "load_mu", "load_safety", "transient"):
            value = getattr(self, key)
            if not _finite(value):
                raise err(key, f"{key}: must be a finite number, got {value!r}")
            if value <= 0 and key != "transient":
                raise err(key, f"{key}: must be > 0, got {value!r}")
        if self.load_width is not None and (not _finite(self.load_width) or self.load_width <= 0):
            raise err("load_width", f"load_width: must be a finite number > 0, got {self.load_width!r}")
        if self.transient < 0:
            raise err("transient", f"transient: must be >= 0 [s], got {self.transient!r}")
        if self.load_safety < 1:
            raise err("load_safety", f"load_safety: must be >= 1 (1 = the paper), got {self.load_safety!r}")
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) or self.substeps < 1:
            raise err("substeps", f"substeps: must be an integer >= 1, got {self.substeps!r}")
        try:
            tick_times(self.duration, self.control_rate)
        except InputError as e:
            raise err("duration", f"duration: {e}") from None
        if self.path not in ("line", "arc"):
            raise err("path", f"path: unknown path {self.path!r}; valid: 'line', 'arc'")
        if self.initial not in INITIAL_MODES:
            raise err("initial", f"initial: unknown initial state {self.initial!r}; valid: {list(INITIAL_MODES)}")
        if self.plant_load not in PLANT_LOAD_MODES:
            raise err(
                "plant_load",
                f"plant_load: unknown plant load mode {self.plant_load!r}; valid: {list(PLANT_LOAD_MODES)}",
            )
        for key in ("q_seed", "q_initial"):
            value = getattr(self, key)
            if not isinstance(value, (tuple, list)) or not all(_finite(x) for x in value):
                raise err(key, f"{key}: must be finite numbers, got {list(value)!r}")
        for key in ("load_size", "load_normal"):
            value = getattr(self, key)
            if not isinstance(value, (tuple, list)) or (
                value and (len(value) != 3 or not all(_finite(x) for x in value))
            ):
                raise err(key, f"{key}: must be 3 finite numbers, got {value!r}")
        if self.load_size and min(self.load_size) <= 0:
            raise err("load_size", f"load_size: must be 3 numbers > 0 [m], got {list(self.load_size)!r}")
        if self.load_normal and float(np.linalg.norm(self.load_normal)) < 1e-12:
            raise err("load_normal", "load_normal: must be a non-zero vector")
        if self.gravity is not None and (len(self.gravity) != 3 or not all(_finite(x) for x in self.gravity)):
            raise err("gravity", f"gravity: must be 3 finite numbers [m/s^2], got {self.gravity!r}")
        if not all(isinstance(f, str) for f in self.tool_frames):
            raise err("tool_frames", f"tool_frames: must be frame names, got {list(self.tool_frames)!r}")
        if len(set(self.tool_frames)) != len(self.tool_frames):
            raise err("tool_frames", f"tool_frames: a frame is listed twice: {list(self.tool_frames)!r}")
        if not all(isinstance(j, str) for j in self.joints):
            raise err("joints", f"joints: must be joint names, got {list(self.joints)!r}")
        if not isinstance(self.locked, dict) or not all(isinstance(k, str) for k in self.locked):
            raise err("locked", f"locked: must be a table of joint = value, got {self.locked!r}")
        for name, value in self.locked.items():
            ok = _finite(value) or (isinstance(value, (list, tuple)) and value and all(_finite(x) for x in value))
            if not ok:
                raise err(
                    ("robot", "locked", name),
                    f"locked: joint {name!r} needs a number [rad or m] "
                    f"(or its configuration coordinates), got {value!r}",
                )
        self._validate_torque_limit()
        if not self.controllers:
            raise err("controllers", "controllers: needs at least one controller")
        for name in self.controllers:
            if name not in CONTROLLERS:
                raise err(
                    "controllers", f"controllers: unknown controller {name!r}; valid controllers: {list(CONTROLLERS)}"
                )
        for name, gains in self.gains.items():
            if name not in CONTROLLERS:
                raise err(
                    name, f"{name}: gains for unknown controller {name!r}; valid controllers: {list(CONTROLLERS)}"
                )
            if not isinstance(gains, dict):
                raise err(name, f"{name}: gains must be a table of gain = value, got {gains!r}")
        kind = self.disturbance.get("kind")
        if kind not in DISTURBANCES:
            raise err("kind", f"kind: unknown disturbance kind {kind!r}; valid kinds: {list(DISTURBANCES)}")
        self._validate_robot()
        self._validate_reference()

    def _validate_torque_limit(self) -> None:
        lim = self.torque_limit
        if lim is None or lim in TORQUE_LIMIT_MODES:
            return
        values = lim if isinstance(lim, (list, tuple)) else [lim]
        if not values or not all(_finite(x) and x > 0 for x in values):
            raise self._err(
                "torque_limit",
                f"torque_limit: must be 'none', 'urdf', or numbers > 0 [N m] (one, or one per joint), got {lim!r}",
            )

    def _validate_robot(self) -> None:
        if self.arms:
            for i, arm in enumerate(self.arms):
                where = ("robot", "arms", i)
                if not isinstance(arm, dict):
                    raise self._err(where, f"arms[{i}]: must be a table, got {arm!r}")
                unknown = sorted(set(arm) - {"urdf", "prefix", "xyz", "rpy", "package_dirs"})
                if unknown:
                    raise self._err(
                        (*where, unknown[0]),
                        f"arms[{i}]: unknown key {unknown[0]!r}; valid keys: "
                        "['package_dirs', 'prefix', 'rpy', 'urdf', 'xyz']",
                    )
                for key in ("urdf", "prefix"):
                    if not isinstance(arm.get(key), str) or not arm.get(key):
                        raise self._err(
                            (*where, key) if key in arm else where,
                            f"arms[{i}]: {key} must be a non-empty string, got {arm.get(key)!r}",
                        )
                try:
                    ArmPlacement(
                        arm["urdf"],
                        arm["prefix"],
                        tuple(arm.get("xyz", (0, 0, 0))),
                        tuple(arm.get("rpy", (0, 0, 0))),
                        tuple(arm.get("package_dirs", ())),
                    )
                except (InputError, TypeError) as e:
                    bad = "xyz" if "xyz" in str(e) else "rpy"
                    raise self._err((*where, bad), f"arms[{i}]: {e}") from None
                self._resolve(arm["urdf"], (*where, "urdf"))
            prefixes = [a["prefix"] for a in self.arms]
            if len(set(prefixes)) != len(prefixes):
                raise self._err(("robot", "arms"), f"arms: every arm needs its own prefix, got {prefixes}")
            return
        self._resolve(self.robot, ("robot", "urdf"))

    def _resolve(self, spec: str, keypath: tuple[str | int, ...]) -> None:
        try:
            resolve_robot(spec, None, self.package_dirs)
        except ExampleRobotDataMissing as e:
            raise self._err(keypath, str(e)) from None
        except ModelError as e:  # URDFNotFound, NameNotFound
            if spec.startswith(ERD_PREFIX):
                raise self._err(keypath, f"robot: {e}") from None
            raise self._err(
                keypath,
                f"robot {spec!r} is neither a shipped URDF ({', '.join(shipped_urdfs())}), "
                f"nor {ERD_PREFIX}NAME, nor an existing file",
            ) from None
        except DSCError as e:
            raise self._err(keypath, f"robot: {e}") from None

    def _validate_reference(self) -> None:
        kind = self.reference_kind
        if kind not in REFERENCE_KINDS:
            raise self._err(
                ("reference", "kind"), f"reference kind: unknown kind {kind!r}; valid kinds: {list(REFERENCE_KINDS)}"
            )
        try:
            if kind == "paper":
                extra = sorted(set(self.reference) - {"kind"})
                if extra:
                    raise SettingError(
                        ("reference", extra[0]),
                        f"unknown key {extra[0]!r} for the paper's reference "
                        "(its keys: path, initial, q_seed, q_initial)",
                    )
                if len(self.tool_frames) != 2:
                    raise SettingError(
                        ("robot", "tool_frames"),
                        f"the paper's reference needs two tool frames, got {list(self.tool_frames)!r}",
                    )
            elif kind == "task":
                if not self.tool_frames:
                    raise SettingError(("robot", "tool_frames"), "a task reference needs tool frames")
                task_reference(self.reference, self.tool_frames)
            else:
                joint_space_reference(self.reference)
        except SettingError as e:
            raise ConfigError(str(e), self.source, _line(self.source, e.keypath)) from None

    def with_options(self, **changes: Any) -> Scenario:
        """A copy with some settings changed (validated)."""
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain data (for metrics.json)."""
        return _plain(asdict(self))

    def urdf_file(self) -> Path:
        """The robot's URDF file (not for composed robots: see :func:`build_robot`)."""
        if self.arms:
            raise ConfigError(
                "the robot is composed from arms: it has no single URDF file (use build_robot)",
                self.source,
                _line(self.source, ("robot", "arms")),
            )
        return resolve_robot(self.robot, None, self.package_dirs).path


def _plain(x: Any) -> Any:
    """Tuples to lists, numpy to Python, recursively (JSON-ready)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


# ---------------------------------------------------------------------- TOML
_TOML_KEYS: dict[str, dict[str, str]] = {
    "robot": {
        "urdf": "robot",
        "name": "robot",
        "tool_frames": "tool_frames",
        "joints": "joints",
        "locked": "locked",
        "gravity": "gravity",
        "arms": "arms",
        "package_dirs": "package_dirs",
    },
    "reference": {"path": "path", "initial": "initial", "q_seed": "q_seed", "q_initial": "q_initial"},
    "simulation": {
        "duration": "duration",
        "control_rate": "control_rate",
        "substeps": "substeps",
        "plant_load": "plant_load",
        "torque_limit": "torque_limit",
    },
    "load": {
        "mass": "load_mass",
        "mu": "load_mu",
        "width": "load_width",
        "safety": "load_safety",
        "size": "load_size",
        "normal": "load_normal",
    },
    "metrics": {"transient": "transient"},
}
#: [reference] keys that go into ``Scenario.reference`` (validated by its kind).
_REFERENCE_EXTRA = ("kind", "frames", "load", "center", "amplitude", "frequency", "phase", "times", "positions")
_TOP_LEVEL = {*_TOML_KEYS, "disturbance", "controllers"}


def _toml_keypath(key: str) -> tuple[str | int, ...]:
    """(section, key) in the TOML file of a Scenario attribute or TOML key."""
    for section, keys in _TOML_KEYS.items():
        for tk, attr in keys.items():
            if key == attr:
                return (section, tk)
    for section, keys in _TOML_KEYS.items():
        if key in keys:
            return (section, key)
    extra: dict[str, tuple[str | int, ...]] = {
        "controllers": ("controllers", "run"),
        "run": ("controllers", "run"),
        "kind": ("disturbance", "kind"),
        "disturbance": ("disturbance",),
    }
    if key in extra:
        return extra[key]
    if key in CONTROLLERS:
        return ("controllers", key)
    return (key,)


def _line(source: str | None, keypath: tuple[str | int, ...] | None) -> int | None:
    """1-based line of a setting in a TOML file (None if unknown)."""
    if not source or keypath is None:
        return None
    try:
        text = Path(source).read_text(encoding="utf-8")
    except OSError:
        return None
    line = locate(text, keypath)
    if line is None and keypath and keypath[0] == "robot" and len(keypath) > 1 and keypath[1] == "urdf":
        line = locate(text, ("robot", "name"))
    return line


def _line_of(source: str | None, key: str | None, section: str | None = None) -> int | None:
    """1-based line of ``key`` (inside ``[section]``; the section's header when
    the key is absent), for messages."""
    if key is None:
        return _line(source, (section,) if section else None)
    if section is None:
        return _line(source, _toml_keypath(key))
    return _line(source, (*section.split("."), key))


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario TOML file; :class:`ConfigError` names the file, line and problem.

    Relative URDF paths and package folders are resolved against the file's
    folder. A file whose reference is not the paper's (kind "task" or
    "joint") starts from generic defaults instead of the paper robot's: no
    tool frames, empty ``q_seed`` and ``q_initial``, the load width from the tips.
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise ConfigError("scenario file not found", src)
    text = path.read_text(encoding="utf-8")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"line (\d+)", str(e))
        raise ConfigError(f"malformed TOML: {e}", src, int(m.group(1)) if m else None) from None

    def fail(keypath: tuple[str | int, ...], msg: str) -> ConfigError:
        return ConfigError(msg, src, _line(src, keypath))

    unknown = sorted(set(raw) - _TOP_LEVEL)
    if unknown:
        raise fail((unknown[0],), f"unknown section {unknown[0]!r}; valid sections: {sorted(_TOP_LEVEL)}")
    kwargs: dict[str, Any] = {"source": src}
    robot_raw = raw.get("robot", {})
    ref_raw = raw.get("reference", {})
    if isinstance(ref_raw, dict) and ref_raw.get("kind", "paper") != "paper":
        # the paper robot's tool frames, seeds and load width belong to the paper's reference
        kwargs.update(tool_frames=(), q_seed=(), q_initial=(), load_width=None)
    if isinstance(robot_raw, dict) and isinstance(robot_raw.get("arms"), list):
        kwargs["robot"] = "dual_arm" if len(robot_raw["arms"]) == 2 else "composed"
    reference: dict[str, Any] = {}
    for section, keys in _TOML_KEYS.items():
        table = raw.get(section, {})
        if not isinstance(table, dict):
            raise fail((section,), f"[{section}] must be a table")
        for key, value in table.items():
            if section == "reference" and key in _REFERENCE_EXTRA:
                reference[key] = value
                continue
            if key not in keys:
                valid = sorted(keys) + (sorted(_REFERENCE_EXTRA) if section == "reference" else [])
                raise fail((section, key), f"unknown key {key!r} in [{section}]; valid keys: {sorted(valid)}")
            kwargs[keys[key]] = value
    if "urdf" in robot_raw and "arms" in robot_raw:
        raise fail(("robot", "arms"), "[robot] takes either urdf (one URDF) or arms (composed), not both")
    if "name" in robot_raw and "arms" not in robot_raw:
        raise fail(("robot", "name"), "[robot] name names a composed robot: use it with arms")
    for key in ("robot",):
        if key in kwargs and not isinstance(kwargs[key], str):
            raise fail(("robot", "urdf"), f"[robot] urdf must be a string, got {kwargs[key]!r}")
    if "urdf" in robot_raw:
        kwargs["robot"] = _resolve_relative(kwargs["robot"], path.parent)
    if "arms" in kwargs:
        arms = kwargs["arms"]
        if not isinstance(arms, list) or not arms:
            raise fail(("robot", "arms"), f"[robot] arms must be a list of tables ([[robot.arms]]), got {arms!r}")
        fixed = []
        for i, arm in enumerate(arms):
            if not isinstance(arm, dict):
                raise fail(("robot", "arms", i), f"[[robot.arms]] entry {i} must be a table, got {arm!r}")
            arm = dict(arm)
            if isinstance(arm.get("urdf"), str):
                arm["urdf"] = _resolve_relative(arm["urdf"], path.parent)
            if isinstance(arm.get("package_dirs"), list):
                arm["package_dirs"] = [str((path.parent / p).resolve()) for p in arm["package_dirs"]]
            fixed.append(arm)
        kwargs["arms"] = tuple(fixed)
    for key, kp in (
        ("tool_frames", ("robot", "tool_frames")),
        ("q_seed", ("reference", "q_seed")),
        ("q_initial", ("reference", "q_initial")),
        ("joints", ("robot", "joints")),
        ("package_dirs", ("robot", "package_dirs")),
        ("load_size", ("load", "size")),
        ("load_normal", ("load", "normal")),
        ("gravity", ("robot", "gravity")),
    ):
        if key in kwargs and not isinstance(kwargs[key], tuple):
            if not isinstance(kwargs[key], list):
                raise fail(kp, f"{kp[1]} must be a list, got {kwargs[key]!r}")
            kwargs[key] = tuple(kwargs[key])
    if "package_dirs" in kwargs:
        kwargs["package_dirs"] = tuple(str((path.parent / p).resolve()) for p in kwargs["package_dirs"])
    if "locked" in kwargs and not isinstance(kwargs["locked"], dict):
        raise fail(("robot", "locked"), f"locked must be a table of joint = value, got {kwargs['locked']!r}")
    if isinstance(kwargs.get("torque_limit"), list):
        kwargs["torque_limit"] = tuple(kwargs["torque_limit"])
    if reference:
        kwargs["reference"] = reference
        if reference.get("kind", "paper") == "paper":
            kwargs["reference"] = {k: v for k, v in reference.items() if k != "kind"}
            if reference.get("kind") == "paper":
                kwargs["reference"]["kind"] = "paper"
    dist = raw.get("disturbance")
    if dist is not None:
        if not isinstance(dist, dict):
            raise fail(("disturbance",), "[disturbance] must be a table")
        kwargs["disturbance"] = {"kind": "multisine", **dist}
    ctrl = raw.get("controllers")
    if ctrl is not None:
        if not isinstance(ctrl, dict):
            raise fail(("controllers",), "[controllers] must be a table")
        run_list = ctrl.get("run", list(Scenario.controllers))
        if not isinstance(run_list, list) or not all(isinstance(x, str) for x in run_list):
            raise fail(("controllers", "run"), f"[controllers] run must be a list of names, got {run_list!r}")
        kwargs["controllers"] = tuple(run_list)
        gains = {k: v for k, v in ctrl.items() if k != "run"}
        for name, table in gains.items():
            if not isinstance(table, dict):
                raise fail(("controllers", name), f"[controllers.{name}] must be a table of gains, got {table!r}")
        kwargs["gains"] = gains
    try:
        scn = Scenario(**kwargs)
    except ConfigError:
        raise
    except TypeError as e:
        raise ConfigError(f"bad setting: {e}", src) from None
    # Check the robot, gains and disturbance options now, before anything runs.
    _check_components(scn)
    return scn


def _resolve_relative(spec: str, folder: Path) -> str:
    """A spec with a relative file path made absolute against ``folder``."""
    if spec in shipped_urdfs() or spec.startswith(ERD_PREFIX) or Path(spec).is_absolute():
        return spec
    return str((folder / spec).resolve())


def _check_components(scn: Scenario) -> None:
    """Build the robot, the controllers and the disturbance once so that bad
    joint names, gains or options fail before any run."""
    robot = build_robot(scn).model
    for name in scn.controllers:
        gains = scn.gains.get(name, {})
        try:
            make_controller(name, robot, 1.0 / scn.control_rate, **gains)
        except DSCError as e:
            bad = next((g for g in gains if re.search(rf"\b{re.escape(g)}\b", str(e))), None)
            line = _line_of(scn.source, bad, f"controllers.{name}")
            raise ConfigError(f"controller {name!r}: {e}", scn.source, line) from None
    opts = {k: v for k, v in scn.disturbance.items() if k != "kind"}
    try:
        make_disturbance(scn.disturbance["kind"], robot.nv, **opts)
    except DSCError as e:
        bad = next((o for o in opts if re.search(rf"\b{re.escape(o)}\b", str(e))), None)
        raise ConfigError(f"disturbance: {e}", scn.source, _line_of(scn.source, bad, "disturbance")) from None


# ---------------------------------------------------------------------- the robot
@dataclass(frozen=True)
class RobotBuild:
    """A scenario's robot.

    Attributes:
        full: every joint of the URDF (or of the composed arms).
        model: the controlled model (locked joints removed).
        urdf_text: URDF whose model is ``model`` (locked joints written as
            fixed) with absolute mesh paths: what a run stores for playback.
        locked: each locked joint's q slice.
    """

    full: RobotModel
    model: RobotModel
    urdf_text: str
    locked: dict[str, np.ndarray]


def build_robot(scn: Scenario) -> RobotBuild:
    """Load (or compose) the URDF, apply gravity, lock the joints that are not
    controlled; :class:`ConfigError` with the file and line for bad names."""
    if scn.arms:
        placements = [
            ArmPlacement(
                a["urdf"],
                a["prefix"],
                tuple(a.get("xyz", (0, 0, 0))),
                tuple(a.get("rpy", (0, 0, 0))),
                tuple(a.get("package_dirs", ())) + tuple(scn.package_dirs),
            )
            for a in scn.arms
        ]
        try:
            text = compose_arms(placements, name=scn.robot)
        except DSCError as e:
            raise scn._err(("robot", "arms"), f"arms: {e}") from None
        source = f"composed from {[a['urdf'] for a in scn.arms]}"
    else:
        src = resolve_robot(scn.robot, None, scn.package_dirs)
        text = src.text()
        source = str(src.path)
    try:
        full = RobotModel.from_urdf(text, gravity=scn.gravity)
    except InputError as e:
        raise scn._err("gravity", f"gravity: {e}") from None
    except ModelError as e:
        raise scn._err(("robot", "arms") if scn.arms else ("robot", "urdf"), f"robot: {e}") from None
    full = RobotModel(full.model, name=full.name, source=source)
    try:
        model, locked = controlled_model(full, scn.joints, scn.locked)
    except JointNotFound as e:
        key = "locked" if e.name in scn.locked else "joints"
        raise scn._err(key, f"{key}: {e}") from None
    except InputError as e:
        bad = next((n for n in scn.locked if repr(n) in str(e)), None)
        raise scn._err(("robot", "locked", bad) if bad else "joints", f"locked joints: {e}") from None
    if locked:
        text = lock_joints_in_urdf(text, locked)
    return RobotBuild(full, model, text, locked)


# ---------------------------------------------------------------------- building and running
@dataclass(frozen=True)
class Prepared:
    """What every controller's run of a scenario shares: models, grasp, references, initial state.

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


def _default_seed(model: RobotModel) -> np.ndarray:
    q = model.neutral()
    for name in model.joint_names:
        j = model.model.joints[model.joint_id(name)]
        q[j.idx_q : j.idx_q + j.nq] = default_locked_value(model, name)
    return q


def _frames_checked(scn: Scenario, model: RobotModel) -> None:
    for f in scn.tool_frames:
        try:
            model.frame_id(f)
        except FrameNotFound as e:
            raise scn._err("tool_frames", f"tool_frames: {e}") from None


def _torque_limit(scn: Scenario, model: RobotModel) -> np.ndarray | None:
    lim = scn.torque_limit
    if lim is None or lim == "none":
        return None
    if lim == "urdf":
        eff = model.effort_limits
        bad = [n for n in model.joint_names if not np.all(eff[model.joint_velocity_slice(n)] > 0)]
        if bad:
            raise scn._err("torque_limit", f"torque_limit: the URDF gives no effort limit (> 0) for joints {bad}")
        return eff
    arr = np.asarray(lim, dtype=float).reshape(-1)
    if arr.size == 1:
        return np.full(model.nv, float(arr[0]))
    if arr.size != model.nv:
        raise scn._err(
            "torque_limit",
            f"torque_limit: has {arr.size} entries; the robot has nv = {model.nv} (joints {model.joint_names})",
        )
    return arr


def _reference_error(scn: Scenario, e: DSCError, keypath: tuple[str | int, ...]) -> ConfigError:
    if isinstance(e, SettingError):
        return ConfigError(str(e), scn.source, _line(scn.source, e.keypath))
    return ConfigError(f"reference: {e}", scn.source, _line(scn.source, keypath))


def prepare(scn: Scenario) -> Prepared:
    """Load the robot, build the grasp and tabulate the references at the ticks.

    Warns (:class:`ReferenceLimitWarning`) where the joint reference leaves the
    URDF's position or velocity limits.

    Raises:
        ConfigError: a name not in the model (the message lists the valid
            ones), settings of the wrong size, a reference the robot cannot
            follow (IK: where, when and why), a model whose mass matrix is not
            positive definite.
    """
    built = build_robot(scn)
    model = built.model
    _frames_checked(scn, model)
    _check_mass_matrix(scn, model)
    if scn.q_seed:
        seed = np.asarray(scn.q_seed, dtype=float)
        if seed.shape != (model.nq,):
            raise scn._err(
                "q_seed", f"q_seed has {seed.size} entries; the robot has nq = {model.nq} (joints {model.joint_names})"
            )
    else:
        seed = _default_seed(model)
    t = tick_times(scn.duration, scn.control_rate)
    frames = list(scn.tool_frames)
    grasp_normal = np.array([1.0, 0.0, 0.0])
    width = scn.load_width
    kind = scn.reference_kind
    task_ref: TaskReference | None = None
    try:
        if kind == "paper":
            task = PaperReference(path=scn.path, width=scn.load_width if scn.load_width is not None else 0.25).sample(t)
            width = scn.load_width if scn.load_width is not None else 0.25
            chains = _two_link_chains(model, scn.tool_frames, seed)
            joint = tabulate_joint_reference(model, frames, t, task, seed, chains)
            tips, load, load_acc, held = task.p, task.load, task.load_dd, task.grasp
        elif kind == "task":
            task_ref = task_reference(
                scn.reference, scn.tool_frames, load_width=scn.load_width, load_normal=scn.load_normal or None
            )
            initial = [model.frame_placement(seed, f) for f in frames]
            if task_ref.load is not None:
                try:
                    _, width, grasp_normal = task_ref.grasp_geometry(initial)
                except InputError as e:
                    at = ("load", "width") if scn.load_width else ("reference", "load")
                    raise _reference_error(scn, e, at) from None
            task = task_ref.sample(t, initial)
            chains = _two_link_chains(model, scn.tool_frames, seed) if not any(task.oriented) else None
            joint = tabulate_joint_reference(model, frames, t, task, seed, chains)
            tips, load, load_acc, held = task.p, task.load, task.load_dd, task.grasp
        else:
            jref = joint_space_reference(scn.reference, model.nv)
            joint = joint_space_tabulate(model, jref, t, seed)
            tips = _forward_tips(model, frames, joint)
            load, load_acc, held = np.full((t.size, 3), np.nan), np.zeros((t.size, 3)), np.zeros(t.size, dtype=bool)
    except SettingError as e:
        raise _reference_error(scn, e, ("reference",)) from None
    except (IKError, InputError) as e:
        named = next((f for f in frames if repr(f) in str(e)), None)
        where: tuple[str | int, ...] = ("reference", "path") if kind == "paper" else ("reference", "kind")
        if named is not None and kind == "task" and named in scn.reference.get("frames", {}):
            where = ("reference", "frames", named)
        raise _reference_error(scn, e, where) from None
    found = limit_violations(model, joint)
    for msg in found:
        warnings.warn(f"reference leaves the joint limits: {msg}", ReferenceLimitWarning, stacklevel=2)
    grasp = None
    if scn.has_load:
        assert width is not None
        size = tuple(scn.load_size) if scn.load_size else (width, 0.1, 0.1)
        grasp = FrictionGrasp(
            frames=(frames[0], frames[1]),
            mass=scn.load_mass,
            mu=scn.load_mu,
            normal=grasp_normal,
            gravity=model.gravity,
            safety=scn.load_safety,
            size=size,  # type: ignore[arg-type]
        )
    reference = RunReference(t=t, q=joint.q, v=joint.v, a=joint.a, tips=tips, load=load, load_acc=load_acc, grasp=held)
    if scn.initial == "on-reference":
        q0, v0 = joint.q[0].copy(), joint.v[0].copy()
    else:
        q0 = np.asarray(scn.q_initial, dtype=float) if scn.q_initial else seed.copy()
        if q0.shape != (model.nq,):
            raise scn._err(
                "q_initial",
                f"q_initial has {q0.size} entries; the robot has nq = {model.nq} (joints {model.joint_names})",
            )
        v0 = np.zeros(model.nv)
    return Prepared(
        scn, model, grasp, reference, q0, v0, built.urdf_text, _torque_limit(scn, model), built.locked, tuple(found)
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


def _check_mass_matrix(scn: Scenario, model: RobotModel) -> None:
    """ConfigError unless M(q) is positive definite at a few configurations
    (a moving body without inertia makes it singular and the dynamics meaningless)."""
    rng = np.random.default_rng(0)
    for q in [model.neutral(), *(model.random_configuration(rng) for _ in range(3))]:
        M = model.mass_matrix(q)
        w, V = np.linalg.eigh(M)
        if not (w[0] > 1e-12 * max(1.0, float(w[-1]))):
            k = int(np.argmax(np.abs(V[:, 0])))
            joint = next(n for n in model.joint_names if k in range(*model.joint_velocity_slice(n).indices(model.nv)))
            raise scn._err(
                ("robot", "arms") if scn.arms else ("robot", "urdf"),
                f"robot {model.name!r}: the mass matrix is not positive definite (smallest eigenvalue {w[0]:.3g}, "
                f"mostly joint {joint!r}): a moving link has no mass or inertia; give it an <inertial>, or lock "
                "the joint (dsc-sim check-model URDF shows the identities)",
            )


def run(
    prepared: Prepared,
    controller: str,
    *,
    plant_model: RobotModel | None = None,
    plant_grasp: FrictionGrasp | None = None,
    on_divergence: str = "raise",
    progress: Any = None,
    engine: str | None = None,
) -> SimulationResult:
    """Simulate one controller on a prepared scenario.

    ``plant_model`` and ``plant_grasp`` (optional) are the plant's own robot
    and load, e.g. perturbed copies; the controller always uses the nominal ones.
    ``engine``: as :func:`dsc_framework.simulate` ("auto", "native", "python").
    """
    scn = prepared.scenario
    model = prepared.model
    dt = 1.0 / scn.control_rate
    ctrl = make_controller(controller, model, dt, **scn.gains.get(controller, {}))
    opts = {k: v for k, v in scn.disturbance.items() if k != "kind"}
    disturbance = make_disturbance(scn.disturbance["kind"], model.nv, **opts)
    plant = Plant(
        plant_model or model,
        plant_grasp or prepared.grasp,
        disturbance,
        scn.plant_load,
        torque_limit=prepared.torque_limit,
    )
    robot_meta: dict[str, Any] = {"urdf": prepared.urdf_text}
    if prepared.locked:
        robot_meta["locked"] = {k: v.tolist() for k, v in prepared.locked.items()}
    meta = {
        "scenario": scn.to_dict(),
        "disturbance": disturbance.describe(),
        "robot": robot_meta,
    }
    if prepared.torque_limit is not None:
        meta["torque_limit_Nm"] = prepared.torque_limit.tolist()
    return simulate(
        plant,
        ctrl,
        prepared.reference,
        prepared.q0,
        prepared.v0,
        tool_frames=list(scn.tool_frames),
        substeps=scn.substeps,
        on_divergence=on_divergence,
        meta=meta,
        progress=progress,
        expected_grasp=prepared.grasp,
        engine=engine,
    )


def fields_of_scenario() -> list[str]:
    """Names of the scenario's settings."""
    return [f.name for f in fields(Scenario)]
