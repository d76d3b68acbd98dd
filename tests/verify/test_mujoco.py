"""Tests of ``dsc_framework.verify.mujoco`` (``check-model --against mujoco``): Pinocchio
and MuJoCo's URDF compiler agree on M, bias forces, gravity and end-link Jacobians."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from urdfs import SPATIAL_3DOF_URDF

from dsc_framework import InputError
from dsc_framework.cli import main
from dsc_framework.model.description import shipped_urdfs
from dsc_framework.model.robots import has_example_robot_data
from dsc_framework.verify import mujoco as mjv

pytest.importorskip("mujoco", reason="needs the optional mujoco: pip install 'dsc_framework[mujoco]'")

needs_erd = pytest.mark.skipif(
    not has_example_robot_data(), reason="needs the optional example-robot-data: pip install 'dsc_framework[robots]'"
)


def _assert_agree(report: mjv.MujocoReport, bound: float = 1e-12) -> None:
    assert report.passed, report.text()
    assert {q for q, _, _ in report.rows} == {"mass matrix M", "bias forces C v + g", "gravity g", "end-link Jacobians"}
    for q, d, _ in report.rows:
        assert d <= bound, (q, d)


@pytest.mark.parametrize("name", sorted(shipped_urdfs()))
def test_shipped_robots_agree(name: str) -> None:
    report = mjv.compare(name, n_states=5)
    _assert_agree(report)
    assert report.frames == ["arm1_tip", "arm2_tip"]


@needs_erd
@pytest.mark.parametrize("name", ["panda", "ur5", "kinova", "z1", "double_pendulum_continuous"])
def test_example_robot_data_arms_agree(name: str) -> None:
    _assert_agree(mjv.compare(f"example-robot-data:{name}", n_states=3))


def test_continuous_joint_and_off_diagonal_inertias(tmp_path: Path) -> None:
    path = tmp_path / "spatial.urdf"
    path.write_text(SPATIAL_3DOF_URDF)
    _assert_agree(mjv.compare(str(path), n_states=5))


def test_a_difference_is_reported(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "spatial.urdf"
    path.write_text(SPATIAL_3DOF_URDF)
    original = mjv.mujoco_urdf

    def heavier(text: str, bounded: bool = False) -> str:  # MuJoCo's copy gets one link 1 % heavier
        return original(text.replace('<mass value="1.5"/>', '<mass value="1.515"/>'), bounded)

    monkeypatch.setattr(mjv, "mujoco_urdf", heavier)
    report = mjv.compare(str(path), n_states=3)
    assert not report.passed
    worst = dict((q, d) for q, d, _ in report.rows)
    assert worst["mass matrix M"] > 1e-5  # the 1.5 kg turret turns about the vertical: g does not see it
    assert worst["end-link Jacobians"] < 1e-12  # kinematics untouched
    assert main(["check-model", str(path), "--against", "mujoco", "--states", "2"]) == 1
    assert "FAIL  mass matrix M" in capsys.readouterr().out


POINT_MASS_URDF = """<robot name="point_pendulum"><link name="base"/>
  <joint name="hinge" type="revolute"><parent link="base"/><child link="bob"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="5" velocity="3"/></joint>
  <link name="bob"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>
    <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link></robot>"""


def test_point_masses_are_bounded_and_said(tmp_path: Path) -> None:
    path = tmp_path / "point.urdf"
    path.write_text(POINT_MASS_URDF)
    report = mjv.compare(str(path), n_states=3)
    assert any("compiled with masses >= 1e-9 kg" in n for n in report.notes)
    assert report.passed and max(d for _, d, _ in report.rows) < 1e-9  # 1e-12 kg m^2 against m l^2 = 0.25


def test_mujoco_copy_has_no_geometry() -> None:
    text = (Path(shipped_urdfs()["paper_dual_arm"])).read_text()
    out = mjv.mujoco_urdf(text)
    assert "<visual" not in out and "<collision" not in out
    assert re.search(r'<compiler [^>]*fusestatic="false"', out)


def test_cli_prints_the_differences(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check-model", "paper_dual_arm", "--against", "mujoco", "--states", "3"]) == 0
    out = capsys.readouterr().out
    assert "against MuJoCo's URDF compiler, 3 random states" in out
    assert "PASS  end-link Jacobians" in out and "Pinocchio and MuJoCo agree" in out


def test_floating_base_is_refused() -> None:
    with pytest.raises(InputError, match="fixed-base models only"):
        mjv.compare("paper_dual_arm", free_flyer=True)


def test_without_mujoco_the_option_says_how_to_install(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(mjv, "available", lambda: False)
    assert main(["check-model", "paper_dual_arm", "--against", "mujoco"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'dsc_framework[mujoco]'" in err


@needs_erd
def test_compiler_warnings_go_to_the_report(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.chdir(tmp_path)
    report = mjv.compare("example-robot-data:double_pendulum", n_states=2)
    assert report.passed
    assert "MuJoCo's compiler: joint 'joint1' has equal lower and upper limits, limit ignored" in report.notes
    assert "WARNING" not in capfd.readouterr().out
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_an_inertia_mujoco_refuses_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "rod.urdf"
    path.write_text(POINT_MASS_URDF.replace('ixx="0" iyy="0" izz="0"', 'ixx="0.001" iyy="0.001" izz="0.01"'))
    assert main(["check-model", str(path), "--against", "mujoco"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("dsc-sim: error: MuJoCo rejected the URDF: ")
    assert "A + B >= C" in err
