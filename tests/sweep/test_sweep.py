"""Sweeps (dsc_framework.sweep, ``dsc-sim sweep``): validation with file and
line, executors giving identical results, the crash-safe results file
(SIGKILL) and --resume, failures recorded, summaries. The results file's own
checks, the folder lock and Ctrl-C: tests/sweep/test_sweep_files.py."""

from __future__ import annotations

import csv
import importlib.util
import io
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dsc_framework import ConfigError
from dsc_framework import sweep as sw
from dsc_framework.cli import main
from dsc_framework.sweep import COLUMNS, SweepProgress, SweepReport, load_sweep, read_results, run_sweep
from dsc_framework.sweep.runs import identity_file

ROOT = Path(__file__).resolve().parents[2]
HAVE_DASK = importlib.util.find_spec("distributed") is not None


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


#: 2 controllers x 2 scales x 2 draws = 8 short runs, with random link masses and load mass.
SMALL = """\
[sweep]
samples = 2
seed = 5
workers = 2

[base]
duration = 0.3

[grid]
controller = ["dsc", "smc"]
disturbance_scale = [0.0, 1.5]

[random]
load_mass_factor = [0.8, 1.2]

[perturb.random]
mass = 0.2
"""

#: 32 runs that take long enough (into the grasp at 2 s) to be interrupted midway.
LONG = """\
[sweep]
samples = 16
seed = 11
workers = 2

[base]
duration = 2.2

[grid]
controller = ["dsc", "smc"]

[random]
disturbance_scale = [0.0, 2.0]
"""


def parse_strictly(path: Path) -> list[dict[str, str]]:
    """Every line of a results file, each a complete row (or the test fails)."""
    data = path.read_bytes()
    assert data.endswith(b"\n"), "the file ends in a partial line"
    lines = data.decode("utf-8").split("\n")[:-1]
    assert next(csv.reader([lines[0]])) == list(COLUMNS)
    rows = []
    for i, line in enumerate(lines[1:], start=2):
        fields = next(csv.reader([line]))
        assert len(fields) == len(COLUMNS), f"line {i} has {len(fields)} fields"
        row = dict(zip(COLUMNS, fields, strict=True))
        assert row["status"] == "ok", row["message"]
        for key in ("max_tip_error_m", "torque_tv_Nm", "max_friction_use", "wall_time_s"):
            assert math.isfinite(float(row[key]))
        rows.append(row)
    return rows


def metrics_by_id(path: Path) -> dict[str, dict[str, str]]:
    return {r["run_id"]: {k: v for k, v in r.items() if k != "wall_time_s"} for r in parse_strictly(path)}


# ---------------------------------------------------------------------- the runs of a sweep
def test_the_examples_load_and_have_their_runs() -> None:
    mc = load_sweep(ROOT / "examples" / "paper_montecarlo.toml")
    assert len(mc.runs) == 100 and {r.controller for r in mc.runs} == {"dsc", "smc"}
    assert mc.base.simulation.duration == 4.0 and mc.executor == "local"
    # Common random numbers: both controllers meet the same 50 plants.
    plants = {
        c: [
            (r.disturbance_scale, r.load_mass_factor, r.load_mu_factor, r.perturbation)
            for r in mc.runs
            if r.controller == c
        ]
        for c in ("dsc", "smc")
    }
    assert plants["dsc"] == plants["smc"]
    scales = [p[0] for p in plants["dsc"]]
    assert 0.0 <= min(scales) < 0.3 and 1.7 < max(scales) <= 2.0
    assert all(0.8 <= r.load_mass_factor <= 1.2 and 0.9 <= r.load_mu_factor <= 1.1 for r in mc.runs)
    assert all(
        0.8 <= f <= 1.2 and len(r.perturbation.link_mass_factor) == 4
        for r in mc.runs
        for f in r.perturbation.link_mass_factor.values()
    )
    gains = load_sweep(ROOT / "examples" / "paper_gain_sweep.toml")
    assert len(gains.runs) == 18
    assert {r.gains["c1"] for r in gains.runs if r.controller == "dsc"} == {25.0, 50.0, 100.0}


def test_run_ids_are_stable_hashes_of_the_settings(tmp_path: Path) -> None:
    a = load_sweep(write(tmp_path, SMALL))
    other = tmp_path / "elsewhere"
    other.mkdir()
    b = load_sweep(write(other, SMALL, "renamed.toml"))
    assert a.run_ids() == b.run_ids()  # not the file's name or place
    assert len(set(a.run_ids())) == 8 and all(len(i) == 16 for i in a.run_ids())
    c = load_sweep(write(tmp_path, SMALL.replace("seed = 5", "seed = 6"), "c.toml"))
    assert not set(a.run_ids()) & set(c.run_ids())
    d = load_sweep(write(tmp_path, SMALL.replace("[0.0, 1.5]", "[0.0, 1.25]"), "d.toml"))
    assert len(set(a.run_ids()) & set(d.run_ids())) == 4  # the scale-0 runs are the same runs


def test_disturbance_scale_maps_to_each_kinds_amplitude(tmp_path: Path) -> None:
    s = load_sweep(
        write(
            tmp_path,
            """\
[base]
duration = 0.3
[grid]
controller = ["ctc"]
disturbance_kind = ["multisine", "noise", "step", "none"]
disturbance_scale = [0.5]
seed = [3]
""",
        )
    )
    by_kind = {r.disturbance["kind"]: r.disturbance for r in s.runs}
    assert by_kind["multisine"] == {"kind": "multisine", "scale": 0.5}
    assert by_kind["noise"] == {"kind": "noise", "rms": 0.5, "seed": 3}
    assert by_kind["step"] == {"kind": "step", "amplitude": 0.5}
    assert by_kind["none"] == {"kind": "none"}


# ---------------------------------------------------------------------- executors
@pytest.mark.slow
def test_local_and_dask_give_identical_metrics(tmp_path: Path) -> None:
    if not HAVE_DASK:
        pytest.skip("dask.distributed is not installed (pip install 'dask[distributed]'); CI installs it")
    sweep = load_sweep(write(tmp_path, SMALL))
    local = run_sweep(sweep, tmp_path / "local", executor="local", workers=2)
    dask = run_sweep(sweep, tmp_path / "dask", executor="dask", workers=2)
    assert (local.done, local.ok, dask.done, dask.ok) == (8, 8, 8, 8)
    assert local.executor == "local x2" and dask.executor.startswith("dask LocalCluster x2")
    a, b = metrics_by_id(local.results), metrics_by_id(dask.results)
    assert set(a) == set(sweep.run_ids()) and a == b
    # And a run in this process gives the same figures as the workers did.
    spec = sweep.runs[3]
    row = sw.execute_run(sweep.base, spec)
    assert {k: v for k, v in row.items() if k != "wall_time_s"} == {
        k: v for k, v in a[spec.run_id].items() if k in row and k != "wall_time_s"
    }


def test_workers_take_the_shipped_base_and_give_the_same_rows(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A worker given the sweep's prepared base (pickled) does not prepare it
    again and records the rows a worker that prepares it records; a shipped
    base of another scenario is not taken."""
    import pickle

    from dsc_framework.sweep import runner

    sweep = load_sweep(write(tmp_path, SMALL))
    assert sweep.prepared is not None
    specs = list(sweep.runs[:3])
    runner._PREPARED.clear()
    own = runner.execute_runs(sweep.base, specs)  # prepared here
    runner._PREPARED.clear()
    calls: list[object] = []
    real = runner.prepare
    monkeypatch.setattr(runner, "prepare", lambda base: calls.append(base) or real(base))
    shipped = runner.execute_runs(sweep.base, specs, pickle.dumps(sweep.prepared))
    assert calls == []
    strip = [{k: v for k, v in row.items() if k != "wall_time_s"} for row in own]
    assert [{k: v for k, v in row.items() if k != "wall_time_s"} for row in shipped] == strip
    assert all(row["status"] == "ok" for row in shipped)
    runner._PREPARED.clear()
    other = load_sweep(write(tmp_path, SMALL.replace("duration = 0.3", "duration = 0.2"), "other.toml"))
    runner.execute_runs(sweep.base, specs[:1], pickle.dumps(other.prepared))
    assert len(calls) == 1  # the other base's preparation was refused: this one was prepared
    runner._PREPARED.clear()


def test_unknown_executor_lists_the_available_ones(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(
        ConfigError, match=r"unknown executor 'ray'; available executors: \['local', 'dask', 'inline'\]"
    ):
        sw.make_executor("ray")
    sweep = load_sweep(write(tmp_path, SMALL))
    with pytest.raises(ConfigError, match="pip install"):
        run_sweep(sweep, tmp_path / "out", executor="ray")
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "distributed" else real(name))
    with pytest.raises(
        ConfigError,
        match=r"needs dask.distributed, which is not installed; install it with: pip "
        r"install 'dsc_framework\[sweep\]'",
    ):
        sw.make_executor("dask")
    path = write(tmp_path, SMALL.replace("workers = 2", 'executor = "dask"'), "d.toml")
    with pytest.raises(ConfigError, match="not installed") as err:
        load_sweep(path)
    assert err.value.path == str(path) and err.value.line == 4


def test_a_script_from_standard_input_is_told_to_use_a_file(tmp_path: Path) -> None:
    # The local pool's workers re-run the main script: "<stdin>" is none (multiprocessing's
    # spawn would break the pool at the first run). The inline executor needs no script.
    toml = write(tmp_path, SMALL)
    script = (
        "from dsc_framework import ConfigError\n"
        "from dsc_framework.sweep import load_sweep, run_sweep\n"
        f"sweep = load_sweep({str(toml)!r})\n"
        "try:\n"
        f"    run_sweep(sweep, {str(tmp_path / 'local')!r})\n"
        "except ConfigError as e:\n"
        "    print('refused:', e)\n"
        f"report = run_sweep(sweep, {str(tmp_path / 'inline')!r}, executor='inline')\n"
        "print('inline:', report.ok, 'of', report.total)\n"
    )
    dask = importlib.util.find_spec("distributed") is not None
    if dask:  # dask's LocalCluster starts its workers the same way (refused before it starts one)
        script += (
            "try:\n"
            f"    run_sweep(sweep, {str(tmp_path / 'dask')!r}, executor='dask')\n"
            "except ConfigError as e:\n"
            "    print('refused:', e)\n"
        )
    proc = subprocess.run([sys.executable, "-"], input=script, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "refused: the 'local' executor's worker processes start by running the main script '<stdin>'" in proc.stdout
    assert "executor = 'inline'" in proc.stdout
    assert f"inline: {len(load_sweep(toml).runs)} of {len(load_sweep(toml).runs)}" in proc.stdout
    assert "BrokenProcessPool" not in proc.stdout + proc.stderr
    if dask:
        assert "refused: the 'dask' executor's worker processes start by running the main script" in proc.stdout


@pytest.mark.parametrize("caller", [None, "native"])
def test_the_sweep_command_leaves_the_callers_engine_setting(tmp_path: Path, monkeypatch, caller) -> None:
    # dsc-sim sweep sets $DSC_FRAMEWORK_ENGINE for its workers; run from a program, the
    # program's own setting (or its absence) is back after the sweep.
    if caller is None:
        monkeypatch.delenv("DSC_FRAMEWORK_ENGINE", raising=False)
    else:
        monkeypatch.setenv("DSC_FRAMEWORK_ENGINE", caller)
    toml = write(tmp_path, SMALL)
    args = ["sweep", str(toml), "--out", str(tmp_path / "out"), "--executor", "inline", "--engine", "python"]
    assert main([*args, "--quiet", "--no-summary"]) == 0
    assert os.environ.get("DSC_FRAMEWORK_ENGINE") == caller


def test_a_main_script_is_found_where_the_workers_look_for_it(tmp_path: Path, monkeypatch) -> None:
    # A relative __file__ is relative to the directory the process started in (as
    # multiprocessing's spawn reads it), not to the current one; a frozen app runs none.
    import multiprocessing.process
    import types

    from dsc_framework.sweep import executors

    start = Path(multiprocessing.process.ORIGINAL_DIR)
    script = tmp_path / "study.py"
    script.write_text("")
    main = types.ModuleType("__main__")
    main.__file__ = os.path.relpath(script, start)
    main.__spec__ = None
    monkeypatch.setitem(sys.modules, "__main__", main)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    executors._check_main_script("local")  # found from the start directory: no error
    main.__file__ = "<stdin>"
    with pytest.raises(ConfigError, match="the 'local' executor's worker processes .* '<stdin>'"):
        executors._check_main_script("local")
    monkeypatch.setattr(sys, "frozen", True, raising=False)
    executors._check_main_script("local")


# ---------------------------------------------------------------------- crash safety and resume
def start_cli(toml: Path, out: Path) -> subprocess.Popen[bytes]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "dsc_framework.cli", "sweep", str(toml), "--out", str(out), "--quiet", "--no-summary"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        start_new_session=True,
    )


def wait_for_rows(path: Path, n: int, proc: subprocess.Popen[bytes], timeout: float = 60.0) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if path.exists():
            rows = path.read_bytes().count(b"\n") - 1
            if rows >= n:
                return rows
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.01)
    raise AssertionError("the sweep recorded no rows in time")


def resume_and_check(toml: Path, out: Path, sweep: sw.Sweep, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", str(toml), "--out", str(out), "--resume", "--quiet", "--no-summary"]) == 0
    err = capsys.readouterr().err
    assert "sweep complete" in err and f"0 of {len(sweep.runs)} left" in err
    rows = parse_strictly(out / "results.csv")
    ids = [r["run_id"] for r in rows]
    assert sorted(ids) == sorted(sweep.run_ids())  # every run exactly once


@pytest.mark.slow
def test_sigkill_then_resume_every_run_once(tmp_path: Path, capsys) -> None:
    toml = write(tmp_path, LONG)
    sweep = load_sweep(toml)
    out = tmp_path / "out"
    proc = start_cli(toml, out)
    wait_for_rows(out / "results.csv", 3, proc)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers: a crash
    proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    recorded = read_results(out / "results.csv")
    assert 3 <= len(recorded) < len(sweep.runs)
    resume_and_check(toml, out, sweep, capsys)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the process tree from /proc")
@pytest.mark.slow
def test_killing_only_the_parent_leaves_no_worker_behind(tmp_path: Path) -> None:
    toml = write(tmp_path, LONG)
    out = tmp_path / "out"
    proc = start_cli(toml, out)
    wait_for_rows(out / "results.csv", 2, proc)
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
    assert children, "the sweep should have worker processes"
    os.kill(proc.pid, signal.SIGKILL)  # the parent alone: its workers are orphaned
    proc.wait(timeout=30)  # (not communicate: the orphans may hold the output pipes a while)
    deadline = time.monotonic() + 90  # a generous bound for a loaded machine; they usually go within a second
    alive = children
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = [
            pid
            for pid in children
            if Path(f"/proc/{pid}").exists() and "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()
        ]
    for pid in alive:  # do not leave them to the rest of the suite
        os.kill(int(pid), signal.SIGKILL)
    for pipe in (proc.stdout, proc.stderr):
        if pipe is not None:
            pipe.close()
    assert not alive, f"worker processes {alive} outlived the killed sweep"


# ---------------------------------------------------------------------- failures and summaries
def test_a_diverging_run_is_recorded_as_failed_and_the_sweep_goes_on(tmp_path: Path) -> None:
    sweep = load_sweep(
        write(
            tmp_path,
            """\
[sweep]
workers = 2
[base]
duration = 0.2
[grid]
controller = ["dsc", "smc"]
disturbance_scale = [1.0, 1e7]
""",
        )
    )
    report = run_sweep(sweep, tmp_path / "out")
    assert (report.done, report.ok, report.failed) == (4, 2, 2)
    rows = read_results(report.results)
    failed = [r for r in rows if r["status"] == "failed"]
    assert {r["disturbance_scale"] for r in failed} == {"10000000.0"}
    assert all("simulation diverged at t =" in r["message"] and float(r["diverged_at_s"]) < 0.2 for r in failed)
    assert all(r["max_tip_error_m"] == "" for r in failed)
    table, written = sw.write_summary(sweep, tmp_path / "out")
    assert {p.name for p in written} == {
        "summary.csv",
        "summary.md",
        "tip_error_vs_disturbance.png",
        "torque_tv_vs_disturbance.png",
        "friction_use.png",
    }
    assert all(p.stat().st_size > 100 for p in written)
    # A grid-only sweep: grouped by controller and disturbance scale.
    assert [(e["group"], e["disturbance_scale"], e["ok"], e["failed"]) for e in table] == [
        ("dsc", 1.0, 1, 0),
        ("dsc", 1e7, 0, 1),
        ("smc", 1.0, 1, 0),
        ("smc", 1e7, 0, 1),
    ]
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "| group | disturbance_scale | runs |" in md and "4 of 4 runs recorded (2 ok, 2 failed)" in md
    hidden = [p.name for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]
    assert hidden == [identity_file("results.csv")]  # the sweep's identity; no temporary files


def test_summary_labels_carry_the_varied_gains() -> None:
    base = {c: "" for c in COLUMNS}
    rows = []
    for c1, tip in ((25.0, 0.004), (50.0, 0.002), (25.0, 0.006)):
        rows.append(
            {
                **base,
                "run_id": "0" * 16,
                "status": "ok",
                "controller": "dsc",
                "gains": f'{{"c1":{c1},"c2":50.0}}',
                "disturbance_scale": "1.0",
                "draw": "0",
                "max_tip_error_m": str(tip),
                "slip_ticks": "0",
            }
        )
    rows.append(
        {
            **base,
            "status": "ok",
            "controller": "smc",
            "gains": "{}",
            "disturbance_scale": "1.0",
            "draw": "0",
            "max_tip_error_m": "0.001",
            "slip_ticks": "3",
        }
    )
    table = sw.summarize(rows)
    assert [e["group"] for e in table] == ["dsc c1=25", "dsc c1=50", "smc"]
    assert table[0]["max tip err median [mm]"] == pytest.approx(5.0) and table[0]["runs"] == 2
    assert table[2]["slipped share"] == 1.0 and math.isnan(table[0]["disturbance_scale"])
    text = sw.format_table(table)
    assert text.splitlines()[0].startswith("group") and "dsc c1=25" in text


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_only_on_a_terminal() -> None:
    report = SweepReport(total=10, recorded_before=2, done=3, ok=2, failed=1, elapsed=1.5)
    tty, pipe = _Tty(), io.StringIO()
    SweepProgress(tty)(report)
    SweepProgress(pipe)(report)
    assert pipe.getvalue() == ""
    line = tty.getvalue()
    assert line.startswith("\rsweep [") and "3/8 done, 1 failed, 5 left" in line and "2.00 runs/s" in line
    assert "eta     2 s" in line
    assert "3 runs (2 ok, 1 failed) in 1.5 s (2.00 runs/s" in report.line() and "5 of 10 left" in report.line()


# ---------------------------------------------------------------------- malformed sweep files
BAD = [
    ('[sweep]\nsamples = "ten"\n', r"sweep.samples: must be an integer >= 0, got 'ten'", 2),
    ("[sweep]\nworkers = 1.5\n", r"workers must be an integer >= 0 and <= 256 \(0 = every core\), got 1.5", 2),
    ("[sweep]\nworkers = 100000\n", r"workers must be an integer >= 0 and <= 256 \(0 = every core\), got 100000", 2),
    ("[sweep]\nseed = -1\n", r"sweep.seed: must be an integer >= 0, got -1", 2),
    ("[grid]\nseed = [0, -1]\n", r"grid.seed: must be an integer >= 0, got -1", 2),
    ('[grids]\ncontroller = ["dsc"]\n', r"unknown section 'grids'; valid sections", 1),
    ('[grid]\ncontroler = ["dsc"]\n', r"unknown key 'controler' in \[grid\]; valid keys", 2),
    ("[sweep]\nsample = 3\n", r"unknown key 'sample' in \[sweep\]", 2),
    ("[base]\nduraton = 1.0\n", r"unknown key 'duraton' in \[base\]", 2),
    (
        '[grid]\ncontroller = ["pid"]\n',
        r"unknown controller 'pid'; valid controllers: \['dsc', 'smc', 'ctc', 'adaptive', 'rbf_dsc'\]",
        2,
    ),
    ('[grid]\ncontroller = ["dsc", "dsc"]\n', r"controller lists 'dsc' twice", 2),
    (
        '[grid]\ncontroller = ["dsc"]\n\n[grid.gains.dsc]\nc1 = [10.0, -5.0]\n',
        r"controller 'dsc': gain c1 must be finite and > 0, got -5.0",
        5,
    ),
    (
        '[grid]\ncontroller = ["smc"]\n[grid.gains.smc]\nk = [nan]\n',
        r"controller 'smc': gain k: must be a finite number, got nan",
        4,
    ),
    ('[grid]\ncontroller = ["dsc"]\n[grid.gains.dsc]\nc3 = [1.0]\n', r"unknown gain\(s\) \['c3'\]", 4),
    ('[grid]\ncontroller = ["dsc"]\n[grid.gains.smc]\nk = [1.0]\n', r"gains for controller 'smc', which the sweep", 3),
    ("[grid.gains.pid]\nkp = [1.0]\n", r"gains for unknown controller 'pid'; valid controllers", 1),
    ("[grid]\ngains = { dsc = 3 }\n", r"grid.gains.dsc: must be a table", 2),
    ('[grid]\ncontroller = ["dsc"]\n[grid.gains.dsc]\nc1 = 50.0\n', r"c1 must be a non-empty list", 4),
    (
        "[sweep]\nsamples = 3\n[random.gains.smc]\nk = [0.0, 10.0]\n",
        r"random.gains.smc.k\[0\]: must be > 0, got 0.0",
        4,
    ),
    (
        "[sweep]\nsamples = 3\n[random]\ndisturbance_scale = [0.0, nan]\n",
        r"random.disturbance_scale\[1\]: must be a finite number, got nan",
        4,
    ),
    ("[grid]\ndisturbance_scale = [1.0, -0.5]\n", r"grid.disturbance_scale\[1\]: must be >= 0, got -0.5", 2),
    ('[grid]\ndisturbance_scale = ["1"]\n', r"grid.disturbance_scale\[0\]: must be a number >= 0, got '1'", 2),
    ("[grid]\ndisturbance_scale = 1.0\n", r"disturbance_scale must be a non-empty list", 2),
    ("[sweep]\nsamples = 2\n[random]\nload_mass_factor = [1.2, 0.8]\n", r"lo <= hi", 4),
    ("[grid]\nload_mu_factor = [0.0]\n", r"grid.load_mu_factor\[0\]: must be > 0, got 0.0", 2),
    ("[grid]\nload_mu = [1.0]\n", r"grid.load_mu: was renamed 'load_mu_factor' \(it holds a factor\)", 2),
    (
        "[sweep]\nsamples = 2\n[random]\nlink_mass = [0.9, 1.1]\n",
        r"random.link_mass: was renamed 'link_mass_factor'",
        4,
    ),
    ('[grid]\ndisturbance_kind = ["wind"]\n', r"unknown disturbance kind 'wind'; valid kinds", 2),
    ("[random]\nload_mass_factor = [0.8, 1.2]\n", r"\[random\] axes need samples >= 1", 1),
    ("[sweep]\nsamples = 4\n", r"samples = 4 but nothing is random", 2),
    (
        "[grid]\nload_mass_factor = [1.0]\n[random]\nload_mass_factor = [0.8, 1.2]\n",
        r"'load_mass_factor' is in both \[grid\] and \[random\]",
        4,
    ),
    ('[sweep]\nexecutor = "ray"\n', r"unknown executor 'ray'; available executors: \['local', 'dask', 'inline'\]", 2),
    ('[sweep]\nscheduler = "tcp://127.0.0.1:8786"\n', r"scheduler applies to the 'dask' executor only", 2),
    ('[base]\nscenario = "nowhere.toml"\n', r"base scenario file not found: .*nowhere.toml", 2),
    ("[base]\nscenario = 3\n", r"base.scenario: must be a string, got 3", 2),
    (
        '[base]\nurdf = "missing.urdf"\n',
        r"\[base\] robot '.*missing.urdf' is neither a shipped URDF \(paper_dual_arm",
        2,
    ),
    ("[base]\nduration = -1.0\n", r"\[base\] duration: must be > 0, got -1.0", 2),
    ('[base]\nduration = "1"\n', r"\[base\] duration: must be a number > 0, got '1'", 2),
    ("[base]\ncontrol_rate = 333.0\nduration = 0.5\n", r"\[base\] duration: the control period", 3),
    ("[base]\nduration = nan\n", r"\[base\] duration: must be a finite number", 2),
    (
        "[perturb]\nlink_mass_factor = { arm9_link1 = 1.1 }\n",
        r"unknown link 'arm9_link1'; valid links: '\*', 'arm1_link1'",
        2,
    ),
    (
        "[perturb]\njoint_damping_factor = { arm1_joint1 = -0.5 }\n",
        r"perturb.joint_damping_factor.arm1_joint1: must be > 0",
        2,
    ),
    ('[perturb]\nlink_inertia_factor = { "*" = inf }\n', r"perturb.link_inertia_factor.\*: must be a finite number", 2),
    ('[perturb]\nlink_mass_factor = "1.2"\n', r"perturb.link_mass_factor: must be a number > 0, got '1.2'", 2),
    ("[perturb]\nmass = { arm1_link1 = 1.1 }\n", r"perturb.mass: was renamed 'link_mass_factor'", 2),
    ("[perturb]\n[perturb.random]\nmass = 1.5\n", r"random mass spread must be < 1", 3),
    ("[perturb.random]\nmas = 0.2\n", r"unknown key 'mas' in \[perturb.random\]", 2),
    ("[sweep\nsamples = 2\n", r"malformed TOML", 1),
]


@pytest.mark.parametrize(("text", "match", "line"), BAD, ids=[f"{i}:{b[1][:30]}" for i, b in enumerate(BAD)])
def test_malformed_sweep_files_name_the_file_and_line(tmp_path: Path, text: str, match: str, line: int) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError, match=match) as err:
        load_sweep(path)
    assert err.value.path == str(path)
    assert err.value.line == line, str(err.value)
    assert str(err.value).startswith(f"{path}, line {line}: ")


def test_a_base_scenario_whose_urdf_is_missing_names_its_own_file(tmp_path: Path) -> None:
    scenario = write(tmp_path, '[robot]\nurdf = "gone.urdf"\n', "scenario.toml")
    path = write(tmp_path, '[base]\nscenario = "scenario.toml"\n')
    with pytest.raises(ConfigError, match="neither a shipped URDF") as err:
        load_sweep(path)
    assert err.value.path == str(scenario) and err.value.line == 2
    # The CLI prints the one line.
    proc = subprocess.run(
        [sys.executable, "-m", "dsc_framework.cli", "sweep", str(path)], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [f"dsc-sim: error: {err.value}"]


def test_a_missing_sweep_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="sweep file not found"):
        load_sweep(tmp_path / "nope.toml")


def test_the_base_scenario_file_and_overrides(tmp_path: Path) -> None:
    shutil.copy(ROOT / "examples" / "paper_arc.toml", tmp_path / "arc.toml")
    s = load_sweep(write(tmp_path, '[base]\nscenario = "arc.toml"\nduration = 2.5\nsafety = 1.1\n'))
    assert s.base.reference.path == "arc" and s.base.simulation.duration == 2.5 and s.base.load.safety == 1.1
    assert [r.controller for r in s.runs] == ["dsc", "smc"]  # the scenario's controllers
    assert s.base.source == str(tmp_path / "arc.toml")


def test_a_binary_sweep_file_is_one_line_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "sweep.toml"
    path.write_bytes(b'[sweep]\nname = "\xff\xfe"\n')
    with pytest.raises(ConfigError, match="not a UTF-8 text file") as err:
        load_sweep(path)
    assert err.value.path == str(path) and "\n" not in str(err.value)


def test_batches_of_runs_per_worker_call_record_every_run_as_its_own(tmp_path: Path) -> None:
    from dsc_framework.sweep.core import batch_size

    assert [batch_size(n, 2) for n in (1, 15, 16, 40, 64, 1000)] == [1, 1, 1, 2, 4, 4]
    assert batch_size(10, 0) == 1
    sweep = load_sweep(
        write(
            tmp_path,
            '[sweep]\nworkers = 1\n[base]\nduration = 0.02\n[grid]\ncontroller = ["dsc", "ctc"]\n'
            "disturbance_scale = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5]\n",
        )
    )
    assert batch_size(len(sweep.runs), 1) == 2
    report = run_sweep(sweep, tmp_path / "out", executor="inline")
    assert (report.done, report.ok) == (16, 16)
    rows = {r["run_id"]: r for r in read_results(report.results)}
    assert set(rows) == {s.run_id for s in sweep.runs}
    for spec in sweep.runs:  # each row is its own run's: the settings, and metrics of that run
        assert {k: rows[spec.run_id][k] for k in spec.settings_row()} == spec.settings_row()
    tv = {(r["controller"], float(r["disturbance_scale"])): float(r["torque_tv_Nm"]) for r in rows.values()}
    assert len(set(tv.values())) == 16  # no two rows share one run's figures
