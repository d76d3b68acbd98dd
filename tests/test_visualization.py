"""Meshcat playback: frame decimation, the animation, the self-contained HTML
page (opened in headless Chromium when it is installed), the live viewer and
bad input."""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dsc_framework import InputError, ModelError, urdf_path
from dsc_framework.model.robots import has_example_robot_data, resolve_robot
from dsc_framework.results.result import SimulationResult
from dsc_framework.visualization import (
    LivePlayer,
    Playback,
    ViewerError,
    check_robot_matches,
    export_html,
    frame_box,
    frame_samples,
    frame_times,
    play,
    stop_all,
)
from dsc_framework.visualization.collada import read_collada
from dsc_framework.visualization.geometry import box_corners
from dsc_framework.visualization.live import LIVE_PLAYERS
from dsc_framework.visualization.paths import path_segments
from dsc_framework.visualization.style import GHOST_OPACITY, run_color

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium" if os.access("/usr/bin/chromium", os.X_OK) else shutil.which("chromium")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="Chromium not installed (apt-get install chromium); CI installs it"
)
needs_robot_data = pytest.mark.skipif(
    not has_example_robot_data(),
    reason="example-robot-data not installed (pip install 'dsc_framework[robots]'): no mesh robot to draw",
)

L = 1.2  # paper robot link length [m]
BASE = 0.6  # half the distance between its bases [m]


# ====================================================================== fixture
def _two_link_ik(x: np.ndarray, y: np.ndarray, base_x: float, elbow: float) -> tuple[np.ndarray, np.ndarray]:
    dx = x - base_x
    c2 = np.clip((dx**2 + y**2 - 2 * L * L) / (2 * L * L), -1.0, 1.0)
    q2 = elbow * np.arccos(c2)
    q1 = np.arctan2(y, dx) - np.arctan2(L * np.sin(q2), L + L * np.cos(q2))
    return q1, q2


def make_fake_result(
    duration: float = 2.0,
    rate: float = 1000.0,
    *,
    controller: str = "dsc",
    load_size: tuple[float, float, float] | None = (0.25, 0.1, 0.1),
    error: float = 0.03,
    grasp_from: float = 0.25,
) -> SimulationResult:
    """A synthetic run of the paper robot: the tips close on a load during the
    first quarter, then carry it up and sideways (smoothly, over ``duration``
    seconds sampled at ``rate`` Hz); the actual tips wobble around the
    references by a decaying ``error`` [m]; the load box sits at the tips'
    midpoint and is held from ``grasp_from * duration`` on."""
    text = urdf_path().read_text(encoding="utf-8")
    model = pin.buildModelFromXML(text)
    data = model.createData()
    n = int(round(duration * rate)) + 1
    t = np.arange(n) / rate
    s = np.clip(t / duration, 0.0, 1.0)
    close = np.clip(s / 0.25, 0.0, 1.0)
    close = close * close * (3 - 2 * close)
    lift = np.clip((s - 0.25) / 0.75, 0.0, 1.0)
    lift = lift * lift * (3 - 2 * lift)
    half = 0.45 - (0.45 - 0.125) * close
    cx, cy, zero = 0.3 * np.sin(np.pi * lift), 1.3 + 0.5 * lift, np.zeros(n)
    ref = np.stack([np.column_stack([cx + half, cy, zero]), np.column_stack([cx - half, cy, zero])], axis=1)
    wobble = error * np.exp(-3 * s)[:, None] * np.column_stack([np.sin(9 * s), np.cos(7 * s), zero])
    actual = ref + wobble[:, None, :]

    def joints(tips: np.ndarray) -> np.ndarray:
        q1, q2 = _two_link_ik(tips[:, 0, 0], tips[:, 0, 1], BASE, +1.0)
        q3, q4 = _two_link_ik(tips[:, 1, 0], tips[:, 1, 1], -BASE, -1.0)
        return np.column_stack([q1, q2, np.mod(q3, 2 * np.pi), q4])

    q, q_ref = joints(actual), joints(ref)
    frames = ["arm1_tip", "arm2_tip"]
    fids = [model.getFrameId(f) for f in frames]
    tips = np.empty((n, 2, 3))
    for k in range(n):
        pin.framesForwardKinematics(model, data, q[k])
        for i, f in enumerate(fids):
            tips[k, i] = data.oMf[f].translation
    load = tips.mean(axis=1) if load_size is not None else np.full((n, 3), np.nan)
    z = np.zeros((n, model.nv))
    meta = {
        "controller": controller,
        "tool_frames": frames,
        "robot": {
            "name": "paper_dual_arm",
            "urdf": text,
            "joint_names": list(model.names)[1:],
            "nq": model.nq,
            "nv": model.nv,
        },
        "load": {"size": list(load_size)} if load_size is not None else None,
    }
    return SimulationResult(
        t=t, q=q, v=z, q_ref=q_ref, v_ref=z, a_ref=z, tau=z, disturbance=z,
        tip_positions=tips, tip_references=ref, load_position=load,
        load_reference=ref.mean(axis=1) if load_size is not None else load.copy(),
        contact_forces=np.zeros((n, 2, 3)), friction_use=np.zeros((n, 2)),
        grasp_active=s >= grasp_from if load_size is not None else np.zeros(n, dtype=bool),
        lyapunov=np.full(n, np.nan), meta=meta,
    )  # fmt: skip


OTHER_URDF = """<?xml version="1.0"?>
<robot name="other_arm">
  <link name="base"/>
  <link name="l1"><visual><geometry><box size="0.5 0.05 0.05"/></geometry></visual></link>
  <link name="l2"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
  <joint name="elbow" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def run2s() -> SimulationResult:
    return make_fake_result(2.0)


def make_panda_run(controller: str, duration: float = 0.5, rate: float = 100.0, swing: float = 0.3) -> SimulationResult:
    """A short synthetic run of the Franka Panda (example-robot-data, meshes
    in COLLADA files): two joints swing from its ready pose; the tool path is
    the hand's."""
    text = resolve_robot("example-robot-data:panda").text()
    model = pin.buildModelFromXML(text)
    data = model.createData()
    n = int(round(duration * rate)) + 1
    t = np.arange(n) / rate
    q = np.tile([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02, 0.02], (n, 1))
    q[:, 0] += swing * np.sin(2 * np.pi * t / duration)
    q[:, 3] += 0.5 * swing * (1 - np.cos(2 * np.pi * t / duration))
    tcp = model.getFrameId("panda_hand_tcp")
    tips = np.empty((n, 1, 3))
    for k in range(n):
        pin.framesForwardKinematics(model, data, q[k])
        tips[k, 0] = data.oMf[tcp].translation
    z = np.zeros((n, model.nv))
    meta = {
        "controller": controller,
        "tool_frames": ["panda_hand_tcp"],
        "robot": {"name": "panda", "urdf": text, "joint_names": list(model.names)[1:], "nq": model.nq},
    }
    return SimulationResult(
        t=t, q=q, v=z, q_ref=q.copy(), v_ref=z, a_ref=z, tau=z, disturbance=z,
        tip_positions=tips, tip_references=tips.copy(), load_position=np.full((n, 3), np.nan),
        load_reference=np.full((n, 3), np.nan), contact_forces=np.zeros((n, 2, 3)), friction_use=np.zeros((n, 2)),
        grasp_active=np.zeros(n, dtype=bool), lyapunov=np.full(n, np.nan), meta=meta,
    )  # fmt: skip


def _drawn_vertices(objs: list[dict], node: str) -> np.ndarray:
    """The vertices of the packed mesh at scene path ``.../node`` in its joint's
    frame: the int16 positions (three.js normalized) through the node's transform."""
    geometry = next(o for o in objs if o["type"] == "set_object" and o["path"].endswith("/" + node))
    position = geometry["object"]["geometries"][0]["data"]["attributes"]["position"]
    assert position["type"] == "Int16Array" and position["normalized"] and position["itemSize"] == 3
    local = np.frombuffer(position["array"].data, dtype=np.int16).reshape(-1, 3) / 32767.0
    transform = next(o for o in objs if o["type"] == "set_transform" and o["path"].endswith("/" + node))
    matrix = np.array(transform["matrix"]).reshape(4, 4).T  # meshcat sends it column-major
    return local @ matrix[:3, :3].T + matrix[:3, 3]


# ====================================================================== frames
def test_frame_times_count_and_spacing() -> None:
    ft = frame_times(2.0, 30)
    assert ft.size == math.floor(2.0 * 30) + 1 == 61
    assert ft[0] == 0.0 and ft[-1] == pytest.approx(2.0)
    np.testing.assert_allclose(np.diff(ft), 1 / 30)
    assert frame_times(1.999, 30).size == math.floor(1.999 * 30) + 1 == 60
    assert frame_times(0.0, 30).size == 1
    assert frame_times(1999 * 0.001, 1000).size == 2000  # rounding keeps the last frame
    assert frame_times(4.0, 12.5).size == 51


def test_frame_samples_pick_the_nearest_sample() -> None:
    t = np.arange(2001) / 1000.0  # 2 s at 1 kHz
    times, idx = frame_samples(t, 30)
    assert times.size == idx.size == 61
    np.testing.assert_array_equal(idx, np.round(times * 1000).astype(int))
    assert idx[-1] == 2000
    # irregular and offset sampling: still the nearest sample, duration from t[0]
    t2 = 5.0 + np.cumsum(np.r_[0.0, np.full(99, 0.013)])
    times2, idx2 = frame_samples(t2, 20)
    assert times2.size == math.floor((t2[-1] - t2[0]) * 20) + 1
    for tf, i in zip(times2, idx2, strict=True):
        assert abs((t2[i] - t2[0]) - tf) == pytest.approx(np.min(np.abs(t2 - t2[0] - tf)))
    assert frame_samples([0.0], 30)[1].tolist() == [0]


@pytest.mark.parametrize("fps", [0, -1, float("nan"), float("inf"), "x"])
def test_bad_fps_is_input_error(fps: object) -> None:
    with pytest.raises(InputError, match="fps"):
        frame_times(1.0, fps)  # type: ignore[arg-type]


def test_bad_times_are_input_errors() -> None:
    with pytest.raises(InputError, match="increasing"):
        frame_samples([0.0, 0.2, 0.1])
    with pytest.raises(InputError, match="non-empty"):
        frame_samples([])


# ====================================================================== animation
def _clip_facts(clip: dict) -> dict[str, tuple[int, float]]:
    """track name -> (key count, last key time in seconds) of a lowered clip."""
    return {tr["name"]: (len(tr["keys"]), tr["keys"][-1]["time"] / clip["fps"]) for tr in clip["tracks"]}


@pytest.mark.parametrize("duration, fps", [(2.0, 30.0), (1.37, 30.0), (2.0, 24.0)])
def test_animation_frames_and_duration_match_the_run(duration: float, fps: float) -> None:
    run = make_fake_result(duration)
    pb = Playback(run, fps=fps)
    expected = math.floor(duration * fps) + 1
    assert pb.frame_count == expected
    assert pb.duration == pytest.approx(duration)
    lowered = pb.animation().lower()
    paths = {a["path"] for a in lowered}
    for joint in ("arm1_joint1", "arm1_joint2", "arm2_joint1", "arm2_joint2"):
        assert f"/meshcat/dsc/dsc/robot/{joint}" in paths
    assert "/meshcat/dsc/dsc/load" in paths
    for anim in lowered:
        assert anim["clip"]["fps"] == fps
        for count, last in _clip_facts(anim["clip"]).values():
            assert count == expected
            assert last == pytest.approx((expected - 1) / fps)  # the last frame ...
            assert duration - 1 / fps < last <= duration + 1e-9  # ... within one frame of the run's end


def test_animation_speed_scales_the_clip_rate(run2s: SimulationResult) -> None:
    lowered = Playback(run2s, fps=30).animation(speed=2.0).lower()
    for anim in lowered:
        assert anim["clip"]["fps"] == 60.0
        for _, last in _clip_facts(anim["clip"]).values():
            assert last == pytest.approx(1.0)  # a 2 s run plays in 1 s
    with pytest.raises(InputError, match="speed"):
        Playback(run2s).animation(speed=0)


def test_animation_poses_follow_the_run(run2s: SimulationResult) -> None:
    pb = Playback(run2s, fps=30)
    anim = {a["path"]: a["clip"] for a in pb.animation().lower()}
    model = pin.buildModelFromXML(run2s.meta["robot"]["urdf"])
    data = model.createData()
    track = {tr["name"]: tr for tr in anim["/meshcat/dsc/dsc/robot/arm1_joint2"]["tracks"]}
    for k in (0, 17, 60):
        i = int(round(k / 30 * 1000))
        pin.forwardKinematics(model, data, run2s.q[i])
        M = data.oMi[model.getJointId("arm1_joint2")]
        np.testing.assert_allclose(track[".position"]["keys"][k]["value"], M.translation, atol=1e-12)
        np.testing.assert_allclose(
            track[".quaternion"]["keys"][k]["value"], pin.Quaternion(M.rotation).coeffs(), atol=1e-12
        )
    # the load: at its position, solid while held, a ghost otherwise
    load = {tr["name"]: tr for tr in anim["/meshcat/dsc/dsc/load"]["tracks"]}
    np.testing.assert_allclose(load[".position"]["keys"][30]["value"], run2s.load_position[1000])
    held = [k["value"] for k in anim["/meshcat/dsc/dsc/load/held"]["tracks"][0]["keys"]]
    free = [k["value"] for k in anim["/meshcat/dsc/dsc/load/free"]["tracks"][0]["keys"]]
    expected = [bool(run2s.grasp_active[int(round(k / 30 * 1000))]) for k in range(61)]
    assert held == expected and free == [not v for v in expected]
    assert held[0] is False and held[-1] is True


def test_no_load_means_no_load_objects() -> None:
    pb = Playback(make_fake_result(1.0, load_size=None))
    assert not any("/load" in a["path"] for a in pb.animation().lower())
    assert b"/load" not in b"".join(pb.commands())


def test_several_runs_are_named_and_faded() -> None:
    runs = [make_fake_result(1.0), make_fake_result(1.5, controller="smc", error=0.2), make_fake_result(1.0)]
    pb = Playback(runs)
    assert pb.labels == ["dsc", "smc", "dsc_2"]
    assert pb.duration == pytest.approx(1.5)
    assert pb.frame_count == 46
    colours, opacity, paths = _run_materials(pb)
    assert opacity["dsc"] == {1.0} and len(colours["dsc"]) > 1  # the first run: solid, in the URDF's colours
    for i, label in ((1, "smc"), (2, "dsc_2")):  # the others: ghosts, each whole in its run's colour
        assert colours[label] == {run_color(i)} and opacity[label] == {GHOST_OPACITY}
    assert 0.3 <= GHOST_OPACITY < 1.0
    assert paths == {"dsc": {run_color(0)}, "smc": {run_color(1)}, "dsc_2": {run_color(2)}}
    assert len({run_color(i) for i in range(3)}) == 3
    import umsgpack

    behind = {}  # run -> whether its robot is drawn behind what it coincides with (a depth offset)
    for c in pb.commands():
        cmd = umsgpack.unpackb(c)
        if cmd["type"] == "set_object" and "/robot/" in cmd["path"]:
            for m in cmd["object"]["materials"]:
                behind.setdefault(cmd["path"].split("/")[3], set()).add(bool(m.get("polygonOffset")))
    assert behind == {"dsc": {False}, "smc": {True}, "dsc_2": {True}}


def _run_materials(pb: Playback) -> tuple[dict[str, set[int]], dict[str, set[float]], dict[str, set[int]]]:
    """Per run label: its robot's material colours and opacities, its actual tool paths' colours."""
    import umsgpack

    colours: dict[str, set[int]] = {}
    opacity: dict[str, set[float]] = {}
    paths: dict[str, set[int]] = {}
    for c in pb.commands():
        cmd = umsgpack.unpackb(c)
        if cmd["type"] != "set_object":
            continue
        label = cmd["path"].split("/")[3]
        materials = cmd["object"]["materials"]
        if "/robot/" in cmd["path"]:
            colours.setdefault(label, set()).update(m["color"] for m in materials)
            opacity.setdefault(label, set()).update(m["opacity"] for m in materials)
        elif cmd["path"].endswith("/actual"):
            paths.setdefault(label, set()).update(m["color"] for m in materials)
    return colours, opacity, paths


def test_urdf_material_colours_are_used(run2s: SimulationResult) -> None:
    import umsgpack

    colours = {}
    for c in Playback(run2s).commands():
        cmd = umsgpack.unpackb(c)
        if cmd["type"] == "set_object" and "/robot/" in cmd["path"]:
            colours[cmd["path"].rsplit("/", 1)[1]] = cmd["object"]["materials"][0]["color"]
    assert colours["arm1_link1_0"] == (217 << 16) + (84 << 8) + 26  # arm1_color 0.85 0.33 0.10
    assert colours["arm2_link2_0"] == (0 << 16) + (115 << 8) + 189  # arm2_color 0.00 0.45 0.74
    assert colours["world_0"] == (77 << 16) + (77 << 8) + 77  # base_color 0.3


def test_mesh_urdf_with_package_dirs(tmp_path: Path) -> None:
    """A URDF that ships meshes: STL via package://, OBJ via a relative path."""
    meshes = tmp_path / "my_pkg" / "meshes"
    meshes.mkdir(parents=True)
    stl = meshes / "tri.stl"
    stl.write_text(
        "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.3 0 0\nvertex 0 0.3 0\n"
        "endloop\nendfacet\nendsolid t\n"
    )
    (meshes / "tri.obj").write_text("v 0 0 0\nv 0.3 0 0\nv 0 0.3 0\nf 1 2 3\n")
    urdf = """<robot name="mesh_arm"><link name="base"/>
      <link name="l1"><visual><geometry><mesh filename="package://my_pkg/meshes/tri.stl" scale="2 2 2"/></geometry>
      <material name="red"><color rgba="1 0 0 1"/></material></visual>
      <visual><geometry><mesh filename="my_pkg/meshes/tri.obj"/></geometry></visual></link>
      <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
      <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    n = 101
    t = np.linspace(0.0, 1.0, n)
    z1, z3 = np.zeros((n, 1)), np.zeros((n, 1, 3))
    result = SimulationResult(
        t=t, q=np.sin(t)[:, None], v=z1, q_ref=z1, v_ref=z1, a_ref=z1, tau=z1, disturbance=z1,
        tip_positions=z3, tip_references=z3, load_position=np.full((n, 3), np.nan),
        load_reference=np.full((n, 3), np.nan), contact_forces=np.zeros((n, 2, 3)),
        friction_use=np.zeros((n, 2)), grasp_active=np.zeros(n, dtype=bool), lyapunov=z1[:, 0],
        meta={"controller": "ctc", "tool_frames": ["l1"],
              "robot": {"name": "mesh_arm", "urdf": urdf, "joint_names": ["j1"], "nq": 1, "nv": 1}},
    )  # fmt: skip
    with pytest.raises(ModelError, match="package_dirs"):
        Playback(result)
    import umsgpack

    pb = Playback(result, package_dirs=[tmp_path])
    objs = [umsgpack.unpackb(c) for c in pb.commands()]
    # both are sent as compact buffers (int16 positions, int8 normals, uint16 indices) ...
    meshes = [o for o in objs if o["type"] == "set_object" and "/robot/" in o["path"]]
    assert len(meshes) == 2
    for o in meshes:
        data = o["object"]["geometries"][0]["data"]
        assert data["attributes"]["normal"]["type"] == "Int8Array" and data["index"]["type"] == "Uint16Array"
    # ... drawn where the files put them, the STL at the URDF's scale 2 (meshScale in the placement)
    tri = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.0, 0.3, 0.0]])
    for node, scale in (("l1_0", 2.0), ("l1_1", 1.0)):
        drawn = _drawn_vertices(objs, f"robot/j1/{node}")
        assert len(drawn) == 3
        np.testing.assert_allclose(sorted(map(tuple, drawn)), sorted(map(tuple, scale * tri)), atol=1e-4)
    assert export_html(result, tmp_path / "mesh.html", package_dirs=tmp_path).stat().st_size > 0


_COLLADA = """<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="meter" meter="1"/><up_axis>Z_UP</up_axis></asset>
  <library_effects>
    <effect id="red-fx"><profile_COMMON><technique sid="c"><phong>
      <diffuse><color sid="diffuse">1 0 0 1</color></diffuse></phong></technique></profile_COMMON></effect>
    <effect id="grey-fx"><profile_COMMON><technique sid="c"><lambert>
      <diffuse><color sid="diffuse">0.25 0.25 0.25 1</color></diffuse></lambert></technique></profile_COMMON></effect>
  </library_effects>
  <library_materials>
    <material id="red"><instance_effect url="#red-fx"/></material>
    <material id="grey"><instance_effect url="#grey-fx"/></material>
  </library_materials>
  <library_geometries><geometry id="g"><mesh>
    <source id="g-pos"><float_array id="g-pos-a" count="15">0 0 0 0.1 0 0 0.1 0.1 0 0 0.1 0 0 0 0.1</float_array>
      <technique_common><accessor source="#g-pos-a" count="5" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/>
        <param name="Z" type="float"/></accessor></technique_common></source>
    <source id="g-nrm"><float_array id="g-nrm-a" count="3">0 0 1</float_array>
      <technique_common><accessor source="#g-nrm-a" count="1" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/>
        <param name="Z" type="float"/></accessor></technique_common></source>
    <vertices id="g-v"><input semantic="POSITION" source="#g-pos"/></vertices>
    <polylist material="m1" count="1"><input semantic="VERTEX" source="#g-v" offset="0"/>
      <input semantic="NORMAL" source="#g-nrm" offset="1"/><vcount>4</vcount><p>0 0 1 0 2 0 3 0</p></polylist>
    <triangles material="m2" count="2"><input semantic="VERTEX" source="#g-v" offset="0"/>
      <input semantic="NORMAL" source="#g-nrm" offset="1"/><p>0 0 1 0 4 0 0 0 4 0 3 0</p></triangles>
  </mesh></geometry></library_geometries>
  <library_visual_scenes><visual_scene id="s"><node id="n">
    <translate>1 0 0</translate><rotate>0 0 1 90</rotate>
    <instance_geometry url="#g"><bind_material><technique_common>
      <instance_material symbol="m1" target="#red"/><instance_material symbol="m2" target="#grey"/>
    </technique_common></bind_material></instance_geometry>
  </node></visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
"""


def test_collada_meshes_are_read_with_their_colours(tmp_path: Path) -> None:
    """A COLLADA file is read directly: polygons as triangle fans, node
    transforms applied, each material's diffuse colour kept."""
    dae = tmp_path / "part.dae"
    dae.write_text(_COLLADA)
    read = read_collada(str(dae))
    assert read is not None
    vertices, faces, rgb = read
    assert faces.shape == (4, 3)  # the quad as two triangles, then two triangles
    # translate 1 m along x, then turn 90 deg about z: (x, y, z) -> (1 - y, x, z)
    np.testing.assert_allclose(vertices[faces[0]], [[1, 0, 0], [1, 0.1, 0], [0.9, 0.1, 0]], atol=1e-12)
    np.testing.assert_allclose(rgb, [[1, 0, 0]] * 2 + [[0.25, 0.25, 0.25]] * 2)
    assert read_collada(str(tmp_path / "missing.dae")) is None
    # drawn as one object per colour, in the file's colours (the URDF gives no material) ...
    import umsgpack

    def colours(material: str) -> dict[str, int]:
        urdf = f"""<robot name="dae_arm"><link name="base"/>
          <link name="l1"><visual><geometry><mesh filename="{dae}"/></geometry>{material}</visual></link>
          <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
          <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
        run = make_fake_result(0.5)
        run.meta["robot"] = {"name": "dae_arm", "urdf": urdf, "joint_names": ["j1"], "nq": 1}
        run.q = np.zeros((len(run.t), 1))
        objs = [umsgpack.unpackb(c) for c in Playback(run).commands()]
        return {
            o["path"].rsplit("/", 1)[1]: o["object"]["materials"][0]["color"]
            for o in objs
            if o["type"] == "set_object" and "/robot/" in o["path"]
        }

    assert colours("") == {"l1_0": 0x404040, "l1_0_1": 0xFF0000}
    # ... or all in the URDF's material colour
    assert colours('<material name="b"><color rgba="0 0 1 1"/></material>') == {"l1_0": 0x0000FF}


@needs_robot_data
def test_runs_of_a_mesh_robot_share_its_meshes(tmp_path: Path) -> None:
    """Three runs of the Panda put each mesh in the page once: the 3-run page
    is barely larger than the 1-run page (it was 3x before)."""
    runs = [make_panda_run(c, swing=s) for c, s in (("dsc", 0.3), ("smc", 0.25), ("ctc", 0.35))]
    one = export_html(runs[:1], tmp_path / "one.html").stat().st_size
    three = export_html(runs, tmp_path / "three.html").stat().st_size
    assert one < 5_000_000  # the Panda's COLLADA files alone are 10.7 MB
    assert three < 1.3 * one, (one, three)
    # the page holds each distinct mesh buffer once
    text = (tmp_path / "three.html").read_text(encoding="utf-8")
    shared = re.search(r"var shared = \[(.*?)\];", text, re.S).group(1)  # type: ignore[union-attr]
    assert len(re.findall(r'"[A-Za-z0-9+/=]{1000,}"', shared)) >= 3 * 11  # positions, normals, indices per link
    # in the COLLADA files' colours (the Panda's URDF gives none): white shells, dark grey joints
    import umsgpack

    colours = {
        umsgpack.unpackb(c)["object"]["materials"][0]["color"]
        for c in Playback(runs[0]).commands()
        if b"/robot/" in c and umsgpack.unpackb(c)["type"] == "set_object"
    }
    assert 0xFFFFFF in colours and 0x404040 in colours


@pytest.mark.parametrize("seed", range(4))
def test_frame_box_sees_the_whole_box(seed: int) -> None:
    """The camera from frame_box has all 8 corners of the box in its view
    (vertical field of view 75 deg, width / height 4:3), in front of it, and
    is no farther than needed (a corner touches the margin)."""
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-2, 1, 3)
    hi = lo + rng.uniform(0.05, 3, 3)
    tan_v = math.tan(math.radians(75.0 / 2))
    for direction in ([1.0, -1.4, 0.8], [0.0, -0.75, 1.0], rng.normal(size=3), [0.0, 0.0, 1.0]):
        for target in (None, [0.0, 0.0, 0.0], (lo + hi) / 2):
            aim, eye = frame_box(lo, hi, direction, target=target)
            forward = (aim - eye) / np.linalg.norm(aim - eye)
            np.testing.assert_allclose(forward, -np.asarray(direction) / np.linalg.norm(direction), atol=1e-9)
            if target is not None:
                np.testing.assert_allclose(aim, target)
            right = np.cross(forward, [0.0, 0.0, 1.0])
            right = right / np.linalg.norm(right) if np.linalg.norm(right) > 1e-9 else np.array([1.0, 0.0, 0.0])
            up = np.cross(right, forward)
            rel = box_corners(lo, hi) - eye
            depth = rel @ forward
            assert np.all(depth > 0), "a corner is behind the camera"
            x, y = np.abs(rel @ right) / (depth * tan_v * 4 / 3), np.abs(rel @ up) / (depth * tan_v)
            assert np.all(x <= 1 / 1.05 + 1e-9) and np.all(y <= 1 / 1.05 + 1e-9), "a corner is out of view"
            if target is None:  # as close as the box allows, its picture centred
                assert max(x.max(), y.max()) == pytest.approx(1 / 1.05, rel=1e-6)


def test_playback_camera_frames_the_scene(run2s: SimulationResult) -> None:
    pb = Playback(run2s)
    lo, hi = pb.bounds()
    # the scene box holds the robot's shapes (the bases sit below the tips' plane), paths and load
    assert lo[2] < -0.05 and hi[1] > run2s.tip_positions[..., 1].max()
    for cam in (pb.camera(), pb.camera(target=(0.0, 0.0, 0.0))):
        eye, aim = np.array(cam["position"]), np.array(cam["target"])
        forward = (aim - eye) / np.linalg.norm(aim - eye)
        assert forward[2] < -0.7  # a planar (xy) robot is seen from above ...
        assert forward[1] > 0.3  # ... tilted, from its front (-y)
        depth = (box_corners(lo, hi) - eye) @ forward
        assert np.all(depth > 0)


def test_tool_paths_are_thinned_within_tolerance() -> None:
    """The solid tool paths keep only the samples needed to stay within the
    tolerance of every recorded sample."""
    s = np.linspace(0.0, 1.0, 2001)
    wobble = 1e-3 * np.sin(40 * np.pi * s)
    path = np.column_stack([0.3 * np.cos(2 * np.pi * s), 0.3 * np.sin(2 * np.pi * s) + wobble, 0.1 * s])
    path[700:710] = np.nan  # a gap: two stretches
    tol = 1e-5
    seg = path_segments(path, None, tol)
    assert seg is not None
    pairs = seg.T.reshape(-1, 2, 3).astype(float)
    assert len(pairs) < 0.3 * 2000
    # every recorded sample lies within tol of the drawn segments (float32 vertices)
    a, b = pairs[:, 0], pairs[:, 1]
    for p in path[np.all(np.isfinite(path), axis=1)]:
        t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
        assert np.min(np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1)) < tol + 1e-6
    assert not np.any(np.all(np.isclose(pairs, path[705]), axis=(1, 2)))  # nothing drawn across the gap
    full = path_segments(path, None)  # without a tolerance: every sample
    assert full is not None and full.shape[1] == 2 * (699 + 1290)


# ====================================================================== HTML
_REMOTE_LOAD = re.compile(
    r"""<(?:script|img|iframe|audio|video|source|embed)\b[^>]*\bsrc\s*=\s*["']?\s*(?:https?:)?//"""
    r"""|<link\b[^>]*\bhref\s*=\s*["']?\s*(?:https?:)?//"""
    r"""|@import\s+(?:url\()?\s*["']?\s*(?:https?:)?//"""
    r"""|url\(\s*["']?\s*(?:https?:)?//""",
    re.IGNORECASE,
)


def test_export_html_is_self_contained(tmp_path: Path, run2s: SimulationResult) -> None:
    out = export_html(run2s, tmp_path / "sub" / "dsc.html")
    assert out == tmp_path / "sub" / "dsc.html"
    assert [p.name for p in out.parent.iterdir()] == ["dsc.html"]  # no temporary file left
    text = out.read_text(encoding="utf-8")
    assert 200_000 < len(text.encode()) < 3_000_000
    assert text.startswith("<!DOCTYPE html>")
    assert _REMOTE_LOAD.search(text) is None
    assert "<script src" not in text.lower() and "<link" not in text.lower()
    # the only URL-like strings in the page are in meshcat's bundled viewer
    # script and never fetched: the XHTML namespace (an argument of
    # document.createElementNS) and the template of Viewer.connect()'s
    # websocket address (the page never calls connect)
    urls = set(re.findall(r"(?:https?|wss?)://[^\s\"'<>)]*", text))
    assert urls <= {"http://www.w3.org/1999/xhtml", "ws://${location.host}`"}, urls
    facts = json.loads(re.search(r"var facts = (\{.*?\});\n", text).group(1))  # type: ignore[union-attr]
    assert facts["frames"] == 61 and facts["duration"] == pytest.approx(2.0) and facts["runs"] == ["dsc"]


def test_export_html_accepts_run_files_and_replaces_atomically(tmp_path: Path, run2s: SimulationResult) -> None:
    run_file = run2s.save(tmp_path / "dsc.npz")
    out = tmp_path / "page.html"
    out.write_text("old")
    export_html(run_file, out, fps=10)
    assert "var viewer = new MeshCat.Viewer" in out.read_text(encoding="utf-8")
    with pytest.raises(InputError):
        export_html(tmp_path / "missing.npz", out)
    assert "MeshCat.Viewer" in out.read_text(encoding="utf-8")  # a failed export leaves the old file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dsc.npz", "page.html"]


# ---------------------------------------------------------------------- browser
def _chromium(url: str, tmp_path: Path, name: str, *, budget_ms: int, netlog: Path | None = None) -> Path:
    """Screenshot ``url`` in headless Chromium after ``budget_ms`` of virtual time."""
    assert CHROMIUM is not None
    profile = tmp_path / f"profile-{name}"
    out = tmp_path / f"{name}.png"
    args = [
        CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
        "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--hide-scrollbars", f"--user-data-dir={profile}", "--window-size=800,600",
        f"--virtual-time-budget={budget_ms}", f"--screenshot={out}",
    ]  # fmt: skip
    if netlog is not None:
        args += [f"--log-net-log={netlog}", "--net-log-capture-mode=Default"]
    proc = subprocess.Popen(
        [*args, url], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        start_new_session=True,
    )  # fmt: skip
    try:
        log, _ = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the browser we started, and its helpers
        proc.communicate()
        pytest.fail(f"chromium did not finish screenshotting {url} within 120 s")
    shutil.rmtree(profile, ignore_errors=True)
    assert out.is_file(), f"chromium wrote no screenshot (exit {proc.returncode}):\n{log.decode()[-2000:]}"
    return out


def _pixels(png: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(png) as im:
        return np.asarray(im.convert("RGB")).astype(int)


def _assert_robot_drawn(img: np.ndarray) -> None:
    """Not blank, and both arms visible in their URDF colours."""
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200
    assert img.std() > 20
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    orange = (r > 170) & (g > 50) & (g < 150) & (b < 90)  # arm1_color
    blue = (r < 40) & (g > 60) & (b > 120) & (b - r > 100)  # arm2_color
    assert orange.sum() > 500, "arm 1 (orange) not visible"
    assert blue.sum() > 500, "arm 2 (blue) not visible"


def _changed(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of pixels that differ noticeably."""
    return float((np.abs(a - b).max(axis=2) > 40).mean())


def _page_requests(netlog: Path) -> list[str]:
    """http(s)/ws(s) requests the page made (the browser's own background
    requests have no origin and are left out)."""
    log = json.loads(netlog.read_text(encoding="utf-8"))
    names = {v: k for k, v in log["constants"]["logEventTypes"].items()}
    found = []
    for event in log["events"]:
        params = event.get("params") or {}
        url = params.get("url")
        if names.get(event["type"]) == "URL_REQUEST_START_JOB" and isinstance(url, str):
            if re.match(r"(?:https?|wss?)://", url) and params.get("initiator") != "not an origin":
                found.append(url)
    return found


@needs_chromium
def test_exported_page_plays_offline_in_chromium(tmp_path: Path, run2s: SimulationResult) -> None:
    page = export_html(run2s, tmp_path / "run.html")
    url = page.as_uri()
    # 1. paused at two animation times (the page's #t=SECONDS seeks and pauses)
    early = _pixels(_chromium(url + "#t=0.2", tmp_path, "seek-early", budget_ms=1500))
    late = _pixels(_chromium(url + "#t=1.8", tmp_path, "seek-late", budget_ms=1500))
    end = _pixels(_chromium(url + "#t=2.0", tmp_path, "seek-end", budget_ms=1500))
    for img in (early, late, end):
        _assert_robot_drawn(img)
    assert _changed(early, late) > 0.003, "the robot did not move between t = 0.2 s and t = 1.8 s"
    # 2. autoplay: the page plays on load; screenshots after two virtual-time
    # budgets differ, and once the run is over the robot rests at its last pose
    netlog = tmp_path / "net.json"
    playing = _pixels(_chromium(url, tmp_path, "play-300ms", budget_ms=300, netlog=netlog))
    done = _pixels(_chromium(url, tmp_path, "play-3500ms", budget_ms=3500))
    _assert_robot_drawn(playing)
    _assert_robot_drawn(done)
    assert _changed(playing, done) > 0.003, "autoplay did not move the robot"
    assert _changed(done, end) < 0.002, "after the run's duration the animation is not at its last frame"
    # 3. nothing was fetched from the network
    assert _page_requests(netlog) == []


@needs_chromium
@needs_robot_data
def test_mesh_robot_page_is_drawn_and_framed_in_chromium(tmp_path: Path) -> None:
    """The Panda page (meshes shared between its three runs) draws the robot,
    whole: its pixels fill a good part of the view and touch no border."""
    runs = [make_panda_run(c, swing=s) for c, s in (("dsc", 0.3), ("smc", 0.25), ("ctc", 0.35))]
    page = export_html(runs, tmp_path / "panda.html")
    scene_only = tmp_path / "panda-scene.html"  # the page without its legend and controls panels
    scene_only.write_text(
        page.read_text(encoding="utf-8").replace("</body>", "<style>.dsc-panel { display: none; }</style></body>"),
        encoding="utf-8",
    )
    img = _pixels(_chromium(scene_only.as_uri() + "#t=0.25", tmp_path, "panda", budget_ms=3000))
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    neutral = (np.abs(r - g) < 20) & (np.abs(g - b) < 20)  # the background is a blue gradient
    robot = neutral & ((r > 185) | (r < 90))  # white shells, dark joints (not the grey grid lines)
    robot[:20] = False  # meshcat's "Open Controls" bar
    rows, cols = np.nonzero(robot)
    assert rows.size > 20_000, "the robot is not drawn"
    height, width = robot.shape
    assert rows.min() > 32 and rows.max() < height - 3 and cols.min() > 3 and cols.max() < width - 3, "cut off"
    assert rows.max() - rows.min() > 0.5 * height, "the robot is drawn too small"


@needs_chromium
def test_page_request_detector_sees_remote_loads(tmp_path: Path) -> None:
    """The network check above is not vacuous: a page that loads a remote image is caught."""
    page = tmp_path / "remote.html"
    page.write_text('<html><body><img src="http://example.invalid/x.png"></body></html>')
    netlog = tmp_path / "net.json"
    _chromium(page.as_uri(), tmp_path, "remote", budget_ms=500, netlog=netlog)
    assert _page_requests(netlog) == ["http://example.invalid/x.png"]


class _Browser:
    """Headless Chromium driven over the DevTools protocol (``--remote-debugging-pipe``:
    JSON messages ending in a NUL byte, commands on fd 3, answers and events on fd 4),
    with one page open; :meth:`evaluate` runs JavaScript in it."""

    def __init__(self, profile: Path) -> None:
        import fcntl

        assert CHROMIUM is not None
        to_browser, from_browser = os.pipe(), os.pipe()
        # the child's fds 3 and 4, copied from fds that cannot be 3 or 4 themselves
        child_in = fcntl.fcntl(to_browser[0], fcntl.F_DUPFD_CLOEXEC, 10)
        child_out = fcntl.fcntl(from_browser[1], fcntl.F_DUPFD_CLOEXEC, 10)

        def wire() -> None:
            os.dup2(child_in, 3)
            os.dup2(child_out, 4)

        args = [
            CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync", "--hide-scrollbars",
            "--remote-debugging-pipe", f"--user-data-dir={profile}", "--window-size=800,600", "about:blank",
        ]  # fmt: skip
        self.proc = subprocess.Popen(
            args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            preexec_fn=wire, close_fds=False, start_new_session=True,
        )  # fmt: skip
        for fd in (to_browser[0], from_browser[1], child_in, child_out):
            os.close(fd)
        self._out, self._in = to_browser[1], from_browser[0]
        self._buffer = b""
        self._id = 0
        self._events: list[dict] = []
        self.session = None
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        self.call("Page.enable")

    def _message(self) -> dict:
        while b"\0" not in self._buffer:
            chunk = os.read(self._in, 1 << 16)
            assert chunk, "chromium closed its DevTools pipe"
            self._buffer += chunk
        text, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(text)

    def call(self, method: str, **params: object) -> dict:
        self._id += 1
        message: dict = {"id": self._id, "method": method, "params": params}
        if self.session is not None:
            message["sessionId"] = self.session
        os.write(self._out, json.dumps(message).encode() + b"\0")
        while True:
            reply = self._message()
            if reply.get("id") == self._id:
                assert "error" not in reply, f"{method}: {reply['error']}"
                return reply["result"]
            self._events.append(reply)

    def open(self, url: str) -> None:
        """Navigate to ``url`` and return as soon as its load event fired."""
        self._events.clear()
        self.call("Page.navigate", url=url)
        while not any(e.get("method") == "Page.loadEventFired" for e in self._events):
            self._events.append(self._message())

    def screenshot(self) -> np.ndarray:
        """The page as RGB pixels."""
        import base64
        import io

        from PIL import Image

        png = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        with Image.open(io.BytesIO(png)) as im:
            return np.asarray(im.convert("RGB")).astype(int)

    def evaluate(self, expression: str) -> object:
        reply = self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        assert "exceptionDetails" not in reply, reply["exceptionDetails"]
        return reply["result"].get("value")

    def close(self) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGKILL)  # the browser we started, and its helpers
        self.proc.wait()
        os.close(self._out)
        os.close(self._in)


@pytest.fixture
def browser(tmp_path: Path):
    b = _Browser(tmp_path / "profile-devtools")
    try:
        yield b
    finally:
        b.close()


_READOUT = "document.getElementById('dsc-time').textContent"
_AFTER_TWO_FRAMES = "new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(0))))"


def _readout_time(browser: _Browser) -> float:
    """The seconds the page's time readout shows ("t = 1.23 s of 2.00 s"), checked against its total."""
    text = browser.evaluate(_READOUT)
    m = re.fullmatch(r"t = (\d+\.\d\d) s of (\d+\.\d\d) s", str(text))
    assert m, text
    assert float(m.group(2)) == pytest.approx(browser.evaluate("dscPlayback.facts.duration"), abs=0.005)
    return float(m.group(1))


def _wait_for(browser: _Browser, predicate, what: str, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout  # a generous limit to give up, not a speed check
    while not predicate():
        assert time.monotonic() < deadline, f"{what}: not within {timeout} s"
        browser.evaluate(_AFTER_TWO_FRAMES)


@needs_chromium
def test_page_time_readout_starts_at_zero_and_the_controls_work(
    tmp_path: Path, run2s: SimulationResult, browser: _Browser
) -> None:
    pb = Playback(run2s)
    page = export_html(run2s, tmp_path / "run.html")
    browser.open(page.as_uri())
    # right after load the motion is at its start (the clock starts once the scene is drawn) ...
    assert _readout_time(browser) < 0.3
    # ... and it plays: the readout advances, and it shows the animation's time
    _wait_for(browser, lambda: _readout_time(browser) > 0.5, "the time readout did not advance")
    assert browser.evaluate("document.getElementById('dsc-play').textContent") == "Pause"
    shown, now = _readout_time(browser), float(browser.evaluate("dscPlayback.time()"))  # type: ignore[arg-type]
    assert abs(shown - now) < 0.3  # a frame or two apart at most
    # the scrubber seeks: it pauses there, and the robot is drawn in its pose at that time
    browser.evaluate("var s = document.getElementById('dsc-scrub'); s.value = 1.5; s.dispatchEvent(new Event('input'))")
    browser.evaluate(_AFTER_TWO_FRAMES)
    browser.evaluate(_AFTER_TWO_FRAMES)
    assert browser.evaluate(_READOUT) == "t = 1.50 s of 2.00 s"
    assert browser.evaluate("document.getElementById('dsc-play').textContent") == "Play"
    drawn = browser.evaluate(
        "viewer.animator.mixer.update(0); "
        "viewer.scene_tree.find(['meshcat', 'dsc', 'dsc', 'robot', 'arm1_joint2']).object.position.toArray()"
    )
    clips = {a["path"]: a["clip"] for a in pb.animation().lower()}
    track = {tr["name"]: tr for tr in clips["/meshcat/dsc/dsc/robot/arm1_joint2"]["tracks"]}
    np.testing.assert_allclose(drawn, track[".position"]["keys"][45]["value"], atol=1e-6)  # frame 1.5 * 30
    # the play button resumes from there, and the run ends at its end
    browser.evaluate("document.getElementById('dsc-play').click()")
    _wait_for(browser, lambda: browser.evaluate("document.getElementById('dsc-play').textContent") == "Play", "end")
    assert browser.evaluate(_READOUT) == "t = 2.00 s of 2.00 s"
    # the space bar plays (from the start, once at the end) and pauses; so does meshcat's own Play button
    space = "document.body.dispatchEvent(new KeyboardEvent('keydown', {key: ' ', bubbles: true}))"
    button = "document.getElementById('dsc-play').textContent"
    browser.evaluate(space)
    assert browser.evaluate(button) == "Pause" and _readout_time(browser) < 2.0
    browser.evaluate(space)
    assert browser.evaluate(button) == "Play"
    browser.evaluate("viewer.animator.play()")
    browser.evaluate(_AFTER_TWO_FRAMES)
    assert browser.evaluate(button) == "Pause" and browser.evaluate("viewer.animator.playing") is False


@needs_chromium
def test_page_legend_shows_the_run_colours_and_hides_runs(tmp_path: Path, browser: _Browser) -> None:
    runs = [make_fake_result(1.0), make_fake_result(1.0, controller="smc", error=0.2)]
    runs.append(make_fake_result(1.0, controller="ctc", error=0.1))
    pb = Playback(runs)
    colours, _, paths = _run_materials(pb)
    page = export_html(runs, tmp_path / "three.html")
    browser.open(page.as_uri() + "#t=0.5")
    swatches = browser.evaluate(
        "Array.from(document.querySelectorAll('#dsc-legend label')).map(l => [l.querySelector('input').dataset.run,"
        " getComputedStyle(l.querySelector('.dsc-swatch')).backgroundColor, l.textContent])"
    )
    assert [s[0] for s in swatches] == ["dsc", "smc", "ctc"]  # type: ignore[index, union-attr]
    for i, (label, css, _) in enumerate(swatches):  # type: ignore[misc, union-attr]
        rgb = tuple(int(x) for x in re.fullmatch(r"rgb\((\d+), (\d+), (\d+)\)", css).groups())  # type: ignore[union-attr]
        colour = (rgb[0] << 16) + (rgb[1] << 8) + rgb[2]
        assert {colour} == paths[label]  # the swatch is the colour of the run's tool paths ...
        if i:
            assert {colour} == colours[label]  # ... and of its ghost robot
    # dark text on a light panel
    text, panel = browser.evaluate(
        "var e = document.getElementById('dsc-legend'), c = getComputedStyle(e); [c.color, c.backgroundColor]"
    )  # type: ignore[misc]
    luminance = [sum(float(x) for x in re.findall(r"[\d.]+", v)[:3]) / 3 for v in (text, panel)]
    assert luminance[0] < 60 and luminance[1] > 200, (text, panel)

    # the checkboxes show and hide whole runs: the ghosts are drawn, and seen once the first run is hidden
    def visible(label: str) -> object:
        return browser.evaluate(f"viewer.scene_tree.find(['meshcat', 'dsc', '{label}']).object.visible")

    def toggle(label: str) -> np.ndarray:
        browser.evaluate(f"document.querySelector('#dsc-legend input[data-run=\"{label}\"]').click()")
        browser.evaluate(_AFTER_TWO_FRAMES)
        return browser.screenshot()

    everything = browser.screenshot()
    assert [visible(r) for r in ("dsc", "smc", "ctc")] == [True, True, True]
    ghosts = toggle("dsc")
    assert [visible(r) for r in ("dsc", "smc", "ctc")] == [False, True, True]
    assert _changed(everything, ghosts) > 0.003, "hiding the first run changed nothing"
    toggle("smc")
    nothing = toggle("ctc")
    assert [visible(r) for r in ("dsc", "smc", "ctc")] == [False, False, False]
    assert _changed(ghosts, nothing) > 0.003, "the ghost robots are not seen"
    assert _changed(toggle("dsc"), everything) > 0.003  # the first run alone: the ghosts showed where they differ


# ====================================================================== live viewer
def _gone(proc: subprocess.Popen) -> bool:
    if proc.poll() is None:
        return False
    try:
        os.kill(proc.pid, 0)
    except ProcessLookupError:
        return True
    return False  # pragma: no cover - a zombie would mean nobody waited


def test_live_player_serves_and_stops(run2s: SimulationResult) -> None:
    with LivePlayer() as player:
        proc = player.server_process
        assert proc is not None and proc.poll() is None
        assert re.match(r"http://127\.0\.0\.1:\d+/static/$", player.url)
        assert re.match(r"tcp://127\.0\.0\.1:\d+$", player.zmq_url)
        pb = player.show([run2s, make_fake_result(2.0, controller="smc", error=0.2)])
        assert pb.labels == ["dsc", "smc"]
        assert player.play(speed=2.0) == pytest.approx(1.0)
        assert player.play(loop=True) == math.inf
        start = time.monotonic()
        player.wait(timeout=0.3)  # keeps serving for 0.3 s
        assert 0.25 < time.monotonic() - start < 5
        with urllib.request.urlopen(player.url, timeout=10) as resp:
            assert resp.status == 200
            assert b"MeshCat" in resp.read()
        # a second client of the same server (zmq_url) neither owns nor stops it
        with LivePlayer(zmq_url=player.zmq_url) as other:
            assert other.url == player.url and other.server_process is None
            other.show(run2s)
        assert proc.poll() is None
    assert player.closed and _gone(proc)
    player.close()  # idempotent
    with pytest.raises(ViewerError, match="closed"):
        player.show(run2s)


def test_play_returns_the_url_and_stop_all_ends_the_server(run2s: SimulationResult, capsys) -> None:
    url = play(run2s, loop=True, speed=0.5)
    assert capsys.readouterr().out == ""  # prints nothing
    procs = [p.server_process for p in LIVE_PLAYERS]
    assert len(procs) == 1
    with urllib.request.urlopen(url, timeout=10) as resp:
        assert resp.status == 200
    stop_all()
    assert all(p is not None and _gone(p) for p in procs)


def _listening(port: int) -> set[str]:
    """The local addresses listening on TCP ``port`` (Linux: /proc/net/tcp, tcp6)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table, encoding="ascii") as fh:
            for line in fh.readlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                address, hexport = local.split(":")
                if state == "0A" and int(hexport, 16) == port:  # 0A: LISTEN
                    raw = bytes.fromhex(address)
                    if len(raw) == 4:
                        found.add(".".join(str(b) for b in raw[::-1]))
                    else:  # four little-endian 32-bit words
                        words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
                        import ipaddress

                        found.add(str(ipaddress.IPv6Address(words)))
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/net")
def test_live_viewer_listens_on_loopback_only_unless_asked(run2s: SimulationResult) -> None:
    with LivePlayer() as player:
        web_port = int(re.search(r":(\d+)/static/$", player.url).group(1))  # type: ignore[union-attr]
        zmq_port = int(player.zmq_url.rsplit(":", 1)[1])
        assert _listening(web_port) == {"127.0.0.1"}
        assert _listening(zmq_port) == {"127.0.0.1"}
    with LivePlayer(host="0.0.0.0") as player:  # asked for: every interface; commands stay local
        web_port = int(re.search(r":(\d+)/static/$", player.url).group(1))  # type: ignore[union-attr]
        assert _listening(web_port) == {"0.0.0.0"}
        assert _listening(int(player.zmq_url.rsplit(":", 1)[1])) == {"127.0.0.1"}


def test_bad_viewer_host_is_input_error() -> None:
    with pytest.raises(InputError, match="host 'no such host!' is not an address") as info:
        LivePlayer(host="no such host!")
    assert info.value.key == "host" and info.value.value == "no such host!"


def test_pages_of_one_run_are_byte_identical_and_anonymous(tmp_path: Path, run2s: SimulationResult) -> None:
    import uuid

    a = export_html(run2s, tmp_path / "a.html")
    b = export_html(make_fake_result(2.0), tmp_path / "b.html")
    assert a.read_bytes() == b.read_bytes()
    text = a.read_text()
    node = f"{uuid.getnode():012x}"
    assert node not in text and node.upper() not in text  # meshcat's uuid1 carries the MAC address
    import umsgpack

    ids = set()
    for command in Playback(run2s).commands():
        ids.update(re.findall(rb"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}", command))
        umsgpack.unpackb(command)  # still valid msgpack
    assert ids and all(i.startswith(b"00000000-0000-4000-8000-") for i in ids)


def test_live_player_bad_input_leaves_no_server(tmp_path: Path) -> None:
    before = set(LIVE_PLAYERS)
    with pytest.raises(InputError, match="not found"):
        play(tmp_path / "missing.npz")
    assert set(LIVE_PLAYERS) == before
    with LivePlayer() as player:
        proc = player.server_process
        with pytest.raises(InputError, match="show"):
            player.play()
    assert proc is not None and _gone(proc)


def test_no_server_at_zmq_url_is_viewer_error() -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # nothing listens there once closed
    with pytest.raises(ViewerError, match="no answer"):
        LivePlayer(zmq_url=f"tcp://127.0.0.1:{port}", timeout=0.5)


def test_server_dies_with_its_parent(tmp_path: Path) -> None:
    """Even when the Python process is killed (no atexit), the server goes."""
    script = "from dsc_framework.visualization import LivePlayer\nimport time\np = LivePlayer()\n"
    script += "print(p.server_process.pid, flush=True)\ntime.sleep(120)\n"
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        server_pid = int(parent.stdout.readline())  # type: ignore[union-attr]
        os.kill(server_pid, 0)  # alive
    finally:
        parent.kill()
        parent.wait()
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:
        try:
            os.kill(server_pid, 0)
        except ProcessLookupError:
            return
        # the orphan is re-parented (to init or a subreaper) which reaps it
        time.sleep(0.1)
    pytest.fail(f"meshcat server {server_pid} outlived its killed parent")


# ====================================================================== bad input
def test_missing_run_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"run file not found: .*nope\.npz"):
        export_html(tmp_path / "nope.npz", tmp_path / "x.html")
    assert not (tmp_path / "x.html").exists()


def test_corrupt_run_file(tmp_path: Path) -> None:
    bad = tmp_path / "corrupt.npz"
    bad.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(InputError, match=r"cannot read run file .*corrupt\.npz.: not an .npz archive"):
        export_html(bad, tmp_path / "x.html")
    with pytest.raises(InputError, match="corrupt"):
        Playback([bad])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["corrupt.npz"]


def test_run_from_a_different_robot(tmp_path: Path, run2s: SimulationResult) -> None:
    other = tmp_path / "other.urdf"
    other.write_text(OTHER_URDF)
    pattern = r"'paper_dual_arm'.*arm1_joint1.*nq = 4.*does not match.*'other_arm'.*shoulder.*nq = 2"
    with pytest.raises(InputError, match=pattern):
        export_html(run2s, tmp_path / "x.html", urdf=other)
    with pytest.raises(InputError, match=pattern):
        check_robot_matches(run2s, OTHER_URDF)
    check_robot_matches(run2s, urdf_path())  # the same robot: fine
    assert export_html(run2s, tmp_path / "ok.html", urdf=urdf_path()).is_file()
    assert not (tmp_path / "x.html").exists()
    with pytest.raises(InputError, match="URDF file not found"):
        export_html(run2s, tmp_path / "x.html", urdf=tmp_path / "missing.urdf")


def test_run_without_robot_description(tmp_path: Path) -> None:
    run = make_fake_result(0.5)
    run.meta.pop("robot")
    with pytest.raises(InputError, match=r"no robot description.*meta\['robot'\]\['urdf'\]"):
        export_html(run, tmp_path / "x.html")


def test_non_finite_configuration(tmp_path: Path) -> None:
    run = make_fake_result(1.0)
    run.q[500:, 1] = np.nan
    with pytest.raises(InputError, match=r"q is not finite at t = 0\.5"):
        export_html(run, tmp_path / "x.html")


def test_bad_load_size() -> None:
    run = make_fake_result(0.5)
    run.meta["load"] = {"size": [0.25, -1, 0.1]}
    with pytest.raises(InputError, match="load"):
        Playback(run)


def test_not_a_result() -> None:
    with pytest.raises(InputError, match="SimulationResult"):
        Playback(42)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="empty"):
        Playback([])


# ====================================================================== example
def test_example_script_writes_the_page(tmp_path: Path, run2s: SimulationResult) -> None:
    run_file = run2s.save(tmp_path / "dsc.npz")
    out = tmp_path / "dsc.html"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "playback.py"), str(run_file), "--out", str(out)],
        capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert out.is_file() and str(out) in proc.stdout
    missing = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "playback.py"), str(tmp_path / "none.npz")],
        capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert missing.returncode == 2 and "run file not found" in missing.stderr


def test_paper_playback_example_runs_headless(tmp_path: Path) -> None:
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[1] / "examples" / "paper_playback.py"
    out = tmp_path / "paper.html"
    proc = subprocess.run(
        [sys.executable, str(script), "--no-open", "--out", str(out), "--duration", "0.5"],
        capture_output=True,
        text=True,
        cwd=str(tmp_path),
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 100_000 and "wrote" in proc.stdout
