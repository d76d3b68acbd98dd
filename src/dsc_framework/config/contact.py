"""The ``[contact]`` table: the contact plant's settings (``plant_load = "contact"``).

Its keys are keyword arguments of :class:`~dsc_framework.physics.contact.ContactPlant`
and its defaults are read from that constructor's signature, so the two cannot
differ. The step stays ``[simulation] contact_step``. ``docs/scenarios.md``
documents the keys, ``docs/contact.md`` what they do.
"""

from __future__ import annotations

import inspect
from dataclasses import asdict, dataclass
from typing import Any

from ..physics.contact import SOLVERS, ContactPlant
from . import checks

__all__ = ["CONTACT_DEFAULTS", "CONTACT_KEYS", "ContactSection", "UnusedContactWarning"]

#: The keys of ``[contact]``: keyword arguments of ContactPlant.
CONTACT_KEYS = (
    "release_window",
    "solver",
    "tolerance",
    "max_iterations",
    "max_unconverged",
    "patch_radius",
    "patch_points",
    "baumgarte",
    "correction_speed",
)
_PARAMETERS = inspect.signature(ContactPlant.__init__).parameters
#: ContactPlant's defaults of the keys of ``[contact]``.
CONTACT_DEFAULTS: dict[str, Any] = {key: _PARAMETERS[key].default for key in CONTACT_KEYS}


#: Upper bounds of the solver's settings (our choice: far above what a step
#: needs - the defaults are 1000 and 20 - and within the C++ solvers' int).
MAX_ITERATIONS = 100_000
MAX_UNCONVERGED = 1_000_000
#: Most points on a soft-finger patch (our choice): each contact step solves
#: a dense Delassus system of 3 rows per point of both patches, (6 P)^2 floats.
MAX_PATCH_POINTS = 64


class UnusedContactWarning(UserWarning):
    """A ``[contact]`` table in a scenario whose plant load is not "contact" (its settings are not used)."""


@dataclass(frozen=True)
class ContactSection:
    """``[contact]``: the contact plant's settings (:class:`ContactPlant`'s arguments).

    Attributes:
        release_window: the latest time [s] after the grasp start at which the load's
            support lets the box go (>= 0; 0: at the grasp start). The support, a
            surface that carries the box's weight and nothing else, lets go earlier
            when the tips' friction can carry the weight or the box leaves it
            (:class:`ContactPlant`); the window only ends a hand-over in which the
            tips never take the box.
        solver: "admm" or "pgs", the constraint solver tried first.
        tolerance: the solver's absolute and relative tolerance (> 0).
        max_iterations: the solver's iteration limit per step (>= 1).
        max_unconverged: unconverged steps in a row that stop the run (>= 1).
        patch_radius: the soft-finger patch's radius [m] (>= 0; 0: point contacts).
        patch_points: the points on the patch's circle (>= 3).
        baumgarte: the fraction of a penetration or drift removed per step, in (0, 1].
        correction_speed: the fastest a penetration or drift is removed [m/s] (> 0).
    """

    release_window: float = CONTACT_DEFAULTS["release_window"]
    solver: str = CONTACT_DEFAULTS["solver"]
    tolerance: float = CONTACT_DEFAULTS["tolerance"]
    max_iterations: int = CONTACT_DEFAULTS["max_iterations"]
    max_unconverged: int = CONTACT_DEFAULTS["max_unconverged"]
    patch_radius: float = CONTACT_DEFAULTS["patch_radius"]
    patch_points: int = CONTACT_DEFAULTS["patch_points"]
    baumgarte: float = CONTACT_DEFAULTS["baumgarte"]
    correction_speed: float = CONTACT_DEFAULTS["correction_speed"]

    def __post_init__(self) -> None:
        k = ("contact",)
        checks.number(self.release_window, (*k, "release_window"), low=0.0)
        checks.choice(self.solver, (*k, "solver"), SOLVERS, "contact solver")
        checks.number(self.tolerance, (*k, "tolerance"), low=0.0, strict=True)
        checks.integer(self.max_iterations, (*k, "max_iterations"), low=1, high=MAX_ITERATIONS)
        checks.integer(self.max_unconverged, (*k, "max_unconverged"), low=1, high=MAX_UNCONVERGED)
        checks.number(self.patch_radius, (*k, "patch_radius"), low=0.0)
        if isinstance(self.patch_points, int) and not isinstance(self.patch_points, bool):
            rows = 6 * self.patch_points
            why = f" (each contact step would solve a {rows} x {rows} Delassus system, {8 * rows**2 / 1e9:.3g} GB)"
        else:
            why = ""
        checks.integer(self.patch_points, (*k, "patch_points"), low=3, high=MAX_PATCH_POINTS, why=why)
        checks.number(self.baumgarte, (*k, "baumgarte"), low=0.0, strict=True, high=1.0)
        checks.number(self.correction_speed, (*k, "correction_speed"), low=0.0, strict=True)

    def plant_settings(self) -> dict[str, Any]:
        """The settings as :class:`ContactPlant`'s keyword arguments."""
        return asdict(self)

    def is_default(self) -> bool:
        """True when every setting is ContactPlant's default."""
        return self.plant_settings() == CONTACT_DEFAULTS
