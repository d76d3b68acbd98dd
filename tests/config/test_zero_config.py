"""Zero-config runs (config/zero_config.py, ``dsc-sim run --robot``), the
scenario writer's round trip (``--write-scenario``) and ``dsc-sim check-reference``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dsc_framework.cli import main
from dsc_framework.config import load_scenario
from dsc_framework.config.writer import scenario_toml
from dsc_framework.config.zero_config import default_tool_frame, end_effector_joints, zero_config
from dsc_framework.errors import InputError
from dsc_framework.model.robot import RobotModel
from dsc_framework.model.robots import has_example_robot_data, resolve_robot

needs_erd = pytest.mark.skipif(not has_example_robot_data(), reason="needs example-robot-data")
ROOT = Path(__file__).resolve().parents[2]


def erd(name: str) -> RobotModel:
    return RobotModel.from_urdf(resolve_robot("example-robot-data:" + name).text())


@needs_erd
@pytest.mark.parametrize(
    "robot, frame, effector",
    [
        ("panda", "panda_hand_tcp", ["panda_finger_joint1", "panda_finger_joint2"]),
        ("ur3", "tool0", []),
        ("z1", "gripperStator", ["jointGripper"]),
        ("talos_left_arm", "wrist_left_ft_tool_link", ["gripper_left_joint"]),
        ("kinova", "j2s6s200_end_effector", []),
        ("finger_edu_description/robots/finger_edu.urdf", "finger_tip_link", []),  # "finger" is every joint's word
    ],
)
def test_the_tool_frame_rule(robot: str, frame: str, effector: list[str]) -> None:
    model = erd(robot)
    assert end_effector_joints(model) == effector
    assert default_tool_frame(model, effector)[0] == frame


@needs_erd
def test_a_zero_config_scenario_is_chosen_from_the_model() -> None:
    zc = zero_config("example-robot-data:tiago_description/robots/tiago_no_hand.urdf", duration=0.5)
    scn = zc.scenario
    assert zc.tool_frames == ("wrist_ft_tool_link",)
    assert zc.locked["arm_7_joint"] == "too fast for the control rate"  # 4e-6 kg m^2 against 1 N m s/rad
    assert zc.locked["head_1_joint"] == "not on the tool's chain"
    assert "arm_7_joint" not in scn.robot.joints and "torso_lift_joint" in scn.robot.joints
    assert zc.oriented == (True,)
    spec = scn.reference.settings["frames"]["wrist_ft_tool_link"]
    circle = spec["segments"][0]
    assert spec["orientation"] == "hold" and circle["kind"] == "circle" and circle["duration"] == 0.5
    assert np.linalg.norm(circle["center"]) == pytest.approx(0.05 * zc.reach[0])  # 5 % of the reach
    assert abs(float(np.dot(circle["center"], circle["axis"]))) < 1e-9  # the start is on the circle
    assert scn.disturbance.options == {} and scn.controllers.settings == {}  # left to the derivation
    text = "\n".join(zc.lines())
    assert "too fast for the control rate" in text and "best of 65 configurations" in text


@needs_erd
def test_a_tool_frame_that_cannot_follow_a_circle_is_refused() -> None:
    with pytest.raises(InputError, match=r"tool frame 'link2' moves in fewer than two directions.*--frame"):
        zero_config("example-robot-data:double_pendulum")


@needs_erd
def test_run_robot_writes_a_scenario_that_runs_the_same(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    written = tmp_path / "ur3.toml"
    args = ["--no-html", "--no-figures", "--engine", "python"]
    assert (
        main(
            ["run", "--robot", "example-robot-data:ur3", "--duration", "1.0", "--out", str(tmp_path / "b"), *args]
            + ["--write-scenario", str(written), "--force"]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "zero-config run of example-robot-data:ur3" in out and "derived from the model" in out
    assert "tool frame   tool0" in out and f"wrote the scenario to {written}" in out
    assert main(["run", str(written), "--out", str(tmp_path / "c"), *args]) == 0
    first = json.loads((tmp_path / "b" / "metrics.json").read_text())
    again = json.loads((tmp_path / "c" / "metrics.json").read_text())
    for doc in (first, again):
        doc["scenario"].pop("source")
        for m in doc["controllers"].values():
            m.pop("wall_time_s")
    assert first == again  # the file states every value the run used
    scn = load_scenario(written)
    assert "scale" in scn.disturbance.options and scn.controllers.spec("smc")[1]["phi"] == pytest.approx(0.1)


def test_the_writer_round_trips_every_example(tmp_path: Path) -> None:
    for path in sorted((ROOT / "examples").glob("*.toml")):
        if "[sweep]" in path.read_text():
            continue
        if "example-robot-data" in path.read_text() and not has_example_robot_data():
            continue
        scn = load_scenario(path, controllers=False)
        copy = tmp_path / path.name
        copy.write_text(scenario_toml(scn, "a copy"))
        a, b = scn.to_dict(), load_scenario(copy, controllers=False).to_dict()
        a.pop("source")
        b.pop("source")
        assert a == b, path.name


def test_check_reference_prints_the_conditioning_without_building_controllers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scn = tmp_path / "s.toml"
    scn.write_text(
        '[simulation]\nduration = 0.5\n[controllers]\nrun = ["mine"]\n'
        '[controllers.mine]\nclass = "no_such_module_anywhere:Controller"\n'
    )
    assert main(["check-reference", str(scn), "--rows", "6"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].startswith(f"reference of {scn}: paper, 501 ticks, frames arm1_tip (position)")
    header = next(i for i, line in enumerate(lines) if line.split()[:2] == ["t", "[s]"])
    rows = [line.split() for line in lines[header + 1 : header + 7]]
    assert [float(r[0]) for r in rows] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    assert all(float(r[1]) > 0.1 for r in rows) and all(r[2].endswith("%") for r in rows)
    assert "smallest singular value (reach-scaled) is" in lines[-1]
    # the same file cannot run: its controller's module does not exist
    assert main(["run", str(scn), "--out", str(tmp_path / "o"), "--no-html", "--no-figures", "--quiet"]) == 2


def test_check_model_with_armature(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check-model", "paper_dual_arm", "--states", "3", "--armature", "arm1_joint1=0.5"]) == 0
    out = capsys.readouterr().out
    assert "arm1_joint1: " in out and "armature [0.5]" in out and "all model identities hold" in out
    assert main(["check-model", "paper_dual_arm", "--states", "2", "--armature", "nope=1"]) == 2
    assert "'nope'" in capsys.readouterr().err
