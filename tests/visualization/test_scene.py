"""The playback scene: frame decimation, the animation, materials, meshes, the camera and the tool paths."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from vis_support import (
    drawn_vertices,
    make_fake_result,
    make_panda_run,
    needs_robot_data,
    run_materials,
)

from dsc_framework import InputError, ModelError
from dsc_framework.results.result import SimulationResult
from dsc_framework.visualization import (
    Playback,
    export_html,
    frame_box,
    frame_samples,
    frame_times,
)
from dsc_framework.visualization.collada import read_collada
from dsc_framework.visualization.geometry import box_corners
from dsc_framework.visualization.paths import path_segments
from dsc_framework.visualization.style import GHOST_OPACITY, run_color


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
    colours, opacity, paths = run_materials(pb)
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


def test_runs_are_named_by_their_run_names_and_a_failure_is_noted() -> None:
    from dsc_framework.visualization.page import _legend

    smc, tuned = make_fake_result(1.0, controller="smc"), make_fake_result(1.0, controller="smc")
    tuned.meta["run"] = "smc_tuned"
    tuned.meta["failure"] = {"kind": "diverged", "time": 0.8125, "tick": 812, "message": "..."}
    pb = Playback([smc, tuned])
    assert pb.labels == ["smc", "smc_tuned"]  # not "smc", "smc_2"
    legend = _legend(pb)
    assert 'data-run="smc_tuned"' in legend and "ghost robot; diverged at 0.812 s" in legend
    assert legend.count("diverged") == 1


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
        drawn = drawn_vertices(objs, f"robot/j1/{node}")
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


@pytest.mark.slow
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


def test_a_body_load_turns_and_its_fall_does_not_frame_the_scene() -> None:
    """With the contact plant's records the box turns with its quaternion, and
    the camera frames the scene up to the drop, not the dropped box's fall."""
    run = make_fake_result(1.0)
    n = run.t.size
    angle = np.linspace(0.0, 1.0, n)
    run.signals["load_quaternion"] = np.column_stack([np.zeros(n), np.zeros(n), np.sin(angle / 2), np.cos(angle / 2)])
    held_bounds = Playback(run).bounds()
    fall = run.load_position.copy()
    fall[n // 2 :, 2] -= 50.0  # it falls 50 m in the second half ...
    run.load_position = fall
    states = np.zeros((n, 2), dtype=int)
    states[n // 2 :] = 3  # ... with both contacts lost
    run.signals.update(contact_state=states, load_supported=np.zeros(n, dtype=bool))
    pb = Playback(run)
    lo, _ = pb.bounds()
    assert lo[2] > held_bounds[0][2] - 1.0  # not 50 m down
    clip = next(a["clip"] for a in pb.animation().lower() if a["path"].endswith("/load"))
    names = {tr["name"] for tr in clip["tracks"]}
    assert {".position", ".quaternion"} <= names


def test_frames_and_fps_are_bounded() -> None:
    from dsc_framework.visualization.frames import MAX_FPS, MAX_FRAMES

    with pytest.raises(InputError, match=f"fps must be a number > 0 and <= {MAX_FPS:g}, got 1000000000.0"):
        frame_times(2.0, 1e9)
    with pytest.raises(InputError, match=rf"a 1000 s motion at 1000 fps has 1000001 frames; the limit is {MAX_FRAMES}"):
        frame_times(1000.0, 1000.0)
    assert frame_times(99.0, 1000.0).size == 99001


def _nested_collada(levels: int) -> str:
    """A few kB of COLLADA whose scene instances 2**levels copies of one triangle."""
    nodes = "".join(
        f'<node id="n{i}"><instance_node url="#n{i + 1}"/><instance_node url="#n{i + 1}"/></node>'
        for i in range(levels)
    )
    head, tail = _COLLADA.split("<library_visual_scenes>")
    tail = tail.split("</library_visual_scenes>")[1]
    return (
        f'{head}<library_nodes>{nodes}<node id="n{levels}"><instance_geometry url="#g"/></node></library_nodes>'
        '<library_visual_scenes><visual_scene id="s"><node id="root"><instance_node url="#n0"/></node>'
        f"</visual_scene></library_visual_scenes>{tail}"
    )


def test_collada_instancing_is_bounded(tmp_path: Path) -> None:
    from dsc_framework.visualization.collada import MAX_INSTANCES, check_collada
    from dsc_framework.visualization.geometry import check_visuals

    small = tmp_path / "small.dae"
    small.write_text(_nested_collada(3))  # 8 copies
    check_collada(str(small))
    read = read_collada(str(small))
    assert read is not None and read[1].shape == (8 * 4, 3)
    bomb = tmp_path / "bomb.dae"
    bomb.write_text(_nested_collada(40))
    assert bomb.stat().st_size < 6000
    match = rf"its scene has 2.2e\+12 node instances, above the {MAX_INSTANCES} a playback draws"
    with pytest.raises(InputError, match=match):
        check_collada(str(bomb))
    with pytest.raises(InputError, match=match):
        read_collada(str(bomb))
    # Checked before Pinocchio's mesh loader (which would build every instance) sees it.
    urdf = f"""<robot name="dae_arm"><link name="base"/>
      <link name="l1"><visual><geometry><mesh filename="{bomb}"/></geometry></visual></link>
      <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
      <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    with pytest.raises(InputError, match=match):
        check_visuals(urdf, "test")
