"""The meshcat scene of runs (:class:`Playback`): robots, load box, paths, camera and animation."""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..results.metrics import load_dropped
from ..results.result import SimulationResult
from .backend import load_meshcat
from .camera import frame_box, to_three
from .frames import DEFAULT_FPS, check_fps, check_speed, frame_samples
from .geometry import RobotScene, robot_scene, sanitize
from .inputs import PathsLike, RunLike, as_results
from .page import page_html
from .paths import fill_nan_rows, path_segments
from .recording import RecordingWindow
from .style import (
    FADED_OPACITY,
    GHOST_OPACITY,
    LOAD_COLOR,
    LOAD_GHOST_OPACITY,
    REFERENCE_COLOR,
    hex_rgb,
    make_material,
    run_color,
)

SCENE_ROOT = "dsc"
#: The tool paths are drawn through the samples that keep them within this
#: fraction of the scene's size of the recorded path (10 um in a 1 m scene).
_PATH_TOLERANCE = 1e-5


@dataclass
class _Run:
    label: str
    result: SimulationResult
    robot: RobotScene
    times: np.ndarray  # frame times relative to the run start [s]
    indices: np.ndarray  # sample index of each frame
    joint_poses: dict[int, np.ndarray] = field(default_factory=dict)  # joint -> (F, 4, 4)


def _unique_labels(results: Sequence[SimulationResult]) -> list[str]:
    labels: list[str] = []
    for i, r in enumerate(results):
        base = sanitize(r.name) if r.name not in ("", "?") else f"run{i + 1}"  # the scenario's run name
        label, k = base, 1
        while label in labels:
            k += 1
            label = f"{base}_{k}"
        labels.append(label)
    return labels


class Playback:
    """The meshcat scene of one or several runs: robots, tip paths, load and
    the animation of their motion.

    Args:
        results: a :class:`~dsc_framework.results.result.SimulationResult`, a run file
            path, or a sequence of them (several runs are drawn on top of each
            other, the second and later robots as ghosts in their run's
            colour (see :mod:`.style`), each under its run's name, e.g. "smc_tuned").
        fps: animation frames per second of motion time.
        urdf: draw this URDF (path or XML text) instead of the one stored in
            the run; :class:`InputError` if its joints or nq differ from the run's.
        package_dirs: folder(s) where ``package://`` and relative mesh paths
            are looked up (the URDF's folder is added when ``urdf`` is a path).

    Raises:
        InputError: missing or corrupt run file, a run without robot
            description, a robot mismatch, non-finite joint positions, bad fps.
        ModelError: the URDF cannot be parsed or its meshes cannot be found.
    """

    def __init__(
        self,
        results: RunLike | Iterable[RunLike],
        *,
        fps: float = DEFAULT_FPS,
        urdf: str | os.PathLike[str] | None = None,
        package_dirs: PathsLike = None,
    ) -> None:
        self.fps = check_fps(fps)
        runs = as_results(results)
        self.runs: list[_Run] = []
        built: dict[tuple[str, tuple[str, ...]], RobotScene] = {}
        for label, result in zip(_unique_labels(runs), runs, strict=True):
            t = np.asarray(result.t, dtype=float)
            if np.asarray(result.q).shape[:1] != t.shape:
                raise InputError(f"run {label!r}: q has {np.asarray(result.q).shape[0]} rows but t has {t.size}")
            robot = robot_scene(result, urdf, package_dirs, built)
            _load_size(result)  # InputError for a bad load size
            times, indices = frame_samples(t, self.fps)
            run = _Run(label, result, robot, times, indices)
            self._compute_poses(run)
            self.runs.append(run)

    # ------------------------------------------------------------ facts
    @property
    def duration(self) -> float:
        """Longest run's duration [s] (``t[-1] - t[0]``)."""
        return max(float(r.result.t[-1] - r.result.t[0]) for r in self.runs)

    @property
    def frame_count(self) -> int:
        """Frames of the longest run: ``floor(duration * fps) + 1``."""
        return max(int(r.times.size) for r in self.runs)

    @property
    def labels(self) -> list[str]:
        return [r.label for r in self.runs]

    # ------------------------------------------------------------ kinematics
    @staticmethod
    def _compute_poses(run: _Run) -> None:
        model, data = run.robot.model, run.robot.data
        q = np.asarray(run.result.q, dtype=float)[run.indices]
        bad = ~np.all(np.isfinite(q), axis=1)
        if np.any(bad):
            k = int(np.argmax(bad))
            t_bad = float(run.result.t[run.indices[k]])
            raise InputError(f"run {run.label!r}: q is not finite at t = {t_bad:.6g} s; cannot draw the robot")
        moving = [j for j in run.robot.shapes_by_joint if j != 0]
        poses = {j: np.empty((len(q), 4, 4)) for j in moving}
        for k, qk in enumerate(q):
            pin.forwardKinematics(model, data, qk)
            for j in moving:
                poses[j][k] = data.oMi[j].homogeneous
        run.joint_poses = poses

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The scene's bounding box ``(lo, hi)`` [m] over the whole animation:
        every robot shape at every frame (its outline: box corners, or a mesh's
        extreme vertices), the tool paths and references, and the load box."""
        pts: list[np.ndarray] = []
        for run in self.runs:
            for j, shapes in run.robot.shapes_by_joint.items():
                poses = run.joint_poses[j] if j != 0 else np.eye(4)[None]
                for s in shapes:
                    outline = np.c_[s.outline, np.ones(len(s.outline))] @ (poses @ s.placement).transpose(0, 2, 1)
                    pts.append(outline[..., :3].reshape(-1, 3))
            for arr in (run.result.tip_positions, run.result.tip_references):
                a = np.asarray(arr, dtype=float).reshape(-1, 3)
                pts.append(a[np.all(np.isfinite(a), axis=1)])
            load, size = self._load_series(run), _load_size(run.result)
            if load is not None and size is not None:
                half = np.asarray(size) / 2.0
                where = load[0]
                dropped = load_dropped(run.result)
                if dropped is not None:  # frame the scene, not the dropped load's fall
                    keep = np.asarray(run.result.t, dtype=float)[run.indices] < dropped
                    where = where[keep] if keep.any() else where[:1]
                pts += [where - half, where + half]
        allp = np.concatenate([p for p in pts if p.size] or [np.zeros((1, 3))], axis=0)
        return allp.min(axis=0), allp.max(axis=0)

    # ------------------------------------------------------------ animation
    def animation(self, speed: float = 1.0, *, root: Sequence[str] = ("meshcat", SCENE_ROOT)) -> Any:
        """The meshcat ``Animation`` of all runs: frame ``k`` of a run is at
        ``k / fps`` seconds of motion time, played back at ``speed`` times
        real time (the clips' rate is ``fps * speed``). ``root`` is the scene
        path the runs are drawn under (a ``Visualizer``'s ``vis["dsc"]``)."""
        meshcat = load_meshcat()
        ma, MPath = meshcat.animation, meshcat.path.Path

        rate = self.fps * check_speed(speed)
        anim = ma.Animation(default_framerate=rate)
        for run in self.runs:
            frames = list(range(run.times.size))
            run_root = (*root, run.label)
            for j, poses in run.joint_poses.items():
                pos = [[float(x) for x in p[:3, 3]] for p in poses]
                quat = [[float(x) for x in pin.Quaternion(p[:3, :3]).coeffs()] for p in poses]  # x, y, z, w
                anim.clips[MPath((*run_root, "robot", _joint_node(run.robot.model, j)))] = ma.AnimationClip(
                    tracks={
                        "position": ma.AnimationTrack("position", "vector3", frames, pos),
                        "quaternion": ma.AnimationTrack("quaternion", "quaternion", frames, quat),
                    },
                    fps=rate,
                )
            load = self._load_series(run)
            if load is not None:
                positions, held = load
                tracks = {
                    "position": ma.AnimationTrack(
                        "position", "vector3", frames, [[float(x) for x in p] for p in positions]
                    )
                }
                turns = run.result.signals.get("load_quaternion")
                if turns is not None:  # the load is a body (the contact plant): it turns too
                    rows = np.asarray(turns, dtype=float)[run.indices]
                    tracks["quaternion"] = ma.AnimationTrack(
                        "quaternion", "quaternion", frames, [[float(x) for x in row] for row in rows]
                    )
                anim.clips[MPath((*run_root, "load"))] = ma.AnimationClip(tracks=tracks, fps=rate)
                for node, visible in (("held", held), ("free", ~held)):
                    anim.clips[MPath((*run_root, "load", node))] = ma.AnimationClip(
                        tracks={"visible": ma.AnimationTrack("visible", "boolean", frames, [bool(v) for v in visible])},
                        fps=rate,
                    )
        return anim

    @staticmethod
    def _load_series(run: _Run) -> tuple[np.ndarray, np.ndarray] | None:
        size = _load_size(run.result)
        if size is None:
            return None
        pos = np.asarray(run.result.load_position, dtype=float)
        if pos.ndim != 2 or pos.shape[1] != 3:
            return None
        filled = fill_nan_rows(pos[run.indices])
        if filled is None:
            return None
        exists = np.all(np.isfinite(pos[run.indices]), axis=1)
        grasp = np.asarray(run.result.grasp_active, dtype=bool).reshape(-1)
        held = grasp[run.indices] & exists if grasp.size == pos.shape[0] else exists
        return filled, held

    # ------------------------------------------------------------ drawing
    def draw(self, vis: Any, *, speed: float = 1.0, loop: bool = False, play: bool = True) -> None:
        """Send the scene and its animation to a meshcat ``Visualizer``."""
        mg, mtf = load_meshcat().geometry, load_meshcat().transformations

        vis[SCENE_ROOT].delete()
        lo, hi = self.bounds()
        self._set_camera(vis)
        for i, run in enumerate(self.runs):
            node = vis[SCENE_ROOT][run.label]
            fade = 1.0 if i == 0 else FADED_OPACITY
            color = run_color(i)
            model = run.robot.model
            for j, shapes in run.robot.shapes_by_joint.items():
                jnode = node["robot"][_joint_node(model, j)]
                if j != 0:
                    jnode.set_transform(run.joint_poses[j][0])
                for s in shapes:
                    snode = jnode[s.name]
                    rgba = s.rgba if i == 0 else (*hex_rgb(color), GHOST_OPACITY)
                    snode.set_object(s.geometry, make_material(rgba, behind=i > 0))
                    snode.set_transform(s.placement)
            tips = np.asarray(run.result.tip_positions, dtype=float)
            refs = np.asarray(run.result.tip_references, dtype=float)
            dash = max(0.01, 0.015 * float(np.max(hi - lo)))
            path_tolerance = _PATH_TOLERANCE * float(np.max(hi - lo))
            for k, frame in enumerate(_tool_frames(run.result, tips)):
                fnode = node["paths"][sanitize(frame)]
                actual = path_segments(tips[:, k, :], None, path_tolerance) if tips.ndim == 3 else None
                if actual is not None:
                    fnode["actual"].set_object(
                        mg.LineSegments(mg.PointsGeometry(actual), mg.LineBasicMaterial(color=color))
                    )
                ref = path_segments(refs[:, k, :], dash) if refs.ndim == 3 and refs.shape[1] > k else None
                if ref is not None:
                    fnode["reference"].set_object(
                        mg.LineSegments(
                            mg.PointsGeometry(ref),
                            mg.LineBasicMaterial(color=REFERENCE_COLOR, opacity=0.9 * fade, transparent=fade < 1),
                        )
                    )
            load = self._load_series(run)
            size = _load_size(run.result)
            if load is not None and size is not None:
                lnode = node["load"]
                lnode.set_transform(mtf.translation_matrix(load[0][0]))
                box = mg.Box(size)
                held = make_material((*hex_rgb(LOAD_COLOR), 1.0), fade, behind=i > 0)
                lnode["held"]["box"].set_object(box, held)
                free = make_material((*hex_rgb(LOAD_COLOR), LOAD_GHOST_OPACITY), fade, behind=i > 0)
                lnode["free"]["box"].set_object(box, free)
                lnode["held"].set_property("visible", bool(load[1][0]))
                lnode["free"].set_property("visible", not bool(load[1][0]))
        repetitions = float("inf") if loop else 1
        vis.set_animation(self.animation(speed, root=vis[SCENE_ROOT].path.entries), play=play, repetitions=repetitions)

    def camera(self, *, target: Sequence[float] | None = None) -> dict[str, list[float]]:
        """A view that frames the whole scene (:meth:`bounds`, see
        :func:`frame_box`): ``target`` (by default the centre of the bounding
        box) and camera ``position``, in world coordinates [m]. A 3-D scene is
        seen from the front right, above (a 3/4 view, z up); a planar (xy) scene
        from above, tilted towards -y."""
        lo, hi = self.bounds()
        extent = hi - lo
        if extent[2] < 0.25 * max(extent[0], extent[1]):
            direction = np.array([0.0, -0.75, 1.0])
        else:
            direction = np.array([1.0, -1.4, 0.8])
        pad = np.maximum(0.0, 0.1 - extent) / 2.0  # a tiny scene is seen as if it were 10 cm wide
        aim, position = frame_box(lo - pad, hi + pad, direction, target=target)
        return {"target": [float(x) for x in aim], "position": [float(x) for x in position]}

    def _set_camera(self, vis: Any) -> None:
        # meshcat's orbit controls always look at the world origin (moving
        # "/Cameras/default" moves the camera but not the point it looks at),
        # so the live view frames the scene as seen looking at the origin; the
        # HTML page sets its own target and position, in JavaScript (see page_html).
        position = self.camera(target=(0.0, 0.0, 0.0))["position"]
        vis["/Cameras/default/rotated/<object>"].set_property("position", to_three(position))

    # ------------------------------------------------------------ HTML
    def commands(self, *, speed: float = 1.0, loop: bool = False) -> list[bytes]:
        """The scene as meshcat commands (msgpack bytes), in order."""
        return self._record(speed=speed, loop=loop).commands

    def _record(self, *, speed: float = 1.0, loop: bool = False) -> RecordingWindow:
        meshcat = load_meshcat()

        window = RecordingWindow()
        self.draw(meshcat.Visualizer(window=window), speed=speed, loop=loop)
        return window

    def html(self, *, loop: bool = False, title: str | None = None) -> str:
        """A self-contained HTML page that plays the runs (see :func:`export_html`)."""
        window = self._record(loop=loop)
        return page_html(self, window.commands, window.payloads, root=("meshcat", SCENE_ROOT), title=title, loop=loop)


def _joint_node(model: pin.Model, j: int) -> str:
    return sanitize(model.names[j]) if j else "universe"


def _tool_frames(result: SimulationResult, tips: np.ndarray) -> list[str]:
    frames = result.tool_frames
    n = tips.shape[1] if tips.ndim == 3 else 0
    return [frames[k] if k < len(frames) else f"tool{k}" for k in range(n)]


def _load_size(result: SimulationResult) -> list[float] | None:
    load = result.meta.get("load")
    if not isinstance(load, dict) or load.get("size") is None:
        return None
    try:
        size = [float(x) for x in load["size"]]
    except (TypeError, ValueError) as err:
        raise InputError(f"meta['load']['size'] must be 3 lengths [m], got {load['size']!r}") from err
    if len(size) != 3 or not all(math.isfinite(x) and x > 0 for x in size):
        raise InputError(f"meta['load']['size'] must be 3 positive lengths [m], got {load['size']!r}")
    return size
