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
