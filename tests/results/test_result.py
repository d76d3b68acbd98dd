"""SimulationResult: save/load round trip, CSV, bad files."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from dsc_framework import InputError
from dsc_framework.config import Scenario, SimulationSection, prepare, run
from dsc_framework.results.result import SimulationResult


@pytest.fixture(scope="module")
def short_run() -> SimulationResult:
    return run(prepare(Scenario(simulation=SimulationSection(duration=0.1))), "dsc")


def test_round_trip(tmp_path: Path, short_run: SimulationResult) -> None:
    path = short_run.save(tmp_path / "r.npz")
    back = SimulationResult.load(path)
    for name in ("t", "q", "v", "tau", "tip_positions", "contact_forces", "lyapunov", "grasp_active"):
        assert np.array_equal(getattr(back, name), getattr(short_run, name), equal_nan=True)
    assert back.meta == short_run.meta
    assert back.meta["robot"]["urdf"].startswith("<?xml")


def test_success_and_message_are_saved_and_derived_for_old_files(tmp_path: Path, short_run: SimulationResult) -> None:
    assert short_run.success is True and short_run.message == ""
    failed = dataclasses.replace(short_run, success=False, message="simulation diverged at t = 0.05 s (...)")
    back = SimulationResult.load(failed.save(tmp_path / "failed.npz"))
    assert back.success is False and back.message.startswith("simulation diverged at t = 0.05 s")
    # A file written before the fields existed: only meta["success"] / meta["message"].
    path = failed.save(tmp_path / "old.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k not in ("success", "message")}
    meta = json.loads(str(arrays["meta"]))
    meta.update(success=False, message="diverged (old file)")
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez_compressed(path, **arrays)
    old = SimulationResult.load(path)
    assert old.success is False and old.message == "diverged (old file)"


def test_save_adds_the_suffix(tmp_path: Path, short_run: SimulationResult) -> None:
    assert short_run.save(tmp_path / "run").name == "run.npz"


def test_csv(tmp_path: Path, short_run: SimulationResult) -> None:
    lines = short_run.to_csv(tmp_path / "r.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert len(lines) == 1 + short_run.t.size
    assert "q[arm2_joint2]" in header and "arm1_tip.ref_x" in header and "lyapunov" in header
    row = np.array(lines[11].split(","), dtype=float)
    assert row[header.index("t")] == pytest.approx(short_run.t[10])
    assert row[header.index("tau[arm1_joint2]")] == pytest.approx(short_run.tau[10, 1], rel=1e-9)


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="run file not found"):
        SimulationResult.load(tmp_path / "none.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"\x00\x01not a zip" * 10)
    with pytest.raises(InputError, match="cannot read run file"):
        SimulationResult.load(junk)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(InputError, match="is not a saved run: missing"):
        SimulationResult.load(other)


def test_csv_header_quotes_names_with_commas_quotes_and_newlines(tmp_path: Path) -> None:
    import csv

    from tests.results.test_metrics import synthetic

    r = synthetic()
    r.meta = {**r.meta, "tool_frames": ["a,b", 'q"uote'], "robot": {"joint_names": ["j,1", "j\n2"]}}
    path = r.to_csv(tmp_path / "r.csv")
    rows = list(csv.reader(path.open(newline="")))
    assert rows[0][:3] == ["t", "q[j,1]", "q[j\n2]"] and 'q"uote.x' in rows[0]
    assert len(rows) == r.t.size + 1 and all(len(row) == len(rows[0]) for row in rows)


def test_a_run_file_that_would_inflate_beyond_the_memory_is_refused(tmp_path: Path) -> None:
    """The size comes from the .npy headers; the arrays are never inflated."""
    import zipfile

    from dsc_framework.results import result as result_module

    shape = (1_000_000_000, 4)  # 32 GB of float64, in a file of a few hundred bytes
    header = io_header(shape)
    path = tmp_path / "bomb.npz"
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in ("t", "q", "meta"):
            zf.writestr(f"{name}.npy", header)
    assert path.stat().st_size < 2000
    with pytest.raises(
        InputError, match=r"would take 89.4 GiB once loaded \(largest array: t \(1000000000, 4\) float64\)"
    ):
        SimulationResult.load(path)
    big = result_module._inflated_bytes(path)[0]
    assert big == 3 * 8 * 4 * 1_000_000_000


def io_header(shape: tuple[int, ...]) -> bytes:
    import io

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
    return buf.getvalue()


def test_to_dataframe_has_a_row_per_tick_and_named_columns(short_run: SimulationResult) -> None:
    pytest.importorskip("pandas")
    frame = short_run.to_dataframe()
    assert len(frame) == short_run.t.size
    assert list(frame.columns) == [name for name, _ in short_run.columns()]
    assert frame.attrs["run"] == "dsc"
    np.testing.assert_array_equal(frame["t"].to_numpy(), short_run.t)
    np.testing.assert_array_equal(frame["tau[arm1_joint2]"].to_numpy(), short_run.tau[:, 1])
    np.testing.assert_array_equal(frame["q[arm2_joint1]"].to_numpy(), short_run.q[:, 2])
    np.testing.assert_array_equal(frame["arm1_tip.ref_y"].to_numpy(), short_run.tip_references[:, 0, 1])


def test_to_dataframe_without_pandas_says_how_to_install(
    monkeypatch: pytest.MonkeyPatch, short_run: SimulationResult
) -> None:
    from dsc_framework.errors import MissingDependency

    monkeypatch.setitem(__import__("sys").modules, "pandas", None)  # import pandas raises ImportError
    with pytest.raises(MissingDependency, match=r"to_dataframe\(\) needs .* pandas.*: pip install pandas") as info:
        short_run.to_dataframe()
    assert isinstance(info.value, ImportError) and info.value.package == "pandas"


def test_the_run_name_is_the_scenarios_entry(short_run: SimulationResult) -> None:
    assert short_run.name == "dsc" and short_run.meta["run"] == "dsc"
    tuned = dataclasses.replace(short_run, meta={**short_run.meta, "run": "dsc_fast"})
    assert tuned.name == "dsc_fast" and tuned.controller == "dsc"
    old = dataclasses.replace(short_run, meta={k: v for k, v in short_run.meta.items() if k != "run"})
    assert old.name == "dsc"  # a run saved before run names: its controller's name
