"""The contact impulses of one time step, from Pinocchio's constraint solvers.

:class:`ImpulseSolver` solves the frictional contact problem of a velocity-level
step: find impulses ``lam`` in the friction cones (the NCP with De Saxce's
correction, ``solve_ncp = True``) such that the constraint velocity
``G lam + g`` complements them, with ``G = J M^-1 J^T`` (the Delassus matrix)
and ``g`` the free constraint velocity. It warm-starts each solve from the last
step's impulses, falls back to the other solver when one reaches its iteration
limit, and raises :class:`PhysicsError` after ``max_unconverged`` failed steps
in a row. Used by :mod:`dsc_framework.physics.contact`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import InputError, PhysicsError

__all__ = ["SOLVERS", "ImpulseSolver", "SolveStats", "positive_setting", "unconverged_error"]

#: The constraint solvers of Pinocchio: ADMM and projected Gauss-Seidel.
SOLVERS = ("admm", "pgs")


@dataclass
class SolveStats:
    """What the solves of one control period did: the largest iteration count,
    the largest residual, the number of steps that did not converge, the
    number of plant steps, and of the stick steps retaken at the short step
    (each counted in ``steps`` once, its retake too)."""

    iterations: int = 0
    residual: float = 0.0
    unconverged: int = 0
    steps: int = 0
    retaken: int = 0


def positive_setting(key: str, value: object, valid: str, *, allow_zero: bool = False) -> float:
    """``value`` as a finite float > 0 (>= 0 with ``allow_zero``); else an
    :class:`InputError` naming ``key``, the value and ``valid``."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        x = math.nan
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        raise InputError(f"contact plant {key} must be {valid}, got {value!r}", key=key, value=value, valid=valid)
    return x


class ImpulseSolver:
    """Pinocchio's ADMM or PGS solver with warm start and fallback.

    Args:
        solver: "admm" or "pgs": the solver tried first.
        tolerance: absolute and relative tolerance of feasibility and complementarity (> 0).
        max_iterations: each solver's iteration limit per step (>= 1).
        max_unconverged: failed steps in a row that raise :class:`PhysicsError` (>= 1).
    """

    def __init__(self, solver: str, tolerance: float, max_iterations: int, max_unconverged: int) -> None:
        if solver not in SOLVERS:
            raise InputError(
                f"unknown contact solver {solver!r}; valid: {list(SOLVERS)}", key="solver", value=solver, valid=SOLVERS
            )
        self.order = (solver, SOLVERS[1] if solver == SOLVERS[0] else SOLVERS[0])
        self.tolerance = positive_setting("tolerance", tolerance, "a tolerance > 0")
        self.max_iterations = int(positive_setting("max_iterations", max_iterations, "an integer >= 1"))
        self.max_unconverged = int(positive_setting("max_unconverged", max_unconverged, "an integer >= 1"))
        self.reset()

    def reset(self) -> None:
        """Forget the warm start, the count of failed steps and the solvers' state
        (a reset plant steps as a new one would)."""
        self._solvers: dict[tuple[str, int], tuple[Any, Any, Any]] = {}
        self._guess: dict[tuple, np.ndarray] = {}
        self._streak = 0

    def state(self) -> tuple:
        """The warm start and the count of failed solves in a row (for :meth:`set_state`)."""
        return dict(self._guess), self._streak

    def set_state(self, state: tuple) -> None:
        """Put back a :meth:`state` (a step undone)."""
        guess, self._streak = state
        self._guess = dict(guess)

    def _settings(self, name: str) -> Any:
        s = pin.ADMMSolverSettings() if name == "admm" else pin.PGSSolverSettings()
        s.solve_ncp = True  # the exact Coulomb problem (the convex relaxation lets a sliding contact separate)
        if name == "admm":  # our choice: start from the last solve's proximal parameter (rho) as well,
            s.warmstart_rho_with_previous_result = True  # which spares the Delassus matrix's spectrum each step
        s.max_iterations = self.max_iterations
        for key in ("feasibility", "complementarity"):
            setattr(s, f"absolute_{key}_tol", self.tolerance)
            setattr(s, f"relative_{key}_tol", self.tolerance)
        return s

    def _solver(self, name: str, size: int) -> tuple[Any, Any, Any]:
        """The solver, its result and settings for a problem of ``size`` rows (made once)."""
        if (name, size) not in self._solvers:
            if name == "admm":
                made = (pin.ADMMConstraintSolver(size), pin.ADMMSolverResult())
            else:
                made = (pin.PGSConstraintSolver(size), pin.PGSSolverResult())
            self._solvers[name, size] = (*made, self._settings(name))
        return self._solvers[name, size]

    def solve(
        self, t: float, G: np.ndarray, g: np.ndarray, models: list, datas: list, key: tuple, stats: SolveStats
    ) -> np.ndarray:
        """The impulses of the constraints ``models`` (the active set ``key``).

        The first solver is warm-started from the last impulses of the same
        active set; if it reaches its iteration limit, the other one from its
        last iterate (our choice: ADMM alone stalls on a few sliding steps of a
        patch's redundant points, PGS alone on the step where contacts close).
        ``stats`` is updated; :class:`PhysicsError` after ``max_unconverged`` failures in a row.
        """
        delassus = pin.DelassusOperatorDense(G)
        guess = self._guess.get(key)
        ok, result = False, None
        for name in self.order:
            solver, result, settings = self._solver(name, g.size)
            if guess is None:
                result.clearConstraintImpulseGuess()
            else:
                result.setConstraintImpulseGuess(guess)
            ok = solver.solve(delassus, g, models, datas, settings, result)
            guess = np.array(result.retrieveConstraintImpulses())
            stats.iterations = max(stats.iterations, int(result.iterations))
            if ok:
                break
        assert result is not None and guess is not None
        residual = float(max(result.primal_feasibility, result.dual_feasibility, result.complementarity))
        self._guess = {key: guess}
        stats.residual = max(stats.residual, residual)
        if ok:
            self._streak = 0
            return guess
        stats.unconverged += 1
        self._streak += 1
        if self._streak >= self.max_unconverged:
            raise unconverged_error(self._streak, residual, t)
        return guess


def unconverged_error(streak: int, residual: float, t: float) -> PhysicsError:
    """The error of a contact solve that failed ``streak`` steps in a row, the
    last at time ``t`` [s] with ``residual``."""
    return PhysicsError(
        f"the contact solver did not converge for {streak} steps in a row (residual {residual:.3g} at t = {t:.6g} s)",
        time=t,
    )
