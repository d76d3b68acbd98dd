r"""References: task-space paths with exact derivatives, inverse kinematics, and
joint references tabulated at the control rate before a run.

* :class:`PaperReference` — the paper's tip and load references: the approach
  (eq. 24) and the transport (eq. 25-26) on a "line" (SCENARIO.md's reading) or
  an "arc" (our choice).
* :class:`TaskReference` — any robot: a path (:mod:`.paths`: points, lines,
  circles, splines) and an orientation reference per tool frame, and
  optionally the path of a load carried between two of them (the tips then
  follow the load from the grasp on). The paper's reference is one instance
  (``tests/test_generic_scenarios.py``).
* :class:`JointSpaceReference` — sinusoids or splines through waypoints, per
  joint coordinate.
* :class:`TwoLinkIK` (analytic, planar 2-link chains) and
  :class:`DampedLeastSquaresIK` (any model, positions and orientations) —
  inverse kinematics on Pinocchio.
* :func:`tabulate_joint_reference` turns task-space references into joint
  references q, v, a at the ticks: q from IK, v from ``J v = x'`` (minimum
  norm) and a its exact time derivative, ``J a = x'' - J' v`` plus, for a
  redundant robot, the null-space part of d/dt (J^+ x') (so that a is the
  derivative of v, not only a solution of the task equation).
* :func:`limit_violations` — where a joint reference leaves the URDF's
  position or velocity limits (the scenario warns).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import IKError, InputError
from ..model.robot import RobotModel
from .paths import (
    Orientation,
    PointPath,
    SettingError,
    _check_keys,
    _number,
    _vector,
    parse_orientation,
    parse_path,
)

__all__ = [
    "exp_profile",
    "PaperReference",
    "TaskSample",
    "FrameTask",
    "LoadTask",
    "TaskReference",
    "JointSpaceReference",
    "JointReference",
    "TwoLinkIK",
    "DampedLeastSquaresIK",
    "REFERENCE_KINDS",
    "task_reference",
    "joint_space_reference",
    "tabulate_joint_reference",
    "limit_violations",
    "joint_space_tabulate",
    "chain_reach",
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def exp_profile(tau: np.ndarray | float, rate: float = 10.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""``e(tau) = exp(-rate tau^2)`` and its first two derivatives (eq. 24-26 use rate 10).

    e' = -2 rate tau e, e'' = (4 rate^2 tau^2 - 2 rate) e.
    """
    tau = np.asarray(tau, dtype=float)
    e = np.exp(-rate * tau * tau)
    return e, -2.0 * rate * tau * e, (4.0 * rate * rate * tau * tau - 2.0 * rate) * e


@dataclass(frozen=True)
class TaskSample:
    """Task-space reference at given times: tool-frame positions (N, F, 3) with
    velocities and accelerations, the load centre (N, 3) with derivatives, and
    whether the load is held (N,).

    Orientation (optional): ``oriented[i]`` says whether frame i's orientation
    is tracked; then ``R`` (N, F, 3, 3) is its world orientation, ``w`` and
    ``wd`` (N, F, 3) its angular velocity [rad/s] and acceleration [rad/s^2]
    in world axes (entries of untracked frames are unused)."""

    p: np.ndarray
    pd: np.ndarray
    pdd: np.ndarray
    load: np.ndarray
    load_d: np.ndarray
    load_dd: np.ndarray
    grasp: np.ndarray
    R: np.ndarray | None = None
    w: np.ndarray | None = None
    wd: np.ndarray | None = None
    oriented: tuple[bool, ...] = ()


@dataclass(frozen=True)
class PaperReference:
    r"""The paper's references (sec. 4; numbers of Table 1 and SCENARIO.md).

    Approach, ``t < t_grasp`` (eq. 24), each tip:
    ``p(t) = p_f + (p_i - p_f) exp(-10 t^2)``.
    Transport, ``t >= t_grasp`` (eq. 25-26), the load centre:
    ``c(t) = c_f + (c_i - c_f) exp(-10 (t - t_grasp)^2)`` with
    ``c_i = (x0 - r_m, y0)``, ``c_f = (x0 + r_m, y0)`` ("line", SCENARIO.md's
    reading), or along the upper half circle of radius r_m about (x0, y0),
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


# ---------------------------------------------------------------------- generic task references
#: Reference kinds of a scenario's ``[reference]``.
REFERENCE_KINDS = ("paper", "task", "joint")
#: Where a path's coordinates are measured from.
FRAME_ORIGINS = ("world", "initial")
LOAD_ORIGINS = ("world", "grasp")


@dataclass(frozen=True)
class FrameTask:
    """One tool frame's task: its path, orientation and the origin of its coordinates.

    ``origin = "initial"``: the path's coordinates are offsets [m] from the
    frame's initial position; ``"world"``: world coordinates. The path starts
    (where its first segment gives no ``start``) at the frame's initial position.
    """

    frame: str
    path: PointPath
    orientation: Orientation
    origin: str = "world"


@dataclass(frozen=True)
class LoadTask:
    """The path of the load's centre from the grasp on (the grasp starts at its
    first segment's ``t0``). ``origin = "grasp"``: coordinates are offsets [m]
    from the grasp point (the midpoint of the two tips' references at the grasp
    start); ``"world"``: world coordinates. It starts at the grasp point unless
    its first segment gives ``start``."""

    path: PointPath
    origin: str = "world"
    width: float | None = None
    normal: np.ndarray | None = None

    @property
    def t_grasp(self) -> float:
        return self.path.t_start


@dataclass(frozen=True)
class TaskReference:
    r"""Task-space references for the tool frames, optionally with a load.

    Before the grasp each frame follows its own path. From the grasp start on
    the load's centre c(t) follows the load path and the two grasping frames
    (contacts 1 and 2, the first two tool frames) follow it rigidly:
    ``p_1 = c + (w/2) n``, ``p_2 = c - (w/2) n``, with the load width w and the
    fixed unit normal n from contact 2 to contact 1 (by default both from the
    frames' references at the grasp start); further tool frames keep their own
    paths. Before the grasp the load rests at its start.
    """

    frames: tuple[FrameTask, ...]
    load: LoadTask | None = None

    @property
    def frame_names(self) -> list[str]:
        return [f.frame for f in self.frames]

    @property
    def oriented(self) -> tuple[bool, ...]:
        return tuple(f.orientation.tracked for f in self.frames)

    def sample(self, t: np.ndarray, initial: Sequence[pin.SE3]) -> TaskSample:
        """The references at times ``t`` [s], the frames starting at the world
        placements ``initial`` (one per frame).

        Raises:
            InputError: the tips do not end their approach on the load's faces
                (their distance is not the load's width), or the load's path
                does not start between them.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        N, F = t.size, len(self.frames)
        p = np.zeros((N, F, 3))
        pd = np.zeros_like(p)
        pdd = np.zeros_like(p)
        R = np.zeros((N, F, 3, 3))
        w = np.zeros((N, F, 3))
        wd = np.zeros((N, F, 3))
        for i, (ft, M0) in enumerate(zip(self.frames, initial, strict=True)):
            p0 = np.array(M0.translation)
            offset = p0 if ft.origin == "initial" else np.zeros(3)
            pi, pdi, pddi = ft.path.sample(t, p0 - offset)
            p[:, i], pd[:, i], pdd[:, i] = pi + offset, pdi, pddi
            R[:, i], w[:, i], wd[:, i] = ft.orientation.sample(t, np.array(M0.rotation))
        load = np.full((N, 3), np.nan)
        load_d = np.zeros((N, 3))
        load_dd = np.zeros((N, 3))
        grasp = np.zeros(N, dtype=bool)
        if self.load is not None:
            load, load_d, load_dd, grasp = self._carry(t, p, pd, pdd, initial)
        return TaskSample(p, pd, pdd, load, load_d, load_dd, grasp, R, w, wd, self.oriented)

    def grasp_geometry(self, initial: Sequence[pin.SE3]) -> tuple[np.ndarray, float, np.ndarray]:
        """(grasp point [m], load width [m], unit normal) at the grasp start."""
        assert self.load is not None
        tg = np.array([self.load.t_grasp])
        ends = []
        for ft, M0 in zip(self.frames[:2], initial[:2], strict=True):
            p0 = np.array(M0.translation)
            offset = p0 if ft.origin == "initial" else np.zeros(3)
            ends.append(ft.path.sample(tg, p0 - offset)[0][0] + offset)
        gap = ends[0] - ends[1]
        dist = float(np.linalg.norm(gap))
        width = self.load.width if self.load.width is not None else dist
        if self.load.normal is not None:
            n = self.load.normal
        elif dist > 1e-9:
            n = gap / dist
        else:
            raise InputError(
                f"at the grasp start t = {tg[0]:g} s both grasping frames' references are at "
                f"{np.round(ends[0], 6).tolist()}: give the load a normal, or end the approach on its faces"
            )
        if np.max(np.abs(gap - width * n)) > 1e-6:
            raise InputError(
                f"at the grasp start t = {tg[0]:g} s the references of {self.frames[0].frame!r} and "
                f"{self.frames[1].frame!r} are {np.round(ends[0], 6).tolist()} and {np.round(ends[1], 6).tolist()} "
                f"({dist:.6g} m apart), but a load {width:.6g} m wide along the normal {np.round(n, 6).tolist()} "
                "needs them at centre +- (width / 2) normal: end their approach on the load's faces"
            )
        return 0.5 * (ends[0] + ends[1]), width, n

    def _carry(
        self, t: np.ndarray, p: np.ndarray, pd: np.ndarray, pdd: np.ndarray, initial: Sequence[pin.SE3]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        assert self.load is not None
        if len(self.frames) < 2:
            raise InputError("a load needs two tool frames (contacts 1 and 2)")
        mid, width, n = self.grasp_geometry(initial)
        offset = mid if self.load.origin == "grasp" else np.zeros(3)
        c, cd, cdd = self.load.path.sample(t, mid - offset)
        c = c + offset
        start = self.load.path.segments[0].start
        c_start = (start + offset) if start is not None else mid
        if np.max(np.abs(c_start - mid)) > 1e-6:
            raise InputError(
                f"the load's path starts at {np.round(c_start, 6).tolist()}, but at the grasp start "
                f"t = {self.load.t_grasp:g} s the tips hold it at {np.round(mid, 6).tolist()} "
                "(omit the first segment's start to begin where they hold it)"
            )
        g = t >= self.load.t_grasp
        N = t.size
        load = np.tile(c_start, (N, 1))
        load_d = np.zeros((N, 3))
        load_dd = np.zeros((N, 3))
        load[g], load_d[g], load_dd[g] = c[g], cd[g], cdd[g]
        half = (width / 2.0) * n
        p[g, 0], p[g, 1] = c[g] + half, c[g] - half
        pd[g, 0] = pd[g, 1] = cd[g]
        pdd[g, 0] = pdd[g, 1] = cdd[g]
        return load, load_d, load_dd, g


def task_reference(
    settings: Mapping[str, Any],
    tool_frames: Sequence[str],
    *,
    where: tuple[str | int, ...] = ("reference",),
    load_width: float | None = None,
    load_normal: Sequence[float] | None = None,
) -> TaskReference:
    """A :class:`TaskReference` from a scenario's ``[reference]`` table (kind "task").

    Settings: ``frames`` (a table per tool frame: ``segments``, ``origin``,
    ``orientation``; tool frames without one hold their initial position and
    orientation ``"free"``), ``load`` (``segments``, ``origin``), and ``kind``.
    Errors are :class:`~.paths.SettingError` with the key path.
    """
    _check_keys(settings, ("kind", "frames", "load"), where, "a task reference")
    frames_d = settings.get("frames", {})
    if not isinstance(frames_d, Mapping):
        raise SettingError((*where, "frames"), f"must be a table of tool frames, got {frames_d!r}")
    for name in frames_d:
        if name not in tool_frames:
            raise SettingError(
                (*where, "frames", name), f"{name!r} is not a tool frame; tool frames: {list(tool_frames)}"
            )
    tasks = []
    for name in tool_frames:
        d = frames_d.get(name, {})
        fw = (*where, "frames", name)
        _check_keys(d, ("segments", "origin", "orientation"), fw, f"the reference of frame {name!r}")
        origin = d.get("origin", "world")
        if origin not in FRAME_ORIGINS:
            raise SettingError((*fw, "origin"), f"unknown origin {origin!r}; valid: {list(FRAME_ORIGINS)}")
        path = parse_path(d.get("segments", []), (*fw, "segments"), np.zeros(3))
        tasks.append(FrameTask(name, path, parse_orientation(d.get("orientation"), (*fw, "orientation")), origin))
    load = None
    if "load" in settings:
        d = settings["load"]
        lw = (*where, "load")
        _check_keys(d, ("segments", "origin"), lw, "the load's reference")
        origin = d.get("origin", "world")
        if origin not in LOAD_ORIGINS:
            raise SettingError((*lw, "origin"), f"unknown origin {origin!r}; valid: {list(LOAD_ORIGINS)}")
        path = parse_path(d.get("segments", []), (*lw, "segments"), np.zeros(3))
        if not path.segments:
            raise SettingError(
                (*lw, "segments"), "the load's path needs at least one segment (its t0 starts the grasp)"
            )
        if len(tool_frames) < 2:
            raise SettingError(lw, f"a load needs two tool frames (contacts 1 and 2), got {list(tool_frames)}")
        for i, ft in enumerate(tasks[:2]):
            for k, seg in enumerate(ft.path.segments):
                if seg.t0 >= path.t_start:
                    raise SettingError(
                        (*where, "frames", ft.frame, "segments", k, "t0"),
                        f"starts at {seg.t0:g} s, at or after the grasp start {path.t_start:g} s: from the grasp on "
                        f"contact {i + 1} follows the load",
                    )
        normal = None
        if load_normal is not None:
            normal = np.asarray(load_normal, dtype=float)
            normal = normal / np.linalg.norm(normal)
        load = LoadTask(path, origin, load_width, normal)
    return TaskReference(tuple(tasks), load)


# ---------------------------------------------------------------------- joint-space references
@dataclass(frozen=True)
class JointSpaceReference:
    r"""A joint-space reference theta(t) [rad or m], one coordinate per joint
    velocity (every controlled joint must have one degree of freedom: revolute,
    continuous or prismatic); the configuration is q = neutral (+) theta, so a
    continuous joint's theta is its angle.

    * ``form = "sine"``: theta = center + amplitude sin(2 pi frequency t + phase)
      (each a number or one per joint; center defaults to the start configuration);
    * ``form = "waypoints"``: a cubic spline through ``positions`` at ``times``
      [s], at rest at both ends; the start configuration is prepended at t = 0
      when the first time is > 0; it holds the last waypoint afterwards.
    """

    form: str
    center: np.ndarray | None = None
    amplitude: np.ndarray | float = 0.0
    frequency: np.ndarray | float = 0.0
    phase: np.ndarray | float = 0.0
    times: np.ndarray | None = None
    positions: np.ndarray | None = None

    def sample(self, t: np.ndarray, theta0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """theta, theta', theta'' (N, n) at times ``t``; ``theta0`` is the start
        configuration's coordinates."""
        t = np.atleast_1d(np.asarray(t, dtype=float))[:, None]
        if self.form == "sine":
            c = self.center if self.center is not None else theta0
            om = 2.0 * math.pi * np.asarray(self.frequency, dtype=float)
            arg = om * t + self.phase
            A = np.asarray(self.amplitude, dtype=float)
            th = c + A * np.sin(arg)
            return th, A * om * np.cos(arg), -A * om * om * np.sin(arg)
        from scipy.interpolate import CubicSpline

        assert self.times is not None and self.positions is not None
        times, pos = self.times, self.positions
        if times[0] > 0:
            times, pos = np.concatenate([[0.0], times]), np.vstack([theta0, pos])
        tt = t[:, 0]
        if times.size < 2:
            z = np.zeros((tt.size, pos.shape[1]))
            return np.tile(pos[0], (tt.size, 1)), z, z.copy()
        cs = CubicSpline(times, pos, axis=0, bc_type="clamped")
        x = np.clip(tt, times[0], times[-1])
        inside = ((tt >= times[0]) & (tt <= times[-1]))[:, None]
        return cs(x), np.where(inside, cs(x, 1), 0.0), np.where(inside, cs(x, 2), 0.0)


def _per_joint(d: Mapping[str, Any], key: str, n: int | None, where: tuple[str | int, ...], default: float) -> Any:
    value = d.get(key, default)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return _number(d, key, where, default)
    if isinstance(value, list):
        if n is None:
            return _vector(value, len(value), (*where, key))
        if len(value) != n:
            raise SettingError((*where, key), f"has {len(value)} entries; the robot has {n} controlled joints")
        return _vector(value, n, (*where, key))
    raise SettingError((*where, key), f"must be a number or a list of numbers (one per joint), got {value!r}")


def joint_space_reference(
    settings: Mapping[str, Any], n: int | None = None, where: tuple[str | int, ...] = ("reference",)
) -> JointSpaceReference:
    """A :class:`JointSpaceReference` from a ``[reference]`` table (kind "joint");
    ``n`` (the number of joint coordinates) checks the sizes when known."""
    keys = ("kind", "center", "amplitude", "frequency", "phase", "times", "positions")
    _check_keys(settings, keys, where, "a joint reference")
    wave = [k for k in ("center", "amplitude", "frequency", "phase") if k in settings]
    points = [k for k in ("times", "positions") if k in settings]
    if wave and points:
        raise SettingError(
            (*where, points[0]), f"give either sinusoids ({', '.join(wave)}) or waypoints (times, positions), not both"
        )
    if points:
        times, pos = settings.get("times"), settings.get("positions")
        if not isinstance(times, list) or not times:
            raise SettingError((*where, "times"), f"must be a list of times [s], got {times!r}")
        tv = _vector(times, len(times), (*where, "times"), "times [s]")
        if tv[0] < 0 or np.any(np.diff(tv) <= 0):
            raise SettingError((*where, "times"), f"must start at >= 0 and increase, got {times!r}")
        if not isinstance(pos, list) or len(pos) != len(times):
            raise SettingError(
                (*where, "positions"), f"must be a list of {len(times)} joint vectors (one per time), got {pos!r}"
            )
        width = n if n is not None else (len(pos[0]) if isinstance(pos[0], list) else 0)
        rows = []
        for i, row in enumerate(pos):
            if isinstance(row, list) and len(row) != width:
                need = f"the robot has {n} controlled joints" if n is not None else f"positions[0] has {width}"
                raise SettingError((*where, "positions", i), f"has {len(row)} entries; {need}")
            rows.append(_vector(row, width, (*where, "positions", i), "joint positions [rad or m]"))
        return JointSpaceReference("waypoints", times=tv, positions=np.array(rows))
    center = settings.get("center")
    return JointSpaceReference(
        "sine",
        center=None if center is None else _per_joint(settings, "center", n, where, 0.0) * np.ones(n or 1),
        amplitude=_per_joint(settings, "amplitude", n, where, 0.0),
        frequency=_per_joint(settings, "frequency", n, where, 0.0),
        phase=_per_joint(settings, "phase", n, where, 0.0),
    )


# ---------------------------------------------------------------------- IK
class TwoLinkIK:
    """Analytic inverse kinematics of a planar 2-link chain (revolute joints with
    parallel axes, tool frame in the plane normal to them).

    The geometry (base, link lengths, axis) is read from the model at its
    neutral configuration; :class:`IKError` if the chain is not of that form.

    Args:
        model: the robot.
        joints: the chain's (shoulder, elbow) joint names.
        frame: the tool frame at the chain's end.
        elbow: +1 for a positive elbow angle, -1 for a negative one.
    """

    def __init__(self, model: RobotModel, joints: Sequence[str], frame: str, elbow: int = 1) -> None:
        if elbow not in (1, -1):
            raise InputError(f"elbow must be +1 or -1, got {elbow!r}")
        if len(joints) != 2:
            raise InputError(f"TwoLinkIK needs 2 joints, got {list(joints)!r}")
        self.model = model
        self.frame = frame
        self.elbow = elbow
        self.fid = model.frame_id(frame)
        ids = [model.joint_id(j) for j in joints]
        pm = model.model
        if pm.parents[ids[1]] != ids[0]:
            raise IKError(f"{joints[1]!r} is not the child of {joints[0]!r}: not a 2-link chain")
        self.v_idx: list[int] = []
        self.q_idx: list[int] = []
        for jid, jn in zip(ids, joints, strict=True):
            j = pm.joints[jid]
            if j.nv != 1 or j.nq != 1:
                raise IKError(f"joint {jn!r} is not a revolute joint with one coordinate (TwoLinkIK)")
            self.v_idx.append(j.idx_v)
            self.q_idx.append(j.idx_q)
        q0 = model.neutral()
        data = pm.createData()
        pin.forwardKinematics(pm, data, q0)
        pin.updateFramePlacements(pm, data)
        J = pin.computeJointJacobians(pm, data, q0)
        axes = [J[3:, self.v_idx[0]], J[3:, self.v_idx[1]]]
        if np.linalg.norm(axes[0]) < 0.5 or np.linalg.norm(np.cross(axes[0], axes[1])) > 1e-9:
            raise IKError(f"joints {list(joints)!r} are not revolute joints with parallel axes")
        self.axis = axes[0] / np.linalg.norm(axes[0])
        self.base = np.array(data.oMi[ids[0]].translation)
        elbow_p = np.array(data.oMi[ids[1]].translation)
        tip = np.array(data.oMf[self.fid].translation)
        for name, p in (("elbow", elbow_p), ("tool frame", tip)):
            if abs(self.axis @ (p - self.base)) > 1e-9:
                raise IKError(f"the {name} is not in the chain's plane: TwoLinkIK does not apply")
        self.L1 = float(np.linalg.norm(elbow_p - self.base))
        self.L2 = float(np.linalg.norm(tip - elbow_p))
        # In-plane axes: e1 along the first link at q = 0, e2 = axis x e1.
        self.e1 = (elbow_p - self.base) / self.L1
        self.e2 = np.cross(self.axis, self.e1)
        d = tip - elbow_p
        self.offset2 = math.atan2(float(self.e2 @ d), float(self.e1 @ d))

    def solve(self, target: np.ndarray, q_near: Sequence[float] | np.ndarray | None = None) -> np.ndarray:
        """Joint angles (shoulder, elbow) [rad] putting the tool frame at ``target`` [m].

        ``q_near`` picks the 2 pi multiple of each angle nearest to it.
        """
        d = np.asarray(target, dtype=float) - self.base
        x, y = float(self.e1 @ d), float(self.e2 @ d)
        if abs(float(self.axis @ d)) > 1e-6:
            raise IKError(f"target {np.round(target, 6)} is {float(self.axis @ d):.3g} m off the chain's plane")
        r2 = x * x + y * y
        c2 = (r2 - self.L1**2 - self.L2**2) / (2.0 * self.L1 * self.L2)
        if c2 > 1.0 + 1e-12 or c2 < -1.0 - 1e-12:
            r = math.sqrt(r2)
            raise IKError(
                f"target {np.round(target, 6)} is out of reach of the chain ending at {self.frame!r}: "
                f"distance {r:.4g} m from the base, "
                f"reach [{round(abs(self.L1 - self.L2), 9):.4g}, {self.L1 + self.L2:.4g}] m"
            )
        c2 = min(1.0, max(-1.0, c2))
        q2 = self.elbow * math.acos(c2)
        q1 = math.atan2(y, x) - math.atan2(self.L2 * math.sin(q2), self.L1 + self.L2 * math.cos(q2))
        q = np.array([q1, q2 - self.offset2])
        if q_near is not None:
            near = np.asarray(q_near, dtype=float)
            q = q + 2.0 * math.pi * np.round((near - q) / (2.0 * math.pi))
        return q


def chain_reach(model: RobotModel, frame: str) -> tuple[str, np.ndarray, float]:
    """(first moving joint, its world position [m], the farthest distance [m]
    the frame can get from it) for the chain that carries ``frame``: the sum of
    the distances between consecutive joint origins and to the frame, plus the
    upper limits of prismatic joints. Used to explain an IK failure."""
    pm = model.model
    fr = pm.frames[model.frame_id(frame)]
    support = [int(j) for j in pm.supports[fr.parentJoint]][1:]
    if not support:
        return "universe", np.array(fr.placement.translation), 0.0
    data = pm.createData()
    pin.forwardKinematics(pm, data, pin.neutral(pm))
    reach = float(np.linalg.norm(fr.placement.translation))
    for jid in support[1:]:
        reach += float(np.linalg.norm(pm.jointPlacements[jid].translation))
    for jid in support:
        j = pm.joints[jid]
        if "Prismatic" in j.shortname():
            hi = pm.upperPositionLimit[j.idx_q]
            lo = pm.lowerPositionLimit[j.idx_q]
            reach += float(max(abs(hi), abs(lo))) if np.isfinite(hi) and np.isfinite(lo) else math.inf
    return str(pm.names[support[0]]), np.array(data.oMi[support[0]].translation), reach


def _why_unreached(model: RobotModel, frames: Sequence[str], targets: np.ndarray) -> str:
    """Which target is out of reach (and by how much), or '' if none obviously is."""
    for f, target in zip(frames, targets, strict=True):
        base_joint, base, reach = chain_reach(model, f)
        dist = float(np.linalg.norm(target - base))
        if dist > reach + 1e-9:
            return (
                f"frame {f!r}, target {np.round(target, 6).tolist()} m is out of reach: {dist:.4g} m from the "
                f"chain's first joint {base_joint!r} at {np.round(base, 4).tolist()}, "
                f"which reaches at most {reach:.4g} m"
            )
    return ""


class DampedLeastSquaresIK:
    r"""Inverse kinematics for any model: damped least squares on the stacked
    errors of several frames (positions, and orientations where asked),
    ``dv = J^T (J J^T + lambda^2 I)^{-1} e``, ``q <- q (+) dv``. The
    orientation error is ``log3(R_target R^T)`` (world axes, the angular rows
    of the world-aligned Jacobian).

    Args:
        model: the robot.
        frames: tool frames whose positions are targeted.
        damping: lambda [m] (our choice: 1e-6 near the solution makes it Gauss-Newton).
        tol: position [m] and orientation [rad] tolerance.
        max_iter: iteration limit.
        orientations: per frame, whether its orientation is targeted too (default: none).
    """

    def __init__(
        self,
        model: RobotModel,
        frames: Sequence[str],
        damping: float = 1e-6,
        tol: float = 1e-12,
        max_iter: int = 100,
        orientations: Sequence[bool] | None = None,
    ) -> None:
        self.model = model
        self.frames = list(frames)
        self.fids = [model.frame_id(f) for f in self.frames]
        self.damping = damping
        self.tol = tol
        self.max_iter = max_iter
        self.orientations = (
            tuple(bool(o) for o in orientations) if orientations is not None else (False,) * len(self.frames)
        )
        if len(self.orientations) != len(self.frames):
            raise InputError(f"orientations has {len(self.orientations)} entries for {len(self.frames)} frames")
        self.data = model.model.createData()

    def _error(self, targets: np.ndarray, rotations: np.ndarray | None) -> np.ndarray:
        data = self.data
        parts = []
        for i, f in enumerate(self.fids):
            parts.append(targets[i] - data.oMf[f].translation)
            if self.orientations[i]:
                assert rotations is not None
                parts.append(pin.log3(rotations[i] @ data.oMf[f].rotation.T))
        return np.concatenate(parts)

    def jacobian(self) -> np.ndarray:
        """The stacked task Jacobian at the last computed configuration."""
        pm, data = self.model.model, self.data
        rows = []
        for i, f in enumerate(self.fids):
            J = pin.getFrameJacobian(pm, data, f, _LWA)
            rows.append(J if self.orientations[i] else J[:3])
        return np.vstack(rows)

    def solve(self, targets: np.ndarray, q0: np.ndarray, rotations: np.ndarray | None = None) -> np.ndarray:
        """A configuration with the frames at ``targets`` (F, 3) [m] (and at the
        world orientations ``rotations`` (F, 3, 3) where targeted), started from ``q0``."""
        pm, data = self.model.model, self.data
        q = self.model.check_q(q0).copy()
        targets = np.asarray(targets, dtype=float).reshape(len(self.fids), 3)
        if any(self.orientations) and rotations is None:
            raise InputError("orientation targets are needed for the frames whose orientation is tracked")
        lam2 = self.damping**2
        err_norm = math.inf
        for _ in range(self.max_iter):
            pin.computeJointJacobians(pm, data, q)
            pin.updateFramePlacements(pm, data)
            e = self._error(targets, rotations)
            err_norm = float(np.max(np.abs(e)))
            if err_norm < self.tol:
                return q
            J = self.jacobian()
            dv = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(J.shape[0]), e)
            step = float(np.max(np.abs(dv)))
            if step > 0.5:  # our choice: limit each step for robustness far from the solution
                dv *= 0.5 / step
            q = pin.integrate(pm, q, dv)
        why = _why_unreached(self.model, self.frames, targets)
        raise IKError(
            f"inverse kinematics did not converge for frames {self.frames} to targets "
            f"{np.round(targets, 6).tolist()}: error {err_norm:.3g} after {self.max_iter} iterations ("
            + (
                why
                or "the target is at the edge of the workspace, at a singularity, beyond a reachable "
                "orientation, or on another branch: try another q_seed"
            )
            + ")"
        )


def _strip_ik(err: Exception) -> str:
    text = str(err)
    return text[len("inverse kinematics ") :] if text.startswith("inverse kinematics ") else text


@dataclass(frozen=True)
class JointReference:
    """Joint references tabulated at the control ticks: q (N, nq), v and a (N, nv)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray


def tabulate_joint_reference(
    model: RobotModel,
    frames: Sequence[str],
    t: np.ndarray,
    task: TaskSample,
    q_seed: np.ndarray,
    chains: Sequence[TwoLinkIK] | None = None,
) -> JointReference:
    """Joint references for task-space references of ``frames`` at times ``t``.

    Positions by the analytic ``chains`` when given (each solves its own
    joints; the others keep ``q_seed``), otherwise by damped least squares
    (positions, and orientations where ``task.oriented``), warm-started from
    the previous tick's q (+) (v dt + a dt^2 / 2). Velocities and
    accelerations from the stacked world-aligned Jacobians: ``v = J^+ x'`` and
    ``a = J^+ (x'' - J' v) + (I - J^+ J) J'^T (J^+)^T v``, the exact derivative
    of the minimum-norm velocity (the second term vanishes unless the robot is
    redundant for the task).

    Raises:
        IKError: a target cannot be reached or followed; the message gives the
            time, the frame, the target and the reason.
    """
    if chains:
        return _tabulate_chains(model, frames, t, task, q_seed, chains)
    pm = model.model
    data = pm.createData()
    fids = [model.frame_id(f) for f in frames]
    oriented = tuple(task.oriented) if task.oriented else (False,) * len(frames)
    N = t.size
    q_seed = model.check_q(q_seed)
    Q = np.zeros((N, model.nq))
    V = np.zeros((N, model.nv))
    A = np.zeros((N, model.nv))
    dls = DampedLeastSquaresIK(model, frames, orientations=oriented)
    eye = np.eye(model.nv)
    q = q_seed.copy()
    for k in range(N):
        rot = task.R[k] if task.R is not None else None
        if k > 0:
            dt = float(t[k] - t[k - 1])
            q = pin.integrate(pm, Q[k - 1], V[k - 1] * dt + 0.5 * A[k - 1] * dt * dt)
        try:
            q = dls.solve(task.p[k], q, rot)
        except IKError as err:
            raise IKError(f"inverse kinematics failed at t = {t[k]:.6g} s: {_strip_ik(err)}") from None
        xd = (
            np.concatenate(
                [np.concatenate([task.pd[k, i], task.w[k, i]]) if o else task.pd[k, i] for i, o in enumerate(oriented)]
            )
            if task.w is not None
            else task.pd[k].reshape(-1)
        )
        xdd = (
            np.concatenate(
                [
                    np.concatenate([task.pdd[k, i], task.wd[k, i]]) if o else task.pdd[k, i]
                    for i, o in enumerate(oriented)
                ]
            )
            if task.wd is not None
            else task.pdd[k].reshape(-1)
        )
        pin.computeJointJacobians(pm, data, q)
        pin.updateFramePlacements(pm, data)
        J = np.vstack(
            [pin.getFrameJacobian(pm, data, f, _LWA)[: 6 if o else 3] for f, o in zip(fids, oriented, strict=True)]
        )
        Jp = np.linalg.pinv(J, rcond=1e-10)
        v = Jp @ xd
        resid = float(np.max(np.abs(J @ v - xd))) if xd.size else 0.0
        if resid > 1e-6 * (1.0 + float(np.max(np.abs(xd)))):
            raise IKError(
                f"inverse kinematics failed at t = {t[k]:.6g} s: the reference velocity of frames {list(frames)} "
                f"cannot be followed (residual {resid:.3g}): the robot is at a singularity of the task "
                f"(Jacobian rank {np.linalg.matrix_rank(J, 1e-8)} < {J.shape[0]} task rows)"
            )
        pin.computeJointJacobiansTimeVariation(pm, data, q, v)
        Jd = np.vstack(
            [
                pin.getFrameJacobianTimeVariation(pm, data, f, _LWA)[: 6 if o else 3]
                for f, o in zip(fids, oriented, strict=True)
            ]
        )
        a = Jp @ (xdd - Jd @ v) + (eye - Jp @ J) @ (Jd.T @ (Jp.T @ v))
        Q[k], V[k], A[k] = q, v, a
    return JointReference(t=np.array(t, dtype=float), q=Q, v=V, a=A)


def _tabulate_chains(
    model: RobotModel,
    frames: Sequence[str],
    t: np.ndarray,
    task: TaskSample,
    q_seed: np.ndarray,
    chains: Sequence[TwoLinkIK],
) -> JointReference:
    """:func:`tabulate_joint_reference` with analytic 2-link chains (positions only)."""
    pm = model.model
    data = pm.createData()
    fids = [model.frame_id(f) for f in frames]
    N = t.size
    q_seed = model.check_q(q_seed)
    Q = np.zeros((N, model.nq))
    V = np.zeros((N, model.nv))
    A = np.zeros((N, model.nv))
    q = q_seed.copy()
    zero = np.zeros(model.nv)
    for k in range(N):
        for chain in chains:
            for i, ch_frame in enumerate(frames):
                if ch_frame == chain.frame:
                    idx = chain.q_idx
                    try:
                        q[idx] = chain.solve(task.p[k, i], q_near=q[idx])
                    except IKError as err:
                        raise IKError(f"inverse kinematics failed at t = {t[k]:.6g} s: {_strip_ik(err)}") from None
                    break
            else:
                raise InputError(f"chain frame {chain.frame!r} is not among the reference frames {list(frames)}")
        pin.computeJointJacobians(pm, data, q)
        pin.updateFramePlacements(pm, data)
        J = np.vstack([pin.getFrameJacobian(pm, data, f, _LWA)[:3] for f in fids])
        reached = np.concatenate([data.oMf[f].translation for f in fids])
        if np.max(np.abs(reached - task.p[k].reshape(-1))) > 1e-8:
            raise IKError(
                f"inverse kinematics missed the reference at t = {t[k]:.6g} s by "
                f"{np.max(np.abs(reached - task.p[k].reshape(-1))):.3g} m"
            )
        v = np.linalg.lstsq(J, task.pd[k].reshape(-1), rcond=1e-10)[0]
        pin.forwardKinematics(pm, data, q, v, zero)
        drift = np.concatenate([pin.getFrameClassicalAcceleration(pm, data, f, _LWA).linear for f in fids])
        a = np.linalg.lstsq(J, task.pdd[k].reshape(-1) - drift, rcond=1e-10)[0]
        Q[k], V[k], A[k] = q, v, a
    return JointReference(t=np.array(t, dtype=float), q=Q, v=V, a=A)


def joint_space_tabulate(
    model: RobotModel, ref: JointSpaceReference, t: np.ndarray, q_start: np.ndarray
) -> JointReference:
    """Joint references q = neutral (+) theta(t), v = theta', a = theta'' at times ``t``.

    Raises:
        InputError: a joint with more than one degree of freedom (theta is one
            coordinate per joint).
    """
    pm = model.model
    multi = [pm.names[j] for j in range(1, pm.njoints) if pm.joints[j].nv != 1]
    if multi:
        raise InputError(f"joint-space references need one-degree-of-freedom joints; {multi} have more")
    neutral = model.neutral()
    theta0 = model.difference(neutral, q_start)
    th, thd, thdd = ref.sample(t, theta0)
    Q = np.array([pin.integrate(pm, neutral, x) for x in th])
    return JointReference(t=np.array(t, dtype=float), q=Q, v=np.array(thd), a=np.array(thdd))


def limit_violations(model: RobotModel, ref: JointReference, joints: Sequence[str] | None = None) -> list[str]:
    """Where a joint reference leaves the model's position limits (one-coordinate
    joints with finite limits) or velocity limits (finite and > 0): one message
    per joint and kind, with the extreme value and its time."""
    pm = model.model
    out = []
    for jid in range(1, pm.njoints):
        j = pm.joints[jid]
        name = str(pm.names[jid])
        if joints is not None and name not in joints:
            continue
        unit, vunit = ("m", "m/s") if "Prismatic" in j.shortname() else ("rad", "rad/s")
        if j.nq == 1 and j.nv == 1:
            lo, hi = float(pm.lowerPositionLimit[j.idx_q]), float(pm.upperPositionLimit[j.idx_q])
            q = ref.q[:, j.idx_q]
            if np.isfinite(lo) and np.isfinite(hi) and hi > lo:
                k = int(np.argmin(q))
                if q[k] < lo - 1e-9:
                    out.append(
                        f"joint {name!r}: the reference reaches {q[k]:.4g} {unit} at t = {ref.t[k]:.4g} s, "
                        f"below its lower limit {lo:.4g} {unit} (by {lo - q[k]:.3g})"
                    )
                k = int(np.argmax(q))
                if q[k] > hi + 1e-9:
                    out.append(
                        f"joint {name!r}: the reference reaches {q[k]:.4g} {unit} at t = {ref.t[k]:.4g} s, "
                        f"above its upper limit {hi:.4g} {unit} (by {q[k] - hi:.3g})"
                    )
        for i in range(j.nv):
            vl = float(pm.velocityLimit[j.idx_v + i])
            if np.isfinite(vl) and vl > 0:
                v = np.abs(ref.v[:, j.idx_v + i])
                k = int(np.argmax(v))
                if v[k] > vl + 1e-9:
                    out.append(
                        f"joint {name!r}: the reference speed reaches {v[k]:.4g} {vunit} at t = "
                        f"{ref.t[k]:.4g} s, above its velocity limit {vl:.4g} {vunit}"
                    )
    return out
