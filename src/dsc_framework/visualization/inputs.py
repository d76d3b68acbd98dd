"""The runs and URDFs the viewer is given: loading, checking the robot matches."""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..model.robot import RobotModel
from ..results.result import SimulationResult

RunLike = SimulationResult | str | os.PathLike
PathsLike = str | os.PathLike | Sequence[str | os.PathLike] | None


def as_results(results: RunLike | Iterable[RunLike]) -> list[SimulationResult]:
    """One or several runs given as results or run-file paths."""
    if isinstance(results, (SimulationResult, str, os.PathLike)):
        items: list[Any] = [results]
    else:
        try:
            items = list(results)
        except TypeError:
            raise InputError(
                f"expected a SimulationResult, a run file or a list of them, got {type(results).__name__}"
            ) from None
    if not items:
        raise InputError("no run to show: the list of results is empty")
    out = []
    for item in items:
        if isinstance(item, SimulationResult):
            out.append(item)
        elif isinstance(item, (str, os.PathLike)):
            out.append(SimulationResult.load(item))  # InputError when missing or corrupt
        else:
            raise InputError(f"expected a SimulationResult or a run file path, got {type(item).__name__}")
    return out


def robot_meta(result: SimulationResult) -> dict[str, Any]:
    robot = result.meta.get("robot")
    if not isinstance(robot, dict) or not isinstance(robot.get("urdf"), str) or "<robot" not in robot["urdf"]:
        raise InputError(
            "the run has no robot description: meta['robot']['urdf'] must hold the URDF text "
            f"(controller {result.controller!r})"
        )
    return robot


def urdf_text(urdf: str | os.PathLike[str]) -> tuple[str, Path | None]:
    if isinstance(urdf, str) and "<robot" in urdf:
        return urdf, None
    path = Path(urdf)
    if not path.is_file():
        raise InputError(f"URDF file not found: {str(path)!r}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{str(path)!r} is not a URDF: it is not UTF-8 text") from None
    except OSError as err:
        raise InputError(f"cannot read URDF {str(path)!r}: {err.strerror or err}") from None
    if "<robot" not in text:  # else it would be taken for a path, and echoed
        raise InputError(f"{str(path)!r} is not a URDF: it has no <robot> element")
    return text, path


def build_model(text: str, where: str) -> tuple[pin.Model, str]:
    """The Pinocchio model of a URDF's text through the model layer's loader
    (:meth:`RobotModel.from_urdf`: the same checks and messages as everywhere
    else, ``where`` naming the URDF in them), and the robot's name."""
    robot = RobotModel.from_urdf(text, where=where)
    return robot.model, robot.name


def check_robot_matches(result: SimulationResult, urdf: str | os.PathLike[str]) -> None:
    """:class:`InputError` unless the robot of ``urdf`` (a path or XML text)
    has the run's joint names and ``nq``; the message names both robots."""
    robot = robot_meta(result)
    text, path = urdf_text(urdf)
    model, name = build_model(text, str(path) if path else "<string>")
    compare_robot(result, robot, model, name, str(path) if path else "<string>")


def compare_robot(result: SimulationResult, robot: dict[str, Any], model: pin.Model, name: str, where: str) -> None:
    run_joints = [str(j) for j in robot.get("joint_names") or []]
    nq = robot.get("nq")
    if nq is None:
        nq = result.q.shape[1] if np.ndim(result.q) == 2 else -1
    try:
        run_nq = int(nq)
    except (TypeError, ValueError):
        raise InputError(f"meta['robot']['nq'] must be an integer, got {nq!r}") from None
    joints = list(model.names)[1:]
    # a run that does not list its joints is compared by nq alone
    if (run_joints and run_joints != joints) or run_nq != model.nq:
        raise InputError(
            f"the run's robot {robot.get('name', '?')!r} (joints {run_joints}, nq = {run_nq}) does not match "
            f"the URDF {name!r} from {where} (joints {joints}, nq = {model.nq})"
        )


def resolve_package_dirs(package_dirs: PathsLike, extra: Path | None = None) -> list[str]:
    if package_dirs is None:
        dirs: list[str] = []
    elif isinstance(package_dirs, (str, os.PathLike)):
        dirs = [os.fspath(package_dirs)]
    else:
        dirs = [os.fspath(p) for p in package_dirs]
    for d in dirs:
        if not Path(d).is_dir():
            raise InputError(f"package/mesh directory not found: {d!r}")
    if extra is not None:
        dirs.append(str(extra))
    return dirs
