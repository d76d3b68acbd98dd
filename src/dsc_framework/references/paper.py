r"""The paper's references (sec. 4, eq. 24-26): the tips' approach and the
load's transport on a "line" (the reading of docs/paper.md, C1) or an "arc" (our choice)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .paths import exp_profile
from .task import TaskSample

__all__ = ["PaperReference"]


@dataclass(frozen=True)
class PaperReference:
    r"""The paper's references (sec. 4; numbers of Table 1 and docs/paper.md).

    Approach, ``t < t_grasp`` (eq. 24), each tip:
    ``p(t) = p_f + (p_i - p_f) exp(-10 t^2)``.
    Transport, ``t >= t_grasp`` (eq. 25-26), the load centre:
    ``c(t) = c_f + (c_i - c_f) exp(-10 (t - t_grasp)^2)`` with
    ``c_i = (x0 - r_m, y0)``, ``c_f = (x0 + r_m, y0)`` ("line", the reading of
    docs/paper.md, C1), or along the upper half circle of radius r_m about (x0, y0),
    ``phi = pi exp(-10 (t - t_grasp)^2)`` ("arc", our choice). Tips during
    transport: ``c +- (d1/2, 0)``. Before the grasp the load rests at c_i.
    """

    path: str = "line"
    p_i: tuple[tuple[float, float], tuple[float, float]] = ((0.76, 0.6), (-0.76, 0.6))
    p_f: tuple[tuple[float, float], tuple[float, float]] = ((-0.275, 1.4), (-0.525, 1.4))
    center: tuple[float, float] = (0.0, 1.4)  #: (x0, y0) [m]
    radius: float = 0.4  #: r_m [m]
    width: float = 0.25  #: d1 [m], the load's width
    t_grasp: float = 2.0  #: end of the approach [s]
    rate: float = 10.0  #: the exponent's rate [1/s^2] of eq. 24-26

    def __post_init__(self) -> None:
        if self.path not in ("line", "arc"):
            raise InputError(f"unknown path {self.path!r}; valid paths: 'line', 'arc'")
        for name in ("radius", "width", "t_grasp", "rate"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"reference {name} must be a finite number > 0, got {value!r}")

    def sample(self, t: np.ndarray) -> TaskSample:
        """The references at times ``t`` [s] (a 1-D array)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        N = t.size
        p = np.zeros((N, 2, 3))
        pd = np.zeros_like(p)
        pdd = np.zeros_like(p)
        load = np.zeros((N, 3))
        load_d = np.zeros_like(load)
        load_dd = np.zeros_like(load)
        grasp = t >= self.t_grasp
        x0, y0 = self.center
        c_i = np.array([x0 - self.radius, y0, 0.0])
        c_f = np.array([x0 + self.radius, y0, 0.0])
        # Approach (eq. 24).
        e, ed, edd = exp_profile(t, self.rate)
        for k in range(2):
            pi_ = np.array([*self.p_i[k], 0.0])
            pf_ = np.array([*self.p_f[k], 0.0])
            p[:, k] = pf_ + np.outer(e, pi_ - pf_)
            pd[:, k] = np.outer(ed, pi_ - pf_)
            pdd[:, k] = np.outer(edd, pi_ - pf_)
        load[:] = c_i
        # Transport (eq. 25-26).
        tau = np.where(grasp, t - self.t_grasp, 0.0)
        e, ed, edd = exp_profile(tau, self.rate)
        if self.path == "line":
            c = c_f + np.outer(e, c_i - c_f)
            cd = np.outer(ed, c_i - c_f)
            cdd = np.outer(edd, c_i - c_f)
        else:
            phi, phid, phidd = math.pi * e, math.pi * ed, math.pi * edd
            r = self.radius
            cos, sin = np.cos(phi), np.sin(phi)
            c = np.column_stack([x0 + r * cos, y0 + r * sin, np.zeros(N)])
            cd = np.column_stack([-r * sin * phid, r * cos * phid, np.zeros(N)])
            cdd = np.column_stack(
                [-r * cos * phid**2 - r * sin * phidd, -r * sin * phid**2 + r * cos * phidd, np.zeros(N)]
            )
        half = np.array([self.width / 2.0, 0.0, 0.0])
        g = grasp
        load[g], load_d[g], load_dd[g] = c[g], cd[g], cdd[g]
        p[g, 0], p[g, 1] = c[g] + half, c[g] - half
        pd[g, 0] = pd[g, 1] = cd[g]
        pdd[g, 0] = pdd[g, 1] = cdd[g]
        return TaskSample(p, pd, pdd, load, load_d, load_dd, grasp)
