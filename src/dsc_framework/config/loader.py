"""Reading a scenario TOML file into a :class:`Scenario` (format: ``docs/scenarios.md``).

Every error is a :class:`ConfigError` naming the file, the line and the
setting (``key``, ``value``, ``valid``)."""

from __future__ import annotations

import os
from dataclasses import fields
from pathlib import Path
from typing import Any

from ..errors import ConfigError, SettingError
from . import checks
from .build import check_components, resolve_relative
from .sections import (
    PAPER_CONTROLLER_GAINS,
    PAPER_DISTURBANCE,
    PAPER_LOST_TIP_ERROR,
    REFERENCE_SETTINGS,
    SECTIONS,
    ControllersSection,
    DisturbanceSection,
    Scenario,
)
from .tomlpos import config_error, parse

__all__ = ["load_scenario", "scenario_from_dict"]


def _keys(section: str) -> list[str]:
    return [f.name for f in fields(SECTIONS[section])]


def _robot(tbl: dict[str, Any], folder: Path) -> dict[str, Any]:
    checks.known_keys(tbl, ("robot",), _keys("robot"))
    if "urdf" in tbl and "arms" in tbl:
        raise SettingError(("robot", "arms"), "[robot] takes either urdf (one URDF) or arms (composed), not both")
    if "name" in tbl and "arms" not in tbl:
        raise SettingError(("robot", "name"), "[robot] name names a composed robot: use it with arms")
    out = dict(tbl)
    if "urdf" in out:
        out["urdf"] = resolve_relative(checks.string(out["urdf"], ("robot", "urdf"), nonempty=True), folder)
    if "package_dirs" in out:
        dirs = checks.strings(out["package_dirs"], ("robot", "package_dirs"), "folders")
        out["package_dirs"] = tuple(str((folder / p).resolve()) for p in dirs)
    if "arms" in out:
        arms = out["arms"]
        if not isinstance(arms, list) or not arms:
            raise SettingError(
                ("robot", "arms"), f"must be a list of tables ([[robot.arms]]), got {arms!r}", value=arms
            )
        fixed = []
        for i, arm in enumerate(arms):
            arm = dict(checks.table(arm, ("robot", "arms", i)))
            if isinstance(arm.get("urdf"), str):
                arm["urdf"] = resolve_relative(arm["urdf"], folder)
            if isinstance(arm.get("package_dirs"), list):
                arm["package_dirs"] = [str((folder / p).resolve()) for p in arm["package_dirs"]]
            fixed.append(arm)
        out["arms"] = tuple(fixed)
    return out


def _reference(tbl: dict[str, Any]) -> dict[str, Any]:
    plain_keys = [k for k in _keys("reference") if k != "settings"]
    checks.known_keys(tbl, ("reference",), [*plain_keys, *REFERENCE_SETTINGS])
    out = {k: v for k, v in tbl.items() if k in plain_keys}
    out["settings"] = {k: v for k, v in tbl.items() if k in REFERENCE_SETTINGS}
    return out


def _controllers(tbl: dict[str, Any], paper: bool) -> ControllersSection:
    """``[controllers]``; for the paper's reference every built-in controller's
    table starts from the paper's gains (:data:`PAPER_CONTROLLER_GAINS`), the
    file's keys on top; otherwise the gains a table leaves out are derived from
    the model when the scenario is prepared."""
    run = tbl.get("run", ControllersSection.run)
    settings = {k: v for k, v in tbl.items() if k != "run"}
    for name, value in settings.items():
        checks.table(value, ("controllers", name))
    if paper:
        merged = {k: dict(v) for k, v in PAPER_CONTROLLER_GAINS.items()}
        for name, value in settings.items():
            spec = value.get("class", name)
            paper_gains = PAPER_CONTROLLER_GAINS.get(spec, {}) if isinstance(spec, str) else {}
            merged[name] = {**paper_gains, **value}
        settings = merged
    return ControllersSection(run=run, settings=settings)


def _disturbance(tbl: dict[str, Any], paper: bool) -> DisturbanceSection:
    """``[disturbance]``; for the paper's reference the paper's multi-sine
    (:data:`PAPER_DISTURBANCE`) unless the file names another kind."""
    if paper and tbl.get("kind", PAPER_DISTURBANCE["kind"]) == PAPER_DISTURBANCE["kind"]:
        tbl = {**PAPER_DISTURBANCE, **tbl}
    return DisturbanceSection.from_dict(tbl)


def scenario_from_dict(
    raw: dict[str, Any], source: str | None = None, folder: str | os.PathLike[str] = "."
) -> Scenario:
    """A :class:`Scenario` from a parsed scenario file (relative paths against
    ``folder``); :class:`SettingError` names the bad setting.

    A file whose reference is not the paper's (kind "task" or "joint") starts
    from generic defaults instead of the paper robot's: no tool frames, empty
    ``q_seed`` and ``q_initial``, the load width from the tips, and the
    disturbance's size and the gains it leaves out derived from the model
    (:mod:`.defaults`); a paper file starts from the paper's (explicit) ones."""
    checks.known_keys(raw, (), list(SECTIONS))
    tables = {name: checks.table(raw.get(name, {}), (name,)) for name in SECTIONS}
    generic = tables["reference"].get("kind", "paper") != "paper"
    robot = {"tool_frames": ()} if generic else {}
    robot.update(_robot(tables["robot"], Path(folder)))
    reference = {"q_seed": (), "q_initial": ()} if generic else {}
    reference.update(_reference(tables["reference"]))
    load = {"width": None} if generic else {}
    load.update(tables["load"])
    sections: dict[str, Any] = {}
    for name, cls in SECTIONS.items():
        if name == "disturbance":
            sections[name] = _disturbance(tables[name], not generic)
        elif name == "controllers":
            sections[name] = _controllers(tables[name], not generic)
        else:
            paper_metrics = {} if generic else {"lost_tip_error": PAPER_LOST_TIP_ERROR}
            metrics = {**paper_metrics, **tables["metrics"]}
            given: dict[str, dict[str, Any]] = {
                "robot": robot,
                "reference": reference,
                "load": load,
                "metrics": metrics,
            }
            kwargs = given.get(name, tables[name])
            if name != "reference":
                checks.known_keys(kwargs, (name,), _keys(name))
            sections[name] = cls(**kwargs)
    return Scenario(**sections, source=source)


def load_scenario(path: str | os.PathLike[str], *, controllers: bool = True) -> Scenario:
    """Read a scenario TOML file; :class:`ConfigError` names the file, line and problem.

    Relative URDF paths and package folders are resolved against the file's
    folder. The robot, the controllers and the disturbance are built once, so
    that bad names, gains and options fail here, before anything runs.

    A scenario file is code: a controller ``class = "module:Class"`` imports
    that module, from the file's folder first (docs/scenarios.md). With
    ``controllers=False`` (the commands that only inspect a scenario, such as
    ``dsc-sim frames --scenario``) no controller is built, so no module is
    imported; the controllers' names are still checked.
    """
    path = Path(path)
    src = str(path)
    if not path.exists():
        raise ConfigError("scenario file not found", src)
    if not path.is_file():
        kind = "a folder" if path.is_dir() else "not a regular file (a FIFO, socket or device)"
        raise ConfigError(f"the scenario file is {kind}; give a .toml file", src)
    raw = parse(src)
    try:
        scn = scenario_from_dict(raw, src, path.parent)
    except SettingError as e:
        raise config_error(src, e) from None
    check_components(scn, controllers=controllers)
    return scn
