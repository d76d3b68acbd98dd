r"""``FrictionGrasp``: a rigid load squeezed between two tool frames by Coulomb friction.

The load (mass m) is carried without rotation (the paper's assumption, sec. 2)
between contact 1 and contact 2. Its contact normal ``n`` is a fixed world
direction pointing from contact 2 to contact 1 (in the paper: +x, from the left
arm's tip to the right arm's tip). From the load's acceleration ``a`` the arms
must supply the total force

.. math::  f = m (a - g)            \qquad (eq. 3, with g the gravity vector)

split into its normal part ``f_n = n . f`` and tangential part
``f_t = f - f_n n``. Each contact carries half of the tangential load (no
rotation, eq. 3: F_s1y = F_s2y, F_s1z = F_s2z); the minimal squeeze that keeps
it inside the friction cone ``|f_t| / 2 <= mu N`` (eq. 4-5) is

.. math::  N_{min} = s \, |f_t| / (2 \mu)

with a safety factor ``s`` (our choice; s = 1 is the paper, on the cone's edge).
The normal forces are ``N_1 = N_min + max(0, -f_n)``, ``N_2 = N_min + max(0, f_n)``
(so N_2 - N_1 = f_n, eq. 3's first row). In the planar case
(``g = (0, 0, -9.81)``, ``n = +x``) this is exactly eq. 6 (``x'' >= 0``) and
eq. 7 (``x'' <= 0``): ``F_1 = N_1``, ``F_2 = N_2``, ``F_s1y = F_s2y = m y''/2``.

The force the load applies **to** each tip is the opposite of what the tip
applies to the load: on tip 1 ``N_1 n - f_t/2``, on tip 2 ``-N_2 n - f_t/2``
(docs/paper.md#interaction-forces: arm 1's tip gets (+F1, -Fs1y), arm 2's (-F2, -Fs2y)). These
reach the arms as world-aligned wrenches at the tool frames
(:meth:`FrictionGrasp.wrenches`), through the model layer.

"Actual" load acceleration (docs/paper.md, C5): the plant takes the load's
acceleration as the mean of the two tips' actual accelerations, so the forces
depend on q''. :meth:`FrictionGrasp.solve_coupled` solves that relation in
closed form (a quadratic in N_min on each branch of ``sign(f_n)``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..errors import GraspSingular, GraspUnbounded, GraspWarning, InputError

__all__ = ["FrictionGrasp", "ContactForces", "GraspLaw"]


class ContactForces(NamedTuple):
    """Forces of one grasp state (a named tuple: cheap to make in the loop).

    Attributes:
        on_tips: force [N] the load applies to tip 1 and tip 2, world axes, shape (2, 3).
        on_tips6: the same as wrenches (force, zero torque), shape (2, 6).
        normal: normal forces N_1, N_2 [N] (the paper's F1, F2).
        tangential: tangential force [N] each tip applies to the load (f_t / 2), shape (3,).
        friction_use: |f_t / 2| / (mu N_i) per contact (1 = on the cone's edge).
    """

    on_tips: np.ndarray
    on_tips6: np.ndarray
    normal: np.ndarray
    tangential: np.ndarray
    friction_use: np.ndarray


@dataclass(frozen=True)
class GraspLaw:
    """The constants of the force law (eq. 3-7), as the native engine reads them.

    Attributes:
        mass: load mass m [kg].
        mu: the contacts' true friction coefficient (friction use is measured against it).
        squeeze_constant: c = s / (2 mu_squeeze), so that N_min = 2 c |f_t / 2| (eq. 4-5 with the safety factor).
        normal: unit contact normal, world axes (3,).
        gravity: gravity vector [m/s^2] (3,).
    """

    mass: float
    mu: float
    squeeze_constant: float
    normal: np.ndarray
    gravity: np.ndarray


def _positive_part(x: float) -> float:
    return x if x > 0.0 else 0.0


def _ratio(num: float, den: float) -> float:
    return num / den if num != 0.0 else 0.0


def _ratio_table(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    return np.divide(num, den, out=np.zeros_like(num), where=num != 0.0)


def _inverse3(A: list[list[float]]) -> list[list[float]]:
    """Inverse of a 3 x 3 matrix (lists of floats) by its adjugate."""
    (a, b, c), (d, e, f), (g, h, i) = A
    co0, co1, co2 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co0 + b * co1 + c * co2
    if det == 0.0 or not math.isfinite(det):
        raise GraspSingular()
    k = 1.0 / det
    return [
        [co0 * k, (c * h - b * i) * k, (b * f - c * e) * k],
        [co1 * k, (a * i - c * g) * k, (c * d - a * f) * k],
        [co2 * k, (b * g - a * h) * k, (a * e - b * d) * k],
    ]


def _as_vec3(x: object, what: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{what} must be 3 finite numbers, got {x!r}")
    return arr


@dataclass(frozen=True, eq=False)
class FrictionGrasp:
    """A rigid load of mass ``mass`` [kg] between two tool frames.

    Args:
        frames: (contact 1, contact 2) tool frame names; the normal points from 2 to 1.
        mass: load mass m [kg] (Table 1: 1).
        mu: Coulomb friction coefficient (Table 1: 0.35).
        normal: world unit vector from contact 2 to contact 1 (paper: +x).
        gravity: gravity vector [m/s^2] (paper: (0, 0, -9.81)).
        safety: squeeze safety factor s > 0 (our choice; 1 = the paper, on the
            friction cone's edge): below 1 the squeeze is less than the friction
            cone needs (a :class:`~dsc_framework.errors.GraspWarning` says so) and
            a load that is a body (the "contact" plant) slips.
        size: the load's box size [m] along (normal, second, third) axes, for
            display; the paper gives its width d1 = 0.25 along the normal.
        squeeze_mu: the friction coefficient the squeeze is planned with, when
            it differs from the true ``mu`` (model mismatch: the arms squeeze for
            the nominal mu while the contact's cone has the true one, so the
            friction use can exceed 1 = slip). None: ``mu`` (our choice of how
            a mismatched mu acts).
    """

    frames: tuple[str, str]
    mass: float
    mu: float
    normal: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    safety: float = 1.0
    size: tuple[float, float, float] = (0.25, 0.1, 0.1)
    squeeze_mu: float | None = None

    def __post_init__(self) -> None:
        if len(self.frames) != 2 or self.frames[0] == self.frames[1]:
            raise InputError(f"a grasp needs two different tool frames, got {self.frames!r}")
        for name, value, lo in (("mass", self.mass, 0.0), ("mu", self.mu, 0.0)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > lo):
                raise InputError(f"grasp {name} must be a finite number > 0, got {value!r}")
        if not (isinstance(self.safety, (int, float)) and math.isfinite(self.safety) and self.safety > 0.0):
            raise InputError(
                f"grasp safety factor must be a finite number > 0 (1 = the paper), got {self.safety!r}",
                key="safety",
                value=self.safety,
                valid="a number > 0",
            )
        if self.safety < 1.0:
            warnings.warn(
                GraspWarning(
                    f"grasp safety factor {self.safety:g} < 1: the squeeze is below what the friction cone "
                    "needs, and the load will slip"
                ),
                stacklevel=3,
            )
        n = _as_vec3(self.normal, "grasp normal")
        norm = float(np.linalg.norm(n))
        if norm < 1e-12:
            raise InputError("grasp normal must be a non-zero vector")
        object.__setattr__(self, "normal", n / norm)
        object.__setattr__(self, "gravity", _as_vec3(self.gravity, "gravity"))
        size = tuple(float(s) for s in self.size)
        if len(size) != 3 or not all(math.isfinite(s) and s > 0 for s in size):
            raise InputError(f"load size must be 3 positive numbers [m], got {self.size!r}")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "frames", tuple(self.frames))
        if self.squeeze_mu is not None and not (math.isfinite(self.squeeze_mu) and self.squeeze_mu > 0):
            raise InputError(f"grasp squeeze_mu must be a finite number > 0, got {self.squeeze_mu!r}")
        object.__setattr__(self, "_c", self.safety / (2.0 * (self.squeeze_mu or self.mu)))
        object.__setattr__(self, "_n", tuple(float(x) for x in n / norm))
        object.__setattr__(self, "_g", tuple(float(x) for x in self.gravity))

    # ------------------------------------------------------------ the force law
    @property
    def law(self) -> GraspLaw:
        """The force law's constants (for the native engine)."""
        return GraspLaw(self.mass, self.mu, self._c, self.normal.copy(), self.gravity.copy())  # type: ignore[attr-defined]

    def _law(self, ax, ay, az, sqrt, pos, ratio):  # type: ignore[no-untyped-def]
        """Eq. 3-7 on the load acceleration's components ``ax, ay, az``: floats
        (one state, with ``math.sqrt``) or arrays (a table, with ``np.sqrt``), so
        that one state and a table run the same arithmetic. ``pos(x)`` is
        max(0, x), ``ratio(x, y)`` is x / y, and 0 where x = 0.

        Returns (force on tip 1, force on tip 2, N_1, N_2, f_t / 2, friction use 1, 2),
        vectors as (x, y, z) component triples."""
        n0, n1, n2 = self._n  # type: ignore[attr-defined]
        g0, g1, g2 = self._g  # type: ignore[attr-defined]
        m, c = self.mass, self._c  # type: ignore[attr-defined]
        f0, f1, f2 = m * (ax - g0), m * (ay - g1), m * (az - g2)  # eq. 3: what the arms supply
        f_n = n0 * f0 + n1 * f1 + n2 * f2
        t = (0.5 * (f0 - f_n * n0), 0.5 * (f1 - f_n * n1), 0.5 * (f2 - f_n * n2))  # each contact's tangential share
        half = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
        n_min = 2.0 * c * half  # eq. 4-5 on the cone's edge (x s)
        N1 = n_min + pos(-f_n)  # eq. 7 (x'' <= 0) / eq. 6 (x'' >= 0)
        N2 = n_min + pos(f_n)
        tip1 = (N1 * n0 - t[0], N1 * n1 - t[1], N1 * n2 - t[2])
        tip2 = (-N2 * n0 - t[0], -N2 * n1 - t[1], -N2 * n2 - t[2])
        return tip1, tip2, N1, N2, t, ratio(half, self.mu * N1), ratio(half, self.mu * N2)

    def forces(self, a_load: np.ndarray) -> ContactForces:
        """Contact forces for the load acceleration ``a_load`` [m/s^2] (eq. 3-7)."""
        a = _as_vec3(a_load, "load acceleration")
        return self._forces(a)

    def _forces(self, a: np.ndarray) -> ContactForces:
        ax, ay, az = a.tolist()
        tip1, tip2, N1, N2, t, use1, use2 = self._law(ax, ay, az, math.sqrt, _positive_part, _ratio)
        on_tips6 = np.array((tip1 + (0.0, 0.0, 0.0), tip2 + (0.0, 0.0, 0.0)))
        return ContactForces(on_tips6[:, :3], on_tips6, np.array((N1, N2)), np.array(t), np.array((use1, use2)))

    def forces_table(self, a_load: np.ndarray) -> ContactForces:
        """:meth:`forces` of many load accelerations at once, shape (K, 3) [m/s^2]
        (eq. 3-7, the same arithmetic on columns; used to tabulate a run's forces
        before its loop). Every field of the result gets a leading axis of size K."""
        A = np.asarray(a_load, dtype=float).reshape(-1, 3)
        with np.errstate(divide="ignore", invalid="ignore"):
            tip1, tip2, N1, N2, t, use1, use2 = self._law(
                A[:, 0], A[:, 1], A[:, 2], np.sqrt, lambda x: np.maximum(0.0, x), _ratio_table
            )
        on_tips6 = np.zeros((A.shape[0], 2, 6))
        on_tips6[:, 0, :3] = np.stack(tip1, axis=1)
        on_tips6[:, 1, :3] = np.stack(tip2, axis=1)
        return ContactForces(
            on_tips6[:, :, :3],
            on_tips6,
            np.stack((N1, N2), axis=1),
            np.stack(t, axis=1),
            np.stack((use1, use2), axis=1),
        )

    def wrenches(self, forces: ContactForces) -> dict[str, np.ndarray]:
        """The forces on the tips as world-aligned wrenches at the tool frames."""
        return {self.frames[0]: forces.on_tips[0], self.frames[1]: forces.on_tips[1]}

    def paper_forces(self, a_load: np.ndarray) -> np.ndarray:
        """The paper's F = [F1, Fs1y, F2, Fs2y] (appendix) for the planar case:
        normal forces and the y components of the friction forces on the load."""
        c = self.forces(a_load)
        return np.array([c.normal[0], c.tangential[1], c.normal[1], c.tangential[1]])

    # ------------------------------------------------------------ coupled with the arms
    def solve_coupled(
        self, a0: np.ndarray, G1: np.ndarray, G2: np.ndarray, first: float = 1.0
    ) -> tuple[np.ndarray, ContactForces]:
        r"""Solve ``a = a0 + G1 t1(a) + G2 t2(a)`` for the load acceleration.

        ``a0`` [m/s^2] is the load acceleration (mean of the tips'
        accelerations) without the grasp forces; ``G_i`` [3 x 3] maps a force
        on tip i to the load acceleration,
        ``G_i = (J_1 + J_2)/2 M^{-1} J_i^T`` (linear rows of the world-aligned
        tip Jacobians). On each branch of sign(f_n) the tip forces are
        ``t_1 = N n + L_1 m (a - g)``, ``t_2 = -N n + L_2 m (a - g)`` with
        N = N_min, so ``a = alpha + beta N``, and ``N = c |P m (a - g)|``
        becomes a quadratic in N with one non-negative root. The branch whose
        sign of f_n agrees is taken (the two coincide at f_n = 0).

        ``first`` (+1 or -1) is the branch tried first (e.g. the last one found).
        Returns the load acceleration and the contact forces. Raises
        :class:`GraspUnbounded` if the arms are so light that no bounded squeeze
        exists (the quadratic's leading coefficient is not positive) and
        :class:`GraspSingular` if the relation cannot be solved.
        """
        # Plain floats: a 3 x 3 problem is cheaper in Python arithmetic than in
        # numpy calls (this runs at every plant evaluation of a held load).
        n = self._n  # type: ignore[attr-defined]
        g = self._g  # type: ignore[attr-defined]
        m, c = self.mass, self._c  # type: ignore[attr-defined]
        a0l, G1l, G2l = a0.tolist(), G1.tolist(), G2.tolist()
        r3 = range(3)
        G1n = [sum(G1l[i][j] * n[j] for j in r3) for i in r3]
        G2n = [sum(G2l[i][j] * n[j] for j in r3) for i in r3]
        # Shared by both branches: G1 L1 + G2 L2 = -(G1 + G2) P m / 2 - m G_k n n^T
        # (k = 2 on the f_n >= 0 branch, k = 1 on the other), P = I - n n^T.
        GP = [[-0.5 * m * ((G1l[i][j] + G2l[i][j]) - (G1n[i] + G2n[i]) * n[j]) for j in r3] for i in r3]
        dn = [G1n[i] - G2n[i] for i in r3]
        best: tuple[float, list[float]] | None = None
        for sign in (first, -first):
            # f_n >= 0 (sign +): N1 = N, N2 = N + f_n; f_n <= 0 (sign -): N1 = N - f_n, N2 = N.
            Gkn = G2n if sign > 0 else G1n
            GL = [[GP[i][j] - m * Gkn[i] * n[j] for j in r3] for i in r3]
            A = [[(1.0 if i == j else 0.0) - GL[i][j] for j in r3] for i in r3]
            rhs = [a0l[i] - sum(GL[i][j] * g[j] for j in r3) for i in r3]
            inv = _inverse3(A)
            alpha = [sum(inv[i][j] * rhs[j] for j in r3) for i in r3]
            beta = [sum(inv[i][j] * dn[j] for j in r3) for i in r3]
            d = [alpha[i] - g[i] for i in r3]
            dn_ = sum(d[i] * n[i] for i in r3)
            bn = sum(beta[i] * n[i] for i in r3)
            u = [m * (d[i] - dn_ * n[i]) for i in r3]  # m P (alpha - g)
            w = [m * (beta[i] - bn * n[i]) for i in r3]  # m P beta
            qa = 1.0 - c * c * sum(x * x for x in w)
            qb = -2.0 * c * c * sum(u[i] * w[i] for i in r3)
            qc = -c * c * sum(x * x for x in u)
            if qa <= 0.0:
                raise GraspUnbounded(math.sqrt(1.0 - qa), self.mu, self.safety)
            N = (-qb + math.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa)
            a = [alpha[i] + beta[i] * N for i in r3]
            f_n = m * (dn_ + bn * N)  # m n . (a - g)
            violation = max(0.0, -sign * f_n)
            if violation == 0.0:
                arr = np.array(a)
                return arr, self._forces(arr)
            if best is None or violation < best[0]:
                best = (violation, a)
        assert best is not None
        arr = np.array(best[1])
        return arr, self._forces(arr)
