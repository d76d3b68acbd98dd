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


def contact_series() -> SimulationResult:
    """A hand-made contact-plant run: 45 ticks of 10 ms, the load a body turning
    about z (0.1 rad per tick) and moving, its tips at +-0.125 m along its e1.

    * the grasp starts at tick 10; the support lets go at tick 12;
    * tick 13: contact 1 in "slip" for one tick, tip 1 moved 50 nm on the load (and back);
    * ticks 20-22: contact 2 in "slip", tip 2 moves 1, 2, 3 um along the load's e3 and stays;
    * ticks 25-28 both contacts open (4 ticks), tick 29 stick, ticks 30-39 open or lost:
      and on: dropped at 0.30 s; after it, at tick 42, a slip state and a 1 m jump of tip 1 (the fall);
    * the deepest violation 0.25 mm, at tick 17.
    """
    n = 45
    t = np.arange(n) * 0.01
    r = synthetic()
    angle = 0.1 * np.arange(n)
    quat = np.column_stack([np.zeros(n), np.zeros(n), np.sin(angle / 2), np.cos(angle / 2)])  # (x, y, z, w)
    centre = np.column_stack([0.01 * np.arange(n), np.zeros(n), -0.001 * np.arange(n)])
    on_load = np.tile(np.array([[0.125, 0.0, 0.0], [-0.125, 0.0, 0.0]]), (n, 1, 1))
    on_load[13, 0, 2] += 5e-8
    on_load[20:, 1, 2] += np.concatenate([[1e-6, 2e-6], np.full(n - 22, 3e-6)])
    on_load[42:, 0, 2] += 1.0
    R = np.stack([[[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]] for a in angle])
    tips = centre[:, None, :] + np.einsum("nij,nkj->nki", R, on_load)
    states = np.zeros((n, 2), dtype=np.int8)  # stick
    states[:10] = 2  # open before the grasp
    states[13, 0] = 1
    states[20:23, 1] = 1
    states[25:29] = 2
    states[30:] = [2, 3]
    states[42, 0] = 1  # after the drop: not a slip of the load
    violation = np.zeros(n)
    violation[17] = 2.5e-4
    violation[5] = 1e-4
    supported = np.arange(n) < 12
    return SimulationResult(
        t=t,
        q=np.zeros((n, 2)),
        v=np.zeros((n, 2)),
        q_ref=np.zeros((n, 2)),
        v_ref=np.zeros((n, 2)),
        a_ref=np.zeros((n, 2)),
        tau=np.zeros((n, 2)),
        disturbance=np.zeros((n, 2)),
        tip_positions=tips,
        tip_references=tips.copy(),
        load_position=centre,
        load_reference=centre.copy(),
        contact_forces=np.zeros((n, 2, 3)),
        friction_use=np.full((n, 2), 0.5),
        grasp_active=t >= 0.1 - 1e-12,
        lyapunov=np.full(n, np.nan),
        signals={
            "load_quaternion": quat,
            "contact_state": states,
            "load_supported": supported,
            "contact_violation": violation,
        },
        meta=r.meta,
    )


def test_contact_metrics_on_a_hand_made_run() -> None:
    r = contact_series()
    assert mt.load_dropped(r) == pytest.approx(0.30)  # not 0.25: ticks 25-28 are only 4
    # From 50 ms after the grasp start (tick 15) to the drop: tip 2's 3 um on the load;
    # the 50 nm at tick 13 is before it, the fall after the drop is not slip.
    assert mt.max_load_slip(r) == pytest.approx(3e-6, rel=1e-6)
    assert mt.max_load_slip(r, settle=0.0) == pytest.approx(3e-6, rel=1e-6)  # the 50 nm is less
    assert mt.max_contact_violation(r) == pytest.approx(2.5e-4)
    # One slip: ticks 20-22 (3 um); the one-tick 50 nm blip and the slip state after the drop are none.
    assert mt.load_slips(r) == [(20, 22, pytest.approx(3e-6, rel=1e-6))]
    assert mt.slip_ticks(r) == pytest.approx([0.20, 0.21, 0.22])
    s = mt.summary_record(r)
    assert s["slip_ticks"] == 3 and s["load_dropped"] == pytest.approx(0.30)
    assert s["max_load_slip_m"] == pytest.approx(3e-6, rel=1e-6)
    assert s["max_contact_violation_m"] == pytest.approx(2.5e-4)
    # The rule's distance: 3 um is over 2.5 um, not over 4 um.
    assert len(mt.load_slips(r, distance=2.5e-6)) == 1 and mt.load_slips(r, distance=4e-6) == []


def test_contact_metrics_without_a_drop_or_a_body() -> None:
    r = contact_series()
    r.signals["contact_state"][30:] = 0  # held to the end
    r.signals["contact_state"][42, 0] = 1
    assert mt.load_dropped(r) is None
    # Then tip 1's 1 m jump at tick 42 (with a slip state) counts: the largest slip, and a slip.
    assert mt.max_load_slip(r) == pytest.approx(1.0, rel=1e-6)
    assert [s.first for s in mt.load_slips(r)] == [20, 42]
    plain = synthetic()  # the planned-force plant: no body, no contact signals
    assert np.isnan(mt.max_load_slip(plain)) and np.isnan(mt.max_contact_violation(plain))
    assert mt.load_dropped(plain) is None and mt.load_slips(plain) is None
