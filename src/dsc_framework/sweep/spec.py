"""The sweep file: :func:`load_sweep` reads and validates it (errors with
file and line) and builds the run list (format: the :mod:`dsc_framework.sweep`
docstring).

:func:`load_sweep` runs five stages, each a function of its own:

1. :func:`_read_options`: the ``[sweep]`` table (name, executor, samples, ...);
2. :func:`read_base` (``sections.py``): the ``[base]`` scenario, prepared once;
3. :func:`_read_axes`: the ``[grid]`` and ``[random]`` axes, checked against
   the base (controllers and their gains, disturbance kinds, numeric axes);
4. :func:`_read_plant_layers`: ``[perturb]`` on top of the base's ``[plant]``;
   then :func:`_check_count` (something random when ``samples > 0``, at most
   :data:`MAX_RUNS` runs);
5. :func:`_expand`: the cartesian product, per random draw, as
   :class:`RunSpec` s (:func:`_run_spec` builds one).
"""

from __future__ import annotations

import hashlib
import itertools
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Prepared, Scenario
from ..config.sections import PLANT_FACTORS
from ..config.tomlpos import parse
from ..control import BUILTIN, CONTROLLERS, resolve_controller
from ..errors import ConfigError, InputError
from ..names import check_name
from ..physics.disturbance import DISTURBANCES
from ..physics.perturb import Perturbation, RandomPerturbation, combine
from .executors import check_executor, check_scheduler, check_workers
from .reader import Reader
from .runs import RunSpec, Sweep, run_id_of
from .sections import check_controllers, check_disturbances, read_base, read_gains, read_perturb, scale_disturbance
from .summary import check_results_name

__all__ = ["NUMERIC_AXES", "load_sweep"]

#: The numeric axes of [grid] and [random]: a scale (>= 0), then factors (> 0).
NUMERIC_AXES = ("disturbance_scale", "load_mass_factor", "load_mu_factor", *PLANT_FACTORS)
#: Old axis names, refused with their new names.
RENAMED_AXES = {a.removesuffix("_factor"): a for a in NUMERIC_AXES if a.endswith("_factor")}
GRID_KEYS = ("controller", "disturbance_kind", "seed", "gains", *NUMERIC_AXES)
RANDOM_KEYS = ("gains", *NUMERIC_AXES)
SWEEP_KEYS = ("name", "executor", "workers", "scheduler", "samples", "seed", "results")
SWEEP_SECTIONS = ("sweep", "base", "grid", "random", "perturb")
#: Largest number of runs of one sweep (our choice).
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class _Options:
    """The ``[sweep]`` table."""

    name: str
    executor: str
    workers: int
    scheduler: str
    samples: int
    seed: int
    results: str


@dataclass(frozen=True)
class _Axes:
    """What the ``[grid]`` and ``[random]`` tables vary: every numeric axis has
    grid values (``[1.0]`` when not swept) unless it is random (uniform bounds)."""

    controllers: list[str]
    kinds: list[str]
    seeds: list[int | None]
    grid_values: dict[str, list[float]]
    random_bounds: dict[str, tuple[float, float]]
    gain_grid: dict[str, dict[str, list[float]]]
    gain_bounds: dict[str, dict[str, tuple[float, float]]]


@dataclass(frozen=True)
class _PlantLayers:
    """The plant's perturbation layers: the explicit one (the base's ``[plant]``
    and ``[perturb]`` combined), the random spreads of ``[perturb.random]``, and
    the load's factors."""

    explicit: Perturbation
    random: RandomPerturbation | None
    inertia_follows_mass: bool
    load_factors: dict[str, float]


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
    if not path.exists():
        raise ConfigError("sweep file not found", src)
    if not path.is_file():
        kind = "a folder" if path.is_dir() else "not a regular file (a FIFO, socket or device)"
        raise ConfigError(f"the sweep file is {kind}; give a .toml file", src)
    raw = parse(src)
    rd = Reader(src)
    rd.keys(raw, SWEEP_SECTIONS, "")
    for section, value in raw.items():
        rd.table(value, section, None)

    options = _read_options(rd, raw.get("sweep", {}), path)
    base, prepared = read_base(rd, path, raw.get("base", {}))
    axes = _read_axes(rd, raw, options, base, prepared)
    layers = _read_plant_layers(rd, raw.get("perturb", {}), base, prepared)
    _check_count(rd, raw.get("sweep", {}), options, axes, layers)
    base_key = _base_settings(base, prepared.urdf_text)
    classes = {c: _class_identity(base, c) for c in axes.controllers}
    runs = _expand(rd, options, axes, layers, base, base_key, classes, prepared.urdf_text)
    return Sweep(
        name=options.name,
        source=src,
        base=base,
        runs=tuple(runs),
        executor=options.executor,
        workers=options.workers,
        scheduler=options.scheduler,
        results=options.results,
        identity={"base": base_key, "controllers": classes},
        prepared=prepared,
    )


def _read_options(rd: Reader, sw: dict[str, Any], path: Path) -> _Options:
    """The ``[sweep]`` table: its keys, types, the sweep's name (the default
    output folder is results/NAME) and the results file's name."""
    rd.keys(sw, SWEEP_KEYS, "sweep")
    name = rd.string(sw.get("name", path.stem), "name", "sweep")
    try:
        check_name(name, "sweep name", "[sweep] name" if "name" in sw else "the sweep file's name ([sweep] name)")
    except InputError as e:
        raise rd.fail(e.message, "name" if "name" in sw else None, "sweep", value=name, valid=e.valid) from None
    executor = check_executor(sw.get("executor", "local"), rd)
    workers = check_workers(sw.get("workers", 0), lambda m: rd.fail(m, "workers", "sweep"))
    scheduler = check_scheduler(
        rd.string(sw.get("scheduler", ""), "scheduler", "sweep"), lambda m: rd.fail(m, "scheduler", "sweep")
    )
    if scheduler and executor != "dask":
        raise rd.fail(f"scheduler applies to the 'dask' executor only, not to {executor!r}", "scheduler", "sweep")
    samples = rd.integer(sw.get("samples", 0), "samples", "sweep")
    seed = rd.integer(sw.get("seed", 0), "seed", "sweep")
    results = rd.string(sw.get("results", "results.csv"), "results", "sweep")
    try:
        check_name(results, "results file name", "[sweep] results")
        check_results_name(results)
    except (InputError, ConfigError) as e:
        raise rd.fail(getattr(e, "message", str(e)), "results", "sweep", value=results) from None
    return _Options(
        name=name,
        executor=executor,
        workers=workers,
        scheduler=scheduler,
        samples=samples,
        seed=seed,
        results=results,
    )


def _read_axes(rd: Reader, raw: dict[str, Any], options: _Options, base: Scenario, prepared: Prepared) -> _Axes:
    """The ``[grid]`` and ``[random]`` axes, checked against the base scenario:
    controllers and disturbance kinds by name, numeric axes in range, load
    factors only with a load, every controller built with its gains."""
    grid = raw.get("grid", {})
    rnd = raw.get("random", {})
    rd.keys(grid, GRID_KEYS, "grid", RENAMED_AXES)
    rd.keys(rnd, RANDOM_KEYS, "random", RENAMED_AXES)
    both = sorted((set(grid) & set(rnd)) - {"gains"})
    if both:
        raise rd.fail(f"axis {both[0]!r} is in both [grid] and [random]; keep it in one", both[0], "random")
    if rnd and options.samples == 0:
        sw = raw.get("sweep", {})
        raise rd.fail(
            "[random] axes need samples >= 1 in [sweep]",
            "samples" if "samples" in sw else None,
            "sweep" if "samples" in sw else "random",
        )
    controllers = _read_names(
        rd,
        grid.get("controller", list(base.controllers.run)),
        "controller",
        list(dict.fromkeys([*CONTROLLERS, *base.controllers.settings])),
        "controller",
        "controllers",
    )
    kinds = _read_names(
        rd,
        grid.get("disturbance_kind", [base.disturbance.kind]),
        "disturbance_kind",
        list(DISTURBANCES),
        "disturbance kind",
        "kinds",
    )
    grid_values, random_bounds = _read_numeric_axes(rd, grid, rnd)
    if getattr(prepared, "grasp", None) is None:
        for axis in ("load_mass_factor", "load_mu_factor"):
            if axis in random_bounds or grid_values[axis] != [1.0]:
                where = "random" if axis in random_bounds else "grid"
                raise rd.fail(f"{axis}: the base scenario carries no load", axis, where)
    seeds: list[int | None] = [None]
    if "seed" in grid:
        seeds = [rd.integer(s, "seed", "grid") for s in rd.values(grid["seed"], "seed", "grid")]
    gain_grid, gain_bounds = read_gains(rd, grid.get("gains", {}), rnd.get("gains", {}), controllers)
    check_controllers(rd, prepared, base, controllers, gain_grid, gain_bounds)
    check_disturbances(rd, base.disturbance.as_dict(), kinds, grid_values, random_bounds, prepared.model)
    return _Axes(controllers, kinds, seeds, grid_values, random_bounds, gain_grid, gain_bounds)


def _read_names(rd: Reader, value: Any, key: str, valid: list[str], label: str, what: str) -> list[str]:
    """A ``[grid]`` list of names (controllers, disturbance kinds), each one of ``valid``."""
    names = rd.values(value, key, "grid")
    for name in names:
        if name not in valid:
            raise rd.fail(f"unknown {label} {name!r}; valid {what}: {valid}", key, "grid", value=name, valid=valid)
    return names


def _read_numeric_axes(
    rd: Reader, grid: dict[str, Any], rnd: dict[str, Any]
) -> tuple[dict[str, list[float]], dict[str, tuple[float, float]]]:
    """Every numeric axis: its grid values, or its random bounds; ``[1.0]`` when neither."""
    grid_values: dict[str, list[float]] = {}
    random_bounds: dict[str, tuple[float, float]] = {}
    for axis in NUMERIC_AXES:
        strict = axis != "disturbance_scale"  # scales >= 0, factors > 0
        if axis in grid:
            vals = rd.values(grid[axis], axis, "grid")
            grid_values[axis] = [rd.number(v, ("grid", axis, i), low=0.0, strict=strict) for i, v in enumerate(vals)]
        elif axis in rnd:
            random_bounds[axis] = rd.bounds(rnd[axis], axis, "random", low=0.0, strict=strict)
        else:
            grid_values[axis] = [1.0]
    return grid_values, random_bounds


def _read_plant_layers(rd: Reader, table: dict[str, Any], base: Scenario, prepared: Prepared) -> _PlantLayers:
    """``[perturb]`` on top of the base scenario's ``[plant]``: the explicit
    perturbation, the random spreads and the load's factors."""
    plant, random_pert = read_perturb(rd, table, prepared.urdf_text)
    try:
        explicit = combine(prepared.urdf_text, base.plant.perturbation(), plant.perturbation())
    except InputError as e:
        raise rd.fail(f"[perturb] {e}", "inertia_follows_mass", "perturb") from None
    load_factors = {
        "load_mass_factor": base.plant.load_mass_factor * plant.load_mass_factor,
        "load_mu_factor": base.plant.load_mu_factor * plant.load_mu_factor,
    }
    if prepared.grasp is None and any(f != 1.0 for f in load_factors.values()):
        raise rd.fail("load factors: the base scenario carries no load", "load_mass_factor", "perturb")
    return _PlantLayers(explicit, random_pert, plant.inertia_follows_mass, load_factors)


def _check_count(rd: Reader, sw: dict[str, Any], options: _Options, axes: _Axes, layers: _PlantLayers) -> None:
    """``samples > 0`` needs something random; the sweep has at most :data:`MAX_RUNS` runs."""
    samples = options.samples
    nothing_random = not axes.random_bounds and not axes.gain_bounds and layers.random is None
    if samples > 0 and nothing_random and "noise" not in axes.kinds:
        raise rd.fail(
            f"samples = {samples} but nothing is random: add [random] axes, [perturb.random] spreads or "
            "a 'noise' disturbance, or set samples = 0",
            "samples",
            "sweep",
        )
    n_grid = sum(math.prod(len(v) for v in axes.gain_grid[c].values()) for c in axes.controllers)
    n_grid *= len(axes.kinds) * len(axes.seeds) * math.prod(len(v) for v in axes.grid_values.values())
    total = n_grid * max(samples, 1)
    if total > MAX_RUNS:
        raise rd.fail(
            f"the sweep has {total} runs; the limit is {MAX_RUNS}",
            "samples" if samples else None,
            "sweep" if samples else "grid",
        )


def _expand(
    rd: Reader,
    options: _Options,
    axes: _Axes,
    layers: _PlantLayers,
    base: Scenario,
    base_key: dict[str, Any],
    classes: dict[str, dict[str, str]],
    urdf_text: str,
) -> list[RunSpec]:
    """The runs, in the sweep's order: per random draw (one ``None`` draw when
    ``samples = 0``), per controller, per point of its gain grid, per
    disturbance kind, grid seed and point of the numeric grid. Two runs with the
    same settings are refused. ``base_key`` and ``classes`` (per controller) are
    what of the base scenario and of each controller's class a run's id covers."""
    runs: list[RunSpec] = []
    ids: dict[str, int] = {}
    draws: list[int | None] = list(range(options.samples)) if options.samples > 0 else [None]
    axis_names = list(axes.grid_values)
    for draw in draws:
        drawn, drawn_gains = _draw(options.seed, draw, axes)
        for ctrl in axes.controllers:
            names = list(axes.gain_grid[ctrl])
            for gain_values in itertools.product(*(axes.gain_grid[ctrl][g] for g in names)):
                gains = {
                    **base.controllers.spec(ctrl)[1],
                    **dict(zip(names, gain_values, strict=True)),
                    **drawn_gains.get(ctrl, {}),
                }
                for kind, grid_seed, point in itertools.product(
                    axes.kinds, axes.seeds, itertools.product(*(axes.grid_values[a] for a in axis_names))
                ):
                    values = {**dict(zip(axis_names, point, strict=True)), **drawn}
                    if draw is None:
                        seed = options.seed if grid_seed is None else grid_seed
                    else:
                        seed = _derived_seed(options.seed, draw, 1, *(() if grid_seed is None else (grid_seed,)))
                    identity = {"base": base_key, "class": classes[ctrl]}
                    spec = _run_spec(
                        len(runs), ctrl, gains, kind, values, seed, draw, layers, base, identity, urdf_text
                    )
                    if spec.run_id in ids:
                        raise rd.fail(f"runs {ids[spec.run_id]} and {len(runs)} have the same settings", None, "grid")
                    ids[spec.run_id] = len(runs)
                    runs.append(spec)
    return runs


def _draw(master_seed: int, draw: int | None, axes: _Axes) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
    """One random draw of the ``[random]`` axes and gains (uniform, from the
    stream ``[master_seed, draw, 0]``); empty for the grid-only draw ``None``."""
    drawn: dict[str, float] = {}
    drawn_gains: dict[str, dict[str, float]] = {}
    if draw is not None:
        rng = np.random.default_rng([master_seed, draw, 0])
        for axis in sorted(axes.random_bounds):
            lo, hi = axes.random_bounds[axis]
            drawn[axis] = float(rng.uniform(lo, hi))
        for c in sorted(axes.gain_bounds):
            drawn_gains[c] = {g: float(rng.uniform(lo, hi)) for g, (lo, hi) in sorted(axes.gain_bounds[c].items())}
    return drawn, drawn_gains


def _run_spec(
    index: int,
    ctrl: str,
    gains: dict[str, Any],
    kind: str,
    values: dict[str, float],
    seed: int,
    draw: int | None,
    layers: _PlantLayers,
    base: Scenario,
    identity: dict[str, Any],
    urdf_text: str,
) -> RunSpec:
    """One run: its plant (the explicit layer, a sample of the random spreads,
    the common factors of the numeric axes), its disturbance and its id (of its
    settings and ``identity``: the base scenario's key and the controller's class)."""
    load = {a: values[a] * f for a, f in layers.load_factors.items()}
    parts = [layers.explicit]
    if layers.random is not None:
        parts.append(layers.random.sample(urdf_text, seed))
    common = {a: {"*": values[a]} for a in PLANT_FACTORS if values[a] != 1.0}
    if common:
        parts.append(Perturbation(**common, inertia_follows_mass=layers.inertia_follows_mass))
    pert = combine(urdf_text, *parts)
    dist = scale_disturbance(base.disturbance.as_dict(), kind, values["disturbance_scale"], seed)
    settings = {
        "base": identity["base"],
        "controller": ctrl,
        "class": identity["class"],
        "gains": gains,
        "disturbance": dist,
        **{a: values[a] for a in NUMERIC_AXES},
        **load,
        "seed": seed,
        "plant": pert.to_dict(),
    }
    return RunSpec(
        run_id=run_id_of(settings),
        index=index,
        controller=ctrl,
        gains=gains,
        disturbance=dist,
        disturbance_scale=values["disturbance_scale"],
        load_mass_factor=load["load_mass_factor"],
        load_mu_factor=load["load_mu_factor"],
        link_mass_factor=values["link_mass_factor"],
        link_com_factor=values["link_com_factor"],
        link_inertia_factor=values["link_inertia_factor"],
        joint_damping_factor=values["joint_damping_factor"],
        seed=seed,
        draw=draw,
        perturbation=pert,
    )


def _class_identity(base: Scenario, name: str) -> dict[str, str]:
    """What of controller ``name``'s class a run's id depends on: its spec
    (``class``), and for a class outside the package (a "module:Class" or an
    entry point) the SHA-256 of its module's file, so that an edited
    controller is a new run. The class was built (imported) by the checks."""
    spec, _ = base.controllers.spec(name)
    out = {"class": spec}
    if spec in BUILTIN:
        return out
    folder = str(Path(base.source).resolve().parent) if base.source and ":" in spec else None
    cls = resolve_controller(spec, search_dir=folder)
    source = getattr(sys.modules.get(cls.__module__), "__file__", None)
    if source and Path(source).is_file():
        out["source_sha256"] = hashlib.sha256(Path(source).read_bytes()).hexdigest()
    return out


def _base_settings(base: Scenario, urdf_text: str) -> dict[str, Any]:
    """What of the base scenario a run's id depends on: its settings and its
    robot's URDF text, not where the files are (paths are left out)."""
    d = base.to_dict()
    for key in ("source", "controllers", "disturbance", "plant"):
        d.pop(key)
    for key in ("urdf", "arms", "package_dirs"):
        d["robot"].pop(key)
    d["urdf_sha256"] = hashlib.sha256(urdf_text.encode("utf-8")).hexdigest()
    return d
