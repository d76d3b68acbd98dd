"""The files of a sweep: the results file's checks (torn lines, edits, another
sweep's runs), --resume, the output folder's lock, results and summary never
the same file, one-line errors, Ctrl-C. The runs go through the in-process
``inline`` executor (no process pool to start) unless a test is about the pool."""

from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from dsc_framework import ConfigError, InputError
from dsc_framework import sweep as sw
from dsc_framework.cli import main
from dsc_framework.sweep import COLUMNS, EXECUTORS, format_table, load_sweep, read_results, run_sweep

#: 2 controllers x 2 scales x 2 draws = 8 short runs.
SMALL = """\
[sweep]
samples = 2
seed = 5
executor = "inline"

[base]
duration = 0.1

[grid]
controller = ["dsc", "smc"]
disturbance_scale = [0.0, 1.5]

[random]
load_mass_factor = [0.8, 1.2]
"""


def write(folder: Path, text: str, name: str = "sweep.toml") -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def done(tmp_path_factory: pytest.TempPathFactory) -> tuple[sw.Sweep, bytes]:
    """The SMALL sweep, run once: (sweep, its complete results file's bytes)."""
    folder = tmp_path_factory.mktemp("done")
    sweep = load_sweep(write(folder, SMALL))
    report = run_sweep(sweep, folder / "out")
    assert (report.done, report.ok, report.executor) == (8, 8, "inline")
    return sweep, report.results.read_bytes()


def recorded(tmp_path: Path, data: bytes) -> Path:
    """An output folder whose results file holds ``data``."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").write_bytes(data)
    return out


def one_line_error(capsys: pytest.CaptureFixture[str], rc: int, match: str) -> str:
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and err.startswith("dsc-sim: error: "), err
    assert match in err, err
    return err


def ids_of(path: Path) -> list[str]:
    return [r["run_id"] for r in read_results(path)]


# ---------------------------------------------------------------------- the inline executor
def test_inline_executor_is_registered_and_matches_a_run_in_this_process(done) -> None:
    sweep, data = done
    assert "inline" in EXECUTORS
    rows = list(csv.DictReader(data.decode().splitlines()))
    assert sorted(r["run_id"] for r in rows) == sorted(sweep.run_ids())
    row = sw.execute_run(sweep.base, sweep.runs[2])
    mine = next(r for r in rows if r["run_id"] == sweep.runs[2].run_id)
    assert {k: v for k, v in row.items() if k != "wall_time_s"} == {k: mine[k] for k in row if k != "wall_time_s"}
    with pytest.raises(ConfigError, match="applies to the 'dask' executor only"):
        sw.make_executor("inline", 0, "tcp://127.0.0.1:8786")


# ---------------------------------------------------------------------- results file checks
def test_a_torn_last_line_is_dropped_at_start(tmp_path: Path, done) -> None:
    sweep, full = done
    lines = full.split(b"\n")
    # The header and 3 rows, then half of the 4th row: a crash mid-write.
    out = recorded(tmp_path, b"\n".join(lines[:4]) + b"\n" + lines[4][: len(lines[4]) // 2])
    path = out / "results.csv"
    with pytest.raises(sw.SweepError, match="exists: continue that sweep with --resume"):
        run_sweep(sweep, out)
    report = run_sweep(sweep, out, resume=True)
    assert (report.recorded_before, report.done, report.dropped) == (3, 5, 1)
    assert sorted(ids_of(path)) == sorted(sweep.run_ids())
    # A NUL-filled tail (a file extended by a crash before its data reached the disk) goes too.
    path.write_bytes(b"\n".join(lines[:6]) + b"\n" + b"\0" * 40 + b"\n")
    report = run_sweep(sweep, out, resume=True)
    assert (report.recorded_before, report.done, report.dropped) == (5, 3, 1)
    assert sorted(ids_of(path)) == sorted(sweep.run_ids())


@pytest.mark.parametrize("where", ["middle", "last"])
def test_a_junk_line_is_refused_not_deleted(tmp_path: Path, done, where: str) -> None:
    sweep, full = done
    lines = full.split(b"\n")[:-1]
    junk = [*lines[:3], b"not,a,row", *lines[3:]] if where == "middle" else [*lines, b"not,a,row"]
    data = b"\n".join(junk) + b"\n"
    out = recorded(tmp_path, data)
    line = 4 if where == "middle" else len(junk)
    with pytest.raises(sw.SweepError, match=rf"line {line}: corrupt row .*'not,a,row'"):
        run_sweep(sweep, out, resume=True)
    assert (out / "results.csv").read_bytes() == data


def _edit(data: bytes, line: int, column: str, value: str) -> bytes:
    rows = list(csv.reader(data.decode().splitlines()))
    rows[line - 1][COLUMNS.index(column)] = value
    return "".join(sw.results.csv_line(r) for r in rows).encode()


@pytest.mark.parametrize(
    "column, value, match",
    [
        ("load_mass_factor", "1.3", r"line 3: column 'load_mass_factor' is '1.3', but run [0-9a-f]{16} has '[0-9.]+'"),
        ("gains", '{"c1":1.0}', r"line 3: column 'gains' is"),
        ("max_tip_error_m", "abc", r"line 3: metric 'max_tip_error_m' is 'abc', not a number"),
        ("wall_time_s", "", r"line 3: metric 'wall_time_s' is '', not a number"),
    ],
)
def test_an_edited_row_is_refused(tmp_path: Path, done, column: str, value: str, match: str) -> None:
    sweep, full = done
    data = _edit(full, 3, column, value)
    out = recorded(tmp_path, data)
    with pytest.raises(sw.SweepError, match=match):
        run_sweep(sweep, out, resume=True)
    assert (out / "results.csv").read_bytes() == data


def test_resume_with_a_changed_sweep_file_is_refused(tmp_path: Path, done) -> None:
    _, full = done
    changed = load_sweep(write(tmp_path, SMALL.replace("seed = 5", "seed = 6"), "changed.toml"))
    out = recorded(tmp_path, full)
    with pytest.raises(sw.SweepError, match=r"8 recorded runs are not runs of this sweep .*line 2.*sweep file changed"):
        run_sweep(changed, out, resume=True)
    assert (out / "results.csv").read_bytes() == full
    # A grown sweep keeps every recorded run: it resumes.
    grown = load_sweep(write(tmp_path, SMALL.replace("[0.0, 1.5]", "[0.0, 1.5, 3.0]"), "grown.toml"))
    report = run_sweep(grown, out, resume=True)
    assert (report.recorded_before, report.done) == (8, 4)


def test_a_failed_executor_start_leaves_no_results_file(tmp_path: Path, done, monkeypatch) -> None:
    sweep, _ = done

    def broken(workers: int, scheduler: str) -> None:
        raise sw.SweepError("cannot reach the dask scheduler 'tcp://nowhere:1'")

    monkeypatch.setitem(EXECUTORS, "inline", broken)
    with pytest.raises(sw.SweepError, match="cannot reach"):
        run_sweep(sweep, tmp_path / "out")
    assert not (tmp_path / "out" / "results.csv").exists()
    monkeypatch.undo()
    # A results file with the header alone holds no run: a new start needs no --resume.
    (tmp_path / "out" / "results.csv").write_text(sw.results.csv_line(COLUMNS))
    assert run_sweep(sweep, tmp_path / "out").done == 8


# ---------------------------------------------------------------------- the command line
def test_existing_results_need_resume_on_the_command_line(tmp_path: Path, capsys) -> None:
    toml = write(tmp_path, SMALL)
    out = tmp_path / "out"
    assert main(["sweep", str(toml), "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "sweep complete: 8 runs (8 ok, 0 failed)" in err and "inline" in err
    one_line_error(
        capsys, main(["sweep", str(toml), "--out", str(out), "--quiet"]), "continue that sweep with --resume"
    )
    assert main(["sweep", str(toml), "--out", str(out), "--resume"]) == 0  # nothing left: just the summaries
    text = capsys.readouterr()
    assert "8 recorded before" in text.err and "0 runs" in text.err and "dsc" in text.out
    # The printed table fits 100 columns (the last line names the files written).
    table, wrote = text.out.splitlines()[:-1], text.out.splitlines()[-1]
    assert max(len(line) for line in table) <= 100 and wrote.startswith(f"wrote {out}/")
    assert set(sw.SUMMARY_FILES) <= {p.name for p in out.iterdir()}


@pytest.mark.parametrize("name", ["summary.csv", "summary.md", "friction_use.png"])
def test_results_and_summary_are_never_the_same_file(tmp_path: Path, capsys, name: str) -> None:
    toml = write(tmp_path, SMALL.replace("[sweep]\n", f'[sweep]\nresults = "{name}"\n'))
    rc = main(["sweep", str(toml), "--out", str(tmp_path / "out"), "--quiet"])
    one_line_error(capsys, rc, f"the results file {name!r} would be overwritten by the summary")
    assert not (tmp_path / "out" / name).exists()
    with pytest.raises(ConfigError) as err:
        sw.write_summary(load_sweep(toml), tmp_path / "out")
    assert err.value.key == "sweep.results" and err.value.value == name


def test_sweep_keeps_the_users_summary_files(tmp_path: Path, capsys) -> None:
    toml = write(tmp_path, SMALL)
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.md").write_text("my notes\n")
    one_line_error(capsys, main(["sweep", str(toml), "--out", str(out), "--quiet"]), "summary.md' exists and was not")
    assert (out / "summary.md").read_text() == "my notes\n" and not (out / "results.csv").exists()
    assert main(["sweep", str(toml), "--out", str(out), "--quiet", "--no-summary"]) == 0
    assert (out / "summary.md").read_text() == "my notes\n"


def test_bad_output_folders_are_one_line(tmp_path: Path, capsys) -> None:
    toml = write(tmp_path, SMALL)
    afile = tmp_path / "afile"
    afile.write_text("x")
    one_line_error(capsys, main(["sweep", str(toml), "--out", str(afile)]), "is a file, not a folder")
    one_line_error(capsys, main(["sweep", str(toml), "--out", str(afile / "o")]), "which is a file, not a folder")
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
    elif not os.access("/proc/sys", os.W_OK):
        ro = Path("/proc/sys")
    else:  # pragma: no cover
        pytest.skip("no read-only folder for this user")
    one_line_error(capsys, main(["sweep", str(toml), "--out", str(ro / "o")]), "is not writable")
    with pytest.raises(InputError, match="cannot create the output folder"):  # the library: folder_lock's check
        run_sweep(load_sweep(toml), ro / "o")


# ---------------------------------------------------------------------- the folder lock
LOCKER = """
import sys
from dsc_framework.fileio import folder_lock
with folder_lock(sys.argv[1], "dsc-sim sweep"):
    print("locked", flush=True)
    sys.stdin.read()
"""


def test_a_second_sweep_on_the_same_folder_is_refused(tmp_path: Path, capsys) -> None:
    toml = write(tmp_path, SMALL)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    other = subprocess.Popen(
        [sys.executable, "-c", LOCKER, str(out)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env
    )
    try:
        assert other.stdout is not None and other.stdout.readline() == "locked\n"  # it holds the lock now
        rc = main(["sweep", str(toml), "--out", str(out), "--resume", "--quiet"])
        one_line_error(capsys, rc, f"another dsc-sim sweep (pid {other.pid}) is writing")
        assert not (out / "results.csv").exists()
        with pytest.raises(InputError, match=f"pid {other.pid}"):
            run_sweep(load_sweep(toml), out, resume=True)
    finally:
        other.communicate("")  # end of input: it releases the lock and exits
    assert main(["sweep", str(toml), "--out", str(out), "--resume", "--quiet"]) == 0
    assert sorted(ids_of(out / "results.csv")) == sorted(load_sweep(toml).run_ids())


# ---------------------------------------------------------------------- Ctrl-C
def _interrupt_after(monkeypatch: pytest.MonkeyPatch, n: int, times: int) -> None:
    """Raise SIGINT ``times`` times in this process when the ``n``-th finished
    run is reported (the sweep's own handler receives it: deterministic)."""
    real = sw.SweepProgress.__call__

    def progress(self: sw.SweepProgress, report: sw.SweepReport) -> None:
        real(self, report)
        if report.done == n:
            for _ in range(times):
                signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(sw.SweepProgress, "__call__", progress)


@pytest.mark.parametrize("executor", ["inline", "local"])
def test_ctrl_c_records_what_finished_and_prints_how_to_resume(tmp_path: Path, capsys, monkeypatch, executor) -> None:
    toml = write(tmp_path, SMALL)
    sweep = load_sweep(toml)
    out = tmp_path / "out"
    _interrupt_after(monkeypatch, 3, 1)
    args = ["sweep", str(toml), "--out", str(out), "--quiet", "--no-summary", "--executor", executor]
    assert main([*args, "--workers", "2"]) == 130
    err = capsys.readouterr().err
    assert "sweep interrupted" in err and f"--out {out} --resume" in err
    rows = read_results(out / "results.csv")
    assert 3 <= len(rows) <= len(sweep.runs)  # what finished is recorded
    if executor == "inline":  # one run at a time: no new one starts after the Ctrl-C
        assert len(rows) == 3
    # (the local pool's workers may finish every short run before the parent
    # handles the Ctrl-C: how many is a race, so it is not asserted)
    monkeypatch.undo()
    assert main([*args, "--resume"]) == 0
    assert sorted(ids_of(out / "results.csv")) == sorted(sweep.run_ids())  # every run exactly once


def test_a_second_ctrl_c_abandons_but_keeps_the_resume_hint(tmp_path: Path, capsys, monkeypatch) -> None:
    toml = write(tmp_path, SMALL)
    out = tmp_path / "out"
    _interrupt_after(monkeypatch, 2, 2)
    real_close = sw.executors.InlineExecutor.close

    def close(self: sw.executors.InlineExecutor) -> None:
        signal.raise_signal(signal.SIGINT)  # a third Ctrl-C while the session winds up: ignored
        real_close(self)

    monkeypatch.setattr(sw.executors.InlineExecutor, "close", close)
    assert main(["sweep", str(toml), "--out", str(out), "--quiet", "--no-summary"]) == 130
    err = capsys.readouterr().err
    assert "sweep interrupted: 2 of 8 runs are recorded" in err and "--resume" in err and "Traceback" not in err
    assert len(read_results(out / "results.csv")) == 2


def test_ctrl_c_while_the_workers_start_still_prints_how_to_resume(tmp_path: Path, capsys, monkeypatch) -> None:
    def starting(workers: int, scheduler: str) -> None:
        raise KeyboardInterrupt

    monkeypatch.setitem(EXECUTORS, "inline", starting)
    toml = write(tmp_path, SMALL)
    assert main(["sweep", str(toml), "--out", str(tmp_path / "out"), "--quiet"]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "sweep interrupted; continue with: dsc-sim sweep" in err and "--resume" in err


# ---------------------------------------------------------------------- the summary table
def test_the_summary_table_fits_100_columns() -> None:
    entry = {"group": "dsc c1=25 c2=100", "disturbance_scale": 1.5, "runs": 10, "ok": 9, "failed": 1}
    entry["slipped share"] = 0.25
    stats = ["max tip err median [mm]", "max tip err p90 [mm]", "max tip err max [mm]", "steady tip err median [mm]"]
    stats += ["rms joint err median [mrad]", "TV(u) median [N m]", "peak u median [N m]"]
    stats += ["max friction use median", "max friction use max"]
    table = [{**entry, **dict.fromkeys(stats, 123456.789)}, {**entry, "group": "smc", **dict.fromkeys(stats, math.nan)}]
    text = format_table(table)
    assert max(len(line) for line in text.splitlines()) <= 100
    blocks = text.split("\n\n")
    assert len(blocks) >= 2 and all(b.startswith("group") and "scale" in b.splitlines()[0] for b in blocks)
    for short in ("tip med", "tip p90", "tip max", "steady tip", "rms joint", "TV(u)", "peak u", "fric med"):
        assert text.count(short) >= 1
    assert "smc" in blocks[-1] and "-" in blocks[-1]
    md = format_table(table, markdown=True)
    assert "| max tip err median [mm] |" in md  # the markdown table keeps the full titles


# ---------------------------------------------------------------------- what a run id covers
CLASSED = """\
[sweep]
executor = "inline"

[base]
scenario = "base.toml"

[grid]
controller = ["fast"]
disturbance_scale = [0.0]
"""


def test_resume_after_a_class_change_is_refused_naming_it(tmp_path: Path, capsys) -> None:
    base = tmp_path / "base.toml"
    base.write_text('[simulation]\nduration = 0.05\n[controllers]\nrun = ["fast"]\n[controllers.fast]\nclass = "dsc"\n')
    toml = write(tmp_path, CLASSED)
    out = tmp_path / "out"
    assert main(["sweep", str(toml), "--out", str(out), "--quiet", "--no-summary"]) == 0
    capsys.readouterr()
    first = ids_of(out / "results.csv")
    base.write_text('[simulation]\nduration = 0.05\n[controllers]\nrun = ["fast"]\n[controllers.fast]\nclass = "ctc"\n')
    assert load_sweep(toml).run_ids() != first  # the class is part of the run's id
    rc = main(["sweep", str(toml), "--out", str(out), "--quiet", "--no-summary", "--resume"])
    err = one_line_error(
        capsys, rc, "the sweep changed since its runs were recorded (controllers.fast.class: 'dsc' -> 'ctc')"
    )
    assert "run it with another --out" in err
    assert ids_of(out / "results.csv") == first  # nothing mixed in
    # A base scenario setting, too.
    base.write_text('[simulation]\nduration = 0.1\n[controllers]\nrun = ["fast"]\n[controllers.fast]\nclass = "dsc"\n')
    rc = main(["sweep", str(toml), "--out", str(out), "--quiet", "--no-summary", "--resume"])
    one_line_error(capsys, rc, "(base.simulation.duration: 0.05 -> 0.1)")


@pytest.mark.parametrize("name", [".dsc-sim-files.json", ".dsc-sim.lock"])
def test_the_manifest_and_lock_are_never_results(tmp_path: Path, name: str) -> None:
    from dsc_framework.sweep.summary import check_results_name

    with pytest.raises(ConfigError, match="is dsc-sim's own manifest|is dsc-sim's lock file"):
        check_results_name(name)
    toml = write(tmp_path, SMALL.replace("[sweep]\n", f'[sweep]\nresults = "{name}"\n'))
    with pytest.raises(ConfigError, match=r"from \[sweep\] results is not a valid file name \(a leading dot\)"):
        load_sweep(toml)


@pytest.mark.parametrize(
    "args, match",
    [
        (["--workers", "100000"], "workers must be an integer >= 0 and <= 256"),
        (["--executor", "dask", "--scheduler", "not a url"], "scheduler 'not a url' is not a dask scheduler address"),
    ],
)
def test_bad_executor_options_are_one_line(tmp_path: Path, capsys, args: list[str], match: str) -> None:
    toml = write(tmp_path, SMALL)
    rc = main(["sweep", str(toml), "--out", str(tmp_path / "out"), "--quiet", *args])
    one_line_error(capsys, rc, match)
    assert not (tmp_path / "out" / "results.csv").exists()


def test_a_scheduler_that_is_not_an_address_is_refused_in_the_file(tmp_path: Path) -> None:
    pytest.importorskip("dask.distributed", reason="without it the file is refused for the missing package first")
    toml = write(tmp_path, SMALL.replace('executor = "inline"', 'executor = "dask"\nscheduler = "not a url"'))
    with pytest.raises(
        ConfigError, match=r"scheduler 'not a url' is not a dask scheduler address: give tcp://HOST:PORT"
    ):
        load_sweep(toml)
