"""A sweep's runs: :class:`RunSpec` (one run's settings), :class:`Sweep`
(the validated sweep) and the run ids (a hash of canonical JSON)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..config import PlantSection, Prepared, Scenario
from ..names import shown
from ..physics.perturb import Perturbation

__all__ = ["RunSpec", "Sweep", "canonical_json", "first_difference", "identity_file", "run_id_of"]


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: everything that differs from the base scenario.

    Attributes:
        run_id: stable hash of the settings (16 hex digits).
        index: position in the sweep's order.
        controller: registry name.
        gains: the controller's gains (the base scenario's, updated by the sweep).
        disturbance: the disturbance's kind and options (``DisturbanceSection.as_dict``).
        disturbance_scale: factor on the base disturbance's amplitude (>= 0).
        load_mass_factor, load_mu_factor: factors on the plant's load mass and friction coefficient.
        link_mass_factor, link_com_factor, link_inertia_factor, joint_damping_factor: common
            factors on every link / joint.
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
    load_mass_factor: float
    load_mu_factor: float
    link_mass_factor: float
    link_com_factor: float
    link_inertia_factor: float
    joint_damping_factor: float
    seed: int
    draw: int | None
    perturbation: Perturbation

    def plant(self) -> PlantSection:
        """The run's plant: its perturbation and load factors, as a scenario's ``[plant]``."""
        return PlantSection.from_perturbation(self.perturbation, self.load_mass_factor, self.load_mu_factor)

    def settings_row(self) -> dict[str, str]:
        """The settings columns of the results file (text)."""
        return {
            "run_id": self.run_id,
            "controller": self.controller,
            "gains": canonical_json(self.gains),
            "disturbance_kind": str(self.disturbance["kind"]),
            "disturbance_scale": repr(float(self.disturbance_scale)),
            "disturbance": canonical_json(self.disturbance),
            "load_mass_factor": repr(float(self.load_mass_factor)),
            "load_mu_factor": repr(float(self.load_mu_factor)),
            "link_mass_factor": repr(float(self.link_mass_factor)),
            "link_com_factor": repr(float(self.link_com_factor)),
            "link_inertia_factor": repr(float(self.link_inertia_factor)),
            "joint_damping_factor": repr(float(self.joint_damping_factor)),
            "seed": str(self.seed),
            "draw": "" if self.draw is None else str(self.draw),
            "plant_factors": canonical_json({k: v for k, v in self.perturbation.to_dict().items() if v}),
        }


def canonical_json(x: Any) -> str:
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


def run_id_of(settings: dict[str, Any]) -> str:
    """A run's id: 16 hex digits of the SHA-256 of its settings' canonical JSON."""
    return hashlib.sha256(canonical_json(settings).encode("utf-8")).hexdigest()[:16]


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
        identity: what every run id depends on besides the run's own
            settings: ``{"base": the base scenario's settings and URDF hash,
            "controllers": {name: {"class": spec, "source_sha256": ...}}}``;
            kept beside the results (:func:`identity_file`) so that a resume
            names what changed.
        prepared: the base scenario prepared (``load_sweep`` prepares it to
            check it), handed to the workers so that none prepares it again
            (our choice); None: each worker prepares it once.
    """

    name: str
    source: str | None
    base: Scenario
    runs: tuple[RunSpec, ...]
    executor: str = "local"
    workers: int = 0
    scheduler: str = ""
    results: str = "results.csv"
    identity: dict[str, Any] = field(default_factory=dict)
    prepared: Prepared | None = field(default=None, compare=False, repr=False)

    def run_ids(self) -> list[str]:
        return [r.run_id for r in self.runs]


def identity_file(results: str) -> str:
    """The file beside ``results`` that keeps its sweep's :attr:`Sweep.identity`."""
    return f".{results}.identity.json"


def first_difference(old: Any, new: Any, path: str = "") -> str | None:
    """The first setting where two identities differ, as
    ``"KEY: OLD -> NEW"`` (values cut to a few dozen characters), or None."""
    if isinstance(old, dict) and isinstance(new, dict):
        for key in sorted(set(old) | set(new), key=str):
            where = f"{path}.{key}" if path else str(key)
            if key not in old:
                return f"{where}: (none) -> {shown(new[key], 60)}"
            if key not in new:
                return f"{where}: {shown(old[key], 60)} -> (none)"
            found = first_difference(old[key], new[key], where)
            if found:
                return found
        return None
    if canonical_json(old) != canonical_json(new):
        return f"{path or 'settings'}: {shown(old, 60)} -> {shown(new, 60)}"
    return None
