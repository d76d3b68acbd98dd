"""Bad input to the playback, and the example scripts."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from vis_support import (
    OTHER_URDF,
    ROOT,
    make_fake_result,
)

from dsc_framework import InputError, urdf_path
from dsc_framework.results.result import SimulationResult
from dsc_framework.visualization import (
    Playback,
    check_robot_matches,
    export_html,
)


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

    script = Path(__file__).resolve().parents[2] / "examples" / "paper_playback.py"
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
