"""The dual-UR5 example on the contact plant: the DSC grasps the 1 kg box,
lifts it 0.2 m and carries it, held by friction alone (docs/contact.md, "Dual UR5")."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from dsc_framework.config import load_scenario, prepare, run
from dsc_framework.errors import LoadEventWarning
from dsc_framework.model.robots import has_example_robot_data
from dsc_framework.results import metrics as mt

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
needs_erd = pytest.mark.skipif(
    not has_example_robot_data(),
    reason="example-robot-data is not installed (optional: pip install 'dsc_framework[robots]')",
)


@pytest.mark.slow
@needs_erd
def test_the_dsc_carries_the_box_on_the_contact_plant() -> None:
    # The whole 2 s example (grasp at 0.6 s, lift by 1.3 s, carry to 2 s): about 4 s on the Python engine.
    scn = load_scenario(EXAMPLES / "dual_ur5_box.toml").with_options(simulation={"plant_load": "contact"})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = run(prepare(scn), "dsc", engine="python")
    events = [w.message.event for w in caught if isinstance(w.message, LoadEventWarning)]
    assert "drop" not in events and mt.load_dropped(res) is None
    k0 = int(np.flatnonzero(res.grasp_active)[0])
    assert res.t[k0] == pytest.approx(0.6)
    supported = res.signals["load_supported"]
    assert supported[k0] and not supported[k0 + 50 :].any()  # let go within 50 ms, into the two contacts
    # Both contacts carry the planned squeeze: m g safety / (2 mu) = 14.7 N. The noise moves each
    # tick's normal force between 9.7 and 17.4 N; its median from 0.1 s after the grasp start is
    # within 1 % of the plan (measured 14.82 and 14.84 N); the bound is 2 %.
    median = np.median(res.signals["contact_normal"][k0 + 100 :], axis=0)
    assert median == pytest.approx([9.81 * 1.5 / (2 * 0.5)] * 2, rel=0.02)
    # Lifted 0.2 m and carried on its reference. Measured: the box within 0.22 mm of it, the
    # tips 0.142 mm over the box (its slip, driven by the noise on the wrist-3 joints, whose axes
    # are the grasp normal), tips 8e-9 m into it. Bounds: about 3 times those.
    rise = res.load_position[-1, 2] - res.load_position[k0, 2]
    assert rise == pytest.approx(0.2, abs=1e-3)
    assert np.linalg.norm(res.load_position[k0:] - res.load_reference[k0:], axis=1).max() < 7e-4
    assert mt.max_load_slip(res) < 0.5e-3
    assert mt.max_contact_violation(res) < 3e-8
    # The tips stay the box's width apart (0.3 m): no opening, no crushing.
    width = np.linalg.norm(res.tip_positions[k0:, 0] - res.tip_positions[k0:, 1], axis=1)
    assert np.abs(width - 0.3).max() < 3e-4  # measured 0.11 mm, at the grasp start
