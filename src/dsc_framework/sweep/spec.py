"""The sweep file: :func:`load_sweep` reads and validates it (errors with
file and line) and builds the run list (format: the :mod:`dsc_framework.sweep`
docstring)."""

from __future__ import annotations

import hashlib
import itertools
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Scenario
from ..config.sections import PLANT_FACTORS
from ..config.tomlpos import parse
from ..control import BUILTIN, CONTROLLERS, resolve_controller
from ..errors import ConfigError, InputError
from ..names import check_name
from ..physics.disturbance import DISTURBANCES
from ..physics.perturb import Perturbation, combine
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

    # [sweep]
    sw = raw.get("sweep", {})
    rd.keys(sw, SWEEP_KEYS, "sweep")
    name = rd.string(sw.get("name", path.stem), "name", "sweep")
    try:  # the default output folder is results/NAME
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
    master_seed = rd.integer(sw.get("seed", 0), "seed", "sweep")
    results = rd.string(sw.get("results", "results.csv"), "results", "sweep")
    try:
        check_name(results, "results file name", "[sweep] results")
        check_results_name(results)
    except (InputError, ConfigError) as e:
        raise rd.fail(getattr(e, "message", str(e)), "results", "sweep", value=results) from None

    base, prepared = read_base(rd, path, raw.get("base", {}))
    urdf_text = prepared.urdf_text

    # [grid] and [random]
    grid = raw.get("grid", {})
    rnd = raw.get("random", {})
    rd.keys(grid, GRID_KEYS, "grid", RENAMED_AXES)
    rd.keys(rnd, RANDOM_KEYS, "random", RENAMED_AXES)
    both = sorted((set(grid) & set(rnd)) - {"gains"})
    if both:
        raise rd.fail(f"axis {both[0]!r} is in both [grid] and [random]; keep it in one", both[0], "random")
    if rnd and samples == 0:
        raise rd.fail(
            "[random] axes need samples >= 1 in [sweep]",
            "samples" if "samples" in sw else None,
            "sweep" if "samples" in sw else "random",
        )

    known = list(dict.fromkeys([*CONTROLLERS, *base.controllers.settings]))
    controllers = rd.values(grid.get("controller", list(base.controllers.run)), "controller", "grid")
    for c in controllers:
        if c not in known:
            raise rd.fail(
                f"unknown controller {c!r}; valid controllers: {known}", "controller", "grid", value=c, valid=known
            )
    kinds = rd.values(grid.get("disturbance_kind", [base.disturbance.kind]), "disturbance_kind", "grid")
    for k in kinds:
        if k not in DISTURBANCES:
            raise rd.fail(
                f"unknown disturbance kind {k!r}; valid kinds: {list(DISTURBANCES)}",
                "disturbance_kind",
                "grid",
                value=k,
                valid=list(DISTURBANCES),
            )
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

    # [perturb], on top of the base scenario's [plant]
    plant, random_pert = read_perturb(rd, raw.get("perturb", {}), urdf_text)
    follows = plant.inertia_follows_mass
    try:
        explicit = combine(urdf_text, base.plant.perturbation(), plant.perturbation())
    except InputError as e:
        raise rd.fail(f"[perturb] {e}", "inertia_follows_mass", "perturb") from None
    load_factors = {
        "load_mass_factor": base.plant.load_mass_factor * plant.load_mass_factor,
        "load_mu_factor": base.plant.load_mu_factor * plant.load_mu_factor,
    }
    if prepared.grasp is None and any(f != 1.0 for f in load_factors.values()):
        raise rd.fail("load factors: the base scenario carries no load", "load_mass_factor", "perturb")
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
    if total > MAX_RUNS:
        raise rd.fail(
            f"the sweep has {total} runs; the limit is {MAX_RUNS}",
            "samples" if samples else None,
            "sweep" if samples else "grid",
        )
    base_key = _base_settings(base, urdf_text)
    classes = {c: _class_identity(base, c) for c in controllers}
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
                    **base.controllers.spec(ctrl)[1],
                    **dict(zip(names, gain_values, strict=True)),
                    **drawn_gains.get(ctrl, {}),
                }
                for kind, grid_seed, point in itertools.product(
                    kinds, seeds, itertools.product(*(grid_values[a] for a in axes))
                ):
                    values = {**dict(zip(axes, point, strict=True)), **drawn}
                    load = {a: values[a] * f for a, f in load_factors.items()}
                    if draw is None:
                        seed = master_seed if grid_seed is None else grid_seed
                    else:
                        seed = _derived_seed(master_seed, draw, 1, *(() if grid_seed is None else (grid_seed,)))
                    parts = [explicit]
                    if random_pert is not None:
                        parts.append(random_pert.sample(urdf_text, seed))
                    common = {a: {"*": values[a]} for a in PLANT_FACTORS if values[a] != 1.0}
                    if common:
                        parts.append(Perturbation(**common, inertia_follows_mass=follows))
                    pert = combine(urdf_text, *parts)
                    dist = scale_disturbance(base.disturbance.as_dict(), kind, values["disturbance_scale"], seed)
                    settings = {
                        "base": base_key,
                        "controller": ctrl,
                        "class": classes[ctrl],
                        "gains": gains,
                        "disturbance": dist,
                        **{a: values[a] for a in NUMERIC_AXES},
                        **load,
                        "seed": seed,
                        "plant": pert.to_dict(),
                    }
                    rid = run_id_of(settings)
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
        identity={"base": base_key, "controllers": classes},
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
