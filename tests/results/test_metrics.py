"""Metrics on a result with known series."""

import numpy as np
import pytest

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
    s = mt.summary(r, transient=0.3)
    assert s["slip_ticks"] == 1 and s["after_transient"]["max_joint_error_rad"] == pytest.approx([0.1, 0.2])


def test_saturation_from_the_applied_torque() -> None:
    r = synthetic()
    limit = np.array([0.5, 5.0])
    r.signals["tau_applied"] = np.clip(r.tau, -limit, limit)
    assert mt.saturation_fraction(r) == pytest.approx([1.0, 0.0])  # joint 1 is at +-1 > 0.5 every tick
    assert mt.max_saturation(r) == pytest.approx(0.5)
    assert mt.peak_torque(r) == pytest.approx([0.5, 2.0])  # the applied torque, not the commanded
    s = mt.summary(r)
    assert s["saturation_fraction"] == pytest.approx([1.0, 0.0]) and s["max_saturation_Nm"] == pytest.approx(0.5)


def test_orientation_error_per_frame() -> None:
    r = synthetic()
    err = np.full((r.t.size, 2), np.nan)
    err[:, 0] = np.linspace(0.0, 0.3, r.t.size)
    r.signals["orientation_error"] = err
    assert mt.max_orientation_error(r) == [pytest.approx(0.3), None]
    assert mt.rms_orientation_error(r)[0] == pytest.approx(np.sqrt(np.mean(err[:, 0] ** 2)))
    assert mt.summary(r)["max_orientation_error_rad"][1] is None
    assert mt.max_tip_error_per_frame(r) == [pytest.approx(0.3), pytest.approx(0.0)]
