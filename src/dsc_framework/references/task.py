r"""Task-space references of any robot's tool frames, and of a load carried
between two of them: :class:`TaskReference` and its parser :func:`task_reference`.

A path (:mod:`.paths`: points, lines, circles, splines) and an orientation
reference per tool frame, and optionally the path of a load carried between
the first two (the tips then follow the load from the grasp on). The paper's
reference (:mod:`.paper`) is one instance (``tests/config/test_generic_scenarios.py``).
:class:`TaskSample` is what every task-space reference gives at the ticks.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import InputError, SettingError
from .paths import Orientation, PointPath, parse_orientation, parse_path
from .settings import KeyPath, check_keys

__all__ = ["FRAME_ORIGINS", "LOAD_ORIGINS", "FrameTask", "LoadTask", "TaskReference", "TaskSample", "task_reference"]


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
    where: KeyPath = ("reference",),
    load_width: float | None = None,
    load_normal: Sequence[float] | None = None,
) -> TaskReference:
    """A :class:`TaskReference` from a scenario's ``[reference]`` table (kind "task").

    Settings: ``frames`` (a table per tool frame: ``segments``, ``origin``,
    ``orientation``; tool frames without one hold their initial position and
    orientation ``"free"``), ``load`` (``segments``, ``origin``), and ``kind``.
    Errors are :class:`~dsc_framework.errors.SettingError` with the key path.
    """
    check_keys(settings, ("kind", "frames", "load"), where, "a task reference")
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
        check_keys(d, ("segments", "origin", "orientation"), fw, f"the reference of frame {name!r}")
        origin = d.get("origin", "world")
        if origin not in FRAME_ORIGINS:
            raise SettingError((*fw, "origin"), f"unknown origin {origin!r}; valid: {list(FRAME_ORIGINS)}")
        path = parse_path(d.get("segments", []), (*fw, "segments"), np.zeros(3))
        tasks.append(FrameTask(name, path, parse_orientation(d.get("orientation"), (*fw, "orientation")), origin))
    load = None
    if "load" in settings:
        d = settings["load"]
        lw = (*where, "load")
        check_keys(d, ("segments", "origin"), lw, "the load's reference")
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
