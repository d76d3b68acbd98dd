"""File output: a run's files as one set (marked "in progress" first, the
previous run's removed), the folder lock held by run and export-html, and
SIGTERM mid-run: the folder is never a mix that looks complete, and no
temporary file is left."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dsc_framework.cli import main
from dsc_framework.fileio import (
    COMPLETE,
    IN_PROGRESS,
    LOCK_OWNER,
    MANIFEST,
    OutputFiles,
    RunSet,
    folder_lock,
    run_state,
)

QUICK = ["run", "--duration", "0.1", "--no-html", "--quiet", "--engine", "python"]


def _manifest(folder: Path) -> dict:
    return json.loads((folder / MANIFEST).read_text())


def _hidden(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


# ---------------------------------------------------------------------- RunSet
def test_a_run_set_replaces_the_previous_one_as_a_whole(tmp_path: Path) -> None:
    files = OutputFiles()
    first = RunSet(tmp_path, "test", lambda name, listed: False)
    first.begin(["a.npz", "b.npz", "metrics.json"])
    for name in ("a.npz", "b.npz", "metrics.json"):
        (tmp_path / name).write_text(name)
        files.record(tmp_path / name)
    first.finish()
    assert run_state(tmp_path) == {
        "state": COMPLETE,
        "command": "test",
        "pid": os.getpid(),
        "files": ["a.npz", "b.npz", "metrics.json"],
    }
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "b.npz").write_text("edited by the user")  # changed since: the user's now
    (tmp_path / ".a.npz.abcd1234.npz").write_text("")  # a temporary file a killed process left
    second = RunSet(tmp_path, "test", lambda name, listed: False)
    removed = second.begin(["a.npz"])
    assert removed == ["a.npz", "metrics.json"]
    assert run_state(tmp_path)["state"] == IN_PROGRESS and run_state(tmp_path)["files"] == []
    assert sorted(p.name for p in tmp_path.iterdir()) == [MANIFEST, "b.npz", "notes.txt"]
    assert set(_manifest(tmp_path)["files"]) == set()  # b.npz is no longer listed as dsc-sim's


def test_a_manifest_without_a_run_record_names_its_run_files(tmp_path: Path) -> None:
    from dsc_framework.cli import _is_run_file

    for name in ("dsc.npz", "dsc.csv", "summary.csv", "summary.md", "fig4_joints.png", "metrics.json"):
        (tmp_path / name).write_text(name)
        OutputFiles().record(tmp_path / name)
    doc = _manifest(tmp_path)
    assert "run" not in doc
    removed = RunSet(tmp_path, "test", _is_run_file).begin(["smc.npz"])
    assert sorted(removed) == ["dsc.csv", "dsc.npz", "fig4_joints.png", "metrics.json"]
    assert (tmp_path / "summary.csv").exists() and (tmp_path / "summary.md").exists()  # a sweep's


# ---------------------------------------------------------------------- dsc-sim run
@pytest.fixture()
def older_run(tmp_path: Path) -> Path:
    """A folder holding a complete run of dsc and smc with figures."""
    out = tmp_path / "out"
    assert main([*QUICK[:-2], "--controller", "dsc,smc", "--out", str(out)]) == 0
    assert {"dsc.npz", "smc.npz", "metrics.json", "fig4_joints.png"} <= {p.name for p in out.iterdir()}
    assert run_state(out)["state"] == COMPLETE
    return out


def test_a_new_run_removes_the_older_runs_files(older_run: Path) -> None:
    assert main([*QUICK, "--controller", "ctc", "--no-figures", "--out", str(older_run)]) == 0
    assert sorted(p.name for p in older_run.iterdir()) == [MANIFEST, "ctc.csv", "ctc.npz", "metrics.json"]
    state = run_state(older_run)
    assert state["state"] == COMPLETE and state["files"] == ["ctc.csv", "ctc.npz", "metrics.json"]
    assert list(json.loads((older_run / "metrics.json").read_text())["controllers"]) == ["ctc"]


def _start(args: list[str]) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
    return subprocess.Popen(
        [sys.executable, "-m", "dsc_framework", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env
    )


def _wait_in_progress(out: Path, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    """Until the run in ``proc`` has begun its set (its lock held, its record 'in progress')."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        state = run_state(out)
        if state is not None and state.get("pid") == proc.pid and (out / LOCK_OWNER).exists():
            return
        if proc.poll() is not None:
            raise AssertionError(f"the run ended early: {proc.communicate()}")
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("the run did not start")


@pytest.mark.slow
def test_sigterm_mid_run_leaves_a_folder_marked_incomplete_and_no_temporary_file(older_run: Path) -> None:
    before = sorted(p.name for p in older_run.iterdir())
    proc = _start(["run", "--duration", "3", "--engine", "python", "--no-html", "--quiet", "--out", str(older_run)])
    try:
        _wait_in_progress(older_run, proc)
        time.sleep(1.0)  # inside the runs
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    assert err.decode().strip().splitlines()[-1] == "dsc-sim: terminated (SIGTERM)"
    names = {p.name for p in older_run.iterdir()}
    state = run_state(older_run)
    if state["pid"] == proc.pid:  # the new run began: its set is marked incomplete, the old one is gone
        assert state["state"] == IN_PROGRESS
        assert f"warning: {str(older_run)!r} holds an incomplete run" in err.decode()
        assert not names & ({"metrics.json", "smc.npz", "fig4_joints.png"} - set(state["files"]))
        assert names - {MANIFEST} == set(state["files"])  # only the files the new run finished
    else:  # pragma: no cover - it ended before it began: the old set, whole
        assert sorted(names) == before
    assert _hidden(older_run) == [MANIFEST]  # no temporary file, no lock file


@pytest.mark.slow
def test_a_second_run_into_the_same_folder_is_refused_naming_the_first(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    proc = _start(["run", "--duration", "3", "--engine", "python", "--no-html", "--quiet", "--out", str(out)])
    try:
        _wait_in_progress(out, proc)
        rc = main([*QUICK, "--out", str(out)])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1, err
        assert f"another dsc-sim run (pid {proc.pid}) is writing {str(out)!r}" in err
        page = tmp_path / "out" / "p.html"
        rc = main(["export-html", str(tmp_path / "none.npz"), str(page)])
        assert rc == 2  # the run file is missing; checked before the lock
        with pytest.raises(Exception, match=f"another dsc-sim run \\(pid {proc.pid}\\)"):
            with folder_lock(out, "dsc-sim export-html"):
                pass
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=60)
    assert run_state(out)["state"] == IN_PROGRESS and not (out / "metrics.json").exists()


def test_export_html_warns_about_an_incomplete_run(older_run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    doc = _manifest(older_run)
    doc["run"]["state"] = IN_PROGRESS
    (older_run / MANIFEST).write_text(json.dumps(doc))
    assert main(["export-html", str(older_run / "dsc.npz"), str(older_run.parent / "p.html")]) == 0
    err = capsys.readouterr().err
    assert f"warning: {str(older_run)!r} holds an incomplete run (its dsc-sim run did not finish)" in err


def test_a_write_that_fails_names_the_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    import errno

    from dsc_framework.fileio import atomic_path

    target = tmp_path / "r.npz"
    with pytest.raises(OSError) as info:
        with atomic_path(target):
            raise OSError(errno.ENOSPC, "No space left on device")  # a write's error names no file
    assert info.value.filename == str(target) and info.value.errno == errno.ENOSPC
    assert list(tmp_path.iterdir()) == []


def test_export_html_removes_a_killed_writers_temporary_page(older_run: Path, tmp_path: Path) -> None:
    stale = tmp_path / ".p.html.k2j4h5g6.html"
    stale.write_text("")
    assert main(["export-html", str(older_run / "dsc.npz"), str(tmp_path / "p.html")]) == 0
    assert not stale.exists() and (tmp_path / "p.html").stat().st_size > 0
