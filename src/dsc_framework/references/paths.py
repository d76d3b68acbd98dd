r"""Task-space paths with exact derivatives: time profiles, path segments
(point, line, circle or arc, spline through waypoints), piecewise paths of a
point, and orientation references of a frame.

Every function of time here returns the value and its first two derivatives,
exactly (no finite differences), so joint references built from them are
consistent to rounding error.

Profiles s(tau) from 0 to 1, tau = t - t0 [s]:

* ``"min-jerk"``: s = 10 u^3 - 15 u^4 + 6 u^5, u = tau / duration (clamped to
  [0, 1]): starts and ends at rest, no acceleration jump;
* ``"linear"``: s = u (constant speed; it jumps in velocity at both ends);
* ``"exp"``: s = 1 - exp(-rate tau^2), the paper's eq. 24-26 (rate 10 1/s^2),
  which never quite ends (it needs no duration).

A segment starts at ``t0`` and lasts until the next segment's ``t0`` (the last
one to the end of the run). Where a segment's ``start`` is not given it is
where the path is at that ``t0`` (the previous segment, or the path's start
point for the first), so the path is continuous.

Settings come in as plain dictionaries (from TOML); errors are
:class:`~dsc_framework.errors.SettingError` carrying the key path (:mod:`.settings`), so that a scenario file can point
at the offending line.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import InputError, SettingError
from .settings import KeyPath, check_keys, read_number, read_vec3, read_vector

__all__ = [
    "PROFILES",
    "SEGMENT_KINDS",
    "Segment",
    "PointSegment",
    "LineSegment",
    "CircleSegment",
    "SplineSegment",
    "PointPath",
    "Orientation",
    "SEGMENT_KEYS",
    "exp_profile",
    "profile",
    "parse_segment",
    "parse_path",
    "parse_orientation",
]

#: Time profiles of line and circle segments.
PROFILES = ("min-jerk", "linear", "exp")
#: Segment kinds.
SEGMENT_KINDS = ("point", "line", "circle", "spline")


# ---------------------------------------------------------------------- profiles
def exp_profile(tau: np.ndarray | float, rate: float = 10.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""``e(tau) = exp(-rate tau^2)`` and its first two derivatives (eq. 24-26 use rate 10).

    e' = -2 rate tau e, e'' = (4 rate^2 tau^2 - 2 rate) e.
    """
    tau = np.asarray(tau, dtype=float)
    e = np.exp(-rate * tau * tau)
    return e, -2.0 * rate * tau * e, (4.0 * rate * rate * tau * tau - 2.0 * rate) * e


def profile(
    kind: str, tau: np.ndarray, duration: float | None = None, rate: float = 10.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s(tau), s'(tau) [1/s], s''(tau) [1/s^2] of a time profile (module docstring)."""
    tau = np.asarray(tau, dtype=float)
    if kind == "exp":
        e, ed, edd = exp_profile(tau, rate)
        return 1.0 - e, -ed, -edd
    assert duration is not None and duration > 0
    u = np.clip(tau / duration, 0.0, 1.0)
    inside = (tau >= 0) & (tau < duration)
    if kind == "linear":
        return u, np.where(inside, 1.0 / duration, 0.0), np.zeros_like(u)
    if kind == "min-jerk":
        s = u**3 * (10.0 - 15.0 * u + 6.0 * u * u)
        sd = 30.0 * u * u * (1.0 - u) ** 2 / duration
        sdd = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / duration**2
        return s, np.where(inside, sd, 0.0), np.where(inside, sdd, 0.0)
    raise InputError(f"unknown profile {kind!r}; valid profiles: {list(PROFILES)}")


# ---------------------------------------------------------------------- reading settings
def _profile_settings(
    d: Mapping[str, Any], where: KeyPath, default: str = "min-jerk"
) -> tuple[str, float | None, float]:
    kind = d.get("profile", default)
    if kind not in PROFILES:
        raise SettingError((*where, "profile"), f"unknown profile {kind!r}; valid profiles: {list(PROFILES)}")
    rate = read_number(d, "rate", where, 10.0, positive=True)
    if kind == "exp":
        if "duration" in d:
            raise SettingError((*where, "duration"), "the 'exp' profile has no duration (it uses rate)")
        return kind, None, rate
    if "rate" in d:
        raise SettingError((*where, "rate"), f"rate belongs to the 'exp' profile, not {kind!r}")
    return kind, read_number(d, "duration", where, positive=True), rate


# ---------------------------------------------------------------------- segments
@dataclass(frozen=True)
class Segment:
    """A piece of a point's path from ``t0`` [s] on; ``start`` [m] where it begins
    (None: where the path is at ``t0``)."""

    t0: float
    start: np.ndarray | None

    def evaluate(self, tau: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [m], velocity [m/s] and acceleration [m/s^2], each (M, 3), at
        ``tau = t - t0`` [s] (>= 0), the segment beginning at ``start``."""
        raise NotImplementedError


@dataclass(frozen=True)
class PointSegment(Segment):
    """Hold a position (``position``, or where the path is at ``t0``)."""

    position: np.ndarray | None = None

    def evaluate(self, tau: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p = self.position if self.position is not None else start
        z = np.zeros((tau.size, 3))
        return np.tile(p, (tau.size, 1)), z, z.copy()


@dataclass(frozen=True)
class LineSegment(Segment):
    """A straight line from ``start`` to ``end`` with a time profile."""

    end: np.ndarray = field(default_factory=lambda: np.zeros(3))
    profile: str = "min-jerk"
    duration: float | None = 1.0
    rate: float = 10.0

    def evaluate(self, tau: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = start - self.end
        if self.profile == "exp":  # the paper's form (eq. 24): p = p_f + (p_i - p_f) exp(-rate tau^2)
            e, ed, edd = exp_profile(tau, self.rate)
            return self.end + np.outer(e, d), np.outer(ed, d), np.outer(edd, d)
        s, sd, sdd = profile(self.profile, tau, self.duration, self.rate)
        return start + np.outer(s, -d), np.outer(sd, -d), np.outer(sdd, -d)


@dataclass(frozen=True)
class CircleSegment(Segment):
    r"""An arc of a circle about the line through ``center`` along ``axis``,
    swept by ``angle`` [rad] (right hand about ``axis``; 2 pi = a full turn)
    with a time profile. It begins at ``start``, which fixes the radius and
    the circle's plane (normal to the axis through the start; ``center`` may be
    any point of the axis); or, with ``radius`` given, it lies in the plane
    through ``center`` and begins at angle ``phase`` from the in-plane axis e1
    (the world x axis projected on the plane; y if the axis is along x)."""

    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    angle: float = 2.0 * math.pi
    radius: float | None = None
    phase: float = 0.0
    profile: str = "linear"
    duration: float | None = 1.0
    rate: float = 10.0

    def basis(self, start: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, np.ndarray, float]:
        """(centre, radius, e1, e2, angle at the start) of the circle through ``start``."""
        n = self.axis
        if self.radius is not None:
            ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            e1 = ref - (ref @ n) * n
            e1 /= np.linalg.norm(e1)
            return self.center, self.radius, e1, np.cross(n, e1), self.phase
        d = start - self.center
        off = float(d @ n)
        radial = d - off * n
        r = float(np.linalg.norm(radial))
        if r < 1e-9:
            raise InputError(
                f"circle: the start point {np.round(start, 6).tolist()} is on the circle's axis "
                "(through the centre): give a start point off the axis, or a radius"
            )
        e1 = radial / r
        return self.center + off * n, r, e1, np.cross(n, e1), 0.0

    def evaluate(self, tau: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        center, r, e1, e2, th0 = self.basis(start)
        s, sd, sdd = profile(self.profile, tau, self.duration, self.rate)
        th, thd, thdd = th0 + self.angle * s, self.angle * sd, self.angle * sdd
        c, sn = np.cos(th), np.sin(th)
        u = np.outer(c, e1) + np.outer(sn, e2)  # radial unit vector
        w = -np.outer(sn, e1) + np.outer(c, e2)  # its derivative with respect to the angle
        p = center + r * u
        pd = r * thd[:, None] * w
        pdd = r * (thdd[:, None] * w - (thd * thd)[:, None] * u)
        return p, pd, pdd


@dataclass(frozen=True)
class SplineSegment(Segment):
    """A cubic spline through ``points`` [m] at ``times`` [s] after ``t0``,
    starting and ending at rest (clamped); the segment's start is prepended at
    time 0 when the first time is > 0. After the last time it holds the last point."""

    points: np.ndarray = field(default_factory=lambda: np.zeros((1, 3)))
    times: np.ndarray = field(default_factory=lambda: np.zeros(1))

    def evaluate(self, tau: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from scipy.interpolate import CubicSpline

        times, points = self.times, self.points
        if times[0] > 0:
            times = np.concatenate([[0.0], times])
            points = np.vstack([start, points])
        if times.size < 2:
            raise InputError("spline needs at least two points (the start and one waypoint)")
        cs = CubicSpline(times, points, axis=0, bc_type="clamped")
        x = np.clip(tau, times[0], times[-1])
        inside = ((tau >= times[0]) & (tau <= times[-1]))[:, None]
        return cs(x), np.where(inside, cs(x, 1), 0.0), np.where(inside, cs(x, 2), 0.0)


#: The keys each segment kind takes.
SEGMENT_KEYS: dict[str, tuple[str, ...]] = {
    "point": ("kind", "t0", "position"),
    "line": ("kind", "t0", "start", "end", "profile", "duration", "rate"),
    "circle": ("kind", "t0", "start", "center", "axis", "angle", "radius", "phase", "profile", "duration", "rate"),
    "spline": ("kind", "t0", "start", "points", "times"),
}


def parse_segment(d: Any, where: KeyPath, t0_default: float, offset: np.ndarray) -> Segment:
    """A segment from its settings; coordinates are shifted by ``offset`` [m]
    (the path's origin). ``t0`` defaults to ``t0_default``."""
    if not isinstance(d, Mapping):
        raise SettingError(where, f"a segment must be a table, got {d!r}")
    kind = d.get("kind")
    if kind not in SEGMENT_KINDS:
        raise SettingError((*where, "kind"), f"unknown segment kind {kind!r}; valid kinds: {list(SEGMENT_KINDS)}")
    check_keys(d, SEGMENT_KEYS[kind], where, f"a {kind!r} segment")
    t0 = read_number(d, "t0", where, t0_default, nonneg=True)
    start = read_vec3(d, "start", where)
    start = None if start is None else start + offset
    if kind == "point":
        pos = read_vec3(d, "position", where)
        return PointSegment(t0, None, None if pos is None else pos + offset)
    if kind == "line":
        end = read_vec3(d, "end", where)
        if end is None:
            raise SettingError((*where, "end"), "is required")
        prof, duration, rate = _profile_settings(d, where)
        return LineSegment(t0, start, end + offset, prof, duration, rate)
    if kind == "circle":
        center = read_vec3(d, "center", where)
        if center is None:
            raise SettingError((*where, "center"), "is required")
        axis = read_vec3(d, "axis", where, [0.0, 0.0, 1.0])
        assert axis is not None
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise SettingError((*where, "axis"), "must be a non-zero vector")
        radius = None if "radius" not in d else read_number(d, "radius", where, positive=True)
        if radius is not None and start is not None:
            raise SettingError((*where, "radius"), "give either start or radius, not both")
        prof, duration, rate = _profile_settings(d, where, "linear")
        return CircleSegment(
            t0,
            start,
            center + offset,
            axis / norm,
            read_number(d, "angle", where, 2.0 * math.pi),
            radius,
            read_number(d, "phase", where, 0.0),
            prof,
            duration,
            rate,
        )
    # spline
    pts = d.get("points")
    if not isinstance(pts, list) or not pts:
        raise SettingError((*where, "points"), f"must be a list of points [[x, y, z], ...], got {pts!r}")
    points = np.array([read_vector(p, 3, (*where, "points", i), "numbers [m]") for i, p in enumerate(pts)]) + offset
    times = d.get("times")
    if not isinstance(times, list) or len(times) != len(pts):
        raise SettingError((*where, "times"), f"must be a list of {len(pts)} times [s] (one per point), got {times!r}")
    tv = read_vector(times, len(pts), (*where, "times"), "times [s]")
    if tv[0] < 0 or np.any(np.diff(tv) <= 0):
        raise SettingError((*where, "times"), f"must start at >= 0 and increase, got {times!r}")
    return SplineSegment(t0, start, points, tv)


@dataclass(frozen=True)
class PointPath:
    """A point's path: segments in time order (the first from its ``t0`` on;
    before it the path rests at its start point)."""

    segments: tuple[Segment, ...] = ()

    @property
    def t_start(self) -> float:
        return self.segments[0].t0 if self.segments else 0.0

    def sample(self, t: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration (N, 3) at times ``t`` (sorted), the
        path starting at ``start`` [m]."""
        t = np.asarray(t, dtype=float)
        p = np.tile(np.asarray(start, dtype=float), (t.size, 1))
        pd = np.zeros_like(p)
        pdd = np.zeros_like(p)
        here = np.asarray(start, dtype=float)
        for i, seg in enumerate(self.segments):
            t1 = self.segments[i + 1].t0 if i + 1 < len(self.segments) else math.inf
            s0 = seg.start if seg.start is not None else here
            m = (t >= seg.t0) & (t < t1)
            if np.any(m):
                p[m], pd[m], pdd[m] = seg.evaluate(t[m] - seg.t0, s0)
            if i + 1 < len(self.segments):
                here = seg.evaluate(np.array([t1 - seg.t0]), s0)[0][0]
        return p, pd, pdd

    def jumps(self, start: np.ndarray, tol: float = 1e-6) -> list[tuple[float, float]]:
        """(time [s], size [m]) of each position jump where a segment with an
        explicit start does not begin where the path is."""
        out = []
        here = np.asarray(start, dtype=float)
        for i, seg in enumerate(self.segments):
            s0 = seg.start if seg.start is not None else here
            gap = float(np.linalg.norm(s0 - here))
            if gap > tol:
                out.append((seg.t0, gap))
            if i + 1 < len(self.segments):
                here = seg.evaluate(np.array([self.segments[i + 1].t0 - seg.t0]), s0)[0][0]
        return out


def parse_path(segments: Any, where: KeyPath, offset: np.ndarray) -> PointPath:
    """A :class:`PointPath` from a list of segment tables (see :func:`parse_segment`)."""
    if not isinstance(segments, list):
        raise SettingError(where, f"segments must be a list of tables, got {segments!r}")
    out: list[Segment] = []
    t_prev = 0.0
    for i, d in enumerate(segments):
        seg = parse_segment(d, (*where, i), t_prev, offset)
        if out and seg.t0 <= out[-1].t0:
            raise SettingError(
                (*where, i, "t0"),
                f"segments must start in time order: t0 = {seg.t0:g} s is not after "
                f"the previous segment's t0 = {out[-1].t0:g} s",
            )
        ends = getattr(seg, "duration", None)
        if isinstance(seg, SplineSegment):
            ends = float(seg.times[-1])
        t_prev = seg.t0 + (ends if ends is not None else 0.0)
        out.append(seg)
    return PointPath(tuple(out))


# ---------------------------------------------------------------------- orientation
@dataclass(frozen=True)
class Orientation:
    r"""A frame's orientation reference.

    * ``mode = "free"``: not tracked (position rows only);
    * ``"hold"``: the frame's initial orientation, constant;
    * ``"fixed"``: the constant world orientation ``rpy`` [rad];
    * ``"rotate"``: R(t) = exp(rate (t - t0) axis) R0 for t >= t0 (R0 = ``rpy``
      when given, else the initial orientation), a constant angular velocity
      ``rate`` [rad/s] about the world ``axis``.
    """

    mode: str = "free"
    rpy: np.ndarray | None = None
    axis: np.ndarray | None = None
    rate: float = 0.0
    t0: float = 0.0

    @property
    def tracked(self) -> bool:
        return self.mode != "free"

    def sample(self, t: np.ndarray, R_initial: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """R (N, 3, 3), angular velocity (N, 3) [rad/s] and acceleration (N, 3), world axes."""
        N = t.size
        R0 = pin.rpy.rpyToMatrix(*self.rpy) if self.rpy is not None else np.asarray(R_initial, dtype=float)
        R = np.tile(R0, (N, 1, 1))
        w = np.zeros((N, 3))
        if self.mode == "rotate":
            assert self.axis is not None
            m = t >= self.t0
            for k in np.flatnonzero(m):
                R[k] = pin.exp3(self.axis * self.rate * (t[k] - self.t0)) @ R0
            w[m] = self.axis * self.rate
        return R, w, np.zeros((N, 3))


def parse_orientation(value: Any, where: KeyPath) -> Orientation:
    """An :class:`Orientation` from ``"free"``, ``"hold"``, ``[roll, pitch, yaw]``
    or a table ``{axis = [...], rate = ..., rpy = [...], t0 = ...}``."""
    if value is None or value == "free":
        return Orientation("free")
    if value == "hold":
        return Orientation("hold")
    if isinstance(value, list):
        return Orientation("fixed", rpy=read_vector(value, 3, where, "angles [rad] (roll, pitch, yaw)"))
    if isinstance(value, Mapping):
        check_keys(value, ("axis", "rate", "rpy", "t0"), where, "a rotating orientation")
        axis = read_vec3(value, "axis", where)
        if axis is None:
            raise SettingError((*where, "axis"), "is required")
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise SettingError((*where, "axis"), "must be a non-zero vector")
        rpy = value.get("rpy")
        return Orientation(
            "rotate",
            rpy=None if rpy is None else read_vector(rpy, 3, (*where, "rpy"), "angles [rad]"),
            axis=axis / norm,
            rate=read_number(value, "rate", where),
            t0=read_number(value, "t0", where, 0.0, nonneg=True),
        )
    raise SettingError(where, f"must be 'free', 'hold', [roll, pitch, yaw] or a table {{axis, rate}}, got {value!r}")
