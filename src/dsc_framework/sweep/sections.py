"""Readers and checks of the sweep file's sections: [base], the gains of
[grid] and [random], the controllers and disturbances they build, and
[perturb]; with the scenario's own sections and checks (one schema)."""

from __future__ import annotations

import inspect
from dataclasses import fields
from pathlib import Path
from typing import Any

from ..config import PlantSection, Prepared, Scenario, load_scenario, prepare
from ..config.build import build_controller, check_plant, resolve_relative
from ..control import CONTROLLERS
from ..errors import ConfigError, DSCError, SettingError
from ..physics.disturbance import DISTURBANCES, make_disturbance
from ..physics.perturb import FACTOR_FIELDS, RandomPerturbation
from .reader import Reader

__all__ = [
    "AMPLITUDE_OPTIONS",
    "BASE_KEYS",
    "PERTURB_KEYS",
    "check_controllers",
    "check_disturbances",
    "read_base",
    "read_gains",
    "read_perturb",
    "scale_disturbance",
]

#: [base] key -> (scenario section, field).
BASE_KEYS: dict[str, tuple[str, str]] = {
    "urdf": ("robot", "urdf"),
    "path": ("reference", "path"),
    "initial": ("reference", "initial"),
    "duration": ("simulation", "duration"),
    "control_rate": ("simulation", "control_rate"),
    "substeps": ("simulation", "substeps"),
    "plant_load": ("simulation", "plant_load"),
    "transient": ("metrics", "transient"),
    "safety": ("load", "safety"),
}
#: [perturb] keys: the scenario's [plant] factors, and the random spreads.
PERTURB_KEYS = (*(f.name for f in fields(PlantSection)), "random")
#: Old [perturb] keys, refused with their new names.
PERTURB_RENAMED = dict(FACTOR_FIELDS)
#: Options that set a disturbance's amplitude, in order of preference (our
#: choice): the first one a kind's constructor takes is what
#: ``disturbance_scale`` multiplies; a kind without one ignores the scale.
AMPLITUDE_OPTIONS = ("scale", "rms", "amplitude")


def _parameters(kind: str) -> list[str]:
    return list(inspect.signature(DISTURBANCES[kind]).parameters)


def scale_disturbance(base: dict[str, Any], kind: str, scale: float, seed: int) -> dict[str, Any]:
    """The run's disturbance: ``kind`` with its amplitude option (:data:`AMPLITUDE_OPTIONS`)
    times ``scale`` and its ``seed`` option (if it takes one) the run's seed; the
    base's options carry over for its own kind (the :mod:`dsc_framework.sweep` docstring)."""
    opts = {k: v for k, v in base.items() if k != "kind"} if kind == base.get("kind") else {}
    params = _parameters(kind)
    amp = next((o for o in AMPLITUDE_OPTIONS if o in params), None)
    if amp is not None:
        value = opts.get(amp, inspect.signature(DISTURBANCES[kind]).parameters[amp].default)
        opts[amp] = [float(a) * scale for a in value] if isinstance(value, list) else float(value) * scale
    if "seed" in params:
        opts["seed"] = int(seed)
    return {"kind": kind, **opts}


def read_base(rd: Reader, path: Path, table: Any) -> tuple[Scenario, Prepared]:
    """The base scenario ("paper" or a scenario file) with the [base] overrides, prepared once
    (returned with its defaults derived from the model written in, :mod:`dsc_framework.config.defaults`)."""
    rd.table(table, "base", None)
    rd.keys(table, ["scenario", *BASE_KEYS], "base")
    ref = rd.string(table.get("scenario", "paper"), "scenario", "base")
    if ref == "paper":
        base = Scenario()
    else:
        scn_path = Path(ref) if Path(ref).is_absolute() else path.parent / ref
        if not scn_path.is_file():
            raise rd.fail(
                f'base scenario file not found: {str(scn_path)!r} (use "paper" for the built-in one)',
                "scenario",
                "base",
                value=ref,
                valid='"paper" or a scenario file',
            )
        base = load_scenario(scn_path)  # its errors name its own file and line
    changes: dict[str, dict[str, Any]] = {}
    for key, (section, name) in BASE_KEYS.items():
        if key in table:
            value = table[key]
            if key == "urdf" and isinstance(value, str):
                value = resolve_relative(value, path.parent)
            changes.setdefault(section, {})[name] = value
    try:
        base = base.with_options(**changes)
    except SettingError as e:
        bad = next((k for k, sf in BASE_KEYS.items() if e.keypath[:2] == sf), None)
        raise rd.fail(f"[base] {bad or e.key}: {e.message}", bad, "base", value=e.value, valid=e.valid) from None
    try:
        prepared = prepare(base)
    except ConfigError as e:
        bad = next((k for k, sf in BASE_KEYS.items() if e.key == ".".join(sf)), None)
        if ref != "paper" and bad is None:
            raise
        where = bad or ("urdf" if "urdf" in table else None)
        raise rd.fail(f"[base] {e.message}", where, "base", value=e.value, valid=e.valid) from None
    except DSCError as e:
        where = "urdf" if "urdf" in table else ("scenario" if "scenario" in table else None)
        raise rd.fail(f"the base scenario cannot be prepared: {e}", where, "base") from None
    # The prepared scenario states what the base derives from the model (its disturbance's
    # size, its gains): every run starts from those values.
    return prepared.scenario, prepared


def read_gains(
    rd: Reader, grid: Any, rnd: Any, controllers: list[str]
) -> tuple[dict[str, dict[str, list[Any]]], dict[str, dict[str, tuple[float, float]]]]:
    """Gain grids (controller -> gain -> values) and random bounds (controller -> gain -> (lo, hi))."""
    gain_grid: dict[str, dict[str, list[Any]]] = {c: {} for c in controllers}
    gain_bounds: dict[str, dict[str, tuple[float, float]]] = {}
    for where, tables in (("grid", grid), ("random", rnd)):
        rd.table(tables, "gains", where)
        for ctrl, gains in tables.items():
            section = f"{where}.gains.{ctrl}"
            if ctrl not in controllers:
                known = ctrl in CONTROLLERS
                msg = (
                    f"gains for controller {ctrl!r}, which the sweep does not run (controllers: {controllers})"
                    if known
                    else f"gains for unknown controller {ctrl!r}; valid controllers: {controllers}"
                )
                raise rd.fail(msg, None, section, value=ctrl, valid=controllers)
            rd.table(gains, ctrl, f"{where}.gains")
            for gain, value in gains.items():
                if gain in gain_grid[ctrl]:
                    raise rd.fail(f"gain {gain!r} of {ctrl!r} is in both [grid] and [random]", gain, section)
                if where == "grid":
                    gain_grid[ctrl][gain] = rd.values(value, gain, section)
                else:
                    bounds = rd.bounds(value, gain, section, low=0.0, strict=True)
                    gain_bounds.setdefault(ctrl, {})[gain] = bounds
    return gain_grid, gain_bounds


def check_controllers(
    rd: Reader,
    prepared: Prepared,
    base: Scenario,
    controllers: list[str],
    gain_grid: dict[str, dict[str, list[Any]]],
    gain_bounds: dict[str, dict[str, tuple[float, float]]],
) -> None:
    """Build each controller with every gain value (grid) and bound (random) once."""
    for ctrl in controllers:
        spec, nominal = base.controllers.spec(ctrl)
        trials: list[tuple[str | None, str, Any]] = [(None, "", None)]
        trials += [(g, "grid", v) for g, vals in gain_grid[ctrl].items() for v in vals]
        trials += [(g, "random", v) for g, lh in gain_bounds.get(ctrl, {}).items() for v in lh]
        for gain, where, value in trials:
            gains = nominal if gain is None else {**nominal, gain: value}
            section = f"{where}.gains.{ctrl}" if gain else "grid"
            try:
                trial = base.with_options(
                    controllers={"settings": {**base.controllers.settings, ctrl: {"class": spec, **gains}}}
                )
                build_controller(trial, ctrl, prepared.model)
            except SettingError as e:
                message = f"controller {ctrl!r}: gain {gain}: {e.message}"
                raise rd.fail(message, gain or "controller", section, value=value, valid=e.valid) from None
            except ConfigError as e:
                raise rd.fail(e.message, gain or "controller", section, value=value, valid=e.valid) from None


def check_disturbances(
    rd: Reader,
    base: dict[str, Any],
    kinds: list[str],
    grid_values: dict[str, list[float]],
    random_bounds: dict[str, tuple[float, float]],
    robot: Any,
) -> None:
    """Build each disturbance kind at the smallest and largest scale once, for
    ``robot`` (the base scenario's :class:`RobotModel`: sizes relative to its
    effort limits need it)."""
    scales = grid_values.get("disturbance_scale") or list(random_bounds["disturbance_scale"])
    in_grid = "disturbance_scale" in grid_values and grid_values["disturbance_scale"] != [1.0]
    for kind in kinds:
        for scale in (min(scales), max(scales)):
            dist = scale_disturbance(base, kind, scale, 0)
            try:
                make_disturbance(kind, robot, **{k: v for k, v in dist.items() if k != "kind"})
            except DSCError as e:
                key = "disturbance_scale" if (in_grid or "disturbance_scale" in random_bounds) else "disturbance_kind"
                section = "random" if "disturbance_scale" in random_bounds else "grid"
                raise rd.fail(f"disturbance {kind!r} with scale {scale:g}: {e}", key, section, value=scale) from None


def read_perturb(rd: Reader, table: Any, urdf_text: str) -> tuple[PlantSection, RandomPerturbation | None]:
    """[perturb]: the scenario's [plant] factors (same keys, same checks) and the random spreads."""
    rd.table(table, "perturb", None)
    rd.keys(table, PERTURB_KEYS, "perturb", PERTURB_RENAMED)
    try:
        plant = PlantSection(**{k: v for k, v in table.items() if k != "random"})
    except SettingError as e:
        raise rd.setting(SettingError(("perturb", *e.keypath[1:]), e.message, value=e.value, valid=e.valid)) from None
    try:
        check_plant(plant, urdf_text, "perturb")
    except SettingError as e:
        raise rd.setting(e) from None
    random_pert = None
    if "random" in table:
        r = rd.table(table["random"], "random", "perturb")
        rd.keys(r, ("mass", "com", "inertia", "damping"), "perturb.random")
        spreads = {}
        for quantity, value in r.items():
            x = rd.number(value, ("perturb", "random", quantity), low=0.0)
            if x >= 1.0:
                raise rd.fail(
                    f"random {quantity} spread must be < 1 (factors uniform in [1 - x, 1 + x] stay > 0), got {value!r}",
                    quantity,
                    "perturb.random",
                    value=value,
                    valid="a number >= 0 and < 1",
                )
            spreads[quantity] = x
        if any(v != 0.0 for v in spreads.values()):
            random_pert = RandomPerturbation(**spreads, inertia_follows_mass=plant.inertia_follows_mass)
    return plant, random_pert
