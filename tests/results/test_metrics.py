"""Metrics on a result with known series."""

import numpy as np
import pytest

from dsc_framework import InputError
from dsc_framework.results import metrics as mt
from dsc_framework.results.result import SimulationResult


def synthetic() -> SimulationResult:
    t = np.arange(11) * 0.1
    n = t.size
    q_ref = np.zeros((n, 2))
    q = np.column_stack([np.where(t < 0.25, 1.0, 0.1), np.full(n, -0.2)])
    tau = np.column_stack([np.tile([1.0, -1.0], 6)[:n], np.full(n, 2.0)])
    tips = np.zeros((n, 2, 3))
    tips[:, 0, 0] = 0.3
    use = np.full((n, 2), 0.5)
    use[8, 1] = 1.2
    return SimulationResult(
        t=t,
        q=q,
        v=np.zeros((n, 2)),
        q_ref=q_ref,
        v_ref=np.zeros((n, 2)),
        a_ref=np.zeros((n, 2)),
        tau=tau,
        disturbance=np.zeros((n, 2)),
        tip_positions=tips,
        tip_references=np.zeros((n, 2, 3)),
        load_position=np.zeros((n, 3)),
        load_reference=np.zeros((n, 3)),
        contact_forces=np.zeros((n, 2, 3)),
        friction_use=use,
        grasp_active=t >= 0.5,
        lyapunov=np.full(n, np.nan),
        meta={"controller": "x", "tool_frames": ["a", "b"]},
    )


def test_errors_and_windows() -> None:
    r = synthetic()
    assert mt.max_joint_error(r) == pytest.approx([1.0, 0.2])
    assert mt.max_joint_error(r, after=0.3) == pytest.approx([0.1, 0.2])
    assert mt.rms_joint_error(r) == pytest.approx([np.sqrt((3 * 1 + 8 * 0.01) / 11), 0.2])
    assert mt.max_tip_error(r) == pytest.approx(0.3)


def test_torque_figures() -> None:
    r = synthetic()
    assert mt.peak_torque(r) == pytest.approx([1.0, 2.0])
    assert mt.torque_total_variation(r) == pytest.approx([20.0, 0.0])
    assert mt.control_energy(r) == pytest.approx(10 * (1 + 4) * 0.1)


def test_friction_use_and_slip() -> None:
    r = synthetic()
    assert mt.max_friction_use(r) == pytest.approx(1.2)
    assert mt.slip_ticks(r) == pytest.approx([0.8])
    s = mt.summary_record(r, transient=0.3)
    assert s["slip_ticks"] == 1 and s["after_transient"]["max_joint_error_rad"] == pytest.approx([0.1, 0.2])


def test_saturation_from_the_applied_torque() -> None:
    r = synthetic()
    limit = np.array([0.5, 5.0])
    r.signals["tau_applied"] = np.clip(r.tau, -limit, limit)
    assert mt.saturation_fraction(r) == pytest.approx([1.0, 0.0])  # joint 1 is at +-1 > 0.5 every tick
    assert mt.max_saturation(r) == pytest.approx(0.5)
    assert mt.peak_torque(r) == pytest.approx([0.5, 2.0])  # the applied torque, not the commanded
    s = mt.summary_record(r)
    assert s["saturation_fraction"] == pytest.approx([1.0, 0.0]) and s["max_saturation_Nm"] == pytest.approx(0.5)


def test_orientation_error_per_frame() -> None:
    r = synthetic()
    err = np.full((r.t.size, 2), np.nan)
    err[:, 0] = np.linspace(0.0, 0.3, r.t.size)
    r.signals["orientation_error"] = err
    assert mt.max_orientation_error(r) == [pytest.approx(0.3), None]
    assert mt.rms_orientation_error(r)[0] == pytest.approx(np.sqrt(np.mean(err[:, 0] ** 2)))
    assert mt.summary_record(r)["max_orientation_error_rad"][1] is None
    assert mt.max_tip_error_per_frame(r) == [pytest.approx(0.3), pytest.approx(0.0)]


def test_summary_is_a_flat_table_of_the_record() -> None:
    r = synthetic()
    r.meta["robot"] = {"joint_names": ["j1", "j2"]}
    rows = mt.summary_rows(r, transient=0.3)
    assert all(set(row) == set(mt.SUMMARY_COLUMNS) for row in rows)
    by = {(row["window"], row["metric"], row["item"]): row["value"] for row in rows}
    assert by["run", "max_joint_error_rad", "j1"] == pytest.approx(1.0)
    assert by["after_transient", "max_joint_error_rad", "j1"] == pytest.approx(0.1)
    assert by["run", "max_tip_error_per_frame_m", "a"] == pytest.approx(0.3)  # per tool frame
    assert by["run", "max_friction_use", ""] == pytest.approx(1.2)
    assert by["after_transient", "window_s", ""] == pytest.approx(0.3)
    assert {row["run"] for row in rows} == {"x"}
    # every number of the nested record is in the table once
    record = mt.summary_record(r, transient=0.3)
    count = sum(len(v) if isinstance(v, list) else 1 for k, v in record.items() if k != "after_transient")
    count += sum(len(v) if isinstance(v, list) else 1 for v in record["after_transient"].values())
    assert len(rows) == count


def test_summary_is_a_dataframe_with_pandas_and_records_without(monkeypatch: pytest.MonkeyPatch) -> None:
    a, b = synthetic(), synthetic()
    b.meta = {**b.meta, "run": "x_tuned"}
    monkeypatch.setitem(__import__("sys").modules, "pandas", None)
    rows = mt.summary([a, b])
    assert isinstance(rows, list) and {row["run"] for row in rows} == {"x", "x_tuned"}
    assert {row["run"] for row in mt.summary({"first": a})} == {"first"}
    with pytest.raises(InputError, match="metrics.summary takes runs"):
        mt.summary([a, "b.npz"])  # type: ignore[list-item]
    monkeypatch.undo()
    pd = pytest.importorskip("pandas")
    table = mt.summary([a, b])
    assert isinstance(table, pd.DataFrame) and list(table.columns) == list(mt.SUMMARY_COLUMNS)
    assert len(table) == len(rows)
    wide = table[(table.metric == "peak_torque_Nm") & (table.window == "run")].pivot(
        index="item", columns="run", values="value"
    )
    assert wide.loc["1", "x_tuned"] == pytest.approx(2.0)  # no joint names: entries by index
