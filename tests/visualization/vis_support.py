"""Shared helpers of the playback tests: synthetic runs of the paper robot and a Panda."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dsc_framework import urdf_path
from dsc_framework.model.robots import has_example_robot_data, resolve_robot
from dsc_framework.results.result import SimulationResult
from dsc_framework.visualization import Playback

ROOT = Path(__file__).resolve().parents[2]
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
def two_link_ik(x: np.ndarray, y: np.ndarray, base_x: float, elbow: float) -> tuple[np.ndarray, np.ndarray]:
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
        q1, q2 = two_link_ik(tips[:, 0, 0], tips[:, 0, 1], BASE, +1.0)
        q3, q4 = two_link_ik(tips[:, 1, 0], tips[:, 1, 1], -BASE, -1.0)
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


def drawn_vertices(objs: list[dict], node: str) -> np.ndarray:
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


def run_materials(pb: Playback) -> tuple[dict[str, set[int]], dict[str, set[float]], dict[str, set[int]]]:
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


def changed_fraction(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of pixels that differ noticeably."""
    return float((np.abs(a - b).max(axis=2) > 40).mean())
