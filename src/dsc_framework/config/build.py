"""Building a scenario's robot, controllers and disturbance: the checks that
need the URDF (the filesystem) or the model, with errors that name the file
and line of the setting."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..control import BUILTIN, Controller, make_controller
from ..errors import ConfigError, DSCError, InputError, JointNotFound, ModelError, NameNotFound, SettingError
from ..model.compose import ArmPlacement, compose_arms
from ..model.description import shipped_urdfs
from ..model.reduce import controlled_model, lock_joints_in_urdf
from ..model.robot import RobotModel
from ..model.robots import ERD_PREFIX, ExampleRobotDataMissing, resolve_robot
from ..physics.disturbance import Disturbance, make_disturbance
from ..physics.perturb import Perturbation
from .checks import KeyPath
from .sections import PLANT_FACTORS, PlantSection, Scenario
from .tomlpos import config_error, line_of

__all__ = [
    "RobotBuild",
    "build_robot",
    "build_controller",
    "build_controller_class",
    "build_disturbance",
    "check_components",
    "check_plant",
    "resolve_relative",
    "scenario_error",
]


def scenario_error(
    scn: Scenario, keypath: KeyPath, message: str, *, value: object = None, valid: object = None
) -> ConfigError:
    """A :class:`ConfigError` at a setting of the scenario (its file and line when loaded from one)."""
    key = ".".join(str(k) for k in keypath) or None
    return ConfigError(message, scn.source, line_of(scn.source, keypath), key=key, value=value, valid=valid)


@dataclass(frozen=True)
class RobotBuild:
    """A scenario's robot.

    Attributes:
        full: every joint of the URDF (or of the composed arms), with ``[robot] armature``.
        model: the controlled model (locked joints removed; Pinocchio's reduction keeps the armature).
        urdf_text: URDF whose model is ``model`` (locked joints written as
            fixed) with absolute mesh paths: what a run stores for playback.
        locked: each locked joint's q slice.
    """

    full: RobotModel
    model: RobotModel
    urdf_text: str
    locked: dict[str, np.ndarray]


def _resolve(scn: Scenario, spec: str, keypath: KeyPath) -> Any:
    try:
        return resolve_robot(spec, None, scn.robot.package_dirs)
    except ExampleRobotDataMissing as e:
        raise scenario_error(scn, keypath, str(e), value=spec) from None
    except ModelError as e:  # URDFNotFound, NameNotFound
        if spec.startswith(ERD_PREFIX):
            raise scenario_error(scn, keypath, f"robot: {e}", value=spec) from None
        valid = [*shipped_urdfs(), f"{ERD_PREFIX}NAME", "an existing file"]
        raise scenario_error(
            scn,
            keypath,
            f"robot {spec!r} is neither a shipped URDF ({', '.join(shipped_urdfs())}), "
            f"nor {ERD_PREFIX}NAME, nor an existing file",
            value=spec,
            valid=valid,
        ) from None
    except DSCError as e:
        raise scenario_error(scn, keypath, f"robot: {e}", value=spec) from None


def build_robot(scn: Scenario) -> RobotBuild:
    """Load (or compose) the URDF, apply gravity, lock the joints that are not
    controlled; :class:`ConfigError` with the file and line for bad names."""
    rob = scn.robot
    where: KeyPath = ("robot", "arms") if rob.arms else ("robot", "urdf")
    if rob.arms:
        for i, arm in enumerate(rob.arms):
            _resolve(scn, arm["urdf"], ("robot", "arms", i, "urdf"))
        placements = [
            ArmPlacement(
                a["urdf"],
                a["prefix"],
                tuple(a.get("xyz", (0, 0, 0))),
                tuple(a.get("rpy", (0, 0, 0))),
                tuple(a.get("package_dirs", ())) + tuple(rob.package_dirs),
            )
            for a in rob.arms
        ]
        try:
            text = compose_arms(placements, name=rob.robot_name)
        except DSCError as e:
            raise scenario_error(scn, where, f"arms: {e}") from None
        source = f"composed from {[a['urdf'] for a in rob.arms]}"
    else:
        src = _resolve(scn, rob.urdf, where)
        text = src.text()
        source = str(src.path)
    try:  # from the file itself, so that its errors name it
        full = RobotModel.from_urdf(text if rob.arms else source, gravity=rob.gravity)
    except InputError as e:
        raise scenario_error(scn, ("robot", "gravity"), f"gravity: {e}", value=rob.gravity) from None
    except ModelError as e:
        raise scenario_error(scn, where, f"robot: {e}") from None
    full = RobotModel(full.model, name=full.name, source=source)
    if rob.armature:
        try:
            full = full.with_armature(rob.armature)
        except JointNotFound as e:
            raise scenario_error(scn, ("robot", "armature"), f"armature: {e}", value=e.name, valid=e.valid) from None
        except InputError as e:
            raise scenario_error(
                scn, ("robot", "armature", str(e.key)), f"armature: {e}", value=e.value, valid=e.valid
            ) from None
    try:
        model, locked = controlled_model(full, rob.joints, rob.locked)
    except JointNotFound as e:
        key = "locked" if e.name in rob.locked else "joints"
        raise scenario_error(scn, ("robot", key), f"{key}: {e}", value=e.name, valid=e.valid) from None
    except InputError as e:
        at: KeyPath = ("robot", "locked", e.key) if e.key in rob.locked else ("robot", "joints")
        raise scenario_error(scn, at, f"locked joints: {e}", value=e.value, valid=e.valid) from None
    if locked:
        text = lock_joints_in_urdf(text, locked)
    return RobotBuild(full, model, text, locked)


def build_controller(scn: Scenario, name: str, model: RobotModel) -> Controller:
    """The controller ``name`` of ``[controllers]`` (its class and gains) for ``model``.

    A "module:Class" spec is looked up first in the scenario file's folder."""
    spec, gains = scn.controllers.spec(name)
    extra: dict[str, Any] = {}
    if ":" in spec and scn.source:
        extra["search_dir"] = str(Path(scn.source).resolve().parent)
    try:
        return make_controller(spec, model, 1.0 / scn.simulation.control_rate, **gains, **extra)
    except DSCError as e:
        key = getattr(e, "key", None)
        keypath: KeyPath = ("controllers", name, key) if key in gains else ("controllers", name)
        if name not in scn.controllers.settings:
            keypath = ("controllers", "run")
        raise scenario_error(
            scn, keypath, f"controller {name!r}: {e}", value=getattr(e, "value", None), valid=getattr(e, "valid", None)
        ) from None


def build_controller_class(scn: Scenario, cls: type[Controller], model: RobotModel) -> Controller:
    """An instance of the controller class ``cls`` for ``model`` at the
    scenario's control period, with the gains of the scenario's
    ``[controllers.NAME]`` table whose class is ``cls`` (its registry name or
    its "module:Class" spec; no module is imported to tell), else its defaults."""
    spec = f"{cls.__module__}:{cls.__qualname__}"
    gains: dict[str, Any] = {}
    for name in scn.controllers.settings:
        given, table_gains = scn.controllers.spec(name)
        if given == spec or BUILTIN.get(given) is cls:
            gains = table_gains
            break
    try:
        return make_controller(cls, model, 1.0 / scn.simulation.control_rate, **gains)
    except DSCError as e:
        raise scenario_error(scn, ("controllers",), f"controller {cls.__qualname__!r}: {e}") from None


def build_disturbance(scn: Scenario, model: RobotModel) -> Disturbance:
    """The scenario's disturbance for the controlled ``model`` (its nv, and its
    effort limits for ``relative_to = "effort_limit"``)."""
    d = scn.disturbance
    try:
        return make_disturbance(d.kind, model, **d.options)
    except DSCError as e:
        key = getattr(e, "key", None)
        keypath: KeyPath = ("disturbance", key) if key in d.options else ("disturbance",)
        raise scenario_error(
            scn, keypath, f"disturbance: {e}", value=getattr(e, "value", None), valid=getattr(e, "valid", None)
        ) from None


def check_plant(plant: PlantSection, urdf_text: str, section: str = "plant") -> None:
    """:class:`SettingError` at ``(section, key)`` for a link or joint name of
    ``plant`` that is not in the URDF (the message lists the valid ones)."""
    pert = plant.perturbation()
    for key in PLANT_FACTORS:
        try:
            Perturbation(**{key: getattr(pert, key)}).resolve(urdf_text)
        except NameNotFound as e:
            raise SettingError((section, key), str(e), value=e.name, valid=e.valid) from None


def check_components(scn: Scenario, *, controllers: bool = True) -> RobotBuild:
    """Build the robot, every controller (unless ``controllers`` is False: no
    controller module is imported then) and the disturbance once, and check
    the plant's names, so that bad names, gains or options fail before any
    run; returns the robot."""
    built = build_robot(scn)
    for name in scn.controllers.run if controllers else ():
        build_controller(scn, name, built.model)
    build_disturbance(scn, built.model)
    try:
        check_plant(scn.plant, built.urdf_text)
    except SettingError as e:
        raise config_error(scn.source, e) from None
    return built


def resolve_relative(spec: str, folder: str | os.PathLike[str]) -> str:
    """A robot spec with a relative file path made absolute against ``folder``."""
    if spec in shipped_urdfs() or spec.startswith(ERD_PREFIX) or Path(spec).is_absolute():
        return spec
    return str((Path(folder) / spec).resolve())
