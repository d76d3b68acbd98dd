"""Tests of ``dsc-sim frames`` and :func:`dsc_framework.verify.describe.frame_table`:
every frame's world placement at a configuration, one aligned line per frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dsc_framework import RobotModel, urdf_path
from dsc_framework.cli import main
from dsc_framework.verify.describe import frame_table


def _rows(text: str) -> dict[str, list[str]]:
    """Table rows by frame name (the first occurrence of a name)."""
    rows: dict[str, list[str]] = {}
    for line in text.splitlines()[1:]:
        cells = line.split()
        rows.setdefault(cells[1], cells)
    return rows


def test_table_matches_the_placements(planar_arm: RobotModel) -> None:
    q = np.array([0.4, -1.1])
    text = frame_table(planar_arm, q)
    lines = text.splitlines()
    assert lines[0].split()[:4] == ["#", "frame", "type", "parent"]
    assert len(lines) == 1 + len(planar_arm.frame_names)
    assert len({len(line) for line in lines[1:]}) == 1  # aligned: numbers right-aligned to one width
    rows = _rows(text)
    for name in ("link2", "tool"):
        placement = planar_arm.frame_placement(q, name)
        xyz = [float(x) for x in rows[name][4:7]]
        rpy = [float(x) for x in rows[name][7:10]]
        np.testing.assert_allclose(xyz, placement.translation, atol=1e-6)
        np.testing.assert_allclose(pin.rpy.rpyToMatrix(*rpy), placement.rotation, atol=1e-5)
    # the arm's joints turn about y: the tool is pitched by q1 + q2
    assert float(rows["tool"][8]) == pytest.approx(q.sum(), abs=1e-6)
    assert rows["tool"][2:4] == ["body", "elbow"]
    assert rows["tool_joint"][2] == "fixed" and rows["shoulder"][2] == "joint"


def test_cli_neutral_and_q(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["frames", "paper_dual_arm"]) == 0
    out = capsys.readouterr().out
    assert "14 frames at q = 0 0 0 0 (neutral configuration)" in out
    rows = _rows(out.split("\n", 2)[2])
    assert [float(x) for x in rows["arm1_tip"][4:7]] == [3.0, 0.0, 0.0]  # 0.6 m base + 1.2 m + 1.2 m links
    assert "-0.000000" not in out
    assert main(["frames", str(urdf_path()), "--q", "0.5,0", "0", "0"]) == 0
    rows = _rows(capsys.readouterr().out.split("\n", 2)[2])
    expected = np.array([0.6, 0.0]) + 2.4 * np.array([np.cos(0.5), np.sin(0.5)])  # base at x = 0.6 m
    np.testing.assert_allclose([float(x) for x in rows["arm1_tip"][4:6]], expected, atol=1e-6)
    assert float(rows["arm1_tip"][9]) == pytest.approx(0.5)


def test_cli_scenario_uses_q_seed(capsys: pytest.CaptureFixture[str]) -> None:
    examples = Path(__file__).resolve().parents[2] / "examples"
    assert main(["frames", "--scenario", str(examples / "paper.toml")]) == 0
    out = capsys.readouterr().out
    assert "(q_seed of the scenario)" in out and "q = 0 2.61799 3.14159 -2.61799" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["frames", "paper_dual_arm", "--q", "1", "2", "3"],
            "--q must be 4 finite numbers (nq of robot 'paper_dual_arm'), got 3",
        ),
        (["frames", "paper_dual_arm", "--q", "1", "2", "x", "4"], "--q must be 4 finite numbers"),
        (["frames", "paper_dual_arm", "--q", "1", "2", "nan", "4"], "--q must be 4 finite numbers"),
        (["frames"], "give a robot"),
        (["frames", "paper_dual_arm", "--scenario", "x.toml"], "not both"),
    ],
)
def test_cli_bad_input_is_one_line(args: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("dsc-sim: error: ") and message in err
