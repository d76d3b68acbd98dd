r"""Sweeps: many runs of one scenario, in parallel, recorded as they finish.

``dsc-sim sweep FILE.toml`` reads a sweep file, validates every setting
before any run, runs the runs through an executor and appends each finished
run's settings and metrics to a CSV results file; then it writes summary
tables and plots beside it. ``docs/sweeps.md`` is the user's guide; this
docstring is the reference.

Sweep file format
-----------------
Every section and key is optional; unknown ones are errors. Paths are
relative to the sweep file.

.. code-block:: toml

    [sweep]
    name = "my_sweep"        # default: the file's stem
    executor = "local"       # "local" (processes on this machine) or "dask"
    workers = 0              # processes / LocalCluster workers; 0 = every core
    scheduler = "tcp://host:8786"   # dask only: an existing scheduler (default: a LocalCluster)
    samples = 50             # random draws (0, default: none, the grid only)
    seed = 1                 # master seed of the random draws (default 0)
    results = "results.csv"  # results file name inside the output folder

    [base]                   # the scenario every run starts from
    scenario = "paper"       # "paper" (the built-in one, default) or a scenario TOML file
    urdf = "robot.urdf"      # overrides of the base scenario: urdf, path, initial,
    duration = 4.0           #   duration [s], control_rate [Hz], substeps,
                             #   plant_load, transient [s], safety

    [grid]                   # axes of a cartesian product: each a list of values
    controller = ["dsc", "smc"]      # default: the base scenario's controllers
    disturbance_kind = ["multisine"] # default: the base scenario's kind
    disturbance_scale = [0.0, 1.0]   # >= 0, multiplies the base disturbance's amplitude
    load_mass = [1.0, 1.2]           # factors (> 0) on the plant's load mass ...
    load_mu = [1.0]                  # ... and friction coefficient
    link_mass = [1.0, 1.2]           # factors on every link's mass, com, inertia and
    link_com = [1.0]                 #   every joint's damping in the plant (on top of
    link_inertia = [1.0]             #   [perturb])
    joint_damping = [1.0]
    seed = [0, 1, 2]                 # replicate seeds (integers >= 0)
    [grid.gains.dsc]                 # gain values per controller (each > 0)
    c1 = [25.0, 50.0, 100.0]

    [random]                 # uniform draws in [lo, hi], one set per sample
    disturbance_scale = [0.0, 2.0]   # the numeric axes of [grid], each as [lo, hi]
    load_mass = [0.8, 1.2]
    [random.gains.smc]
    k = [10.0, 40.0]

    [perturb]                # the plant's model mismatch, in every run
    mass = { "*" = 1.0, arm1_link2 = 1.1 }   # link -> factor ("*": every link)
    com = {}                 # link -> factor on the centre-of-mass position
    inertia = {}             # link -> factor on the inertia tensor
    damping = {}             # joint -> factor on the viscous friction
    inertia_follows_mass = true
    [perturb.random]         # per-link (per-joint) factors uniform in [1 - x, 1 + x],
    mass = 0.2               #   drawn from the run's seed
    damping = 0.0

Runs
----
The runs are the grid's cartesian product (controllers carry their own gain
grids), times ``samples`` random draws when ``samples > 0``. Each draw sets
every ``[random]`` axis for every grid point, so all controllers meet the
same draws (common random numbers: a paired comparison; our choice). The
order is draw by draw, the grid inside. A run's **seed** is the grid's
``seed`` (default: ``sweep.seed``) without draws; with draws it is derived
from ``(sweep.seed, draw, grid seed)``. It seeds ``[perturb.random]`` and a
``"noise"`` disturbance (our choice). The plant's model is the product of
``[perturb]``, the run's ``[perturb.random]`` draw and the ``link_*`` /
``joint_damping`` factors (:func:`dsc_framework.perturb.combine`); the
controller always keeps the nominal model and load.

``disturbance_scale`` multiplies the kind's amplitude option (our choice):
``multisine`` scale, ``noise`` rms, ``step`` / ``pulse`` amplitude; ``none``
ignores it. Options of the base scenario's disturbance carry over when the
kind is the base's.

A run's **id** is a stable hash (SHA-256, 16 hex digits) of its settings: the
base scenario (and its URDF's text), controller, gains, disturbance, load
factors, seed and the plant's perturbation factors.

Results file
------------
One CSV line per finished run (columns :data:`COLUMNS`), written and
flushed and fsynced by the parent process alone, one line at a time, as the
run finishes. ``--resume`` skips the run ids already recorded (failed ones
too: a run is deterministic). At start a trailing partial line (a crash in
the middle of a write) is dropped by rewriting the file atomically without
it. A run that diverges or raises a :class:`DSCError` is recorded with status
``failed`` and its message; an unexpected exception in a run as ``error``; the
sweep goes on. Ctrl-C stops submitting, records the runs still running when
they finish (a second Ctrl-C abandons them) and reports how to resume.

Summaries (:func:`write_summary`): ``summary.csv`` and ``summary.md`` (per
controller and varied gains, and per disturbance scale when it is a grid axis
of at most 12 values),
``tip_error_vs_disturbance.png``, ``torque_tv_vs_disturbance.png`` and
``friction_use.png`` in the output folder.
"""

from __future__ import annotations

import csv
import hashlib
import importlib.util
import io
import itertools
import json
import math
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor
from concurrent.futures import wait as _futures_wait
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import tomllib

from .control import CONTROLLERS, make_controller
from .description import shipped_urdfs
from .disturbance import DISTURBANCES, make_disturbance
from .errors import ConfigError, DSCError
from .fileio import atomic_path, atomic_write_text
from .metrics import summary as metrics_summary
from .perturb import Perturbation, RandomPerturbation, combine, perturb_load, perturbed_model
from .scenario import Prepared, Scenario, load_scenario, prepare, run

__all__ = [
    "COLUMNS",
    "EXECUTORS",
    "RunSpec",
    "Sweep",
    "SweepError",
    "SweepProgress",
    "SweepReport",
    "execute_run",
    "format_table",
    "load_sweep",
    "read_results",
    "run_sweep",
    "summarize",
    "write_summary",
]


class SweepError(DSCError, RuntimeError):
    """A sweep cannot go on (a worker died, the results file is not this sweep's ...)."""


# ---------------------------------------------------------------------- the results' columns
#: Settings columns of the results file.
SETTING_COLUMNS = (
    "run_id",
    "status",
    "message",
    "controller",
    "gains",
    "disturbance_kind",
    "disturbance_scale",
    "disturbance",
    "load_mass",
    "load_mu",
    "link_mass",
    "link_com",
    "link_inertia",
    "joint_damping",
    "seed",
    "draw",
    "plant_factors",
)
#: Metric columns: whole run unless "steady_" (after the scenario's transient window).
#: Per-joint figures are reduced: max over joints, except the torque total variation (summed).
METRIC_COLUMNS = (
    "max_joint_error_rad",
    "rms_joint_error_rad",
    "max_tip_error_m",
    "peak_torque_Nm",
    "torque_tv_Nm",
    "control_energy",
    "max_friction_use",
    "slip_ticks",
    "steady_max_tip_error_m",
    "steady_rms_joint_error_rad",
    "steady_torque_tv_Nm",
    "diverged_at_s",
    "wall_time_s",
)
COLUMNS = SETTING_COLUMNS + METRIC_COLUMNS
#: Run statuses: finished, diverged or rejected (DSCError), unexpected exception.
STATUSES = ("ok", "failed", "error")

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
_SECTIONS = ("sweep", "base", "grid", "random", "perturb")
#: The link_* / joint_damping axes as Perturbation quantities.
_AXIS_QUANTITY = {"link_mass": "mass", "link_com": "com", "link_inertia": "inertia", "joint_damping": "damping"}
_MAX_RUNS = 1_000_000


# ---------------------------------------------------------------------- locating settings in the file
def _line_of(source: str | None, key: str | None, section: str | None) -> int | None:
    """1-based line of ``key =`` in ``[section]`` of a TOML file (or in a
    sub-table of it, or as a dotted key); the section's header line when the
    key is not found; None without a file."""
    if not source:
        return None
    try:
        lines = Path(source).read_text(encoding="utf-8").splitlines()
    except OSError:
        return None
    header_re = re.compile(r"^\s*\[+\s*([^\]]+?)\s*\]+")
    key_re = re.compile(rf"^\s*(?:[\w\"'*-]+\s*\.\s*)*[\"']?{re.escape(key)}[\"']?\s*=") if key is not None else None
    current = ""
    header = None
    nested = None
    for i, line in enumerate(lines, start=1):
        m = header_re.match(line)
        if m:
            current = m.group(1).replace('"', "").replace(" ", "")
            if section is not None and current == section and header is None:
                header = i
            continue
        if key_re is None or not key_re.match(line):
            continue
        if section is None or current == section:
            return i
        if nested is None and current.startswith(section + "."):
            nested = i
    return nested or header


# ---------------------------------------------------------------------- one run's settings
@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: everything that differs from the base scenario.

    Attributes:
        run_id: stable hash of the settings (16 hex digits).
        index: position in the sweep's order.
        controller: registry name.
        gains: the controller's gains (the base scenario's, updated by the sweep).
        disturbance: the disturbance's kind and options, as in ``Scenario.disturbance``.
        disturbance_scale: factor on the base disturbance's amplitude (>= 0).
        load_mass, load_mu: factors on the plant's load mass and friction coefficient.
        link_mass, link_com, link_inertia, joint_damping: common factors on every link / joint.
        seed: the run's seed.
        draw: the random draw's index (None for a grid-only sweep).
        perturbation: the plant's resolved perturbation (names explicit, factors != 1).
    """

    run_id: str
    index: int
    controller: str
    gains: dict[str, Any]
    disturbance: dict[str, Any]
    disturbance_scale: float
    load_mass: float
    load_mu: float
    link_mass: float
    link_com: float
    link_inertia: float
    joint_damping: float
    seed: int
    draw: int | None
    perturbation: Perturbation

    def settings_row(self) -> dict[str, str]:
        """The settings columns of the results file (text)."""
        return {
            "run_id": self.run_id,
            "controller": self.controller,
            "gains": _json(self.gains),
            "disturbance_kind": str(self.disturbance["kind"]),
            "disturbance_scale": repr(float(self.disturbance_scale)),
            "disturbance": _json(self.disturbance),
            "load_mass": repr(float(self.load_mass)),
            "load_mu": repr(float(self.load_mu)),
            "link_mass": repr(float(self.link_mass)),
            "link_com": repr(float(self.link_com)),
            "link_inertia": repr(float(self.link_inertia)),
            "joint_damping": repr(float(self.joint_damping)),
            "seed": str(self.seed),
            "draw": "" if self.draw is None else str(self.draw),
            "plant_factors": _json({k: v for k, v in self.perturbation.to_dict().items() if v}),
        }


def _json(x: Any) -> str:
    """Canonical compact JSON (sorted keys; floats as Python's exact repr)."""
    return json.dumps(x, sort_keys=True, separators=(",", ":"), default=_plain)


def _plain(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, tuple):
        return list(x)
    raise TypeError(f"not JSON: {x!r}")


def _run_id(settings: dict[str, Any]) -> str:
    return hashlib.sha256(_json(settings).encode("utf-8")).hexdigest()[:16]


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: the base scenario, the runs and how to execute them.

    Attributes:
        name: the sweep's name (default: the file's stem).
        source: the sweep file, if any.
        base: the base scenario (with the sweep's overrides).
        runs: every run, in order.
        executor: executor name (see :data:`EXECUTORS`).
        workers: processes or workers (0 = every core).
        scheduler: dask scheduler address ("" = a LocalCluster).
        results: results file name inside the output folder.
    """

    name: str
    source: str | None
    base: Scenario
    runs: tuple[RunSpec, ...]
    executor: str = "local"
    workers: int = 0
    scheduler: str = ""
    results: str = "results.csv"

    def run_ids(self) -> list[str]:
        return [r.run_id for r in self.runs]


# ---------------------------------------------------------------------- reading and validating a sweep file
class _Reader:
    """Type checks with errors that name the file, line and setting."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, message: str, key: str | None = None, section: str | None = None) -> ConfigError:
        line = _line_of(self.source, key, section)
        while line is None and section:  # an inline table: the line of its key in the parent
            section, _, leaf = section.rpartition(".")
            line = _line_of(self.source, leaf, section or None)
        return ConfigError(message, self.source, line)

    def fail_table(self, message: str, table: str, parent: str | None, key: str) -> ConfigError:
        """An error about a whole table: its ``[header]`` line, else its ``key =`` line in ``parent``."""
        line = _line_of(self.source, None, table) or _line_of(self.source, key, parent)
        return ConfigError(message, self.source, line)

    def table(self, value: Any, name: str, key: str | None, section: str | None) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(f"{name} must be a table, got {value!r}", key, section)
        return value

    def keys(self, table: dict[str, Any], valid: Sequence[str], section: str) -> None:
        for key in table:
            if key not in valid:
                raise self.fail(f"unknown key {key!r} in [{section}]; valid keys: {sorted(valid)}", key, section)

    def number(
        self, value: Any, what: str, key: str, section: str, *, low: float | None = None, strict: bool = False
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(f"{what} must be a number, got {value!r}", key, section)
        x = float(value)
        if not math.isfinite(x):
            raise self.fail(f"{what} must be a finite number, got {value!r}", key, section)
        if low is not None and (x <= low if strict else x < low):
            raise self.fail(f"{what} must be {'>' if strict else '>='} {low:g}, got {value!r}", key, section)
        return x

    def integer(self, value: Any, what: str, key: str, section: str, low: int = 0) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(f"{what} must be an integer, got {value!r}", key, section)
        if value < low:
            raise self.fail(f"{what} must be >= {low}, got {value!r}", key, section)
        return value

    def string(self, value: Any, what: str, key: str, section: str) -> str:
        if not isinstance(value, str):
            raise self.fail(f"{what} must be a string, got {value!r}", key, section)
        return value

    def values(self, value: Any, what: str, key: str, section: str) -> list[Any]:
        if not isinstance(value, list) or not value:
            raise self.fail(f"{what} must be a non-empty list of values, got {value!r}", key, section)
        seen = set()
        for v in value:
            r = _json(v)
            if r in seen:
                raise self.fail(f"{what} lists {v!r} twice", key, section)
            seen.add(r)
        return value

    def bounds(self, value: Any, what: str, key: str, section: str, *, low: float, strict: bool) -> tuple[float, float]:
        if not isinstance(value, list) or len(value) != 2:
            raise self.fail(f"{what} must be [lo, hi] (uniform draws), got {value!r}", key, section)
        lo, hi = (self.number(v, what, key, section, low=low, strict=strict) for v in value)
        if lo > hi:
            raise self.fail(f"{what} must be [lo, hi] with lo <= hi, got {value!r}", key, section)
        return lo, hi


def _axis_low(axis: str) -> tuple[float, bool]:
    """Lower bound of a numeric axis and whether it is strict: scales >= 0, factors > 0."""
    return (0.0, False) if axis == "disturbance_scale" else (0.0, True)


def _install_hint(name: str) -> str:
    if name == "dask":
        return "install it with: pip install 'dsc_framework[sweep]' (or: pip install 'dask[distributed]')"
    return ""


def _executor_available(name: str) -> str | None:
    """None if the executor can run here, else the reason (with how to install)."""
    if name == "dask" and importlib.util.find_spec("distributed") is None:
        return f"the 'dask' executor needs dask.distributed, which is not installed; {_install_hint('dask')}"
    return None


def _check_executor(name: Any, reader: _Reader | None) -> str:
    def fail(msg: str) -> ConfigError:
        return reader.fail(msg, "executor", "sweep") if reader else ConfigError(msg)

    if not isinstance(name, str) or name not in EXECUTORS:
        raise fail(
            f"unknown executor {name!r}; available executors: {list(EXECUTORS)} (for 'dask', {_install_hint('dask')})"
        )
    missing = _executor_available(name)
    if missing:
        raise fail(missing)
    return name


def _scale_disturbance(base: dict[str, Any], kind: str, scale: float, seed: int) -> dict[str, Any]:
    """The run's disturbance: ``kind`` with its amplitude option times ``scale``
    (see the module docstring); the base's options carry over for its own kind."""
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


def _derived_seed(*entropy: int) -> int:
    """A 32-bit seed derived from non-negative integers (numpy's SeedSequence)."""
    return int(np.random.SeedSequence(list(entropy)).generate_state(1)[0])


def load_sweep(path: str | os.PathLike[str]) -> Sweep:
    """Read and validate a sweep file (format: the module docstring).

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
    executor = _check_executor(sw.get("executor", "local"), rd)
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


# ---------------------------------------------------------------------- one run, in a worker
_PREPARED: dict[str, Prepared] = {}


def _prepared(base: Scenario) -> Prepared:
    """The base scenario prepared once per worker process (references tabulated)."""
    key = _json(base.to_dict())
    if key not in _PREPARED:
        _PREPARED.clear()
        _PREPARED[key] = prepare(base)
    return _PREPARED[key]


def _clean(text: str, limit: int = 500) -> str:
    """A message as one CSV field on one line."""
    one = " ".join(str(text).split())
    return one if len(one) <= limit else one[: limit - 3] + "..."


def execute_run(base: Scenario, spec: RunSpec) -> dict[str, str]:
    """Run one sweep run and return its status and metric columns (as text).

    Never raises for a run's own failure: a divergence or :class:`DSCError` is
    status "failed" with the message, any other exception status "error".
    """
    t0 = time.perf_counter()
    row = {"status": "ok", "message": ""}
    try:
        prepared = _prepared(base)
        ctrl = spec.controller
        scn = prepared.scenario.with_options(
            controllers=(ctrl,), gains={ctrl: dict(spec.gains)}, disturbance=dict(spec.disturbance)
        )
        prep = replace(prepared, scenario=scn)
        plant_model = None
        if not spec.perturbation.is_identity():
            plant_model = perturbed_model(
                prepared.urdf_text, spec.perturbation, gravity=prepared.model.gravity.tolist()
            )
        plant_grasp = None
        if prepared.grasp is not None and (spec.load_mass != 1.0 or spec.load_mu != 1.0):
            plant_grasp = perturb_load(prepared.grasp, mass=spec.load_mass, mu=spec.load_mu)
        result = run(prep, ctrl, plant_model=plant_model, plant_grasp=plant_grasp, on_divergence="return")
        if not result.meta.get("success", True):
            row.update(
                status="failed",
                message=_clean(result.meta.get("message", "diverged")),
                diverged_at_s=repr(float(result.t[-1])),
            )
        else:
            m = metrics_summary(result, scn.transient)
            steady = m["after_transient"]
            row.update(
                {
                    "max_joint_error_rad": repr(max(m["max_joint_error_rad"])),
                    "rms_joint_error_rad": repr(max(m["rms_joint_error_rad"])),
                    "max_tip_error_m": repr(m["max_tip_error_m"]),
                    "peak_torque_Nm": repr(max(m["peak_torque_Nm"])),
                    "torque_tv_Nm": repr(float(sum(m["torque_total_variation_Nm"]))),
                    "control_energy": repr(m["control_energy"]),
                    "max_friction_use": repr(m["max_friction_use"]),
                    "slip_ticks": str(m["slip_ticks"]),
                    "steady_max_tip_error_m": repr(steady["max_tip_error_m"]),
                    "steady_rms_joint_error_rad": repr(max(steady["rms_joint_error_rad"])),
                    "steady_torque_tv_Nm": repr(float(sum(steady["torque_total_variation_Nm"]))),
                }
            )
    except DSCError as e:
        row.update(status="failed", message=_clean(f"{type(e).__name__}: {e}"))
    except Exception as e:  # a bug, not the run's physics: recorded, the sweep goes on
        row.update(status="error", message=_clean(f"{type(e).__name__}: {e}"))
    row["wall_time_s"] = repr(time.perf_counter() - t0)
    return row


# ---------------------------------------------------------------------- the results file
def _csv_line(values: Sequence[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()


def _parse_line(line: str) -> list[str] | None:
    try:
        rows = list(csv.reader([line]))
    except csv.Error:
        return None
    return rows[0] if len(rows) == 1 else None


_RUN_ID_RE = re.compile(r"^[0-9a-f]{16}$")


def _valid_row(fields: list[str] | None) -> bool:
    return (
        fields is not None
        and len(fields) == len(COLUMNS)
        and bool(_RUN_ID_RE.match(fields[0]))
        and fields[1] in STATUSES
    )


def _recover(path: Path) -> tuple[list[dict[str, str]], int]:
    """Read a results file, dropping a trailing partial line (a crash in the
    middle of a write) by rewriting the file atomically without it.

    Returns the recorded rows and how many trailing lines were dropped.
    Raises :class:`SweepError` for a header that is not :data:`COLUMNS` or a
    corrupt line before the last one.
    """
    data = path.read_bytes()
    complete, sep, tail = data.rpartition(b"\n")
    kept = complete + sep
    dropped = 1 if tail else 0
    lines = kept.decode("utf-8", errors="replace").split("\n")[:-1] if kept else []
    if lines and _parse_line(lines[0]) != list(COLUMNS):
        raise SweepError(f"{path}: its header is not this version's results header; use another --out")
    rows: list[dict[str, str]] = []
    body = lines[1:]
    for i, line in enumerate(body):
        fields = _parse_line(line)
        if not _valid_row(fields):
            if i == len(body) - 1:  # the last line: a torn write whose newline reached the disk
                dropped += 1
                body = body[:-1]
                break
            raise SweepError(
                f"{path}, line {i + 2}: corrupt row (not {len(COLUMNS)} fields of a run); "
                "repair or delete that line, then --resume"
            )
        assert fields is not None
        rows.append(dict(zip(COLUMNS, fields, strict=True)))
    if dropped or not lines:
        text = _csv_line(COLUMNS) + "".join(line + "\n" for line in body)
        with atomic_path(path) as tmp:
            with open(tmp, "w", encoding="utf-8", newline="") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
        _fsync_dir(path.parent)
    return rows, dropped


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - not on every platform
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


class _ResultsWriter:
    """Appends one line at a time: a single write, then fsync."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd = os.open(path, os.O_WRONLY | os.O_APPEND)

    def append(self, row: dict[str, str]) -> None:
        data = _csv_line([_clean(row.get(c, ""), 10_000) for c in COLUMNS]).encode("utf-8")
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        os.fsync(self._fd)

    def close(self) -> None:
        os.close(self._fd)


def read_results(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """The rows of a results file (a trailing partial line is ignored, not removed)."""
    data = Path(path).read_bytes()
    lines = data.decode("utf-8", errors="replace").split("\n")
    if not data.endswith(b"\n"):
        lines = lines[:-1]
    rows = []
    for line in lines[1:]:
        fields = _parse_line(line) if line else None
        if _valid_row(fields):
            assert fields is not None
            rows.append(dict(zip(COLUMNS, fields, strict=True)))
    return rows


# ---------------------------------------------------------------------- executors
def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _worker_init() -> None:
    """Workers ignore Ctrl-C (the parent decides: it records what finishes) and
    end when the parent dies (a killed sweep leaves no process behind): on Linux
    the kernel sends SIGTERM (PR_SET_PDEATHSIG); elsewhere a watchdog thread
    notices the new parent id."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)

    def watchdog() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watchdog, name="sweep-parent-watchdog", daemon=True).start()


class LocalExecutor:
    """Processes on this machine (``concurrent.futures.ProcessPoolExecutor``,
    "spawn" start method: our choice, the same on every platform)."""

    def __init__(self, workers: int = 0, scheduler: str = "") -> None:
        if scheduler:
            raise ConfigError("a scheduler address applies to the 'dask' executor only")
        import multiprocessing

        self.workers = workers or _cores()
        self._pool = ProcessPoolExecutor(
            self.workers, mp_context=multiprocessing.get_context("spawn"), initializer=_worker_init
        )

    def describe(self) -> str:
        return f"local x{self.workers}"

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self._pool.submit(fn, *args)

    def wait(self, futures: list[Any], timeout: float) -> list[Any]:
        done, _ = _futures_wait(futures, timeout=timeout, return_when=FIRST_COMPLETED)
        return list(done)

    def cancel(self, futures: list[Any]) -> list[Any]:
        """Cancel what has not started; returns the cancelled futures."""
        return [f for f in futures if f.cancel()]

    def abort(self) -> None:
        """Stop now: terminate the worker processes."""
        for p in list(getattr(self._pool, "_processes", {}).values()):
            p.terminate()
        self._pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    """Dask distributed: a ``LocalCluster`` of ``workers`` single-threaded
    worker processes, or the cluster of an existing scheduler."""

    def __init__(self, workers: int = 0, scheduler: str = "") -> None:
        missing = _executor_available("dask")
        if missing:
            raise ConfigError(missing)
        import logging

        import dask
        from distributed import Client, LocalCluster

        self._cluster = None
        if scheduler:
            try:
                self._client = Client(scheduler, timeout=30)
            except (OSError, TimeoutError) as e:
                raise SweepError(f"cannot reach the dask scheduler {scheduler!r}: {e}") from None
            self.workers = max(len(self._client.scheduler_info().get("workers", {})), 1)
            self._where = scheduler
        else:
            self.workers = workers or _cores()
            # Our choice: no statistical profiler in the workers; it samples the
            # running thread every 10 ms, which cost ~9 % CPU per run here.
            with dask.config.set({"distributed.worker.profile.enabled": False}):
                self._cluster = LocalCluster(
                    n_workers=self.workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
            self._client = Client(self._cluster)
            self._where = "LocalCluster"

    def describe(self) -> str:
        return f"dask {self._where} x{self.workers}"

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self._client.submit(fn, *args, pure=False)

    def wait(self, futures: list[Any], timeout: float) -> list[Any]:
        from distributed import wait

        try:
            done, _ = wait(futures, timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            return []
        return list(done)

    def cancel(self, futures: list[Any]) -> list[Any]:
        """Cancel all but the oldest ``workers`` unfinished futures (dask does not
        tell the client which ones run; they are scheduled in submission order)."""
        pending = [f for f in futures if not f.done()][self.workers :]
        if pending:
            self._client.cancel(pending)
        return pending

    def abort(self) -> None:
        self.close()

    def close(self) -> None:
        try:
            self._client.close()
        finally:
            if self._cluster is not None:
                self._cluster.close()


#: Executors by name (a plain registry).
EXECUTORS: dict[str, Callable[[int, str], Any]] = {"local": LocalExecutor, "dask": DaskExecutor}


def make_executor(name: str, workers: int = 0, scheduler: str = "") -> Any:
    """An executor by registry name; :class:`ConfigError` lists the available
    ones (and how to install dask when it is missing)."""
    _check_executor(name, None)
    return EXECUTORS[name](workers, scheduler)


# ---------------------------------------------------------------------- progress and the driver
@dataclass
class SweepReport:
    """Counts of a sweep session.

    Attributes:
        total: runs in the sweep.
        recorded_before: runs already in the results file (skipped with --resume).
        done, ok, failed: runs finished in this session (failed: status "failed" or "error").
        elapsed: wall time of this session [s].
        interrupted: Ctrl-C stopped the session.
        abandoned: unfinished runs left at a second Ctrl-C (not recorded).
        foreign: rows of the results file that are not runs of this sweep.
        dropped: trailing partial lines removed from the results file.
        results: the results file.
        executor: what ran the runs.
    """

    total: int
    recorded_before: int = 0
    done: int = 0
    ok: int = 0
    failed: int = 0
    elapsed: float = 0.0
    interrupted: bool = False
    abandoned: int = 0
    foreign: int = 0
    dropped: int = 0
    results: Path = field(default_factory=Path)
    executor: str = ""

    @property
    def remaining(self) -> int:
        return self.total - self.recorded_before - self.done

    @property
    def rate(self) -> float:
        """Runs per second of wall time in this session."""
        return self.done / self.elapsed if self.elapsed > 0 else float("nan")

    def line(self) -> str:
        """The final one-line summary."""
        state = "interrupted" if self.interrupted else ("complete" if self.remaining == 0 else "incomplete")
        extra = f"; {self.recorded_before} recorded before" if self.recorded_before else ""
        extra += f"; dropped {self.dropped} partial line(s)" if self.dropped else ""
        return (
            f"sweep {state}: {self.done} runs ({self.ok} ok, {self.failed} failed) in {self.elapsed:.1f} s "
            f"({self.rate:.2f} runs/s, {self.executor}){extra}; {self.remaining} of {self.total} left; "
            f"results {self.results}"
        )


class SweepProgress:
    """A one-line progress bar (runs done, failed, remaining, ETA) on a
    terminal stream; silent on anything else (logs, pipes)."""

    def __init__(self, stream: TextIO | None = None, enabled: bool = True) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self._shown = False
        self._width = 0

    def __call__(self, report: SweepReport) -> None:
        if not self.enabled:
            return
        todo = report.total - report.recorded_before
        frac = report.done / todo if todo else 1.0
        width = 24
        bar = "#" * int(width * frac) + "-" * (width - int(width * frac))
        rate = report.rate
        eta = report.remaining / rate if rate and math.isfinite(rate) and rate > 0 else float("nan")
        eta_text = f"{eta:5.0f} s" if math.isfinite(eta) else "    ? s"
        text = (
            f"sweep [{bar}] {report.done}/{todo} done, {report.failed} failed, "
            f"{report.remaining} left, {rate if math.isfinite(rate) else 0.0:5.2f} runs/s, eta {eta_text}"
        )
        self.stream.write("\r" + text.ljust(self._width))
        self._width = len(text)
        self.stream.flush()
        self._shown = True

    def close(self) -> None:
        if self._shown:
            self.stream.write("\n")
            self.stream.flush()
            self._shown = False


@contextmanager
def _interrupt_flag() -> Iterator[threading.Event]:
    """First Ctrl-C sets the event (stop submitting), a second one raises
    KeyboardInterrupt. Only in the main thread; elsewhere the event is never set."""
    flag = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum: int, frame: Any) -> None:
        if flag.is_set():
            raise KeyboardInterrupt
        flag.set()

    old = signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, old)


def run_sweep(
    sweep: Sweep,
    out: str | os.PathLike[str],
    *,
    resume: bool = False,
    executor: str | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[SweepReport], None] | None = None,
) -> SweepReport:
    """Run the sweep's runs not yet recorded in ``out``/``sweep.results``.

    Args:
        sweep: from :func:`load_sweep`.
        out: output folder (created).
        resume: continue an existing results file (else it must not exist).
        executor, workers, scheduler: override the sweep file's.
        progress: called with the report after every finished run.

    Returns the session's :class:`SweepReport` (``interrupted`` after Ctrl-C).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / sweep.results
    report = SweepReport(total=len(sweep.runs), results=path)
    if path.exists():
        if not resume:
            raise SweepError(f"{path} exists: continue that sweep with --resume, or choose another --out")
        rows, report.dropped = _recover(path)
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            tmp.write_text(_csv_line(COLUMNS), encoding="utf-8")
        _fsync_dir(path.parent)
        rows = []
    ours = set(sweep.run_ids())
    recorded = {r["run_id"] for r in rows}
    report.foreign = len(recorded - ours)
    report.recorded_before = len(recorded & ours)
    todo = [r for r in sweep.runs if r.run_id not in recorded]
    name = executor or sweep.executor
    n_workers = sweep.workers if workers is None else workers
    if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 0:
        raise ConfigError(f"workers must be an integer >= 0 (0 = every core), got {n_workers!r}")
    address = sweep.scheduler if scheduler is None else scheduler
    if not todo:
        report.executor = name
        return report
    start = time.perf_counter()  # the session's time includes starting the workers
    ex = make_executor(name, n_workers, address if name == "dask" else "")
    report.executor = ex.describe()
    writer = _ResultsWriter(path)
    pending: dict[Any, RunSpec] = {}
    infra_error: str | None = None
    window = 2 * ex.workers + 2
    queue = iter(todo)
    exhausted = False
    if progress is not None:
        progress(report)
    try:
        with _interrupt_flag() as stop:
            try:
                while True:
                    while not (stop.is_set() or infra_error or exhausted) and len(pending) < window:
                        spec = next(queue, None)
                        if spec is None:
                            exhausted = True
                            break
                        pending[ex.submit(execute_run, sweep.base, spec)] = spec
                    if (stop.is_set() or infra_error) and pending:
                        for fut in ex.cancel(list(pending)):
                            pending.pop(fut, None)
                    if not pending:
                        break
                    for fut in ex.wait(list(pending), 0.25):
                        spec = pending.pop(fut)
                        try:
                            result = fut.result()
                        except Exception as e:  # the executor's failure, not the run's: not recorded
                            infra_error = infra_error or f"{type(e).__name__}: {e}"
                            continue
                        row = {**spec.settings_row(), **result}
                        writer.append(row)
                        report.done += 1
                        if row["status"] == "ok":
                            report.ok += 1
                        else:
                            report.failed += 1
                        report.elapsed = time.perf_counter() - start
                        if progress is not None:
                            progress(report)
            except KeyboardInterrupt:
                report.abandoned = len(pending)
                ex.abort()
                ex = None
                stop.set()
            report.interrupted = stop.is_set()
    finally:
        writer.close()
        if ex is not None:
            ex.close()
        report.elapsed = time.perf_counter() - start
    if infra_error and not report.interrupted:
        raise SweepError(
            f"the {report.executor} executor failed ({_clean(infra_error, 300)}); {report.done} runs "
            f"of this session are recorded in {path}; continue with --resume"
        )
    return report


# ---------------------------------------------------------------------- summaries
def _float(x: str) -> float:
    try:
        return float(x)
    except ValueError:
        return float("nan")


def _labels(rows: list[dict[str, str]]) -> list[str]:
    """Group labels: the controller, with the gains that vary across its runs."""
    varying: dict[str, set[str]] = {}
    seen: dict[str, dict[str, set[str]]] = {}
    for r in rows:
        g = json.loads(r["gains"] or "{}")
        for k, v in g.items():
            seen.setdefault(r["controller"], {}).setdefault(k, set()).add(_json(v))
    for c, gains in seen.items():
        varying[c] = {k for k, vals in gains.items() if len(vals) > 1}
    labels = []
    for r in rows:
        g = json.loads(r["gains"] or "{}")
        keys = sorted(varying.get(r["controller"], set()))
        labels.append(" ".join([r["controller"], *(f"{k}={_short(g.get(k))}" for k in keys)]))
    return labels


def _natural(label: str) -> list[Any]:
    """Sort key that orders the numbers inside a label by value ("c1=25" before "c1=100")."""
    parts = re.split(r"(\d+(?:\.\d*)?(?:e[-+]?\d+)?)", label)
    return [(0, float(p), "") if i % 2 else (1, 0.0, p) for i, p in enumerate(parts)]


def _short(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "[" + ",".join(_short(x) for x in v) + "]"
    return str(v)


#: Summary columns: (title, row key or None, how to reduce, unit factor, format).
_SUMMARY_STATS = (
    ("max tip err median [mm]", "max_tip_error_m", "median", 1e3, ".3f"),
    ("max tip err p90 [mm]", "max_tip_error_m", "p90", 1e3, ".3f"),
    ("max tip err max [mm]", "max_tip_error_m", "max", 1e3, ".3f"),
    ("steady tip err median [mm]", "steady_max_tip_error_m", "median", 1e3, ".3f"),
    ("rms joint err median [mrad]", "rms_joint_error_rad", "median", 1e3, ".3f"),
    ("TV(u) median [N m]", "torque_tv_Nm", "median", 1.0, ".4g"),
    ("peak u median [N m]", "peak_torque_Nm", "median", 1.0, ".4g"),
    ("max friction use median", "max_friction_use", "median", 1.0, ".4f"),
    ("max friction use max", "max_friction_use", "max", 1.0, ".4f"),
)


def summarize(rows: list[dict[str, str]]) -> list[dict[str, Any]]:
    """Statistics per group (controller and varied gains; and per disturbance
    scale when it is a grid axis of at most 12 values) of the rows of a results file.

    Each entry: ``group``, ``disturbance_scale`` (NaN when not grouped by it),
    ``runs``, ``ok``, ``failed``, ``slipped share`` (ok runs whose grasp slipped:
    max friction use > 1, as a fraction) and the :data:`_SUMMARY_STATS`
    figures over the ok runs.
    """
    if not rows:
        return []
    labels = _labels(rows)
    scales = {_float(r["disturbance_scale"]) for r in rows}
    by_scale = 1 < len(scales) <= 12 and all(r["draw"] == "" for r in rows)  # a grid axis, not random draws
    groups: dict[tuple[str, float], list[dict[str, str]]] = {}  # scale -inf: not grouped by it
    for label, r in zip(labels, rows, strict=True):
        gkey = (label, _float(r["disturbance_scale"]) if by_scale else -math.inf)
        groups.setdefault(gkey, []).append(r)
    out = []
    for (label, scale), members in sorted(groups.items(), key=lambda kv: (_natural(kv[0][0]), kv[0][1])):
        ok = [r for r in members if r["status"] == "ok"]
        entry: dict[str, Any] = {
            "group": label,
            "disturbance_scale": scale if by_scale else float("nan"),
            "runs": len(members),
            "ok": len(ok),
            "failed": len(members) - len(ok),
            "slipped share": (sum(_float(r["slip_ticks"]) > 0 for r in ok) / len(ok)) if ok else float("nan"),
        }
        for title, key, how, unit, _ in _SUMMARY_STATS:
            vals = np.array([_float(r[key]) for r in ok])
            vals = vals[np.isfinite(vals)]
            if vals.size == 0:
                entry[title] = float("nan")
            elif how == "median":
                entry[title] = float(np.median(vals)) * unit
            elif how == "p90":
                entry[title] = float(np.percentile(vals, 90)) * unit
            else:
                entry[title] = float(np.max(vals)) * unit
        out.append(entry)
    return out


def _summary_columns(summary: list[dict[str, Any]]) -> list[tuple[str, str]]:
    cols = [("group", "s")]
    if summary and any(math.isfinite(e["disturbance_scale"]) for e in summary):
        cols.append(("disturbance_scale", "g"))
    cols += [("runs", "d"), ("ok", "d"), ("failed", "d"), ("slipped share", ".3f")]
    cols += [(title, fmt) for title, _, _, _, fmt in _SUMMARY_STATS]
    return cols


def _fmt(value: Any, fmt: str) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "-"
    return format(value, fmt)


def format_table(summary: list[dict[str, Any]], markdown: bool = False) -> str:
    """The summary as an aligned text table (or a markdown table)."""
    cols = _summary_columns(summary)
    cells = [[_fmt(e[c], f) for c, f in cols] for e in summary]
    heads = [c for c, _ in cols]
    if markdown:
        lines = ["| " + " | ".join(heads) + " |", "|" + "|".join("---" for _ in heads) + "|"]
        lines += ["| " + " | ".join(row) + " |" for row in cells]
        return "\n".join(lines)
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(heads)]
    lines = ["  ".join(h.rjust(w) if i else h.ljust(w) for i, (h, w) in enumerate(zip(heads, widths, strict=True)))]
    lines.append("-" * len(lines[0]))
    for row in cells:
        lines.append(
            "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(row, widths, strict=True)))
        )
    return "\n".join(lines)


def write_summary(sweep: Sweep, out: str | os.PathLike[str]) -> tuple[list[dict[str, Any]], list[Path]]:
    """Summaries of the sweep's recorded runs, written atomically beside the
    results file: ``summary.csv``, ``summary.md`` and the PNG plots.

    Returns the summary (see :func:`summarize`) and the files written.
    """
    out = Path(out)
    ours = set(sweep.run_ids())
    rows = [r for r in read_results(out / sweep.results) if r["run_id"] in ours]
    table = summarize(rows)
    written = []
    cols = _summary_columns(table)
    text = _csv_line([c for c, _ in cols]) + "".join(
        _csv_line([repr(e[c]) if isinstance(e[c], float) else str(e[c]) for c, _ in cols]) for e in table
    )
    written.append(atomic_write_text(out / "summary.csv", text))
    n_ok = sum(r["status"] == "ok" for r in rows)
    md = (
        f"# Sweep {sweep.name}\n\n{len(rows)} of {len(sweep.runs)} runs recorded ({n_ok} ok, "
        f"{len(rows) - n_ok} failed); base scenario: {sweep.base.source or 'the paper (built-in)'}, "
        f"{sweep.base.duration:g} s.\n\nFigures over the ok runs; tip error in mm; TV(u) = torque total variation "
        "summed over the joints; slipped share = ok runs whose max friction use exceeds 1.\n\n"
        + format_table(table, markdown=True)
        + "\n"
    )
    written.append(atomic_write_text(out / "summary.md", md))
    if rows:
        written += _plots(rows, out)
    return table, written


def _plots(rows: list[dict[str, str]], out: Path) -> list[Path]:
    """Max tip error and torque TV vs disturbance scale per group, and friction use."""
    from matplotlib.figure import Figure

    labels = _labels(rows)
    groups = sorted(set(labels), key=_natural)
    ok = [(lab, r) for lab, r in zip(labels, rows, strict=True) if r["status"] == "ok"]
    colors = [f"C{i % 10}" for i in range(len(groups))]
    written = []

    def scatter(key: str, unit: float, ylabel: str, fname: str, logy: bool) -> Path:
        fig = Figure(figsize=(7, 4.5), layout="constrained")
        ax = fig.add_subplot()
        for g, color in zip(groups, colors, strict=True):
            x = np.array([_float(r["disturbance_scale"]) for lab, r in ok if lab == g])
            y = np.array([_float(r[key]) * unit for lab, r in ok if lab == g])
            if x.size == 0:
                continue
            ax.scatter(x, y, s=12, alpha=0.6, color=color, label=g)
            xs, ys = _binned_median(x, y)
            ax.plot(xs, ys, color=color, lw=1.5)
        ax.set_xlabel("disturbance scale")
        ax.set_ylabel(ylabel)
        if logy:
            ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(f"{ylabel} vs disturbance scale (lines: medians)", fontsize=10)
        path = out / fname
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=110)
        return path

    written.append(scatter("max_tip_error_m", 1e3, "max tip error [mm]", "tip_error_vs_disturbance.png", True))
    written.append(scatter("torque_tv_Nm", 1.0, "torque total variation [N m]", "torque_tv_vs_disturbance.png", True))
    fig = Figure(figsize=(9, 4), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2, width_ratios=[2, 1])
    shares = []
    for g, color in zip(groups, colors, strict=True):
        x = np.array([_float(r["disturbance_scale"]) for lab, r in ok if lab == g])
        y = np.array([_float(r["max_friction_use"]) for lab, r in ok if lab == g])
        if x.size:
            ax1.scatter(x, y, s=12, alpha=0.6, color=color, label=g)
        slipped = [_float(r["slip_ticks"]) > 0 for lab, r in ok if lab == g]
        shares.append(100.0 * sum(slipped) / len(slipped) if slipped else 0.0)
    ax1.axhline(1.0, color="k", lw=1, ls="--")
    ax1.set_xlabel("disturbance scale")
    ax1.set_ylabel("max friction use (> 1: slip)")
    ax1.grid(True, alpha=0.3)
    ax1.legend(fontsize=8)
    ax2.bar(range(len(groups)), shares, color=colors)
    ax2.set_xticks(range(len(groups)), groups, rotation=30, ha="right", fontsize=8)
    ax2.set_ylabel("runs whose grasp slipped [%]")
    ax2.set_ylim(0, 100)
    path = out / "friction_use.png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    written.append(path)
    return written


def _binned_median(x: np.ndarray, y: np.ndarray, bins: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Medians of y per distinct x (at most 12 of them) or per equal-width bin of x."""
    ux = np.unique(x)
    if ux.size <= 12:
        return ux, np.array([np.median(y[x == v]) for v in ux])
    edges = np.linspace(float(x.min()), float(x.max()), bins + 1)
    idx = np.clip(np.digitize(x, edges) - 1, 0, bins - 1)
    xs, ys = [], []
    for b in range(bins):
        m = idx == b
        if np.any(m):
            xs.append(0.5 * (edges[b] + edges[b + 1]))
            ys.append(float(np.median(y[m])))
    return np.array(xs), np.array(ys)
