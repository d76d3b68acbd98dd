"""Readers and checks of the sweep file's sections: [base], the gains of
[grid] and [random], the controllers and disturbances they build, and [perturb]."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from ..config.scenario import Prepared, Scenario, load_scenario, prepare
from ..control import CONTROLLERS, make_controller
from ..errors import ConfigError, DSCError
from ..model.description import shipped_urdfs
from ..physics.disturbance import make_disturbance
from ..physics.perturb import Perturbation, RandomPerturbation
from .reader import _Reader

#: [base] key -> Scenario attribute.
_BASE_KEYS = {
    "scenario": None,
    "urdf": "robot",
    "path": "path",
    "initial": "initial",
    "duration": "duration",
    "control_rate": "control_rate",
    "substeps": "substeps",
    "plant_load": "plant_load",
    "transient": "transient",
    "safety": "load_safety",
}
_PERTURB_KEYS = ("mass", "com", "inertia", "damping", "inertia_follows_mass", "random")


def _scale_disturbance(base: dict[str, Any], kind: str, scale: float, seed: int) -> dict[str, Any]:
    """The run's disturbance: ``kind`` with its amplitude option times ``scale``
    (see the :mod:`dsc_framework.sweep` docstring); the base's options carry over for its own kind."""
    opts = {k: v for k, v in base.items() if k != "kind"} if kind == base.get("kind") else {}
    if kind == "multisine":
        opts["scale"] = float(opts.get("scale", 1.0)) * scale
    elif kind == "noise":
        opts["rms"] = float(opts.get("rms", 1.0)) * scale
        opts["seed"] = int(seed)
    elif kind in ("step", "pulse"):
        amp = opts.get("amplitude", 1.0)
        opts["amplitude"] = [float(a) * scale for a in amp] if isinstance(amp, list) else float(amp) * scale
    elif kind != "none" and scale != 1.0:
        raise ValueError(f"disturbance_scale does not apply to disturbance kind {kind!r}")
    return {"kind": kind, **opts}


def _read_base(rd: _Reader, path: Path, table: Any) -> tuple[Scenario, Prepared]:
    rd.table(table, "[base]", "base", None)
    rd.keys(table, list(_BASE_KEYS), "base")
    ref = table.get("scenario", "paper")
    ref = rd.string(ref, "base scenario", "scenario", "base")
    if ref == "paper":
        base = Scenario()
    else:
        scn_path = Path(ref) if Path(ref).is_absolute() else path.parent / ref
        if not scn_path.is_file():
            raise rd.fail(
                f'base scenario file not found: {str(scn_path)!r} (use "paper" for the built-in one)',
                "scenario",
                "base",
            )
        base = load_scenario(scn_path)  # its errors name its own file and line
    overrides: dict[str, Any] = {}
    for key, attr in _BASE_KEYS.items():
        if attr is None or key not in table:
            continue
        value = table[key]
        if key == "urdf":
            value = rd.string(value, "urdf", key, "base")
            if value not in shipped_urdfs() and not re.match(r"^[\w-]+:(?!//)", value):  # not a name or NAME:...
                p = Path(value) if Path(value).is_absolute() else path.parent / value
                if not p.is_file():
                    raise rd.fail(
                        f"URDF file not found: {str(p)!r}; shipped URDFs: {list(shipped_urdfs())}", key, "base"
                    )
                value = str(p.resolve())
        overrides[attr] = value
    if overrides:
        try:
            base.with_options(**overrides, source=None)
        except ConfigError as e:
            msg = str(e)
            attr = next((a for a in overrides if msg.startswith(a) or msg.startswith(f"{a}:")), None)
            if attr is None and "robot" in overrides and "robot" in msg:
                attr = "robot"
            bad = next((k for k, a in _BASE_KEYS.items() if a == attr), None)
            raise rd.fail(f"[base] {msg}", bad, "base") from None
        base = base.with_options(**overrides)
    try:
        prepared = prepare(base)
    except ConfigError:
        raise
    except DSCError as e:
        where = "urdf" if "urdf" in table else ("scenario" if "scenario" in table else None)
        raise rd.fail(f"the base scenario cannot be prepared: {e}", where, "base") from None
    return base, prepared


def _read_gains(
    rd: _Reader, grid: Any, rnd: Any, controllers: list[str]
) -> tuple[dict[str, dict[str, list[Any]]], dict[str, dict[str, tuple[float, float]]]]:
    """Gain grids (controller -> gain -> values) and random bounds (controller -> gain -> (lo, hi))."""
    gain_grid: dict[str, dict[str, list[Any]]] = {c: {} for c in controllers}
    gain_bounds: dict[str, dict[str, tuple[float, float]]] = {}
    for where, tables in (("grid", grid), ("random", rnd)):
        rd.table(tables, f"[{where}.gains]", "gains", where)
        for ctrl, gains in tables.items():
            section = f"{where}.gains.{ctrl}"
            if ctrl not in CONTROLLERS:
                raise rd.fail_table(
                    f"gains for unknown controller {ctrl!r}; valid controllers: {list(CONTROLLERS)}",
                    section,
                    f"{where}.gains",
                    ctrl,
                )
            if ctrl not in controllers:
                raise rd.fail_table(
                    f"gains for controller {ctrl!r}, which the sweep does not run (controllers: {controllers})",
                    section,
                    f"{where}.gains",
                    ctrl,
                )
            rd.table(gains, f"[{section}]", ctrl, f"{where}.gains")
            for gain, value in gains.items():
                if where == "grid":
                    if gain in gain_grid[ctrl]:
                        raise rd.fail(f"gain {gain!r} of {ctrl!r} is in both [grid] and [random]", gain, section)
                    gain_grid[ctrl][gain] = rd.values(value, f"gain {gain}", gain, section)
                else:
                    if gain in gain_grid[ctrl]:
                        raise rd.fail(f"gain {gain!r} of {ctrl!r} is in both [grid] and [random]", gain, section)
                    gain_bounds.setdefault(ctrl, {})[gain] = rd.bounds(
                        value, f"gain {gain}", gain, section, low=0.0, strict=True
                    )
    return gain_grid, gain_bounds


def _check_controllers(
    rd: _Reader,
    prepared: Prepared,
    base: Scenario,
    controllers: list[str],
    gain_grid: dict[str, dict[str, list[Any]]],
    gain_bounds: dict[str, dict[str, tuple[float, float]]],
) -> None:
    """Build each controller with every gain value (grid) and bound (random) once."""
    dt = 1.0 / base.control_rate
    for ctrl in controllers:
        nominal = dict(base.gains.get(ctrl, {}))
        trials: list[tuple[str | None, str, Any]] = [(None, "", None)]
        trials += [(g, "grid", v) for g, vals in gain_grid[ctrl].items() for v in vals]
        trials += [(g, "random", v) for g, lh in gain_bounds.get(ctrl, {}).items() for v in lh]
        for gain, where, value in trials:
            gains = nominal if gain is None else {**nominal, gain: value}
            try:
                make_controller(ctrl, prepared.model, dt, **gains)
            except DSCError as e:
                section = f"{where}.gains.{ctrl}" if gain else "grid"
                raise rd.fail(f"controller {ctrl!r}: {e}", gain or "controller", section) from None


def _check_disturbances(
    rd: _Reader,
    base: dict[str, Any],
    kinds: list[str],
    grid_values: dict[str, list[float]],
    random_bounds: dict[str, tuple[float, float]],
    nv: int,
) -> None:
    scales = grid_values.get("disturbance_scale") or list(random_bounds["disturbance_scale"])
    in_grid = "disturbance_scale" in grid_values and grid_values["disturbance_scale"] != [1.0]
    for kind in kinds:
        for scale in (min(scales), max(scales)):
            try:
                dist = _scale_disturbance(base, kind, scale, 0)
                make_disturbance(kind, nv, **{k: v for k, v in dist.items() if k != "kind"})
            except (DSCError, ValueError) as e:
                key = "disturbance_scale" if (in_grid or "disturbance_scale" in random_bounds) else "disturbance_kind"
                section = "random" if "disturbance_scale" in random_bounds else "grid"
                raise rd.fail(f"disturbance {kind!r} with scale {scale:g}: {e}", key, section) from None


def _read_perturb(rd: _Reader, table: Any, urdf_text: str) -> tuple[Perturbation, RandomPerturbation | None]:
    rd.table(table, "[perturb]", "perturb", None)
    rd.keys(table, _PERTURB_KEYS, "perturb")
    follows = table.get("inertia_follows_mass", True)
    if not isinstance(follows, bool):
        raise rd.fail(f"inertia_follows_mass must be true or false, got {follows!r}", "inertia_follows_mass", "perturb")
    factors: dict[str, dict[str, float]] = {}
    for quantity in ("mass", "com", "inertia", "damping"):
        t = rd.table(table.get(quantity, {}), f"perturb {quantity}", quantity, "perturb")
        for name, value in t.items():
            rd.number(value, f"{quantity} factor of {name!r}", quantity, "perturb", low=0.0, strict=True)
        factors[quantity] = t
        try:
            one: dict[str, Any] = {quantity: t}
            Perturbation(**one).resolve(urdf_text)
        except DSCError as e:
            raise rd.fail(f"[perturb] {quantity}: {e}", quantity, "perturb") from None
    explicit = Perturbation(**factors, inertia_follows_mass=follows)
    random_pert = None
    if "random" in table:
        r = rd.table(table["random"], "[perturb.random]", "random", "perturb")
        rd.keys(r, ("mass", "com", "inertia", "damping"), "perturb.random")
        spreads = {}
        for quantity, value in r.items():
            x = rd.number(value, f"random {quantity} spread", quantity, "perturb.random", low=0.0)
            if x >= 1.0:
                raise rd.fail(
                    f"random {quantity} spread must be < 1 (factors uniform in [1 - x, 1 + x] stay > 0), got {value!r}",
                    quantity,
                    "perturb.random",
                )
            spreads[quantity] = x
        random_pert = RandomPerturbation(**spreads, inertia_follows_mass=follows)
        if all(v == 0.0 for v in spreads.values()):
            random_pert = None
    return explicit, random_pert
