"""Writing a scenario back as a TOML file (``dsc-sim run --write-scenario``):
:func:`scenario_toml`. Reading the text with :func:`~dsc_framework.config.load_scenario`
gives the same scenario (every value written, floats to all their digits;
``tests/config/test_writer.py`` checks the round trip), so a scenario whose
defaults were derived from the model is saved as an editable file that runs the same."""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, fields
from typing import Any

from .contact import ContactSection
from .sections import MetricsSection, PlantSection, Scenario, plain

__all__ = ["scenario_toml", "toml_value"]

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k)


def toml_value(x: Any) -> str:
    """A value as TOML text: strings quoted, floats with every digit (``repr``),
    lists in brackets, tables inline."""
    x = plain(x)
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)
    if isinstance(x, str):
        return json.dumps(x)
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in x) + "]"
    if isinstance(x, dict):
        return "{ " + ", ".join(f"{_key(str(k))} = {toml_value(v)}" for k, v in x.items()) + " }" if x else "{}"
    raise TypeError(f"cannot write {x!r} as TOML")


def _table(name: str, items: dict[str, Any]) -> list[str]:
    lines = [f"[{name}]"]
    lines += [f"{_key(k)} = {toml_value(v)}" for k, v in items.items() if v is not None]
    return [*lines, ""]


def _robot(scn: Scenario) -> list[str]:
    rob = scn.robot
    items: dict[str, Any] = {}
    if not rob.arms:
        items["urdf"] = rob.urdf
    else:
        items["name"] = rob.name or None
    items.update(
        tool_frames=list(rob.tool_frames),
        joints=list(rob.joints),
        locked=dict(rob.locked),
        gravity=list(rob.gravity) if rob.gravity is not None else None,
        package_dirs=list(rob.package_dirs),
        armature=dict(rob.armature),
    )
    lines = _table("robot", items)
    for arm in rob.arms:
        lines += ["[[robot.arms]]", *(f"{_key(k)} = {toml_value(v)}" for k, v in arm.items()), ""]
    return lines


def _reference(scn: Scenario) -> list[str]:
    ref = scn.reference
    items: dict[str, Any] = {"kind": ref.kind, "initial": ref.initial, "q_seed": list(ref.q_seed)}
    items["q_initial"] = list(ref.q_initial)
    if ref.kind == "paper":
        items["path"] = ref.path
    settings = dict(ref.settings)
    frames = settings.pop("frames", None)
    load = settings.pop("load", None)
    items.update(settings)  # the joint reference's keys
    lines = _table("reference", items)
    for frame, spec in (frames or {}).items():
        lines += _table(f"reference.frames.{_key(frame)}", dict(spec))
    if load is not None:
        lines += _table("reference.load", dict(load))
    return lines


def _load(scn: Scenario) -> list[str]:
    d = asdict(scn.load)
    d["size"] = list(scn.load.size) or None
    d["normal"] = list(scn.load.normal) or None
    return _table("load", d)


def scenario_toml(scn: Scenario, header: str = "") -> str:
    """The scenario as TOML text (``header``: comment lines put first)."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    if lines:
        lines.append("")
    lines += _robot(scn) + _reference(scn)
    if scn.has_load or scn.reference.kind == "paper":
        lines += _load(scn)
    lines += _table("simulation", asdict(scn.simulation))
    lines += _table("disturbance", scn.disturbance.as_dict())
    lines += _table("controllers", {"run": list(scn.controllers.run)})
    for name, gains in scn.controllers.settings.items():
        lines += _table(f"controllers.{_key(name)}", dict(gains))
    if scn.plant != PlantSection():
        lines += _table("plant", {f.name: getattr(scn.plant, f.name) for f in fields(PlantSection)})
    if scn.metrics != MetricsSection():
        lines += _table("metrics", asdict(scn.metrics))
    if scn.contact != ContactSection():
        lines += _table("contact", asdict(scn.contact))
    return "\n".join(lines).rstrip() + "\n"
