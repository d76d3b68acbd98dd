"""The sweep file: :func:`load_sweep` reads and validates it (errors with
file and line) and builds the run list (format: the :mod:`dsc_framework.sweep`
docstring)."""

from __future__ import annotations

import hashlib
import itertools
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

from ..config.scenario import Scenario
from ..control import CONTROLLERS
from ..errors import ConfigError
from ..physics.disturbance import DISTURBANCES
from ..physics.perturb import Perturbation, combine
from .executors import check_executor
from .reader import _line_of, _Reader
from .runs import RunSpec, Sweep, _run_id
from .sections import (
    _check_controllers,
    _check_disturbances,
    _read_base,
    _read_gains,
    _read_perturb,
    _scale_disturbance,
)

__all__ = ["load_sweep"]

_NUMERIC_AXES = (
    "disturbance_scale",
    "load_mass",
    "load_mu",
    "link_mass",
    "link_com",
    "link_inertia",
    "joint_damping",
)
_GRID_KEYS = ("controller", "disturbance_kind", "seed", "gains", *_NUMERIC_AXES)
_RANDOM_KEYS = ("gains", *_NUMERIC_AXES)
_SWEEP_KEYS = ("name", "executor", "workers", "scheduler", "samples", "seed", "results")
_SECTIONS = ("sweep", "base", "grid", "random", "perturb")
#: The link_* / joint_damping axes as Perturbation quantities.
_AXIS_QUANTITY = {"link_mass": "mass", "link_com": "com", "link_inertia": "inertia", "joint_damping": "damping"}
_MAX_RUNS = 1_000_000


def _axis_low(axis: str) -> tuple[float, bool]:
    """Lower bound of a numeric axis and whether it is strict: scales >= 0, factors > 0."""
    return (0.0, False) if axis == "disturbance_scale" else (0.0, True)


def _derived_seed(*entropy: int) -> int:
    """A 32-bit seed derived from non-negative integers (numpy's SeedSequence)."""
    return int(np.random.SeedSequence(list(entropy)).generate_state(1)[0])


def load_sweep(path: str | os.PathLike[str]) -> Sweep:
    """Read and validate a sweep file (format: the :mod:`dsc_framework.sweep` docstring).

    Every setting is checked before anything runs: types, names (controllers,
    gains, disturbance kinds, links and joints), finite numbers, gains > 0
    (by building each controller), scales >= 0, factors > 0; the base scenario
    is prepared once (its URDF, frames and references). Errors are
    :class:`ConfigError` with the file and line.
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise ConfigError("sweep file not found", src)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"line (\d+)", str(e))
        raise ConfigError(f"malformed TOML: {e}", src, int(m.group(1)) if m else None) from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"not a UTF-8 text file: {e}", src) from None
    rd = _Reader(src)
    for section, value in raw.items():
        if section not in _SECTIONS:
            msg = f"unknown section {section!r}; valid sections: {list(_SECTIONS)}"
            raise ConfigError(msg, src, _line_of(src, None, section) or _line_of(src, section, None))
        rd.table(value, f"[{section}]", section, None)

    # [sweep]
    sw = raw.get("sweep", {})
    rd.keys(sw, _SWEEP_KEYS, "sweep")
    name = rd.string(sw.get("name", path.stem), "sweep name", "name", "sweep")
    executor = check_executor(sw.get("executor", "local"), rd)
    workers = rd.integer(sw.get("workers", 0), "workers", "workers", "sweep")
    scheduler = rd.string(sw.get("scheduler", ""), "scheduler address", "scheduler", "sweep")
    if scheduler and executor != "dask":
        raise rd.fail(f"scheduler applies to the 'dask' executor only, not to {executor!r}", "scheduler", "sweep")
    samples = rd.integer(sw.get("samples", 0), "samples", "samples", "sweep")
    master_seed = rd.integer(sw.get("seed", 0), "seed", "seed", "sweep")
    results = rd.string(sw.get("results", "results.csv"), "results file name", "results", "sweep")
    if not results or Path(results).is_absolute() or ".." in Path(results).parts:
        raise rd.fail(f"results must be a file name inside the output folder, got {results!r}", "results", "sweep")

    base, prepared = _read_base(rd, path, raw.get("base", {}))
    nv = prepared.model.nv
    urdf_text = prepared.urdf_text

    # [grid] and [random]
    grid = raw.get("grid", {})
    rnd = raw.get("random", {})
    rd.keys(grid, _GRID_KEYS, "grid")
    rd.keys(rnd, _RANDOM_KEYS, "random")
    both = sorted((set(grid) & set(rnd)) - {"gains"})
    if both:
        raise rd.fail(f"axis {both[0]!r} is in both [grid] and [random]; keep it in one", both[0], "random")
    if rnd and samples == 0:
        raise rd.fail(
            "[random] axes need samples >= 1 in [sweep]",
            "samples" if "samples" in sw else None,
            "sweep" if "samples" in sw else "random",
        )

    controllers = [
        rd.string(c, "controller", "controller", "grid")
        for c in rd.values(grid.get("controller", list(base.controllers)), "controller", "controller", "grid")
    ]
    for c in controllers:
        if c not in CONTROLLERS:
            raise rd.fail(f"unknown controller {c!r}; valid controllers: {list(CONTROLLERS)}", "controller", "grid")
    base_kind = str(base.disturbance["kind"])
    kinds = [
        rd.string(k, "disturbance kind", "disturbance_kind", "grid")
        for k in rd.values(grid.get("disturbance_kind", [base_kind]), "disturbance_kind", "disturbance_kind", "grid")
    ]
    for k in kinds:
        if k not in DISTURBANCES:
            raise rd.fail(
                f"unknown disturbance kind {k!r}; valid kinds: {list(DISTURBANCES)}", "disturbance_kind", "grid"
            )
    grid_values: dict[str, list[float]] = {}
    random_bounds: dict[str, tuple[float, float]] = {}
    for axis in _NUMERIC_AXES:
        low, strict = _axis_low(axis)
        if axis in grid:
            vals = rd.values(grid[axis], axis, axis, "grid")
            grid_values[axis] = [rd.number(v, axis, axis, "grid", low=low, strict=strict) for v in vals]
        elif axis in rnd:
            random_bounds[axis] = rd.bounds(rnd[axis], axis, axis, "random", low=low, strict=strict)
        else:
            grid_values[axis] = [1.0]
    if getattr(prepared, "grasp", None) is None:
        for axis in ("load_mass", "load_mu"):
            if axis in random_bounds or grid_values[axis] != [1.0]:
                where = "random" if axis in random_bounds else "grid"
                raise rd.fail(f"{axis}: the base scenario carries no load", axis, where)
    seeds: list[int | None] = [None]
    if "seed" in grid:
        seeds = [rd.integer(s, "seed", "seed", "grid") for s in rd.values(grid["seed"], "seed", "seed", "grid")]

    gain_grid, gain_bounds = _read_gains(rd, grid.get("gains", {}), rnd.get("gains", {}), controllers)
    _check_controllers(rd, prepared, base, controllers, gain_grid, gain_bounds)
    _check_disturbances(rd, base.disturbance, kinds, grid_values, random_bounds, nv)

    # [perturb]
    explicit, random_pert = _read_perturb(rd, raw.get("perturb", {}), urdf_text)
    nothing_random = not random_bounds and not gain_bounds and random_pert is None and "noise" not in kinds
    if samples > 0 and nothing_random:
        raise rd.fail(
            f"samples = {samples} but nothing is random: add [random] axes, [perturb.random] spreads or "
            "a 'noise' disturbance, or set samples = 0",
            "samples",
            "sweep",
        )

    # The runs.
    n_grid = sum(math.prod(len(v) for v in gain_grid[c].values()) for c in controllers)
    n_grid *= len(kinds) * len(seeds) * math.prod(len(v) for v in grid_values.values())
    total = n_grid * max(samples, 1)
    if total > _MAX_RUNS:
        raise rd.fail(
            f"the sweep has {total} runs; the limit is {_MAX_RUNS}",
            "samples" if samples else None,
            "sweep" if samples else "grid",
        )
    base_key = _base_settings(base, urdf_text)
    follows = explicit.inertia_follows_mass
    runs: list[RunSpec] = []
    ids: dict[str, int] = {}
    draws: list[int | None] = list(range(samples)) if samples > 0 else [None]
    axes = list(grid_values)
    for draw in draws:
        drawn: dict[str, float] = {}
        drawn_gains: dict[str, dict[str, float]] = {}
        if draw is not None:
            rng = np.random.default_rng([master_seed, draw, 0])
            for axis in sorted(random_bounds):
                lo, hi = random_bounds[axis]
                drawn[axis] = float(rng.uniform(lo, hi))
            for c in sorted(gain_bounds):
                drawn_gains[c] = {g: float(rng.uniform(lo, hi)) for g, (lo, hi) in sorted(gain_bounds[c].items())}
        for ctrl in controllers:
            names = list(gain_grid[ctrl])
            for gain_values in itertools.product(*(gain_grid[ctrl][g] for g in names)):
                gains = {
                    **base.gains.get(ctrl, {}),
                    **dict(zip(names, gain_values, strict=True)),
                    **drawn_gains.get(ctrl, {}),
                }
                for kind, grid_seed, point in itertools.product(
                    kinds, seeds, itertools.product(*(grid_values[a] for a in axes))
                ):
                    values = {**dict(zip(axes, point, strict=True)), **drawn}
                    if draw is None:
                        seed = master_seed if grid_seed is None else grid_seed
                    else:
                        seed = _derived_seed(master_seed, draw, 1, *(() if grid_seed is None else (grid_seed,)))
                    parts = [explicit]
                    if random_pert is not None:
                        parts.append(random_pert.sample(urdf_text, seed))
                    common = {_AXIS_QUANTITY[a]: {"*": values[a]} for a in _AXIS_QUANTITY if values[a] != 1.0}
                    if common:
                        parts.append(Perturbation(**common, inertia_follows_mass=follows))
                    pert = combine(urdf_text, *parts)
                    dist = _scale_disturbance(base.disturbance, kind, values["disturbance_scale"], seed)
                    settings = {
                        "base": base_key,
                        "controller": ctrl,
                        "gains": gains,
                        "disturbance": dist,
                        **{a: values[a] for a in _NUMERIC_AXES},
                        "seed": seed,
                        "plant": pert.to_dict(),
                    }
                    rid = _run_id(settings)
                    if rid in ids:
                        raise rd.fail(f"runs {ids[rid]} and {len(runs)} have the same settings", None, "grid")
                    ids[rid] = len(runs)
                    runs.append(
                        RunSpec(
                            run_id=rid,
                            index=len(runs),
                            controller=ctrl,
                            gains=gains,
                            disturbance=dist,
                            disturbance_scale=values["disturbance_scale"],
                            load_mass=values["load_mass"],
                            load_mu=values["load_mu"],
                            link_mass=values["link_mass"],
                            link_com=values["link_com"],
                            link_inertia=values["link_inertia"],
                            joint_damping=values["joint_damping"],
                            seed=seed,
                            draw=draw,
                            perturbation=pert,
                        )
                    )
    return Sweep(
        name=name,
        source=src,
        base=base,
        runs=tuple(runs),
        executor=executor,
        workers=workers,
        scheduler=scheduler,
        results=results,
    )


def _base_settings(base: Scenario, urdf_text: str) -> dict[str, Any]:
    """What of the base scenario a run's id depends on: its settings and its
    robot's URDF text, not where the files are (paths are left out)."""
    d = base.to_dict()
    for key in ("source", "controllers", "gains", "disturbance", "robot", "arms", "package_dirs"):
        d.pop(key, None)
    d["urdf_sha256"] = hashlib.sha256(urdf_text.encode("utf-8")).hexdigest()
    return d
