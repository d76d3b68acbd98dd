"""dsc-sim: the main job's outputs, check-model, and one-line errors."""

import json
import re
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
    # No temporary files left behind; the manifest lists every file written.
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == [".dsc-sim-files.json"]
    listed = set(json.loads((out / ".dsc-sim-files.json").read_text())["files"])
    assert listed == {p.name for p in out.iterdir()} - {".dsc-sim-files.json"}


def test_run_from_a_scenario_file(tmp_path: Path) -> None:
    scn = tmp_path / "s.toml"
    scn.write_text('[simulation]\nduration = 0.2\n[controllers]\nrun = ["smc"]\n[controllers.smc]\nphi = 0.05\n')
    assert main(["run", str(scn), "--out", str(tmp_path / "o"), "--no-html", "--no-figures", "--quiet"]) == 0
    doc = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert list(doc["controllers"]) == ["smc"]
    # a paper file's table starts from the paper's gains (stated, never derived), the file's phi on top
    assert doc["scenario"]["controllers"]["run"] == ["smc"]
    assert doc["scenario"]["controllers"]["settings"]["smc"] == {"lam": 10.0, "k": 20.0, "phi": 0.05}


@pytest.mark.parametrize(
    "args, match",
    [
        (["run", "--controller", "pid"], "--controller 'pid' is not a controller of this scenario: the scenario runs"),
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


DIVERGING = """
[simulation]
duration = 0.1
plant_load = "actual"

[controllers]
run = ["dsc", "smc_hot"]

[controllers.smc_hot]
class = "smc"
k = 1e9        # [rad/s^2]: far beyond what a 1 kHz loop can hold
phi = 1e-6
"""


def test_a_diverged_controller_does_not_stop_the_comparison(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scn = tmp_path / "hot.toml"
    scn.write_text(DIVERGING)
    out = tmp_path / "o"
    rc = main(["run", str(scn), "--out", str(out), "--engine", "python"])
    assert rc == 1
    captured = capsys.readouterr()
    warnings = [line for line in captured.err.splitlines() if "smc_hot" in line]
    assert len(warnings) == 1 and re.match(
        r"dsc-sim: warning: smc_hot: diverged at [0-9.]+ s: simulation diverged", warnings[0]
    )
    assert "substeps = 'auto'" not in warnings[0]  # the default already
    rows = {line.split()[0]: line for line in captured.out.splitlines() if line.startswith(("dsc ", "smc_hot "))}
    assert rows["dsc"].endswith(" tracked") and re.search(r" diverged at [0-9.]+ s$", rows["smc_hot"])
    assert captured.out.splitlines()[-1].startswith(
        f"wrote {out}/ (runs .npz/.csv, figures .png, metrics.json, playback"
    )
    # every run's files, the figures, metrics.json and the page: for both controllers
    for name in ("dsc", "smc_hot"):
        assert (out / f"{name}.npz").is_file() and (out / f"{name}.csv").is_file()
    for name in ("fig4_joints", "torques", "errors"):
        assert (out / f"{name}.png").stat().st_size > 10_000
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["controllers"]["dsc"]["outcome"] == "tracked"
    assert doc["controllers"]["smc_hot"]["outcome"] == "diverged"
    hot = SimulationResult.load(out / "smc_hot.npz")
    assert not hot.success and hot.t.size < 101 and hot.name == "smc_hot" and hot.controller == "smc"
    page = (out / "playback.html").read_text(encoding="utf-8")
    assert 'data-run="smc_hot"' in page and 'data-run="dsc"' in page


def test_a_lost_track_is_reported_and_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scn = tmp_path / "tight.toml"
    scn.write_text('[simulation]\nduration = 0.05\n[controllers]\nrun = ["dsc"]\n[metrics]\nlost_joint_error = 1e-4\n')
    out = tmp_path / "o"
    rc = main(["run", str(scn), "--out", str(out), "--engine", "python", "--no-html", "--no-figures"])
    captured = capsys.readouterr()
    assert rc == 1
    lines = [line for line in captured.err.splitlines() if "lost" in line]
    assert len(lines) == 1
    assert re.match(
        r"dsc-sim: warning: dsc: lost at 0\.0\d+ s: joint '\w+' is [0-9.e-]+ rad off its reference", lines[0]
    )
    row = next(line for line in captured.out.splitlines() if line.startswith("dsc "))
    assert re.search(r" lost at 0\.0\d+ s$", row)
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["controllers"]["dsc"]["outcome"] == "lost" and doc["controllers"]["dsc"]["tracking_lost"]["joint"]


def test_a_physics_failure_is_a_failed_row(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import dsc_framework.config as config
    from dsc_framework.errors import PhysicsError

    real = config.run

    def run(prepared, name, **kw):  # type: ignore[no-untyped-def]
        if name == "smc":
            raise PhysicsError("the grasp relation is singular (the arms cannot move the load)", 0.25)
        return real(prepared, name, **kw)

    monkeypatch.setattr(config, "run", run)
    out = tmp_path / "o"
    rc = main(
        ["run", "--duration", "0.05", "--controller", "dsc,smc", "--out", str(out), "--no-html", "--engine", "python"]
    )
    captured = capsys.readouterr()
    assert rc == 1
    assert "dsc-sim: warning: smc: failed: the grasp relation is singular" in captured.err
    row = next(line for line in captured.out.splitlines() if line.startswith("smc "))
    assert row.endswith(" failed") and " - " in row
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["controllers"]["smc"] == {
        "outcome": "failed",
        "message": "the grasp relation is singular (the arms cannot move the load)",
    }
    assert doc["controllers"]["dsc"]["outcome"] == "tracked" and (out / "dsc.npz").is_file()
    assert not (out / "smc.npz").exists() and (out / "fig4_joints.png").is_file()


def test_no_figures_claims_none_and_a_loadless_scenario_names_no_load(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scn = tmp_path / "joint.toml"
    scn.write_text(
        '[robot]\nurdf = "paper_dual_arm"\n[reference]\nkind = "joint"\namplitude = 0.1\nfrequency = 1.0\n'
        '[simulation]\nduration = 0.1\n[controllers]\nrun = ["ctc"]\n'
    )
    out = tmp_path / "o"
    rc = main(["run", str(scn), "--out", str(out), "--engine", "python", "--no-figures", "--no-html"])
    assert rc == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == f"wrote {out}/ (runs .npz/.csv, metrics.json)"
    assert not list(out.glob("*.png"))
    scenario = next(line for line in lines if line.startswith("scenario: "))
    assert ", no load, " in scenario and "plant load" not in scenario


def test_run_help_shows_defaults_examples_and_the_scenarios_controllers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["run", "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert "output folder (default: results)" in text and "examples:\n  dsc-sim run" in text
    assert "exit status: 0 every controller tracked its reference; 1 a controller lost its track" in text
    assert "--controller for the paper's scenario: the scenario runs dsc, smc, ctc;" in text
    assert "registry name (dsc, smc, ctc, adaptive, rbf_dsc)" in text.replace("\n", " ").replace("  ", " ")
    scn = tmp_path / "hot.toml"
    scn.write_text(DIVERGING)
    with pytest.raises(SystemExit):
        main(["run", str(scn), "--help"])
    assert f"--controller for {scn}: the scenario runs dsc, smc_hot; the registry's controllers: smc, ctc" in (
        capsys.readouterr().out
    )
    rc = main(["run", str(scn), "--controller", "smc_cold", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert (
        rc == 2
        and "--controller 'smc_cold' is not a controller of this scenario: the scenario runs dsc, smc_hot" in err
    )
    with pytest.raises(SystemExit):
        main(["check-model", "--help"])
    assert "random seed (default: 0)" in capsys.readouterr().out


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


# ---------------------------------------------------------------- output safety
QUICK = ["run", "--duration", "0.1", "--controller", "dsc", "--no-figures", "--quiet"]


def _one_line_error(capsys: pytest.CaptureFixture[str], rc: int, match: str) -> str:
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and err.startswith("dsc-sim: error: "), err
    assert match in err, err
    return err


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("saved")
    assert main([*QUICK, "--controller", "smc", "--no-html", "--out", str(out)]) == 0
    return out


def _read_only_folder(tmp_path: Path) -> Path:
    """A folder this process cannot write (root ignores permissions: /proc/sys is read-only for it)."""
    import os

    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        return ro
    if not os.access("/proc/sys", os.W_OK):
        return Path("/proc/sys")
    pytest.skip("no read-only folder for this user")


def test_export_html_refuses_a_page_name_without_html(saved_run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = (saved_run / "smc.npz").read_bytes()
    # The page name forgotten: the second run file would be the page.
    rc = main(["export-html", str(saved_run / "dsc.npz"), str(saved_run / "smc.npz")])
    _one_line_error(capsys, rc, "does not end in .html")
    assert (saved_run / "smc.npz").read_bytes() == before


def test_run_html_must_be_a_page(saved_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = (saved_run / "dsc.npz").read_bytes()
    rc = main([*QUICK, "--out", str(tmp_path / "o"), "--html", str(saved_run / "dsc.npz")])
    _one_line_error(capsys, rc, "--html")
    assert (saved_run / "dsc.npz").read_bytes() == before
    rc = main([*QUICK, "--out", str(tmp_path / "o"), "--html", str(tmp_path)])
    _one_line_error(capsys, rc, "is a folder; give a file name ending in .html")
    assert not (tmp_path / "o").exists()  # refused before any run


def test_run_out_that_is_a_file_or_under_one(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "afile"
    f.write_text("mine")
    _one_line_error(capsys, main([*QUICK, "--out", str(f)]), f"--out {str(f)!r} is a file, not a folder")
    rc = main([*QUICK, "--out", str(f / "sub")])
    _one_line_error(capsys, rc, f"lies under {str(f)!r}, which is a file")
    assert f.read_text() == "mine"


def test_run_out_read_only(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ro = _read_only_folder(tmp_path)
    _one_line_error(capsys, main([*QUICK, "--out", str(ro / "x")]), "is not writable")
    rc = main(["export-html", str(tmp_path / "none.npz"), str(ro / "p.html")])
    _one_line_error(capsys, rc, f"FILE {str(ro / 'p.html')!r} cannot be written")


def test_run_keeps_the_users_files_unless_forced(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "dsc.csv").write_text("my own table\n")
    (tmp_path / "notes.txt").write_text("keep\n")
    rc = main([*QUICK, "--no-html", "--out", str(tmp_path)])
    _one_line_error(capsys, rc, "dsc.csv' exists and was not written by dsc-sim; use --force")
    assert (tmp_path / "dsc.csv").read_text() == "my own table\n" and not (tmp_path / "dsc.npz").exists()
    assert main([*QUICK, "--no-html", "--out", str(tmp_path), "--force"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "warning: replacing" in err and "dsc.csv" in err
    assert (tmp_path / "dsc.csv").read_text().startswith("t,q[")
    # dsc-sim's own files are replaced without a word; other files are left alone.
    assert main([*QUICK, "--no-html", "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().err == ""
    assert (tmp_path / "notes.txt").read_text() == "keep\n"
    manifest = json.loads((tmp_path / ".dsc-sim-files.json").read_text())
    assert set(manifest["files"]) == {"dsc.npz", "dsc.csv", "metrics.json"}
    # A file of dsc-sim's that the user changed since is the user's.
    (tmp_path / "metrics.json").write_text("{}\n")
    _one_line_error(capsys, main([*QUICK, "--no-html", "--out", str(tmp_path)]), "metrics.json' exists")


def test_export_html_replaces_only_its_own_page(saved_run: Path, tmp_path: Path, capsys) -> None:
    page = tmp_path / "p.html"
    page.write_text("<p>mine</p>")
    _one_line_error(capsys, main(["export-html", str(saved_run / "smc.npz"), str(page)]), "use --force")
    assert page.read_text() == "<p>mine</p>"
    assert main(["export-html", str(saved_run / "smc.npz"), str(page), "--force"]) == 0
    assert "warning: replacing" in capsys.readouterr().err
    assert main(["export-html", str(saved_run / "smc.npz"), str(page)]) == 0
    assert "warning" not in capsys.readouterr().err


def test_export_html_pages_are_byte_identical(saved_run: Path, tmp_path: Path) -> None:
    a, b = tmp_path / "a.html", tmp_path / "b.html"
    assert main(["export-html", str(saved_run / "smc.npz"), str(a)]) == 0
    assert main(["export-html", str(saved_run / "smc.npz"), str(b)]) == 0
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize(
    "content, match",
    [
        (None, "is not a saved run: its meta is a JSON list, not an object"),
        (b"random bytes", "bad.npz': not an .npz archive"),
        ("objects", "holds Python objects"),
        ("other", "is not a saved run: missing ["),
    ],
)
def test_bad_run_files_are_one_line(
    saved_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], content, match: str
) -> None:
    with np.load(saved_run / "smc.npz") as z:
        arrays = {n: z[n] for n in z.files if n != "meta"}
    bad = tmp_path / "bad.npz"
    if content is None:  # a saved run's arrays, but its meta a JSON list
        np.savez(bad, **arrays, meta=np.array("[1, 2]"))
    elif content == "objects":
        np.savez(bad, **{n: np.array([{"a": 1}], dtype=object) for n in arrays}, meta=np.array("{}"))
    elif content == "other":
        np.savez(bad, x=np.zeros(3))
    else:
        bad.write_bytes(content)
    rc = main(["export-html", str(bad), str(tmp_path / "x.html")])
    assert "allow_pickle" not in _one_line_error(capsys, rc, match)
    rc = main(["export-html", str(tmp_path), str(tmp_path / "x.html")])
    _one_line_error(capsys, rc, "is a folder, not a run file")
    assert not (tmp_path / "x.html").exists()


def test_play_says_what_it_plays_and_serves_this_machine(saved_run: Path, capsys) -> None:
    assert main(["play", str(saved_run / "smc.npz"), "--loop", "--speed", "0.5", "--timeout", "0"]) == 0
    out = capsys.readouterr().out
    assert "(looping 0.2 s; Ctrl-C stops)" in out and "inf" not in out
    assert "http://127.0.0.1:" in out
    assert main(["play", str(saved_run / "smc.npz"), "--timeout", "0"]) == 0
    assert "(playing 0.1 s;" in capsys.readouterr().out
    rc = main(["play", str(saved_run / "smc.npz"), "--host", "no such host!", "--timeout", "0"])
    _one_line_error(capsys, rc, "host 'no such host!' is not an address of this machine")
