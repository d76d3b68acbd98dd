r"""The paper's closed-form model of the 4-DOF dual-arm robot (Table 1, Appendix).

This module writes out, in plain numpy, the equations of the paper
("Trajectory Tracking Control Design for Dual-Arm Robots Using Dynamic Surface
Controller"): the forward kinematics of eq. 1-2, the interaction forces of
eq. 6-7, and the Appendix's mass matrix, Coriolis vector, friction and
transposed Jacobian, assembled into eq. 8,

.. math::  M(q) \ddot q + C(q, \dot q) \dot q + G(q) + b \dot q = u + J^T(q) F - W

with the errata of ``docs/paper.md`` corrected (each correction cites its
erratum number). Where a printed formula is wrong, a ``printed=True`` switch
returns the paper's literal version, so that the error can be shown.

It exists to **cross-check Pinocchio**: the tests compare it with
:class:`~dsc_framework.model.RobotModel` built from the shipped URDF, and the
``dsc-sim check-model`` command may do the same. It is used nowhere else in the
control path: controllers and the plant get every model term from Pinocchio.

Conventions
-----------
* ``q = (q1, q2, q3, q4)`` [rad]: q1, q2 arm 1 (the right arm, base at
  (+d2/2, 0)), q3, q4 arm 2 (the left arm, base at (-d2/2, 0)); q2 and q4 are
  relative (elbow) angles. ``v`` = q' [rad/s]; torques in [N m].
* ``F = (F1, Fs1y, F2, Fs2y)`` [N] (Appendix): normal forces F1, F2 and the
  friction components Fs1y, Fs2y. The load pushes arm 1's tip with
  (+F1, -Fs1y) and arm 2's tip with (-F2, -Fs2y) in world (x, y)
  (docs/paper.md#interaction-forces).
* Appendix entries ``m_ij``, ``c_i1``, ``J_ij`` use the paper's 1-based
  indices; ``J_ij`` is the (i, j) entry of the matrix J^T (row i = joint i,
  column j = component j of F), see :func:`jacobian_transpose`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError

if TYPE_CHECKING:  # only for the annotation: this module stays pure numpy
    from ..model.description import PaperRobotParameters

__all__ = [
    "AppendixParameters",
    "TABLE1",
    "inertia_constants",
    "mass_matrix",
    "mass_matrix_derivative",
    "coriolis_vector",
    "friction_vector",
    "damping_vector",
    "tip_positions",
    "tip_jacobians",
    "jacobian_transpose",
    "interaction_torque",
    "interaction_forces",
    "forward_dynamics",
]

_PER_LINK = ("m_link", "I_link", "L", "k", "b")


@dataclass(frozen=True)
class AppendixParameters:
    r"""Parameters of the paper's dual-arm robot and load (Table 1).

    Per-link values are 4-tuples, index i-1 for link/joint i (a single number
    is accepted and repeated). Defaults are Table 1's; ``g`` is standard
    gravity.

    Attributes:
        m_link: link masses m_i [kg].
        I_link: link moments of inertia I_i about the centre of mass, about
            the joint axis z [kg m^2].
        L: link lengths L_i [m] (the Appendix's lower-case l_1, l_3 are L_1, L_3).
        k: distance of link i's centre of mass from its joint k_i [m].
        b: viscous joint friction b_i [N m s/rad].
        d1: width of the load [m].
        d2: distance between the two arm bases [m].
        m_load: mass of the load m [kg].
        mu: dry friction coefficient between tips and load [-].
        g: gravitational acceleration [m/s^2].
    """

    m_link: tuple[float, ...] = (1.5, 1.5, 1.5, 1.5)
    I_link: tuple[float, ...] = (0.18, 0.18, 0.18, 0.18)
    L: tuple[float, ...] = (1.2, 1.2, 1.2, 1.2)
    k: tuple[float, ...] = (0.48, 0.48, 0.48, 0.48)
    b: tuple[float, ...] = (110.0, 110.0, 110.0, 110.0)
    d1: float = 0.25
    d2: float = 1.2
    m_load: float = 1.0
    mu: float = 0.35
    g: float = 9.81

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in _PER_LINK:
                arr = np.atleast_1d(np.asarray(value, dtype=float))
                if arr.size == 1:
                    arr = np.repeat(arr, 4)
                if arr.shape != (4,):
                    raise InputError(f"{f.name} must be one number or 4 numbers (links 1..4), got {value!r}")
                object.__setattr__(self, f.name, tuple(float(x) for x in arr))
                values = arr
            else:
                object.__setattr__(self, f.name, float(value))
                values = np.array([float(value)])
            if not np.all(np.isfinite(values)):
                raise InputError(f"{f.name} must be finite, got {value!r}")
            if f.name in ("b", "g") and np.any(values < 0.0):
                raise InputError(f"{f.name} must be >= 0, got {value!r}")
            if f.name not in ("b", "g") and np.any(values <= 0.0):
                raise InputError(f"{f.name} must be > 0, got {value!r}")

    @classmethod
    def from_paper_robot(cls, params: PaperRobotParameters, **load: float) -> AppendixParameters:
        """The parameters matching a :class:`~dsc_framework.model.description.PaperRobotParameters`
        (the URDF generator's), so that the closed form and a generated URDF
        describe the same robot. Load and gravity values come from ``load``
        keywords (``d1``, ``m_load``, ``mu``, ``g``) or Table 1."""
        return cls(
            m_link=(params.link_mass,) * 4,
            I_link=(params.link_inertia,) * 4,
            L=(params.link_length,) * 4,
            k=(params.com_distance,) * 4,
            b=(params.damping,) * 4,
            d2=params.base_distance,
            **load,
        )


#: Table 1's values.
TABLE1 = AppendixParameters()


# ---------------------------------------------------------------- helpers
def _vec(x: object, n: int, name: str) -> np.ndarray:
    """x as a finite float vector of size n, or :class:`InputError`."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as err:
        raise InputError(f"{name} must be a vector of {n} numbers, got {x!r}") from err
    if arr.shape != (n,):
        raise InputError(f"{name} has shape {arr.shape}, expected ({n},)")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} has non-finite entries: {arr}")
    return arr


def _params(p: AppendixParameters | None) -> AppendixParameters:
    return TABLE1 if p is None else p


def inertia_constants(p: AppendixParameters | None = None) -> tuple[float, float, float, float, float, float]:
    r"""The Appendix's constants A1..A6 [kg m^2]:

    A1 = m1 k1^2 + m2 l1^2 + I1,  A2 = m2 k2^2 + I2,  A3 = m2 l1 k2  (arm 1),
    A4 = m3 k3^2 + m4 l3^2 + I3,  A5 = m4 k4^2 + I4,  A6 = m4 l3 k4  (arm 2).
    """
    p = _params(p)
    m1, m2, m3, m4 = p.m_link
    I1, I2, I3, I4 = p.I_link
    L1, _, L3, _ = p.L
    k1, k2, k3, k4 = p.k
    A1 = m1 * k1**2 + m2 * L1**2 + I1
    A2 = m2 * k2**2 + I2
    A3 = m2 * L1 * k2
    A4 = m3 * k3**2 + m4 * L3**2 + I3
    A5 = m4 * k4**2 + I4
    A6 = m4 * L3 * k4
    return A1, A2, A3, A4, A5, A6


# ---------------------------------------------------------------- dynamics terms
def mass_matrix(q: Sequence[float] | np.ndarray, p: AppendixParameters | None = None) -> np.ndarray:
    r"""The inertia matrix M(q) [kg m^2], 4 x 4 (Appendix, m11..m44; eq. 8).

    m11 = A1 + A2 + 2 A3 cos q2,  m12 = m21 = A2 + A3 cos q2,  m22 = A2,
    m33 = A4 + A5 + 2 A6 cos q4,  m34 = m43 = A5 + A6 cos q4,  m44 = A5;
    the two arms do not couple (m13 = m14 = m23 = m24 = 0 and symmetric).
    """
    q = _vec(q, 4, "q")
    A1, A2, A3, A4, A5, A6 = inertia_constants(p)
    c2, c4 = math.cos(q[1]), math.cos(q[3])
    M = np.zeros((4, 4))
    M[0, 0] = A1 + A2 + 2.0 * A3 * c2
    M[0, 1] = M[1, 0] = A2 + A3 * c2
    M[1, 1] = A2
    M[2, 2] = A4 + A5 + 2.0 * A6 * c4
    M[2, 3] = M[3, 2] = A5 + A6 * c4
    M[3, 3] = A5
    return M


def mass_matrix_derivative(
    q: Sequence[float] | np.ndarray, v: Sequence[float] | np.ndarray, p: AppendixParameters | None = None
) -> np.ndarray:
    r"""dM/dt [kg m^2/s] along the motion (q, q'), differentiated from the
    Appendix's m_ij: only the cos q2 and cos q4 terms vary."""
    q = _vec(q, 4, "q")
    v = _vec(v, 4, "v")
    _, _, A3, _, _, A6 = inertia_constants(p)
    d2 = -A3 * math.sin(q[1]) * v[1]
    d4 = -A6 * math.sin(q[3]) * v[3]
    Md = np.zeros((4, 4))
    Md[0, 0] = 2.0 * d2
    Md[0, 1] = Md[1, 0] = d2
    Md[2, 2] = 2.0 * d4
    Md[2, 3] = Md[3, 2] = d4
    return Md


def coriolis_vector(
    q: Sequence[float] | np.ndarray,
    v: Sequence[float] | np.ndarray,
    p: AppendixParameters | None = None,
    printed: bool = False,
) -> np.ndarray:
    r"""Coriolis and centrifugal torques C(q, q') q' [N m], **without** friction.

    These are the Appendix's c11..c41 minus their b_i q_i' terms (the friction
    is :func:`friction_vector`; erratum E3 of docs/paper.md):

    c11 = -A3 sin q2 (q2'^2 + 2 q1' q2'),   c21 = A3 q1'^2 sin q2,
    c31 = -A6 sin q4 (q4'^2 + 2 q3' q4'),   c41 = A6 q3'^2 sin q4.

    The Appendix prints c11 and c31 with ``q1' q2'`` and ``q3' q4'`` not
    doubled; the Euler-Lagrange equations give the factor 2 (erratum E1
    of docs/paper.md). ``printed=True`` returns the printed, wrong, form; it breaks
    the power balance q'^T (M' q' / 2 - C q') = 0.
    """
    q = _vec(q, 4, "q")
    v = _vec(v, 4, "v")
    _, _, A3, _, _, A6 = inertia_constants(p)
    s2, s4 = math.sin(q[1]), math.sin(q[3])
    cross = 1.0 if printed else 2.0  # erratum E1 of docs/paper.md
    return np.array(
        [
            -A3 * s2 * (v[1] ** 2 + cross * v[0] * v[1]),
            A3 * v[0] ** 2 * s2,
            -A6 * s4 * (v[3] ** 2 + cross * v[2] * v[3]),
            A6 * v[2] ** 2 * s4,
        ]
    )


def friction_vector(
    v: Sequence[float] | np.ndarray, p: AppendixParameters | None = None, printed: bool = False
) -> np.ndarray:
    r"""Viscous joint friction d = (b1 q1', b2 q2', b3 q3', b4 q4') [N m]
    (Appendix, vector d; the b_i q_i' terms of c11..c41).

    The Appendix's c41 prints ``b2 q4'``; b4 is meant (erratum E2 of docs/paper.md).
    ``printed=True`` uses b2 in row 4 (no numerical effect with Table 1, where
    every b_i is 110).
    """
    v = _vec(v, 4, "v")
    b = np.array(_params(p).b)
    if printed:
        b[3] = b[1]  # erratum E2 of docs/paper.md: the printed c41 uses b2
    return b * v


def damping_vector(
    q: Sequence[float] | np.ndarray,
    v: Sequence[float] | np.ndarray,
    p: AppendixParameters | None = None,
    printed: bool = False,
) -> np.ndarray:
    r"""The Appendix's "damping matrix" entries c11..c41 [N m]: Coriolis and
    centrifugal torques **plus** viscous friction, C q' + b q'.

    The Appendix's C already contains b_i q_i', while eq. 8 subtracts d = b q'
    again; friction is counted once (erratum E3 of docs/paper.md), so use either this
    vector or :func:`coriolis_vector` + :func:`friction_vector`, never both.
    ``printed=True`` returns the literal entries (errata E1 and E2 of docs/paper.md uncorrected).
    """
    return coriolis_vector(q, v, p, printed=printed) + friction_vector(v, p, printed=printed)


# ---------------------------------------------------------------- kinematics
def tip_positions(q: Sequence[float] | np.ndarray, p: AppendixParameters | None = None) -> np.ndarray:
    r"""World positions [m] of the two arm tips, as rows ``[[x1, y1], [x2, y2]]``.

    Eq. 1-2 without the load offsets d1/2: arm 1 (base (+d2/2, 0))
    x1 = d2/2 + L1 cos q1 + L2 cos(q1 + q2), y1 = L1 sin q1 + L2 sin(q1 + q2);
    arm 2 (base (-d2/2, 0)) x2 = -d2/2 + L3 cos q3 + L4 cos(q3 + q4),
    y2 = L3 sin q3 + L4 sin(q3 + q4). With the load held, eq. 1 gives its
    centre x_m = x1 - d1/2 = x2 + d1/2 and eq. 2 y_m = y1 = y2.
    """
    q = _vec(q, 4, "q")
    p = _params(p)
    L1, L2, L3, L4 = p.L
    q12, q34 = q[0] + q[1], q[2] + q[3]
    return np.array(
        [
            [p.d2 / 2.0 + L1 * math.cos(q[0]) + L2 * math.cos(q12), L1 * math.sin(q[0]) + L2 * math.sin(q12)],
            [-p.d2 / 2.0 + L3 * math.cos(q[2]) + L4 * math.cos(q34), L3 * math.sin(q[2]) + L4 * math.sin(q34)],
        ]
    )


def tip_jacobians(q: Sequence[float] | np.ndarray, p: AppendixParameters | None = None) -> np.ndarray:
    r"""The planar linear Jacobians [m/rad] of the two tips, shape (2, 2, 2):
    ``J[0]`` = d(x1, y1)/d(q1, q2), ``J[1]`` = d(x2, y2)/d(q3, q4)
    (derivatives of eq. 1-2, :func:`tip_positions`)."""
    q = _vec(q, 4, "q")
    L1, L2, L3, L4 = _params(p).L
    s1, c1, s12, c12 = math.sin(q[0]), math.cos(q[0]), math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    s3, c3, s34, c34 = math.sin(q[2]), math.cos(q[2]), math.sin(q[2] + q[3]), math.cos(q[2] + q[3])
    return np.array(
        [
            [[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]],
            [[-L3 * s3 - L4 * s34, -L4 * s34], [L3 * c3 + L4 * c34, L4 * c34]],
        ]
    )


def jacobian_transpose(q: Sequence[float] | np.ndarray, p: AppendixParameters | None = None) -> np.ndarray:
    r"""The Appendix's 4 x 4 matrix J^T(q) [m], entry by entry as printed.

    Entry ``J_ij`` of the Appendix is ``JT[i-1, j-1]``: row i is joint q_i,
    column j is component j of F = (F1, Fs1y, F2, Fs2y), so that
    ``JT @ F`` is the joint torque. Printed:

    J11 = -L1 sin q1 - L2 sin(q1 + q2),  J12 = -L1 cos q1 - L2 cos(q1 + q2),
    J21 = -L2 sin(q1 + q2),              J22 = -L2 cos(q1 + q2),
    J33 =  L3 sin q3 + L4 sin(q3 + q4),  J34 = -L3 cos q3 - L4 cos(q3 + q4),
    J43 =  L4 sin(q3 + q4),              J44 = -L4 cos(q3 + q4),

    J13 = J14 = J23 = J24 = J31 = J32 = J41 = J42 = 0.

    These are the tip Jacobians of :func:`tip_jacobians` with the force
    directions folded in (docs/paper.md#interaction-forces): the load pushes
    tip 1 with (+F1, -Fs1y) and tip 2 with (-F2, -Fs2y), so

    J^T F = J_1^T (F1, -Fs1y) + J_2^T (-F2, -Fs2y),

    i.e. columns (1, 2) of J^T are J_1^T diag(+1, -1) and columns (3, 4) are
    J_2^T diag(-1, -1). Every printed entry, sign included, agrees with this
    reading when the index convention is "row = joint" (``tests/verify/test_appendix.py``
    checks it); read as J (row = force component) instead, J12 and J21 would
    swap, which no sign folding repairs. No erratum here.
    """
    q = _vec(q, 4, "q")
    L1, L2, L3, L4 = _params(p).L
    s1, c1, s12, c12 = math.sin(q[0]), math.cos(q[0]), math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    s3, c3, s34, c34 = math.sin(q[2]), math.cos(q[2]), math.sin(q[2] + q[3]), math.cos(q[2] + q[3])
    JT = np.zeros((4, 4))
    JT[0, 0] = -L1 * s1 - L2 * s12  # J11
    JT[0, 1] = -L1 * c1 - L2 * c12  # J12
    JT[1, 0] = -L2 * s12  # J21
    JT[1, 1] = -L2 * c12  # J22
    JT[2, 2] = L3 * s3 + L4 * s34  # J33
    JT[2, 3] = -L3 * c3 - L4 * c34  # J34
    JT[3, 2] = L4 * s34  # J43
    JT[3, 3] = -L4 * c34  # J44
    return JT


def interaction_torque(
    q: Sequence[float] | np.ndarray, F: Sequence[float] | np.ndarray, p: AppendixParameters | None = None
) -> np.ndarray:
    r"""The joint torque J^T(q) F [N m] of the load's forces (eq. 8, Appendix),
    with F = (F1, Fs1y, F2, Fs2y) [N]."""
    return jacobian_transpose(q, p) @ _vec(F, 4, "F")


# ---------------------------------------------------------------- the load
def interaction_forces(a_load: Sequence[float] | np.ndarray, p: AppendixParameters | None = None) -> np.ndarray:
    r"""The forces F = (F1, Fs1y, F2, Fs2y) [N] that move the load with
    acceleration ``a_load = (x_m'', y_m'')`` [m/s^2] (eq. 6-7).

    With the friction share N = (1/mu) sqrt((m y''/2)^2 + (m g/2)^2) (eq. 4-5
    at equality):

    * x'' >= 0 (eq. 6): F1 = N, F2 = N + m x'';
    * x'' <= 0 (eq. 7): F1 = N - m x'', F2 = N;

    both branches give F2 - F1 = m x'' (eq. 3) and agree at x'' = 0; and
    Fs1y = Fs2y = m y'' / 2 (eq. 3).
    """
    ax, ay = _vec(a_load, 2, "a_load")
    p = _params(p)
    m = p.m_load
    n = math.hypot(m * ay / 2.0, m * p.g / 2.0) / p.mu
    if ax >= 0.0:
        F1, F2 = n, n + m * ax  # eq. 6
    else:
        F1, F2 = n - m * ax, n  # eq. 7
    fs = m * ay / 2.0  # eq. 3
    return np.array([F1, fs, F2, fs])


# ---------------------------------------------------------------- eq. 8
def forward_dynamics(
    q: Sequence[float] | np.ndarray,
    v: Sequence[float] | np.ndarray,
    u: Sequence[float] | np.ndarray,
    F: Sequence[float] | np.ndarray | None = None,
    W: Sequence[float] | np.ndarray | None = None,
    p: AppendixParameters | None = None,
    *,
    printed: bool = False,
) -> np.ndarray:
    r"""Joint accelerations q'' [rad/s^2] of eq. 8, corrected:

    .. math::  M(q) \ddot q = u + J^T(q) F - W - C(q, \dot q) \dot q - G(q) - b \dot q

    with G = 0 (Appendix: the joint axes are vertical). The sign of J^T F is
    eq. 8's (erratum E4 of docs/paper.md: eq. 17's -J^T F is wrong), friction is
    counted once (erratum E3 of docs/paper.md) and c11, c31 carry the factor 2 (erratum E1 of docs/paper.md).

    Args:
        q: joint angles [rad], (q1, q2, q3, q4).
        v: joint velocities [rad/s].
        u: control torques [N m].
        F: interaction forces (F1, Fs1y, F2, Fs2y) [N]; zero when omitted.
        W: disturbance torques [N m], subtracted (eq. 8); zero when omitted.
        p: parameters; Table 1 when omitted.
        printed: the literal paper instead: the printed "damping matrix" C
            (with b q' inside, errata E1 and E2 of docs/paper.md) **and** eq. 8's d = b q', so
            friction counts twice.
    """
    v = _vec(v, 4, "v")
    rhs = _vec(u, 4, "u").copy()
    if F is not None:
        rhs += interaction_torque(q, F, p)
    if W is not None:
        rhs -= _vec(W, 4, "W")
    if printed:
        rhs -= damping_vector(q, v, p, printed=True) + friction_vector(v, p)
    else:
        rhs -= coriolis_vector(q, v, p) + friction_vector(v, p)
    return np.linalg.solve(mass_matrix(q, p), rhs)
