"""dsc-sim: the main job's outputs, check-model, and one-line errors."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dsc_framework import urdf_path
from dsc_framework.cli import main
from dsc_framework.results.result import SimulationResult


def test_run_writes_every_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "res"
    rc = main(
        [
            "run",
            "--duration",
            "0.3",
            "--out",
            str(out),
            "--no-html",
            "--controller",
            "dsc,smc",
            "--controller",
            "ctc",
            "--disturbance-scale",
            "0.5",
            "--path",
            "arc",
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "dsc" in text and "smc" in text and "ctc" in text and "max|e|" in text
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["scenario"]["simulation"]["duration"] == 0.3 and doc["scenario"]["reference"]["path"] == "arc"
    assert doc["scenario"]["disturbance"] == {"kind": "multisine", "options": {"scale": 0.5}}
    assert set(doc["controllers"]) == {"dsc", "smc", "ctc"}
    m = doc["controllers"]["dsc"]
    for key in ("max_joint_error_rad", "rms_joint_error_rad", "peak_torque_Nm", "torque_total_variation_Nm"):
        assert len(m[key]) == 4 and all(np.isfinite(m[key]))
    for key in ("max_tip_error_m", "control_energy", "max_friction_use", "wall_time_s"):
        assert np.isfinite(m[key])
    for name in ("fig3_disturbance", "fig4_joints", "fig5_tip_paths", "torques", "errors", "lyapunov"):
        assert (out / f"{name}.png").stat().st_size > 10_000
    r = SimulationResult.load(out / "dsc.npz")
    assert r.t.size == 301 and r.controller == "dsc"
    assert m["max_joint_error_rad"] == pytest.approx(np.abs(r.q - r.q_ref).max(axis=0).tolist())
    header = (out / "dsc.csv").read_text().splitlines()[0]
    assert header.startswith("t,q[arm1_joint1]")
    # No temporary files left behind.
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_run_from_a_scenario_file(tmp_path: Path) -> None:
    scn = tmp_path / "s.toml"
    scn.write_text('[simulation]\nduration = 0.2\n[controllers]\nrun = ["smc"]\n[controllers.smc]\nphi = 0.05\n')
    assert main(["run", str(scn), "--out", str(tmp_path / "o"), "--no-html", "--no-figures", "--quiet"]) == 0
    doc = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert list(doc["controllers"]) == ["smc"]
    assert doc["scenario"]["controllers"] == {"run": ["smc"], "settings": {"smc": {"phi": 0.05}}}


@pytest.mark.parametrize(
    "args, match",
    [
        (["run", "--controller", "pid"], "unknown controller 'pid'; valid controllers"),
        (["run", "--duration", "1.0005"], "does not divide the duration"),
        (["run", "missing.toml"], "scenario file not found"),
        (["check-model", "missing.urdf"], "URDF file not found: 'missing.urdf'"),
    ],
)
def test_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], match: str) -> None:
    rc = main([*args, "--out", str(tmp_path)] if args[0] == "run" else args)
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("dsc-sim: error: ")
    assert match in err
    assert not (tmp_path / "metrics.json").exists()


def test_check_model_passes_on_the_paper_robot(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check-model", str(urdf_path()), "--states", "5"]) == 0
    out = capsys.readouterr().out
    assert "arm1_joint1" in out and "arm2_tip" in out and "110" in out
    assert "all model identities hold" in out


def test_check_model_fails_on_a_massless_moving_link(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "massless.urdf"
    bad.write_text("""<robot name="m"><link name="base"/>
      <joint name="j" type="revolute"><parent link="base"/><child link="l"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <link name="l"/></robot>""")
    assert main(["check-model", str(bad), "--states", "3"]) == 1
    assert "FAIL" in capsys.readouterr().out


def test_check_model_on_malformed_xml_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    proc = subprocess.run(
        [sys.executable, "-m", "dsc_framework.cli", "check-model", str(bad)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "malformed URDF XML" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_export_html_from_saved_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "res"
    args = ["run", "--duration", "0.2", "--out", str(out), "--no-figures", "--quiet", "--controller", "dsc,smc"]
    assert main(args) == 0
    assert (out / "playback.html").stat().st_size > 100_000
    html = tmp_path / "both.html"
    assert main(["export-html", str(out / "dsc.npz"), str(out / "smc.npz"), str(html), "--fps", "20"]) == 0
    assert "wrote" in capsys.readouterr().out
    text = html.read_text()
    assert "<script src=" not in text and html.stat().st_size < 5_000_000
    # A corrupt run file: one line, exit 2.
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"junk")
    assert main(["export-html", str(bad), str(tmp_path / "x.html")]) == 2
    assert "cannot read run file" in capsys.readouterr().err
    assert not (tmp_path / "x.html").exists()
